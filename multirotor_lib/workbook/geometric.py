"""Workbook exercise 5: the course template's geometric controller block, written by the student as a function.

The student writes ``geometric_controller(t, state, reference, params, memory) -> [u_T, tau_x, tau_y, tau_z]``
(``simulate``'s Python-function form): ``state.p, .v, .R, .w`` the measured state, ``reference.p_d, .v_d,
.a_d, .psi_d`` the plan's row, ``params`` (:func:`course_params`: ``m, g, Ts, I_b, K_p, K_v, K_R, K_w``) and
``memory``, a dict the function keeps between samples (:func:`initial_memory`: ``R_d_prev = I``,
``w_d_prev = 0`` for the template's backward differences). The template's one-step output delays
(``u_T`` starting at 12 N) are the plant's side and are added here (:func:`with_template_delays`).

:func:`check_geometric_controller` flies it on the course's trajectory with ``simulate`` (interpreted),
flies the library's ``GeometricController.course_template()`` alongside, plots both flights on the
same axes and, when they differ, feeds the reference flight's states to the student's function sample by
sample and names the term that differs (a missing ``omega_d`` in ``e_omega`` or in the feedforward, the
gyroscopic term, a sign of ``e_R``); a flight that diverges is reported with its time and cause.
"""
import functools
from types import SimpleNamespace

import numpy as np

from .. import planning as _planning
from .. import simulation as _simulation
from ..config import FAST_MODE
from ..controllers.geometric import GeometricController
from .feedback import CheckFailed, Report, call, compare_plot, show, student_flight

EXERCISE = "geometric controller"


def course_params(controller=None):
    """The template's constants for the student's function: ``m, g, Ts, I_b`` and the seed's gains (3x3)."""
    c = GeometricController.course_template() if controller is None else controller
    return SimpleNamespace(m=c.mass, g=c.gravity, Ts=1e-3, I_b=c.inertia.copy(), K_p=c.K_p.copy(), K_v=c.K_v.copy(),
                           K_R=c.K_R.copy(), K_w=c.K_w.copy())


def initial_memory():
    """The template's backward differences start from ``R_bd(-1) = I`` and ``w_d(-1) = 0``."""
    return {"R_d_prev": np.eye(3), "w_d_prev": np.zeros(3)}


def with_template_delays(geometric_controller, initial_thrust=12.0):
    """The student's block inside the template: its command goes out one sample late (u_T from 12 N, tau from 0)."""
    def template(t, state, reference, params, memory):
        command = np.asarray(geometric_controller(t, state, reference, params, memory["student"]), dtype=float)
        out, memory["command"] = memory["command"], command
        return out
    template.__name__ = getattr(geometric_controller, "__name__", "geometric_controller")
    template.initial = lambda: {"student": initial_memory(), "command": np.array([initial_thrust, 0.0, 0.0, 0.0])}
    return template


@functools.lru_cache(maxsize=1)
def _course_template():
    """``GeometricController.course_template()``, built once (building it checks every gain: ms per call)."""
    return GeometricController.course_template()


def reference_command(t, state, reference, params, memory):
    """The library's template controller as such a function: its undelayed ``[u_T, tau]`` for this sample.

    Calls the compiled kernel of ``GeometricController.course_template()`` (its own state kept in
    ``memory["kernel"]``); ``params`` is not read (the template's own constants).
    """
    from ..controllers.geometric import LOG_LAYOUT
    c = _course_template()
    if "kernel" not in memory:
        memory["kernel"] = c.initial_memory()
    row = _planning.REFERENCE_LAYOUT.pack(**{name: getattr(reference, name) for name, _ in _planning.REFERENCE_LAYOUT})
    out_cmd, out_log = np.zeros(4), np.zeros(LOG_LAYOUT.size)
    kernel = getattr(c.kernel, "__func__", c.kernel)   # a class attribute binds
    status = kernel(0, float(t), 1e-3, *(np.ascontiguousarray(x, dtype=float) for x in (state.p, state.v, state.R,
                                                                                          state.w)),
                      row, np.zeros(4), c.params, memory["kernel"], out_cmd, out_log)
    if status:
        raise ValueError(c.status_messages.get(status, f"status {status}"))
    logged = LOG_LAYOUT.unpack(out_log)
    return np.concatenate([[float(logged["u_T_now"])], logged["tau_now"]])


def reference_flight(t_final):
    return _simulation.simulate(GeometricController.course_template(), _planning.course_trajectory(), t_final=t_final)


def fly(geometric_controller, t_final):
    """The student's controller flown on the course's trajectory (the template's plant and delays)."""
    template = with_template_delays(geometric_controller)
    c = GeometricController.course_template()
    return _simulation.simulate(template, _planning.course_trajectory(), t_final=t_final, params=course_params(c),
                                memory=template.initial(), mass=c.mass, inertia=c.inertia)


def _vee(S):
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def probe(geometric_controller, flight, samples):
    """The student's undelayed commands on the reference flight's states, sample by sample (fresh memory)."""
    params, memory = course_params(), initial_memory()
    names = [name for name, _ in _planning.REFERENCE_LAYOUT]
    out = np.empty((samples, 4))
    for k in range(samples):
        state = SimpleNamespace(p=flight.p[k].copy(), v=flight.v[k].copy(), R=flight.R[k].copy(), w=flight.w[k].copy())
        reference = SimpleNamespace(**{name: np.array(getattr(flight.reference, _REFERENCE_FIELDS[name])[k])
                                       for name in names})
        out[k] = np.asarray(call(geometric_controller, flight.t[k], state, reference, params, memory,
                                 exercise=EXERCISE), dtype=float).reshape(4)
    return out


_REFERENCE_FIELDS = {"p_d": "p", "v_d": "v", "a_d": "a", "j_d": "j", "s_d": "s", "psi_d": "psi",
                     "psi_d_dot": "psi_dot", "psi_d_ddot": "psi_ddot"}


def _diagnose(mine, flight, samples):
    """The sentence naming the term by which the student's torque differs from the reference's, or None."""
    c = GeometricController.course_template()
    I, K_R, K_w = c.inertia, c.K_R, c.K_w
    tau_ref, u_ref = flight.tau_now[:samples], flight.u_T_now[:samples]
    R, w = flight.R[:samples], flight.w[:samples]
    R_d, w_d, w_d_dot, e_R = flight.R_d[:samples], flight.w_d[:samples], flight.w_d_dot[:samples], flight.e_R[:samples]
    if not np.allclose(mine[:, 0], u_ref, rtol=1e-6, atol=1e-9):
        if np.allclose(mine[:, 0], -u_ref, rtol=1e-6, atol=1e-9):
            return "u_T has the wrong sign: u_T = -A^T R_b e3 (A points down-ish, the thrust up along -z_b)"
        return (f"your u_T differs from the template's at t = {flight.t[np.argmax(np.abs(mine[:, 0] - u_ref) > 1e-6)]:.3f} s: "
                "A = -K_p e_p - K_v e_v - m g e3 + m p_ddot_d and u_T = -A^T R_b e3")
    RtRd = np.einsum("nji,njk->nik", R, R_d)
    w_d_body = np.einsum("nij,nj->ni", RtRd, w_d)
    feedforward = -np.einsum("ij,nj->ni", I, np.cross(w, w_d_body) - np.einsum("nij,nj->ni", RtRd, w_d_dot))
    candidates = {
        "your torque lacks the omega_d feedforward -I_b (S(w) R_b^T R_bd w_d - R_b^T R_bd w_d_dot) "
        "(and uses e_w = w): the attitude loop then damps the very rotation it must follow":
            tau_ref - feedforward - w_d_body @ K_w.T,
        "your torque lacks the omega_d feedforward -I_b (S(w) R_b^T R_bd w_d - R_b^T R_bd w_d_dot)":
            tau_ref - feedforward,
        "your e_w ignores omega_d: e_w = w - R_b^T R_bd w_d":
            tau_ref - w_d_body @ K_w.T,
        "the gyroscopic term S(w) I_b w is missing": tau_ref - np.cross(w, w @ I.T),
        "e_R has the wrong sign: e_R = 1/2 (R_bd^T R_b - R_b^T R_bd)^v": tau_ref + 2 * e_R @ K_R.T,
    }
    scale = np.abs(tau_ref).max() + 1e-12
    for sentence, candidate in candidates.items():
        if np.allclose(mine[:, 1:], candidate, rtol=1e-5, atol=1e-7 * scale):
            return sentence
    k = int(np.argmax(np.abs(mine[:, 1:] - tau_ref).max(axis=1) > 1e-7 * scale))
    return (f"your torque differs from the template's from t = {flight.t[k]:.3f} s "
            f"(yours {np.round(mine[k, 1:], 5).tolist()} N m); check R_bd, the backward differences for w_d, w_d_dot "
            "(R_bd(-1) = I, w_d(-1) = 0) and tau = -K_R e_R - K_w e_w + S(w) I_b w - I_b (S(w) R^T R_bd w_d - "
            "R^T R_bd w_d_dot)")


def check_geometric_controller(geometric_controller, *, t_final=None, plot=True):
    """Fly ``geometric_controller`` on the course's trajectory; compare with the template flight, say what differs."""
    t_final = (4.0 if FAST_MODE else 30.0) if t_final is None else t_final
    report = Report(f"{EXERCISE} ({t_final:g} s of the course's flight)")
    flight = reference_flight(t_final)
    mine, problem = student_flight(
        lambda: fly(geometric_controller, t_final), subject="your controller",
        not_written=(f"{EXERCISE}: geometric_controller is not written yet (it raises NotImplementedError): "
                     "replace the stub's `raise NotImplementedError()` by your code"))
    n = min(len(mine.t), len(flight.t)) if mine is not None else 0
    if problem is None:
        gap = np.abs(mine.p[:n] - flight.p[:n]).max()
        if gap < 1e-9:
            report.passed(f"flies the template's flight: position within {gap:.1g} m of the companion's, final "
                          f"|e_p| = {np.abs(flight.e_p[-1]).max():.2g} m")
        else:
            report.failed(f"your flight leaves the template's by {gap:.3g} m; "
                          + _diagnose(probe(geometric_controller, flight, min(n, 400)), flight, min(n, 400)))
    else:
        report.failed(problem)
    if plot and mine is not None and n > 1:
        curves = [(mine.p[:n, i], flight.p[:n, i]) for i in range(3)] + [(mine.u_T[:n], flight.u_T[:n])]
        fig = compare_plot(flight.t[:n], curves, xlabel="t [s]", ylabels=["x [m]", "y [m]", "z [m] (NED)", "u_T [N]"],
                           title="your geometric controller and the template's, on the course's trajectory")
        show(fig, plot)
    return report.conclude()

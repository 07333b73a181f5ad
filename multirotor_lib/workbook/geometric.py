"""Workbook exercise 5: the course template's geometric controller block, written by the student as a function.

The student writes ``geometric_controller(t, state, reference, params, memory) -> [u_T, tau_x, tau_y, tau_z]``
(``simulate``'s Python-function form): ``state.p, .v, .R, .w`` the measured state, ``reference.p_d, .v_d,
.a_d, .psi_d`` the plan's row, ``params`` (:func:`course_params`: ``m, g, Ts, I_b, K_p, K_v, K_R, K_w``) and
``memory``, a dict the function keeps between samples (:func:`initial_memory`: ``R_d_prev = I``,
``w_d_prev = 0`` for the template's backward differences). The template's one-step output delays
(``u_T`` starting at 12 N) are the plant's side and are added here (:func:`with_template_delays`).

:func:`check_geometric_controller` first calls the student's function on probe samples (:func:`probes`)
that each make some terms of the law non-zero, and names the term a mistake lies in (:data:`SLIPS`); then
it flies it on the course's trajectory with ``simulate`` (interpreted), flies the library's
``GeometricController.course_template()`` alongside and plots both flights on the same axes; a flight
that diverges is reported with its time and cause, after the term the probes found.

The terms of the law and the probe that catches each (every probe also checks the memory it leaves):

* ``A = -K_p e_p - K_v e_v - m g e3 + m p_ddot_d``: "a position and velocity error" (``-K_p e_p``,
  ``-K_v e_v`` missing or with ``p_d - p``: named), every probe (gravity's sign: named), "along the plan"
  (``m p_ddot_d`` missing: named);
* ``u_T = -A^T R_b e3``: "attitude away from R_d" (``u_T = |A|``, which equals it only when R = R_d, and
  the sign: named);
* ``R_d`` from ``z_bd = -A/|A|`` and ``psi_d``: "along the plan" (``psi_d`` = 20 deg there at the end);
* ``e_R = 1/2 (R_d^T R - R^T R_d)^v``: "attitude away from R_d" (its sign, the 1/2: named);
* ``e_w = w - R^T R_d w_d``: "a turning reference" (``w_d`` ignored, ``w_d`` not rotated into the body:
  named);
* ``S(w) I_b w``: "spinning" (missing, wrong sign: named);
* ``-I_b (S(w) R^T R_d w_d - R^T R_d w_d_dot)``: "a turning reference" (the whole feedforward, either of
  its two parts: named);
* ``w_d, w_d_dot`` by backward differences from ``memory`` (``R_d_prev``, ``w_d_prev``) and the memory
  stored for the next sample: "a turning reference" and the memory after each probe (named);
* state kept outside ``memory`` (a global): the same probe called twice (named).
"""
import functools
from types import SimpleNamespace

import numpy as np

from multirotor_lib.physics import planning as _planning
from multirotor_lib.sim import simulation as _simulation
from multirotor_lib import config as _config
from multirotor_lib.controllers.geometric import GeometricController
from multirotor_lib.workbook.feedback import (CheckFailed, Report, as_array, call, check, compare_plot,
                                              function_name, show, state_note, student_flight)

EXERCISE = "geometric controller"
#: The flight of the check in a notebook [s] (4 s in fast mode): 6 s of the plan, interpreted, about 2 s.
FLIGHT_SECONDS = 6.0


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
    name = function_name(geometric_controller)

    def template(t, state, reference, params, memory):
        command = as_array(call(geometric_controller, t, state, reference, params, memory["student"], exercise=EXERCISE),
                           (4,), what=f"your {name}'s command at t = {t:.3f} s", exercise=EXERCISE,
                           hint="[u_T, tau_x, tau_y, tau_z]")
        out, memory["command"] = memory["command"], command
        return out
    template.__name__ = name
    template.initial = lambda: {"student": initial_memory(), "command": np.array([initial_thrust, 0.0, 0.0, 0.0])}
    return template


@functools.lru_cache(maxsize=1)
def _course_template():
    """``GeometricController.course_template()``, built once (building it checks every gain: ms per call)."""
    return GeometricController.course_template()


def _kernel_sample(t, state, reference, kernel_memory, params=None):
    """One sample of the library's template kernel: its log (``u_T_now, tau_now, e_R, R_d, w_d, w_d_dot, A``...)
    as a dict; ``kernel_memory`` (its :data:`MEMORY_LAYOUT` vector) is updated in place."""
    from multirotor_lib.controllers.geometric import LOG_LAYOUT
    c = _course_template()
    row = _planning.REFERENCE_LAYOUT.pack(**{name: getattr(reference, name) for name, _ in _planning.REFERENCE_LAYOUT})
    out_cmd, out_log = np.zeros(4), np.zeros(LOG_LAYOUT.size)
    kernel = getattr(c.kernel, "__func__", c.kernel)   # a class attribute binds
    status = kernel(0, float(t), 1e-3, *(np.ascontiguousarray(x, dtype=float) for x in (state.p, state.v, state.R,
                                                                                          state.w)),
                    row, np.zeros(4), c.params if params is None else params, kernel_memory, out_cmd, out_log)
    if status:
        raise ValueError(c.status_messages.get(status, f"status {status}"))
    return LOG_LAYOUT.unpack(out_log)


def reference_command(t, state, reference, params, memory):
    """The library's template controller as such a function: its undelayed ``[u_T, tau]`` for this sample.

    Calls the compiled kernel of ``GeometricController.course_template()`` on the backward differences'
    state in ``memory`` (``R_d_prev``, ``w_d_prev``, :func:`initial_memory`), which it updates like the
    student's function must; ``params`` is not read (the template's own constants).
    """
    from multirotor_lib.controllers.geometric import MEMORY_LAYOUT
    kernel_memory = MEMORY_LAYOUT.pack(command=np.zeros(4), R_d_prev=memory.get("R_d_prev", np.eye(3)),
                                       w_d_prev=memory.get("w_d_prev", np.zeros(3)))
    logged = _kernel_sample(t, state, reference, kernel_memory)
    stored = MEMORY_LAYOUT.unpack(kernel_memory)
    memory["R_d_prev"], memory["w_d_prev"] = stored["R_d_prev"].copy(), stored["w_d_prev"].copy()
    return np.concatenate([[float(logged["u_T_now"])], logged["tau_now"]])


def reference_flight(t_final):
    return _simulation.simulate(GeometricController.course_template(), _planning.course_trajectory(), t_final=t_final)


def fly(geometric_controller, t_final):
    """The student's controller flown on the course's trajectory (the template's plant and delays)."""
    template = with_template_delays(geometric_controller)
    c = GeometricController.course_template()
    return _simulation.simulate(template, _planning.course_trajectory(), t_final=t_final, params=course_params(c),
                                memory=template.initial(), plant=_simulation.Plant(mass=c.mass, inertia=c.inertia))


_REFERENCE_FIELDS = {"p_d": "p", "v_d": "v", "a_d": "a", "j_d": "j", "s_d": "s", "psi_d": "psi",
                     "psi_d_dot": "psi_dot", "psi_d_ddot": "psi_ddot"}


#: The slips the probes name, by the term they lie in: {term: the sentence the student reads}.
SLIPS = {
    "u_T = |A|": "u_T = |A| is the thrust only while R_b = R_bd: with the attitude away from R_bd the template's "
                 "thrust is u_T = -A^T R_b e3 = |A| z_bd^T z_b (it shrinks with the attitude error)",
    "u_T sign": "u_T has the wrong sign: u_T = -A^T R_b e3 (A points down-ish, the thrust up along -z_b)",
    "K_p e_p": "A lacks the position feedback -K_p e_p, e_p = p - p_d: A = -K_p e_p - K_v e_v - m g e3 + m p_ddot_d",
    "e_p sign": "e_p has the wrong sign: e_p = p - p_d (A = -K_p e_p - ...)",
    "K_v e_v": "A lacks the velocity feedback -K_v e_v, e_v = v - v_d: A = -K_p e_p - K_v e_v - m g e3 + m p_ddot_d",
    "e_v sign": "e_v has the wrong sign: e_v = v - v_d (A = ... - K_v e_v ...)",
    "m p_ddot_d": "A lacks the feedforward m p_ddot_d (reference.a_d): A = -K_p e_p - K_v e_v - m g e3 + m p_ddot_d",
    "gravity": "gravity enters A with the wrong sign: in NED gravity is +g e3, so A = ... - m g e3 + m p_ddot_d",
    "e_R sign": "e_R has the wrong sign: e_R = 1/2 (R_bd^T R_b - R_b^T R_bd)^v",
    "e_R half": "e_R lacks the 1/2: e_R = 1/2 (R_bd^T R_b - R_b^T R_bd)^v",
    "omega_d in e_w and tau": "your torque lacks the omega_d feedforward -I_b (S(w) R_b^T R_bd w_d - R_b^T R_bd w_d_dot) "
                              "and uses e_w = w: the attitude loop then damps the very rotation it must follow",
    "omega_d feedforward": "your torque lacks the omega_d feedforward -I_b (S(w) R_b^T R_bd w_d - R_b^T R_bd w_d_dot)",
    "w_d_dot feedforward": "your feedforward lacks its w_d_dot part: tau = ... - I_b (S(w) R_b^T R_bd w_d - "
                           "R_b^T R_bd w_d_dot)",
    "S(w) w_d feedforward": "your feedforward lacks its S(w) R_b^T R_bd w_d part: tau = ... - I_b (S(w) R_b^T R_bd w_d - "
                            "R_b^T R_bd w_d_dot)",
    "omega_d in e_w": "your e_w ignores omega_d: e_w = w - R_b^T R_bd w_d",
    "omega_d frame": "your e_w uses w_d without turning it into the body frame: e_w = w - R_b^T R_bd w_d",
    "gyroscopic": "the gyroscopic term S(w) I_b w is missing from tau",
    "gyroscopic sign": "the gyroscopic term has the wrong sign: tau = ... + S(w) I_b w (w x I_b w)",
    "memory": "your function does not store R_bd and w_d in memory for the next sample (memory['R_d_prev'] = R_bd, "
              "memory['w_d_prev'] = w_d): the next sample's backward differences need them",
}


def _rotation(v):
    """``exp(S(v))`` (Rodrigues)."""
    v = np.asarray(v, dtype=float)
    angle = np.linalg.norm(v)
    if angle == 0.0:
        return np.eye(3)
    k = v / angle
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K


class _Probe:
    """One probe sample: the state, the plan's row, the memory given, and the template's answer to them."""

    def __init__(self, what, t, p_error, v_error, R, w, memory):
        from multirotor_lib.controllers.geometric import MEMORY_LAYOUT
        row = _planning.course_trajectory().sample(np.array([t]))
        self.what, self.t = what, float(t)
        self.reference = {name: np.array(getattr(row, field)[0]) for name, field in _REFERENCE_FIELDS.items()}
        level = _kernel_sample(t, SimpleNamespace(p=self.reference["p_d"], v=self.reference["v_d"], R=np.eye(3),
                                                  w=np.zeros(3)), self.ref(), _course_template().initial_memory())
        self.state = {"p": self.reference["p_d"] + p_error, "v": self.reference["v_d"] + v_error,
                      "R": (level["R_d"] if R is None else R).copy(), "w": np.asarray(w, dtype=float)}
        start = _kernel_sample(t, self.st(), self.ref(), _course_template().initial_memory())
        R_d = start["R_d"]
        if memory == "initial":
            self.memory = initial_memory()
        elif memory == "at R_d":                      # the reference at rest: w_d = 0, w_d_dot = 0
            self.memory = {"R_d_prev": R_d.copy(), "w_d_prev": np.zeros(3)}
        else:                                         # turning: w_d about [0.3, -0.2, 0.5] rad/s, w_d_dot about 1e3 x
            self.memory = {"R_d_prev": R_d @ _rotation(-1e-3 * np.array([0.3, -0.2, 0.5])),
                           "w_d_prev": np.array([0.28, -0.21, 0.52])}
        self.kernel_memory = MEMORY_LAYOUT.pack(command=[12.0, 0.0, 0.0, 0.0], **self.memory)
        after = self.kernel_memory.copy()
        self.log = _kernel_sample(t, self.st(), self.ref(), after)
        stored = MEMORY_LAYOUT.unpack(after)
        self.R_d_next, self.w_d_next = stored["R_d_prev"], stored["w_d_prev"]
        self.command = np.concatenate([[float(self.log["u_T_now"])], self.log["tau_now"]])

    def st(self, **changes):
        return SimpleNamespace(**{k: np.array(v) for k, v in {**self.state, **changes}.items()})

    def ref(self, **changes):
        return SimpleNamespace(**{k: np.array(v) for k, v in {**self.reference, **changes}.items()})

    def arguments(self):
        """Fresh arguments for the student's function (it may change any of them)."""
        return (self.t, self.st(), self.ref(), course_params(),
                {k: np.array(v) for k, v in self.memory.items()})

    def rerun(self, *, state=None, reference=None, gravity=None):
        """The template's command with one input changed (the command of a slip that amounts to it)."""
        from multirotor_lib.controllers.geometric import PARAMS_LAYOUT
        params = _course_template().params.copy()
        if gravity is not None:
            params[PARAMS_LAYOUT.offsets.gravity] = gravity
        try:
            log = _kernel_sample(self.t, state or self.st(), reference or self.ref(), self.kernel_memory.copy(), params)
        except ValueError:
            return None
        return np.concatenate([[float(log["u_T_now"])], log["tau_now"]])

    def slips(self):
        """{term of :data:`SLIPS`: the command a function with that one slip gives on this probe}."""
        c = _course_template()
        log, p, v = self.log, self.state["p"], self.state["v"]
        R, w = self.state["R"], self.state["w"]
        u, tau = self.command[0], self.command[1:]
        RtRd = R.T @ log["R_d"]
        w_d_body = RtRd @ log["w_d"]
        spin_ff, rate_ff = np.cross(w, w_d_body), RtRd @ log["w_d_dot"]
        gyro = np.cross(w, c.inertia @ w)
        torque = lambda t_: np.concatenate([[u], t_])    # noqa: E731
        return {
            "u_T = |A|": np.concatenate([[np.linalg.norm(log["A"])], tau]),
            "u_T sign": np.concatenate([[-u], tau]),
            "K_p e_p": self.rerun(state=self.st(p=self.reference["p_d"])),
            "e_p sign": self.rerun(state=self.st(p=2 * self.reference["p_d"] - p)),
            "K_v e_v": self.rerun(state=self.st(v=self.reference["v_d"])),
            "e_v sign": self.rerun(state=self.st(v=2 * self.reference["v_d"] - v)),
            "m p_ddot_d": self.rerun(reference=self.ref(a_d=np.zeros(3))),
            "gravity": self.rerun(gravity=-c.gravity),
            "e_R sign": torque(tau + 2 * c.K_R @ log["e_R"]),
            "e_R half": torque(tau - c.K_R @ log["e_R"]),
            "omega_d in e_w and tau": torque(tau + c.inertia @ (spin_ff - rate_ff) - c.K_w @ w_d_body),
            "omega_d feedforward": torque(tau + c.inertia @ (spin_ff - rate_ff)),
            "w_d_dot feedforward": torque(tau - c.inertia @ rate_ff),
            "S(w) w_d feedforward": torque(tau + c.inertia @ spin_ff),
            "omega_d in e_w": torque(tau - c.K_w @ w_d_body),
            "omega_d frame": torque(tau - c.K_w @ (w_d_body - log["w_d"])),
            "gyroscopic": torque(tau - gyro),
            "gyroscopic sign": torque(tau - 2 * gyro),
        }


@functools.lru_cache(maxsize=1)
def probes():
    """The probe samples (each makes some terms of the law non-zero; module docstring)."""
    tilt = _rotation([0.3, -0.2, 0.1])
    return (
        _Probe("the template's first sample (level at p_d(0), memory as initial_memory())", 0.0, 0, 0, np.eye(3),
               np.zeros(3), "initial"),
        _Probe("a position and velocity error (e_p = [0.2, -0.1, 0.3] m, e_v = [0.1, 0.2, -0.1] m/s), level, at rest",
               0.0, np.array([0.2, -0.1, 0.3]), np.array([0.1, 0.2, -0.1]), np.eye(3), np.zeros(3), "at R_d"),
        _Probe("the attitude away from R_d (R_b != R_bd), at rest", 0.0, 0, 0, tilt, np.zeros(3), "at R_d"),
        _Probe("spinning (w = [0.4, -0.3, 0.6] rad/s) at R_b = R_bd", 0.0, 0, 0, None, np.array([0.4, -0.3, 0.6]),
               "at R_d"),
        _Probe("a turning reference (memory gives w_d about [0.3, -0.2, 0.5] rad/s and w_d_dot != 0), R_b != R_bd, "
               "w != w_d", 0.0, 0, 0, _rotation([0.1, 0.05, -0.1]), np.array([0.2, 0.1, -0.3]), "turning"),
        _Probe("along the plan at t = 5 s (v_d, a_d, psi_d non-zero) with small errors", 5.0,
               np.array([0.05, -0.03, 0.02]), np.array([-0.02, 0.04, 0.01]), None, np.array([0.05, -0.02, 0.03]),
               "turning"),
    )


def _near(a, b):
    if b is None:
        return False
    scale = max(float(np.abs(b).max()), 1.0)
    return bool(np.allclose(a, b, rtol=1e-6, atol=1e-9 * scale))


def _stored(memory, key, expected):
    try:
        return bool(np.allclose(np.asarray(memory[key], dtype=float), expected, rtol=1e-6, atol=1e-9))
    except (KeyError, TypeError, ValueError):
        return False


def diagnose_terms(geometric_controller):
    """Call the student's function on :func:`probes`: ``(passed, message)``, the probes it answers like the
    template and the sentence naming the term of the first mistake (None when every probe passes)."""
    name = function_name(geometric_controller)
    answers = []
    for pr in probes():
        args = pr.arguments()
        try:
            answer = call(geometric_controller, *args, exercise=EXERCISE)
        except CheckFailed as error:
            if "not written yet" in str(error):
                raise
            raise CheckFailed(f"{error} (the probe: {pr.what}, t = {pr.t:g} s)", exercise=EXERCISE) from None
        command = as_array(answer, (4,), what=f"your {name}'s command on the probe {pr.what}", exercise=EXERCISE,
                           hint="[u_T, tau_x, tau_y, tau_z]")
        answers.append((pr, command, args[-1]))
    wrong = [(pr, command) for pr, command, _ in answers if not _near(command, pr.command)]
    passed = [pr.what for pr, command, _ in answers if _near(command, pr.command)]
    if not wrong:
        for pr, _, memory in answers:
            if not (_stored(memory, "R_d_prev", pr.R_d_next) and _stored(memory, "w_d_prev", pr.w_d_next)):
                return passed, f"on the probe {pr.what}: {SLIPS['memory']}"
        return passed, None
    note = state_note(geometric_controller, wrong[0][0].arguments, exercise=EXERCISE)
    prefix = f"{note}; " if note else ""
    slips = [pr.slips() for pr, _, _ in answers]
    for term, sentence in SLIPS.items():
        if term != "memory" and all(_near(command, slip.get(term)) for (_, command, _), slip in zip(answers, slips)):
            return passed, prefix + sentence
    pr, command = wrong[0]
    parts = []
    if not _near(command[:1], pr.command[:1]):
        parts.append(f"your u_T is {command[0]:.6g} N, the template's {pr.command[0]:.6g} N")
    if not _near(command[1:], pr.command[1:]):
        parts.append(f"your tau is {np.round(command[1:], 5).tolist()} N m, the template's "
                     f"{np.round(pr.command[1:], 5).tolist()}")
    return passed, (prefix + f"on the probe {pr.what}: " + "; ".join(parts) + " (A = -K_p e_p - K_v e_v - m g e3 + "
                    "m p_ddot_d, u_T = -A^T R_b e3, e_R = 1/2 (R_bd^T R_b - R_b^T R_bd)^v, e_w = w - R_b^T R_bd w_d, "
                    "tau = -K_R e_R - K_w e_w + S(w) I_b w - I_b (S(w) R_b^T R_bd w_d - R_b^T R_bd w_d_dot))")


@check
def check_geometric_controller(geometric_controller, *, t_final=None, plot=True):
    """Probe ``geometric_controller`` term by term, then fly it on the course's trajectory next to the template's
    flight; say which term differs (:data:`SLIPS`) and how the flight departs."""
    t_final = (4.0 if _config.FAST_MODE else FLIGHT_SECONDS) if t_final is None else t_final
    name = function_name(geometric_controller)
    report = Report(f"{EXERCISE} (probes, then {t_final:g} s of the course's flight)")
    passed, mistake = diagnose_terms(geometric_controller)
    if mistake is None:
        report.passed(f"answers the {len(passed)} probes like the template (position and velocity errors, R_b != R_bd, "
                      "spinning, a turning reference, along the plan) and stores R_bd, w_d in memory")
    else:
        report.failed(mistake)
    flight = reference_flight(t_final)
    mine, problem = student_flight(
        lambda: fly(geometric_controller, t_final), subject="your controller",
        not_written=(f"{EXERCISE}: {name} is not written yet (it raises NotImplementedError): "
                     "replace the stub's `raise NotImplementedError()` by your code"))
    n = min(len(mine.t), len(flight.t)) if mine is not None else 0
    if problem is None:
        gap = np.abs(mine.p[:n] - flight.p[:n]).max()
        if gap < 1e-9:
            report.passed(f"flies the template's flight: position within {gap:.1g} m of the companion's, final "
                          f"|e_p| = {np.abs(flight.e_p[-1]).max():.2g} m")
        else:
            k = int(np.argmax(np.abs(mine.p[:n] - flight.p[:n]).max(axis=1) > 1e-9))
            report.failed(f"your flight leaves the template's from t = {flight.t[k]:.3f} s, by {gap:.3g} m at most"
                          + ("" if mistake else ", though your function answers every probe like the template: look "
                             "for what changes over many samples (R_bd from psi_d, the backward differences, state "
                             "kept outside memory)"))
    else:
        report.failed(problem)
    if plot and mine is not None and n > 1:
        curves = [(mine.p[:n, i], flight.p[:n, i]) for i in range(3)] + [(mine.u_T[:n], flight.u_T[:n])]
        fig = compare_plot(flight.t[:n], curves, xlabel="t [s]", ylabels=["x [m]", "y [m]", "z [m] (NED)", "u_T [N]"],
                           title="your geometric controller and the template's, on the course's trajectory")
        show(fig, plot)
    return report.conclude()

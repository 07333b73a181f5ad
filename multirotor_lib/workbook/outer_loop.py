"""Workbook exercise 2b: the hierarchical controller's outer-loop inversion, written by the student.

The student writes ``outer_loop_inversion(mu, psi_d, m, g) -> (u_T, phi_d, theta_d)``, the thrust
and desired roll and pitch that make ``m mu = m g e3 - u_T R_b e3`` (NED, ``mu_z < g``).
:func:`check_outer_loop_inversion` compares it with the library's inversion on the virtual
accelerations of the course's trajectory (and on single tilts that isolate roll and pitch), names
sign and convention slips, checks that the inversion really reproduces ``mu``, and plots the
student's ``u_T, phi_d, theta_d`` and the reference's along the flight.

The terms of the inversion and the probe that catches each:

* ``u_T = m |mu - g e3|``, gravity as ``+g e3`` in NED: hover (u_T = m g) and the climb ``mu_z = -3``
  (the vertical term ``mu_z - g``, named);
* ``theta_d`` from ``mu_x`` (pitch): the forward acceleration alone, signs and degrees named;
* ``phi_d`` from ``mu_y`` (roll): the rightward acceleration alone, signs and degrees named;
* the heading ``psi_d`` rotating the request (``Rz(psi_d)^T``): ``mu_y`` at ``psi_d = 90 deg``;
* ``m`` and ``g`` from the arguments: the hidden check's other vehicle (4.34 kg, 9.8 m/s^2);
* all at once: a general ``mu`` and ``psi_d``, and the acceleration the student's numbers would produce.
"""
import numpy as np

from multirotor_lib.physics import planning as _planning
from multirotor_lib.controllers import hierarchical as _hierarchical
from multirotor_lib.physics.dynamics import GRAVITY
from multirotor_lib.physics.estimation import thrust_axis
from multirotor_lib.workbook.feedback import (Report, as_number, call, check, compare_plot, fail,
                                              figures_on, function_name, show, state_note)

EXERCISE = "outer-loop inversion"


def reference_inversion(mu, psi_d, m, g):
    """The library's ``(u_T, phi_d, theta_d)`` for one virtual acceleration ``mu`` (3,)."""
    u_T, phi_d, theta_d = _hierarchical.thrust_and_attitude(np.asarray(mu, dtype=float), float(psi_d), m, g)
    return float(u_T), float(phi_d), float(theta_d)


def _student(outer_loop_inversion, mu, psi_d, m, g):
    out = call(outer_loop_inversion, np.array(mu, dtype=float), float(psi_d), m, g, exercise=EXERCISE)
    try:
        parts = list(out)
    except TypeError:
        parts = None
    if parts is None or len(parts) != 3:
        fail(EXERCISE, f"return the three numbers (u_T, phi_d, theta_d); your {function_name(outer_loop_inversion)} "
                       f"returned {'a ' + type(out).__name__ if parts is None else f'{len(parts)} values'}")
    return tuple(as_number(x, what=f"your {name}", exercise=EXERCISE)
                 for name, x in zip(("u_T", "phi_d", "theta_d"), parts))


def _probe_cases(g):
    """(description, mu, psi_d): hover, then accelerations that need one angle each."""
    return [("hover (mu = 0)", [0.0, 0.0, 0.0], 0.0),
            ("forward acceleration mu_x = +2 m/s^2 (needs pitch only)", [2.0, 0.0, 0.0], 0.0),
            ("rightward acceleration mu_y = +2 m/s^2 (needs roll only)", [0.0, 2.0, 0.0], 0.0),
            ("climb mu_z = -3 m/s^2 (NED: up is -z)", [0.0, 0.0, -3.0], 0.0),
            ("mu_y = +2 m/s^2 with psi_d = 90 deg (the heading rotates the request)", [0.0, 2.0, 0.0], np.pi / 2),
            ("a general mu = [1, -1.5, 0.8] m/s^2, psi_d = 20 deg", [1.0, -1.5, 0.8], np.radians(20.0))]


def _compare(name, value, ref, tol):
    if abs(value - ref) <= tol * max(1.0, abs(ref)):
        return None
    if abs(ref) > 1e-9 and abs(value + ref) <= tol * abs(ref):
        return f"{name}: sign: you give {value:+.4g}, the opposite of what this request needs"
    if abs(ref) > 1e-9 and abs(value - np.degrees(ref)) <= 1e-6 * abs(np.degrees(ref)):
        return f"{name}: you give {value:.4g}, an angle in degrees: the controller works in radians"
    return f"{name}: you give {value:.5g}"


@check
def check_outer_loop_inversion(outer_loop_inversion, *, m=1.2, g=GRAVITY, plot=True):
    """Check ``outer_loop_inversion(mu, psi_d, m, g)`` on probe accelerations and along the course's trajectory."""
    report = Report(f"{EXERCISE} (m = {m:g} kg, g = {g:g} m/s^2)")
    for text, mu, psi_d in _probe_cases(g):
        yours = _student(outer_loop_inversion, mu, psi_d, m, g)
        ref = reference_inversion(mu, psi_d, m, g)
        problems = [p for p in (_compare("u_T", yours[0], ref[0], 1e-6), _compare("phi_d", yours[1], ref[1], 1e-6),
                                _compare("theta_d", yours[2], ref[2], 1e-6)) if p]
        if not problems:
            report.passed(text)
            continue
        # the physics behind it: does the student's (u_T, phi_d, theta_d) produce mu at all?
        produced = g * np.array([0, 0, 1.0]) - yours[0] / m * thrust_axis([yours[1], yours[2], psi_d])
        miss = produced - np.asarray(mu, float)
        advice = (f"; with your numbers the vehicle accelerates at {np.round(produced, 3).tolist()} m/s^2 instead of "
                  f"mu = {np.round(mu, 3).tolist()} (m mu = m g e3 - u_T R_b e3 with R_b = Rz Ry Rx)"
                  if np.abs(miss).max() > 1e-6 else "")
        hint = ""
        if yours[0] > 0 and abs(yours[0] - m * np.sqrt(mu[0] ** 2 + mu[1] ** 2 + (mu[2] + g) ** 2)) < 1e-6 * yours[0] \
                and abs(mu[2]) > 0:
            hint = "; gravity in NED is +g e3: the vertical term is (mu_z - g)"
        note = state_note(outer_loop_inversion, lambda: (np.array(mu, dtype=float), float(psi_d), m, g),
                          exercise=EXERCISE)
        if note:
            report.failed(note)
        report.failed(f"{text}: " + "; ".join(problems) + hint + advice)
        break
    if plot and figures_on():
        plan = _planning.course_trajectory()
        t = np.linspace(0.0, 20.0, 201)
        ref_t = plan.sample(t)
        rows = [(_student(outer_loop_inversion, a, psi, m, g), reference_inversion(a, psi, m, g))
                for a, psi in zip(ref_t.a, ref_t.psi)]
        yours = np.array([r[0] for r in rows])
        theirs = np.array([r[1] for r in rows])
        fig = compare_plot(t, [(yours[:, 0], theirs[:, 0]), (np.degrees(yours[:, 1]), np.degrees(theirs[:, 1])),
                               (np.degrees(yours[:, 2]), np.degrees(theirs[:, 2]))],
                           xlabel="t [s]", ylabels=["u_T [N]", "phi_d [deg]", "theta_d [deg]"],
                           title="outer-loop inversion along the course's trajectory (mu = p_ddot_d)")
        show(fig, plot)
    return report.conclude()

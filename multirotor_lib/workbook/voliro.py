"""Workbook exercise (2024/25 task 5): the Voliro allocation of the tilting quadrotor, written by the student.

The student writes ``voliro_allocation(wrench, l, c_f, c_m) -> (u_w, alpha)``: squared rotor speeds
[rad^2/s^2] and tilts [rad] of the template's vehicle (rotors 1..4 on +x, +y, -x, -y, 1 and 3
clockwise) producing the body wrench ``[f_b; tau_b]``. :func:`check_voliro_allocation` applies the
student's commands to the consistent wrench map ``G(alpha)`` (``tilting.body_wrench``) and checks
that they produce the wrench asked for; it names the usual slips (speeds instead of squared speeds,
degrees, ``atan2`` arguments swapped) and says whether the student's answer is the minimum-norm one
the pseudo-inverse gives (``voliro.allocate``), and plots both answers' commands.
"""
from dataclasses import replace

import numpy as np

from .. import tilting as _tilting
from .. import voliro as _voliro
from .feedback import CheckFailed, Report, as_array, call, compare_plot, show

EXERCISE = "Voliro allocation"


def vehicle_for(l, c_f, c_m):
    """The template's tilting quadrotor with these arm length and rotor coefficients."""
    return replace(_tilting.TEMPLATE_VEHICLE, arm_length=l, c_f=c_f, c_m=c_m)


def cases(vehicle):
    """(description, wrench) probes: hover, a lateral force, a yaw torque, the tilted hover of the last 10 s."""
    W = vehicle.mass * vehicle.g
    R_f = _tilting_final_attitude()
    tilted = np.concatenate([R_f.T @ np.array([0.0, 0.0, -W]), np.zeros(3)])
    return [("level hover", np.array([0.0, 0.0, -W, 0, 0, 0])),
            ("hover plus 2 N to the right (body y)", np.array([0.0, 2.0, -W, 0, 0, 0])),
            ("hover plus a yaw torque of 0.1 N m", np.array([0.0, 0.0, -W, 0, 0, 0.1])),
            ("hover at the final attitude (roll = pitch = 45 deg, yaw 180 deg)", tilted)]


def _tilting_final_attitude():
    from ..rotations import rpy_to_R
    return rpy_to_R([np.pi / 4, np.pi / 4, np.pi])


def _slip(u_w, alpha, wrench, vehicle):
    produce = lambda u, a: _tilting.body_wrench(u, a, vehicle)
    with np.errstate(all="ignore"):
        if np.all(u_w >= 0) and np.allclose(produce(u_w ** 2, alpha), wrench, rtol=1e-6, atol=1e-6):
            return "u_w are rotor speeds [rad/s]; the plant takes SQUARED speeds u_w = w^2 [rad^2/s^2]"
        if np.allclose(produce(u_w, np.radians(alpha)), wrench, rtol=1e-6, atol=1e-6):
            return "your tilts are in degrees: the plant takes radians"
        if np.allclose(produce(u_w, np.pi / 2 - alpha), wrench, rtol=1e-6, atol=1e-6):
            return "the atan2 arguments are swapped: alpha_i = atan2(F_l,i, F_v,i) (lateral first)"
        if np.allclose(produce(u_w, -alpha), wrench, rtol=1e-6, atol=1e-6):
            return "every tilt has the wrong sign: a positive alpha_i leans rotor i's thrust along e3 x r_i"
    return None


def check_voliro_allocation(voliro_allocation, *, vehicle=None, plot=True):
    """Check ``voliro_allocation(wrench, l, c_f, c_m)`` on hover, lateral-force, yaw and tilted-hover wrenches."""
    vehicle = _tilting.TEMPLATE_VEHICLE if vehicle is None else vehicle
    l, c_f, c_m = vehicle.arm_length, vehicle.c_f, vehicle.c_m
    report = Report(f"{EXERCISE} (l = {l:g} m, c_f = {c_f:g}, c_m = {c_m:g})")
    mine_all, ref_all = [], []
    for what, wrench in cases(vehicle):
        out = call(voliro_allocation, wrench.copy(), l, c_f, c_m, exercise=EXERCISE)
        try:
            u_w, alpha = out
        except (TypeError, ValueError):
            raise CheckFailed(f"{EXERCISE}: return the pair (u_w, alpha), got {type(out).__name__}") from None
        u_w = as_array(u_w, (4,), what="your u_w", exercise=EXERCISE, hint="one squared speed per rotor")
        alpha = as_array(alpha, (4,), what="your alpha", exercise=EXERCISE, hint="one tilt per rotor")
        ref = _voliro.allocate(wrench, vehicle)
        mine_all.append(np.concatenate([u_w, alpha]))
        ref_all.append(np.concatenate([ref.u_w, ref.alpha]))
        produced = _tilting.body_wrench(u_w, alpha, vehicle)
        scale = max(np.abs(wrench).max(), 1.0)
        if np.any(u_w < 0):
            report.failed(f"{what}: a squared speed is negative (u_w = {np.round(u_w, 1).tolist()}): "
                          "u_w,i = |F_i| / c_f is a magnitude")
            break
        if not np.allclose(produced, wrench, rtol=1e-6, atol=1e-6 * scale):
            slip = _slip(u_w, alpha, wrench, vehicle)
            off = ", ".join(f"{name} {p:+.4g} instead of {w:+.4g}" for name, p, w in
                            zip(_tilting.WRENCH_ROWS, produced, wrench) if abs(p - w) > 1e-6 * scale)
            report.failed(f"{what}: " + (slip or f"your commands produce the wrong wrench: {off}"))
            break
        if np.allclose(u_w, ref.u_w, rtol=1e-6) and np.allclose(np.cos(alpha - ref.alpha), 1.0, atol=1e-9):
            report.passed(f"{what}: produced exactly, with the pseudo-inverse's minimum-norm components")
        else:
            report.passed(f"{what}: produced exactly, but not with the minimum-norm components the pseudo-inverse "
                          f"gives (sum u_w^2 {np.sum(u_w ** 2):.4g} against {np.sum(ref.u_w ** 2):.4g})")
    if plot and mine_all:
        mine, theirs = np.array(mine_all), np.array(ref_all)
        x = np.arange(1, len(mine) + 1)
        curves = [(mine[:, i] / 1e5, theirs[:, i] / 1e5) for i in range(4)] + \
                 [(np.degrees(mine[:, 4 + i]), np.degrees(theirs[:, 4 + i])) for i in range(4)]
        fig = compare_plot(x, curves, xlabel="test wrench", title="Voliro allocation: your commands and the reference",
                           ylabels=[f"u_w,{i} [1e5 rad²/s²]" for i in range(1, 5)] +
                                   [f"alpha_{i} [deg]" for i in range(1, 5)])
        show(fig, plot)
    return report.conclude()

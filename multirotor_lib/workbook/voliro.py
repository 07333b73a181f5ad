"""Workbook exercise (2024/25 task 5): the Voliro allocation of the tilting quadrotor, written by the student.

The student writes ``voliro_allocation(wrench, l, c_f, c_m) -> (u_w, alpha)``: squared rotor speeds
[rad^2/s^2] and tilts [rad] of the template's vehicle (rotors 1..4 on +x, +y, -x, -y, 1 and 3
clockwise) producing the body wrench ``[f_b; tau_b]``, through the constant 6 x 8 component map
``[f_b; tau_b] = A [F_v; F_l]``, its pseudo-inverse, ``u_w,i = sqrt(F_v,i^2 + F_l,i^2) / c_f`` and
``alpha_i = atan2(F_l,i, F_v,i)``.

:func:`check_voliro_allocation` applies the student's commands to the consistent wrench map
``G(alpha)`` (``tilting.body_wrench``) on a few wrenches (hover, a lateral force, a yaw torque, the
tilted hover of the template's last 10 s, hovering upside down) and checks that they produce the
wrench asked for. When they do not, :func:`diagnose` compares them with the library's
``voliro.allocate`` and names the slip: speeds instead of squared speeds, a missing or doubled
``c_f``, a missing square root, degrees, ``F_v`` and ``F_l`` swapped (or the ``atan2`` arguments),
``arctan`` losing the quadrant, the sign of the lateral components, the columns of ``A`` in another
order than the components are read, the rotors in another order, or the template's plant matrix.
It says whether a right answer is the pseudo-inverse's minimum-norm one and plots both answers.

:func:`check_voliro_flight` flies the student's allocation inside the library's full-pose
controller (the wrench from ``voliro.pose_errors``, ``desired_accelerations`` and
``body_wrench_command``, the template's one-step delays) with ``simulate`` (interpreted), flies the
library's compiled controller alongside (``fly_tilting``) and plots both flights on the same axes.

The steps of the allocation and the probe that catches each slip (:func:`cases`: five wrenches; the
slip must explain the student's commands on all five):

* ``A``'s vertical columns ``[0, 0, -1, l y_i... , -+c_m/c_f]``: the lever arm ``l`` (forgotten: named on
  the lateral-force and yaw wrenches), the spin's drag torques (the sign of the ``c_m`` entries:
  named, spins reversed), the rotor order (named);
* ``A``'s lateral columns along ``t_i = e3 x r_i``: their sign per rotor (named), the template's reversed
  torque rows (named), interleaved with the vertical ones (named);
* the pseudo-inverse: a right but not minimum-norm answer is said so;
* ``u_w = |F_i| / c_f``: speeds instead of squared speeds, ``c_f`` missing or divided twice, the square
  root missing (named);
* ``alpha = atan2(F_l, F_v)``: degrees, the arguments swapped, ``arctan`` losing the quadrant (hovering
  upside down: named);
* ``l, c_f, c_m`` from the arguments: :func:`check_scaling`'s other vehicles.
"""
import contextlib
import functools
import io
from dataclasses import replace
from itertools import permutations

import numpy as np

from multirotor_lib.physics import tilting as _tilting
from multirotor_lib.physics import voliro as _voliro
from multirotor_lib import config as _config
from multirotor_lib.workbook.feedback import (CheckFailed, Report, as_array, call, check, compare_plot,
                                              fail, figures_on, function_name, show, state_note,
                                              student_flight, type_name)

EXERCISE = "Voliro allocation"
#: The flight of the check in a notebook [s] (2 s in fast mode): 10 s of the plan, interpreted, about 2 s.
FLIGHT_SECONDS = 10.0


def vehicle_for(l, c_f, c_m):
    """The template's tilting quadrotor with these arm length and rotor coefficients."""
    return replace(_tilting.TEMPLATE_VEHICLE, arm_length=l, c_f=c_f, c_m=c_m)


@functools.lru_cache(maxsize=8)
def _component_pinv(l, c_f, c_m):
    return np.linalg.pinv(_voliro.component_matrix(vehicle_for(l, c_f, c_m)))


def reference_allocation(wrench, l, c_f, c_m):
    """The library's Voliro allocation as the student's function: ``(u_w, alpha)`` for ``wrench`` (6,).

    ``voliro.allocate_into`` with the pseudo-inverse of ``voliro.component_matrix`` computed once per vehicle
    (the same numbers as ``voliro.allocate``, fast enough to fly sample by sample).
    """
    u_w, alpha = np.empty(4), np.empty(4)
    _voliro.allocate_into(u_w, alpha, np.asarray(wrench, dtype=float), _component_pinv(float(l), float(c_f), float(c_m)),
                          float(c_f))
    return u_w, alpha


def _tilting_final_attitude():
    from multirotor_lib.physics.attitude_planning import TEMPLATE_FINAL_ATTITUDE
    return TEMPLATE_FINAL_ATTITUDE


def cases(vehicle):
    """(description, wrench) probes: hover, a lateral force, a yaw torque, the tilted hover of the last 10 s, and
    hovering upside down (every rotor tilted over, pushing along +z_b)."""
    W = vehicle.mass * vehicle.g
    R_f = _tilting_final_attitude()
    tilted = np.concatenate([R_f.T @ np.array([0.0, 0.0, -W]), np.zeros(3)])
    return [("level hover", np.array([0.0, 0.0, -W, 0, 0, 0])),
            ("hover plus 2 N to the right (body y)", np.array([0.0, 2.0, -W, 0, 0, 0])),
            ("hover plus a yaw torque of 0.1 N m", np.array([0.0, 0.0, -W, 0, 0, 0.1])),
            ("hover at the final attitude (roll = pitch = 45 deg, yaw 180 deg)", tilted),
            ("hover upside down (roll 180 deg: f_b = +m g e3) with 1 N along body x", np.array([1.0, 0.0, W, 0, 0, 0]))]


def _same_angle(a, b):
    """Per rotor: the angles agree modulo 2 pi."""
    return np.abs(np.angle(np.exp(1j * (np.asarray(a, float) - np.asarray(b, float))))) < 1e-6


def _rotors(mask):
    names = [str(i + 1) for i in np.flatnonzero(mask)]
    return ("rotor " if len(names) == 1 else "rotors ") + (" and ".join([", ".join(names[:-1]), names[-1]])
                                                           if len(names) > 1 else names[0])


def diagnose(answers, vehicle):
    """The sentence naming the student's slip, or None: ``answers`` is ``[(wrench, u_w, alpha), ...]`` on the probes.

    Each slip is a transformation of the reference commands (``voliro.allocate``, or the template's
    matrix's) that must explain the student's commands on EVERY probe (one wrench alone often fits
    several): the slips a student makes in the four steps (A, pseudo-inverse, ``u_w``, ``alpha``).
    """
    c_f = vehicle.c_f
    refs = [_voliro.allocate(wrench, vehicle) for wrench, _, _ in answers]
    mine = [(np.asarray(u, float), np.asarray(a, float)) for _, u, a in answers]

    def near(a, b, ref):
        return bool(np.allclose(a, b, rtol=1e-6, atol=1e-9 * max(np.abs(ref.u_w).max(), 1.0)))

    def every(test):
        with np.errstate(all="ignore"):
            return all(bool(test(u, a, ref)) for (u, a), ref in zip(mine, refs))

    A = _voliro.component_matrix(vehicle)
    drag = _voliro.component_matrix(vehicle_for(vehicle.arm_length, c_f, 2 * vehicle.c_m)) - A   # A's c_m/c_f part
    variants = {
        ("the spins are reversed: the sign of A's c_m column entries (the drag torques c_m/c_f, tau_z of each F_v,i and "
         "the tau_x or tau_y of each F_l,i) is flipped; rotors 1 and 3 spin clockwise seen from above, 2 and 4 "
         "counter-clockwise, and a rotor's drag torque on the body is opposite to its spin"): A - 2 * drag,
        ("the lever arm l is missing from A: a force at the rotor, l from the centre, gives the torque r_i x F, so the "
         "entries of the arm torques are l (times the unit force), not 1"):
            _voliro.component_matrix(vehicle_for(1.0, c_f, vehicle.c_m)) if abs(vehicle.arm_length - 1.0) > 1e-9 else None,
    }
    for sentence, matrix in variants.items():
        if matrix is None:
            continue
        pinv = np.linalg.pinv(matrix)
        commands = []
        for wrench, _, _ in answers:
            x = pinv @ wrench
            commands.append((np.hypot(x[:4], x[4:]) / c_f, np.arctan2(x[4:], x[:4])))
        if all(np.allclose(u, cu, rtol=1e-6, atol=1e-9 * max(np.abs(cu).max(), 1.0)) and _same_angle(a, ca).all()
               for (u, a), (cu, ca) in zip(mine, commands)):
            return sentence
    templates = [_voliro.allocate(wrench, vehicle, model="template") for wrench, _, _ in answers]
    if all(near(u, t.u_w, t) and _same_angle(a, t.alpha).all() for (u, a), t in zip(mine, templates)):
        return ("these are the commands of the TEMPLATE's plant matrix (its columns 2 and 4 have the torque rows of the "
                "opposite tilt, section 2); the allocation here is derived from the geometry: build A from the "
                "consistent G(alpha), A = [G(0), G(pi/2)] / c_f")
    if every(lambda u, a, r: _same_angle(a, r.alpha).all()):
        if every(lambda u, a, r: np.all(u >= 0) and near(u ** 2, r.u_w, r)):
            return "u_w are rotor speeds [rad/s]; the plant takes SQUARED speeds u_w = w^2 [rad^2/s^2]"
        if every(lambda u, a, r: near(u, c_f * r.u_w, r)):
            return ("your u_w are the rotor forces |F_i| in newtons: divide by c_f, "
                    "u_w,i = sqrt(F_v,i^2 + F_l,i^2) / c_f [rad^2/s^2]")
        if every(lambda u, a, r: near(u, r.u_w / c_f, r)):
            return ("your u_w are 1/c_f times too large: c_f is divided out twice (A = [G(0), G(pi/2)] / c_f maps "
                    "components in NEWTONS, so A^+ w gives F_v, F_l in N; then u_w,i = |F_i| / c_f once)")
        if every(lambda u, a, r: near(u, c_f * r.u_w ** 2, r)):
            return "the square root is missing: u_w,i = sqrt(F_v,i^2 + F_l,i^2) / c_f"
        return "your tilts are right but not your u_w: u_w,i = sqrt(F_v,i^2 + F_l,i^2) / c_f"
    if every(lambda u, a, r: near(u, r.u_w, r)):
        if every(lambda u, a, r: _same_angle(np.radians(a), r.alpha).all()):
            return "your tilts are in degrees: the plant takes radians (np.arctan2 gives radians; no np.degrees)"
        if every(lambda u, a, r: _same_angle(a, np.pi / 2 - r.alpha).all()):
            return ("your tilts are 90 deg - alpha: F_v and F_l are swapped (A's first 4 columns are the VERTICAL "
                    "components F_v,1..4, pushing along -z_b; the last 4 the lateral ones along t_i) or the atan2 "
                    "arguments are: alpha_i = atan2(F_l,i, F_v,i), lateral first")
        if every(lambda u, a, r: (_same_angle(a, -r.alpha) | _same_angle(a, r.alpha)).all()):
            flipped = np.any([~_same_angle(a, r.alpha) for (u, a), r in zip(mine, refs)], axis=0)
            return (f"{_rotors(flipped)}: the tilt has the wrong sign, so the lateral component points the wrong way: "
                    "F_l,i pushes along t_i = e3 x r_i (rotor 1 on +x pushes along +y_b, rotor 2 on +y along -x_b); "
                    "check the sign of A's lateral columns")
        if every(lambda u, a, r: ((_same_angle(a, r.alpha + np.pi) & (r.F_v < 0)) | _same_angle(a, r.alpha)).all()):
            over = np.any([~_same_angle(a, r.alpha) for (u, a), r in zip(mine, refs)], axis=0)
            return (f"{_rotors(over)}: your tilt is off by 180 deg where F_v,i < 0 (the rotor tilted over): "
                    "np.arctan(F_l / F_v) loses the quadrant; use np.arctan2(F_l, F_v), which gives "
                    "alpha_i in (-180, 180] deg")
    for order in permutations(range(4)):
        o = list(order)
        if order != (0, 1, 2, 3) and every(lambda u, a, r: near(u, r.u_w[o], r) and _same_angle(a, r.alpha[o]).all()):
            moved = ", ".join(f"rotor {i + 1}'s at rotor {j + 1}" for j, i in enumerate(order) if i != j)
            return (f"your commands are the right ones for other rotors ({moved}): the rotors are 1 on +x, 2 on +y, "
                    "3 on -x, 4 on -y (arm angles 0, 90, 180, 270 deg), 1 and 3 clockwise; check A's column order")

    def components(u, a):
        return np.concatenate([c_f * u * np.cos(a), c_f * u * np.sin(a)])

    def near_components(x, y):
        return bool(np.allclose(x, y, rtol=1e-6, atol=1e-9 * max(np.abs(y).max(), 1.0)))

    interleaved = every(lambda u, a, r: near_components(components(u, a), np.ravel(np.column_stack([r.F_v, r.F_l]))))
    read_interleaved = every(lambda u, a, r: near_components(components(u, a), np.concatenate(
        [r.components[0::2], r.components[1::2]])))
    if interleaved or read_interleaved:
        return ("your components c_f u_w [cos alpha; sin alpha] are the right numbers in the wrong places: A's "
                "columns and your reading of x = A^+ w disagree; with A = [G(0), G(pi/2)] / c_f (columns F_v,1..4 "
                "then F_l,1..4), F_v = x[:4] and F_l = x[4:], not interleaved rotor by rotor")
    return None


def _check_commands(out, what):
    try:
        u_w, alpha = out
    except (TypeError, ValueError):
        fail(EXERCISE, f"return the pair (u_w, alpha), got a {type_name(out)} ({what})")
    u_w = as_array(u_w, (4,), what=f"your u_w ({what})", exercise=EXERCISE, hint="one squared speed per rotor")
    alpha = as_array(alpha, (4,), what=f"your alpha ({what})", exercise=EXERCISE, hint="one tilt per rotor")
    return u_w, alpha


@check
def check_voliro_allocation(voliro_allocation, *, vehicle=None, plot=True):
    """Check ``voliro_allocation(wrench, l, c_f, c_m)`` on hover, lateral-force, yaw, tilted and upside-down wrenches."""
    vehicle = _tilting.TEMPLATE_VEHICLE if vehicle is None else vehicle
    l, c_f, c_m = vehicle.arm_length, vehicle.c_f, vehicle.c_m
    report = Report(f"{EXERCISE} (l = {l:g} m, c_f = {c_f:g}, c_m = {c_m:g})")
    probes = cases(vehicle)
    answers = []
    for what, wrench in probes:
        u_w, alpha = _check_commands(call(voliro_allocation, wrench.copy(), l, c_f, c_m, exercise=EXERCISE), what)
        answers.append((wrench, u_w, alpha))
    mine_all, ref_all = [], []
    for (what, _), (wrench, u_w, alpha) in zip(probes, answers):
        ref = _voliro.allocate(wrench, vehicle)
        mine_all.append(np.concatenate([u_w, alpha]))
        ref_all.append(np.concatenate([ref.u_w, ref.alpha]))
        scale = max(np.abs(wrench).max(), 1.0)
        if np.any(u_w < 0):
            report.failed(f"{what}: a squared speed is negative (u_w = {np.round(u_w, 1).tolist()}): "
                          "u_w,i = sqrt(F_v,i^2 + F_l,i^2) / c_f is a magnitude")
            break
        produced = _tilting.body_wrench(u_w, alpha, vehicle)
        if not np.allclose(produced, wrench, rtol=1e-6, atol=1e-6 * scale):
            note = state_note(voliro_allocation, lambda: (probes[0][1].copy(), l, c_f, c_m), exercise=EXERCISE)
            slip = diagnose(answers, vehicle)
            if note:
                report.failed(note)
            off = ", ".join(f"{name} {p:+.4g} instead of {w:+.4g}" for name, p, w in
                            zip(_tilting.WRENCH_ROWS, produced, wrench) if abs(p - w) > 1e-6 * scale)
            report.failed(f"{what}: " + (slip or f"your commands produce the wrong wrench: {off}; build "
                                         "A = [G(0), G(pi/2)] / c_f column by column from the geometry"))
            break
        if np.allclose(u_w, ref.u_w, rtol=1e-6) and _same_angle(alpha, ref.alpha).all():
            report.passed(f"{what}: produced exactly, with the pseudo-inverse's minimum-norm components")
        else:
            report.passed(f"{what}: produced exactly, but not with the minimum-norm components the pseudo-inverse "
                          f"gives (sum u_w^2 {np.sum(u_w ** 2):.4g} against {np.sum(ref.u_w ** 2):.4g})")
    if plot and mine_all and figures_on():
        mine, theirs = np.array(mine_all), np.array(ref_all)
        x = np.arange(1, len(mine) + 1)
        curves = [(mine[:, i] / 1e5, theirs[:, i] / 1e5) for i in range(4)] + \
                 [(np.degrees(mine[:, 4 + i]), np.degrees(theirs[:, 4 + i])) for i in range(4)]
        fig = compare_plot(x, curves, xlabel="test wrench", title="Voliro allocation: your commands and the reference",
                           ylabels=[f"u_w,{i} [1e5 rad²/s²]" for i in range(1, 5)] +
                                   [f"alpha_{i} [deg]" for i in range(1, 5)])
        show(fig, plot)
    return report.conclude()


@check
def check_scaling(voliro_allocation):
    """The allocation must follow its arguments (no notebook constants inside): checked on two other vehicles."""
    report = Report(f"{EXERCISE} built from its arguments")
    for l, c_f, c_m in ((0.3, 1.2e-5, 2.0e-7), (0.2, 3.0e-6, 8.0e-8)):
        try:
            with contextlib.redirect_stdout(io.StringIO()):     # one line per vehicle here, not the whole report
                check_voliro_allocation(voliro_allocation, vehicle=vehicle_for(l, c_f, c_m), plot=False)
        except CheckFailed as error:
            report.failed(f"{error} -- your allocation must be built from its arguments l, c_f, c_m "
                          "(not from the notebook's constants)")
            break
        report.passed(f"l = {l:g} m, c_f = {c_f:g}, c_m = {c_m:g}: right")
    return report.conclude()


# ------------------------------------------------------------------------------------------ flight

def student_controller(voliro_allocation, vehicle=_tilting.TEMPLATE_VEHICLE):
    """The template's controller block with the student's allocation, as a controller function for ``simulate``.

    The body wrench is the library's full-pose law's (``voliro_kernel.voliro_law``, compiled: the
    same ``[f_b; tau_b]`` as ``voliro.voliro_control``, default gains); the student's
    ``voliro_allocation`` turns it into ``[u_w, alpha]``, sent out one sample late (the template's
    delays, from ``u_w = m g / (4 c_f)`` and ``alpha = 0``). Flies the plant ``G(alpha) u_w``.
    """
    from multirotor_lib.physics.attitude_planning import POSE_REFERENCE_LAYOUT
    from multirotor_lib.controllers import voliro_kernel
    from multirotor_lib.sim.function_controller import FunctionController
    l, c_f, c_m = vehicle.arm_length, vehicle.c_f, vehicle.c_m
    law = voliro_kernel.VoliroController(vehicle=vehicle, gains=_voliro.VoliroGains())
    start = voliro_kernel.LOG_LAYOUT.offsets.wrench_cmd
    scratch = {"memory": law.initial_memory(), "cmd": np.zeros(8), "log": np.zeros(voliro_kernel.LOG_SIZE)}

    def block(t, state, reference, params, memory):
        row = np.concatenate([reference.p_d, reference.v_d, reference.a_d, np.ravel(reference.R_d), reference.w_d,
                              reference.w_d_dot])
        voliro_kernel.voliro_law(state.p, state.v, state.R, state.w, row, law.params, scratch["memory"],
                                 scratch["cmd"], scratch["log"])
        wrench = scratch["log"][start:start + 6].copy()
        u_w, alpha = _check_commands(call(voliro_allocation, wrench, l, c_f, c_m, exercise=EXERCISE),
                                     f"in flight at t = {t:.3f} s")
        out, memory["command"] = memory["command"], np.concatenate([u_w, alpha])
        return out

    block.__name__ = function_name(voliro_allocation)
    return FunctionController(block, memory={"command": law.initial_memory()}, output=voliro_kernel.COMMAND_LAYOUT,
                              actuator=law.actuator, reference=POSE_REFERENCE_LAYOUT, mass=vehicle.mass,
                              inertia=vehicle.I_b)


def fly(voliro_allocation, t_final):
    """The student's allocation flown on the template's plan (interpreted); returns simulate's result."""
    from multirotor_lib.physics import attitude_planning
    from multirotor_lib.sim import simulation
    return simulation.simulate(student_controller(voliro_allocation), attitude_planning.tilted_hover_trajectory(),
                               t_final=t_final)


@check
def check_voliro_flight(voliro_allocation, *, t_final=None, plot=True):
    """Fly ``voliro_allocation`` inside the template's controller; compare with the library's flight, say what differs."""
    from multirotor_lib.experiments.tilting_flight import fly_tilting
    t_final = (2.0 if _config.FAST_MODE else FLIGHT_SECONDS) if t_final is None else t_final
    report = Report(f"{EXERCISE} in flight ({t_final:g} s of the template's plan)")
    flight = fly_tilting(t_final=t_final)
    mine, problem = student_flight(lambda: fly(voliro_allocation, t_final),
                                   subject="the flight with your allocation")
    if mine is not None and problem is None and getattr(mine, "status", 0):
        problem = f"the flight stopped at t = {mine.t[-1]:.3f} s: {mine.reason}"
    n = min(len(mine.t), len(flight.t)) if mine is not None else 0
    if problem is None:
        gap = np.abs(mine.p[:n] - flight.p[:n]).max()
        turn = np.abs(mine.R[:n] - flight.R[:n]).max()
        if gap < 1e-6 and turn < 1e-6:
            report.passed(f"flies the template's plan like the companion's allocation: position within {gap:.1g} m, "
                          f"attitude within {turn:.1g}; final tilts {np.degrees(mine.u_cmd[n - 1, 4:]).round(1).tolist()} deg")
        else:
            k = int(np.argmax((np.abs(mine.p[:n] - flight.p[:n]).max(axis=1) > 1e-6)
                              | (np.abs(mine.R[:n] - flight.R[:n]).reshape(n, -1).max(axis=1) > 1e-6)))
            report.failed(f"your flight leaves the companion's from t = {mine.t[k]:.3f} s (by {gap:.3g} m, rotation "
                          f"entries by {turn:.3g}): check the allocation on that sample's wrench "
                          f"{np.round(flight.wrench_cmd[max(k - 1, 0)], 4).tolist()} with check_voliro_allocation")
    else:
        report.failed(problem)
    if plot and mine is not None and n > 1:
        t = flight.t[:n]
        command = np.asarray(mine.u_cmd)[:n]
        curves = [(mine.p[:n, i], flight.p[:n, i]) for i in range(3)] + \
                 [(np.degrees(command[:, 4 + i]), np.degrees(flight.alpha[:n, i])) for i in range(4)]
        fig = compare_plot(t, curves, xlabel="t [s]", ylabels=["x [m]", "y [m]", "z [m] (NED)"] +
                           [f"alpha_{i} [deg]" for i in range(1, 5)],
                           title="the template's plan flown with your allocation and with the companion's")
        show(fig, plot)
    return report.conclude()

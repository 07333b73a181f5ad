"""The Voliro controller of the 2024/25 exercise 5 as a compiled kernel of the simulation loop.

One sample of :func:`voliro_law` is :func:`multirotor_lib.physics.voliro.voliro_control` written with
scalar loops (numba): the template's errors, PD + feedforward accelerations, the inverted plant
``[f_b; tau_b] = [m R^T (a_c - g e3); I_b w_dot_c + S(w) I_b w]`` and the Voliro allocation
``[F_v; F_l] = A^+ [f_b; tau_b]``, ``u_w = |F_i| / c_f``, ``alpha_i = atan2(F_l,i, F_v,i)``.

The template's one-step delays: the command computed at ``t_k`` is applied over
``[t_k+1, t_k+2)``; over the first sample the plant gets ``u_w = m g / (4 c_f)`` on every rotor
(195281.58 rad^2/s^2 for the template's vehicle) and ``alpha = 0``.

Limits are never clipped: when the allocation asks a tilt beyond ``alpha_max`` or a speed outside
``[w_min, w_max]`` the kernel stops the flight with a status naming the limit, before anything of
that allocation is applied; :func:`multirotor_lib.experiments.tilting_flight.fly_tilting` says when,
which rotor and how much it asked.

The reference row is the pose plan's 24 values (:data:`attitude_planning.POSE_REFERENCE_LAYOUT`):
``[p_d, v_d, a_d, R_d (row-major), w_d, w_d_dot]``.

>>> from multirotor_lib.physics.tilting import TEMPLATE_VEHICLE as V
>>> ctrl = VoliroController()
>>> ctrl.initial_memory()[:4].round(2), ctrl.initial_memory()[4:]
(array([195281.58, 195281.58, 195281.58, 195281.58]), array([0., 0., 0., 0.]))
"""
import numbers
import warnings

import numpy as np
from numba import njit, types

from multirotor_lib.physics import tilting
from multirotor_lib.physics.attitude_planning import POSE_REFERENCE_LAYOUT
from multirotor_lib.layout import Layout
from multirotor_lib.protocol import KERNEL_SIGNATURE, actuator_map, controller_kernel
from multirotor_lib.protocol import ActuatorMap
from multirotor_lib.physics.tilting import MODELS, TEMPLATE_VEHICLE, check_vehicle
from multirotor_lib.physics.voliro import VoliroGains, component_matrix
from multirotor_lib.controllers.kernel_math import (add, columns_of, cross, dot, rows_at, rows_times,
                                                    scale, sub, transpose_times, vec, vec_at,
                                                    vee_of_skew_part)
from multirotor_lib.compile_notice import announce

announce(__file__)   # numba compiles this module's functions now, or loads them from its cache

#: The law's parameters. ``A_pinv`` (2n x 6 = 8 x 6, row-major) is the pseudo-inverse of the component
#: map of the model the controller assumes; a limit of ``inf`` (or ``w_min = 0``) means none.
PARAMS_LAYOUT = Layout(("mass", ()), ("gravity", ()), ("c_f", ()), ("I_b", (3, 3)),
                       ("K_p", (3,)), ("K_v", (3,)), ("K_R", (3,)), ("K_w", (3,)),
                       ("A_pinv", (8, 6)), ("alpha_max", ()), ("w_max", ()), ("w_min", ()))
PARAMS_SIZE = PARAMS_LAYOUT.size
#: Memory: the delayed command ``[u_w (4), alpha (4)]``.
MEMORY_LAYOUT = Layout(("command", (8,)),)
MEMORY_SIZE = MEMORY_LAYOUT.size
#: One log row: the template's errors, the wrench asked for, the undelayed allocation, and the
#: command applied over this sample (the previous sample's allocation: the one-step delays).
LOG_LAYOUT = Layout(("e_p", (3,)), ("e_v", (3,)), ("e_R", (3,)), ("e_w", (3,)), ("wrench_cmd", (6,)),
                    ("u_w_now", (4,)), ("alpha_now", (4,)), ("u_w", (4,)), ("alpha", (4,)))
LOG_SIZE = LOG_LAYOUT.size
#: Rotor-level command: ``[u_w (4) rad^2/s^2, alpha (4) rad]``.
COMMAND_LAYOUT = Layout(("u_w", (4,)), ("alpha", (4,)))
COMMAND_SIZE = COMMAND_LAYOUT.size
#: The actuator map's parameters: the arms, spins, ``l, c_f, c_m`` and which ``G(alpha)`` (0 consistent, 1 template).
ACTUATOR_LAYOUT = Layout(("cos_arm", (4,)), ("sin_arm", (4,)), ("spins", (4,)), ("l", ()), ("c_f", ()),
                         ("c_m", ()), ("template", ()))

# offsets of the slots, frozen by numba as constants
_P, _M, _L = PARAMS_LAYOUT.offsets, MEMORY_LAYOUT.offsets, LOG_LAYOUT.offsets
_REF, _ACT = POSE_REFERENCE_LAYOUT.offsets, ACTUATOR_LAYOUT.offsets

STATUS_TILT_LIMIT = 1
STATUS_SPEED_ABOVE = 2
STATUS_SPEED_BELOW = 3
STATUS_MESSAGES = {
    STATUS_TILT_LIMIT: "allocation infeasible: a rotor's tilt |alpha_i| exceeds alpha_max "
                       "(not clipped; the asked tilts are in the last row of alpha_now)",
    STATUS_SPEED_ABOVE: "allocation infeasible: a rotor speed sqrt(u_w,i) exceeds w_max "
                        "(not clipped; see the last row of u_w_now)",
    STATUS_SPEED_BELOW: "allocation infeasible: a rotor speed sqrt(u_w,i) is below w_min "
                        "(not clipped; see the last row of u_w_now)",
}


#: Types of :func:`voliro_law`'s arguments: the kernel's (``protocol.KERNEL_SIGNATURE``) without ``k, t, Ts, u_prev``.
LAW_SIGNATURE = types.int64(*(KERNEL_SIGNATURE.args[i] for i in (3, 4, 5, 6, 7, 9, 10, 11, 12)))


@njit(LAW_SIGNATURE, cache=True, inline="always")
def voliro_law(p, v, R, w, ref_row, params, memory, out_cmd, out_log):
    """One sample of the Voliro controller with the template's delays; returns a status (0: go on).

    Writes the DELAYED command (the one computed at the previous sample) into ``out_cmd`` (8,)
    ``[u_w, alpha]`` and stores the new one in ``memory``; the log row gets ``e_p, e_v, e_R, e_w``,
    the commanded wrench, the new (undelayed) ``u_w``, ``alpha`` and the applied (delayed) ones. Equations: module docstring.
    Inlined into :func:`voliro_kernel` (``inline="always"``): a call handing over nine arrays costs
    numba's reference counting about 0.2 us per sample, half as much as the law itself (0.4 us).
    Compiled on import for :data:`LAW_SIGNATURE` too (the workbook calls it from Python, sample by sample).
    """
    m, g, c_f = params[_P.mass], params[_P.gravity], params[_P.c_f]
    I_b = rows_at(params, _P.I_b)                  # by rows (a tuple)
    K_p, K_v, K_R, K_w = vec_at(params, _P.K_p), vec_at(params, _P.K_v), vec_at(params, _P.K_R), vec_at(params, _P.K_w)
    alpha_max, w_max, w_min = params[_P.alpha_max], params[_P.w_max], params[_P.w_min]
    p_d, v_d, a_d = vec_at(ref_row, _REF.p_d), vec_at(ref_row, _REF.v_d), vec_at(ref_row, _REF.a_d)
    r = _REF.R_d                                               # R_d row-major: its columns
    R_d = ((ref_row[r], ref_row[r + 3], ref_row[r + 6]), (ref_row[r + 1], ref_row[r + 4], ref_row[r + 7]),
           (ref_row[r + 2], ref_row[r + 5], ref_row[r + 8]))
    w_d, w_d_dot = vec_at(ref_row, _REF.w_d), vec_at(ref_row, _REF.w_d_dot)
    w = vec(w)
    R_cols = columns_of(R)

    # errors: e_p = p - p_d, e_v = v - v_d, e_R = 1/2 (R_d^T R - R^T R_d)^v, e_w = w - R^T R_d w_d
    e_p, e_v = sub(vec(p), p_d), sub(vec(v), v_d)
    e_R = vee_of_skew_part(transpose_times(R_d, R_cols))
    RtRd = transpose_times(R_cols, R_d)
    w_d_body = rows_times(RtRd, w_d)
    e_w = sub(w, w_d_body)

    # desired accelerations: a_c = a_d - K_p e_p - K_v e_v (world),
    # w_dot_c = R^T R_d w_d_dot - S(w) R^T R_d w_d - K_R e_R - K_w e_w (body)
    a_c = (a_d[0] - K_p[0] * e_p[0] - K_v[0] * e_v[0], a_d[1] - K_p[1] * e_p[1] - K_v[1] * e_v[1],
           a_d[2] - K_p[2] * e_p[2] - K_v[2] * e_v[2])
    ff = sub(rows_times(RtRd, w_d_dot), cross(w, w_d_body))
    w_dot_c = (ff[0] - K_R[0] * e_R[0] - K_w[0] * e_w[0], ff[1] - K_R[1] * e_R[1] - K_w[1] * e_w[1],
               ff[2] - K_R[2] * e_R[2] - K_w[2] * e_w[2])

    # the plant inverted: f_b = m R^T (a_c - g e3), tau_b = I_b w_dot_c + S(w) I_b w
    force = scale(m, (a_c[0], a_c[1], a_c[2] - g))
    f_b = (dot(R_cols[0], force), dot(R_cols[1], force), dot(R_cols[2], force))
    tau_b = add(rows_times(I_b, w_dot_c), cross(w, rows_times(I_b, w)))
    wrench = (f_b[0], f_b[1], f_b[2], tau_b[0], tau_b[1], tau_b[2])

    # the Voliro allocation: [F_v; F_l] = A^+ wrench, u_w = |F| / c_f, alpha = atan2(F_l, F_v)
    status = 0
    n = 4
    for i in range(n):
        F_v = 0.0
        F_l = 0.0
        for j in range(6):
            F_v += params[_P.A_pinv + 6 * i + j] * wrench[j]
            F_l += params[_P.A_pinv + 6 * (n + i) + j] * wrench[j]
        u_w = np.sqrt(F_v * F_v + F_l * F_l) / c_f
        alpha = np.arctan2(F_l, F_v)
        out_log[_L.u_w_now + i] = u_w
        out_log[_L.alpha_now + i] = alpha
        speed = np.sqrt(u_w)
        if abs(alpha) > alpha_max and status == 0:
            status = STATUS_TILT_LIMIT
        if speed > w_max and status == 0:
            status = STATUS_SPEED_ABOVE
        if speed < w_min and status == 0:
            status = STATUS_SPEED_BELOW

    for i in range(3):
        out_log[_L.e_p + i], out_log[_L.e_v + i] = e_p[i], e_v[i]
        out_log[_L.e_R + i], out_log[_L.e_w + i] = e_R[i], e_w[i]
    for j in range(6):
        out_log[_L.wrench_cmd + j] = wrench[j]
    if status != 0:
        return status
    for i in range(n):                      # one-step delays on u_w and alpha
        out_cmd[i], out_cmd[n + i] = memory[_M.command + i], memory[_M.command + n + i]
        out_log[_L.u_w + i], out_log[_L.alpha + i] = out_cmd[i], out_cmd[n + i]
        memory[_M.command + i] = out_log[_L.u_w_now + i]
        memory[_M.command + n + i] = out_log[_L.alpha_now + i]
    return 0


@controller_kernel(params=PARAMS_LAYOUT, memory=MEMORY_LAYOUT, log=LOG_LAYOUT, output=COMMAND_LAYOUT,
                   reference=POSE_REFERENCE_LAYOUT)
def voliro_kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log):
    """One sample of the Voliro controller (calling convention of multirotor_lib.sim.simulation): :func:`voliro_law`."""
    return voliro_law(p, v, R, w, ref_row, params, memory, out_cmd, out_log)


tilting_body_wrench = njit(cache=True, inline="always")(tilting.body_wrench_into)


@njit(cache=True)
def rotors_at(a, offset):
    """``a[offset:offset + 4]``, one value per rotor, as a tuple (no array view to reference-count)."""
    return (a[offset], a[offset + 1], a[offset + 2], a[offset + 3])


@actuator_map(params=ACTUATOR_LAYOUT.size)
def tilting_actuator(command, params, out_wrench):
    """``[f_b; tau_b] = G(alpha) u_w`` of the plant (:func:`tilting.body_wrench_into`) for ``command = [u_w, alpha]``.

    ``params``: :data:`ACTUATOR_LAYOUT` (:func:`actuator_params`). Refuses (status 1) a negative squared speed.
    The per-rotor values travel as tuples (:func:`rotors_at`): five array slices per sample cost numba's
    reference counting more than ``G(alpha) u_w`` itself.
    """
    u_w, alpha = rotors_at(command, 0), rotors_at(command, 4)
    for i in range(4):
        if u_w[i] < 0.0:
            return 1
    tilting_body_wrench(out_wrench, u_w, alpha, rotors_at(params, _ACT.cos_arm), rotors_at(params, _ACT.sin_arm),
                        rotors_at(params, _ACT.spins), params[_ACT.l], params[_ACT.c_f], params[_ACT.c_m],
                        params[_ACT.template] > 0.5)
    return 0


def actuator_params(vehicle=TEMPLATE_VEHICLE, *, model="consistent"):
    """The plant's parameters for :func:`tilting_actuator`: arms, spins, ``l, c_f, c_m`` and the map's flag."""
    vehicle = tilting.check_template_layout(vehicle) if model == "template" else check_vehicle(vehicle)
    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS}, got {model!r}")
    if vehicle.n_rotors != 4:
        raise ValueError(f"the compiled Voliro kernel flies 4 rotors, the vehicle has {vehicle.n_rotors}")
    return ACTUATOR_LAYOUT.pack(cos_arm=np.cos(vehicle.arm_angles), sin_arm=np.sin(vehicle.arm_angles),
                                spins=vehicle.spin_array, l=vehicle.arm_length, c_f=vehicle.c_f, c_m=vehicle.c_m,
                                template=1.0 if model == "template" else 0.0)


def _limit(value, name, unit, none):
    """A limit checked: None gives ``none``; else a positive finite number [``unit``]."""
    if value is None:
        return none
    expected = f"{name} must be None (no limit) or a positive finite number [{unit}]"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.ndarray)) \
            or np.ndim(value) != 0 or (isinstance(value, np.ndarray) and value.dtype.kind not in "iuf"):
        raise TypeError(f"{expected}, got {value!r}")
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"{expected}, got {value!r}")
    return float(value)


def _tilt_limit(alpha_max, stacklevel=3):
    """``alpha_max`` [rad] checked (None: ``inf``); above pi/2 it is most likely degrees: warned."""
    limit = _limit(alpha_max, "alpha_max", "rad", np.inf)
    if np.isfinite(limit) and limit > np.pi / 2:
        warnings.warn(f"alpha_max = {limit:g} rad is {np.degrees(limit):.0f} deg, above pi/2 (90 deg): "
                      f"alpha_max is in radians (np.radians({limit:g}) = {np.radians(limit):.4g} rad, if degrees "
                      f"were meant); None means no limit", UserWarning, stacklevel=stacklevel)
    return limit


class VoliroController:
    """The template's controller block with the Voliro allocation, for the compiled loop.

    Parameters (keyword-only): ``vehicle`` (:class:`tilting.TiltingQuadrotor`, default the
    template's), ``gains`` (:class:`voliro.VoliroGains`, acceleration units), ``model`` the
    ``G(alpha)`` the allocation assumes (``"consistent"`` or ``"template"``), limits ``alpha_max``
    [rad], ``w_max``, ``w_min`` [rad/s] (None: none), checked, never clipped; ``plant`` the
    ``G(alpha)`` of the plant it flies (default: ``model``), through its ``actuator``
    (:class:`protocol.ActuatorMap` of :func:`tilting_actuator`).
    """
    kernel = voliro_kernel
    log_layout = LOG_LAYOUT
    output_layout = COMMAND_LAYOUT
    reference_layout = POSE_REFERENCE_LAYOUT
    status_messages = STATUS_MESSAGES

    def __init__(self, *, vehicle=TEMPLATE_VEHICLE, gains=VoliroGains(), model="consistent",
                 alpha_max=None, w_max=None, w_min=None, plant=None):
        vehicle = check_vehicle(vehicle)
        if vehicle.n_rotors != 4:
            raise ValueError(f"the compiled Voliro kernel flies 4 rotors, the vehicle has {vehicle.n_rotors}")
        if not isinstance(gains, VoliroGains):
            raise TypeError(f"gains must be a voliro.VoliroGains, got {type(gains).__name__}")
        if model not in MODELS:
            raise ValueError(f"model must be one of {MODELS}, got {model!r}")
        self.vehicle, self.gains, self.model = vehicle, gains, model
        self.alpha_max = _tilt_limit(alpha_max)
        self.w_max = _limit(w_max, "w_max", "rad/s", np.inf)
        self.w_min = 0.0 if w_min is None else _limit(w_min, "w_min", "rad/s", 0.0)
        if self.w_min >= self.w_max:
            raise ValueError(f"w_min must be below w_max, got w_min={w_min} and w_max={w_max} [rad/s]")
        self.mass, self.inertia, self.gravity = vehicle.mass, vehicle.I_b, vehicle.g
        self.plant = model if plant is None else plant
        if self.plant not in MODELS:
            raise ValueError(f"plant must be one of {MODELS}, got {plant!r}")
        self.name = f"Voliro ({model} allocation, {self.plant} plant)"
        self.actuator = ActuatorMap(tilting_actuator, actuator_params(vehicle, model=self.plant), COMMAND_LAYOUT,
                                    name=f"G(alpha) u_w ({self.plant})")
        self.params = PARAMS_LAYOUT.pack(
            mass=vehicle.mass, gravity=vehicle.g, c_f=vehicle.c_f, I_b=vehicle.I_b, K_p=gains.K_p, K_v=gains.K_v,
            K_R=gains.K_R, K_w=gains.K_w, A_pinv=np.linalg.pinv(component_matrix(vehicle, model=model)),
            alpha_max=self.alpha_max, w_max=self.w_max, w_min=self.w_min)

    def initial_memory(self):
        """The template's delays: ``u_w = m g / (4 c_f)`` per rotor, ``alpha = 0``."""
        return np.concatenate([np.full(4, self.vehicle.hover_squared_speed), np.zeros(4)])

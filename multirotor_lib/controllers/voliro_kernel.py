"""The Voliro controller of the 2024/25 exercise 5 as a compiled kernel of the simulation loop.

One sample of :func:`voliro_law` is :func:`multirotor_lib.voliro.voliro_control` written with
scalar loops (numba): the template's errors, PD + feedforward accelerations, the inverted plant
``[f_b; tau_b] = [m R^T (a_c - g e3); I_b w_dot_c + S(w) I_b w]`` and the Voliro allocation
``[F_v; F_l] = A^+ [f_b; tau_b]``, ``u_w = |F_i| / c_f``, ``alpha_i = atan2(F_l,i, F_v,i)``.

The template's one-step delays: the command computed at ``t_k`` is applied over
``[t_k+1, t_k+2)``; over the first sample the plant gets ``u_w = m g / (4 c_f)`` on every rotor
(195281.58 rad^2/s^2 for the template's vehicle) and ``alpha = 0``.

Limits are never clipped: when the allocation asks a tilt beyond ``alpha_max`` or a speed outside
``[w_min, w_max]`` the kernel stops the flight with a status naming the limit (the result's
``reason`` says when); the offending command is in the last log row.

The reference row is the pose plan's 24 values (:data:`attitude_planning.POSE_REFERENCE_COLUMNS`):
``[p_d, v_d, a_d, R_d (row-major), w_d, w_d_dot]``.

>>> from multirotor_lib.tilting import TEMPLATE_VEHICLE as V
>>> ctrl = VoliroController()
>>> ctrl.initial_memory()[:4].round(2), ctrl.initial_memory()[4:]
(array([195281.58, 195281.58, 195281.58, 195281.58]), array([0., 0., 0., 0.]))
"""
import numpy as np
from numba import njit

from .. import tilting
from ..tilting import MODELS, TEMPLATE_VEHICLE, check_vehicle
from ..voliro import VoliroGains, component_matrix
from .geometric import add, columns_of, cross, dot, mat_vec, rows_times, scale, sub, transpose_times, vec, \
    vee_of_skew_part

#: The law's parameters. ``A_pinv`` (2n x 6 = 8 x 6, row-major) is the pseudo-inverse of the component
#: map of the model the controller assumes; a limit of ``inf`` (or ``w_min = 0``) means none.
PARAMS_LAYOUT = (("mass", ()), ("gravity", ()), ("c_f", ()), ("I_b", (3, 3)),
                 ("K_p", (3,)), ("K_v", (3,)), ("K_R", (3,)), ("K_w", (3,)),
                 ("A_pinv", (8, 6)), ("alpha_max", ()), ("w_max", ()), ("w_min", ()))
PARAMS_SIZE = 75
#: Memory: the delayed command ``[u_w (4), alpha (4)]``.
MEMORY_LAYOUT = (("command", (8,)),)
MEMORY_SIZE = 8
#: One log row: the template's errors, the wrench asked for, and the undelayed allocation.
LOG_LAYOUT = (("e_p", (3,)), ("e_v", (3,)), ("e_R", (3,)), ("e_w", (3,)), ("wrench_cmd", (6,)),
              ("u_w_now", (4,)), ("alpha_now", (4,)))
LOG_SIZE = 26
#: Rotor-level command: ``[u_w (4) rad^2/s^2, alpha (4) rad]``.
COMMAND_LAYOUT = (("u_w", (4,)), ("alpha", (4,)))
COMMAND_SIZE = 8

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


def _offsets(layout):
    out, start = {}, 0
    for name, shape in layout:
        size = int(np.prod(shape)) if shape else 1
        out[name] = slice(start, start + size)
        start += size
    return out


PARAMS_SLICES = _offsets(PARAMS_LAYOUT)
LOG_SLICES = _offsets(LOG_LAYOUT)


@njit(cache=True)
def voliro_law(p, v, R, w, ref_row, params, memory, out_cmd, out_log):
    """One sample of the Voliro controller with the template's delays; returns a status (0: go on).

    Writes the DELAYED command (the one computed at the previous sample) into ``out_cmd`` (8,)
    ``[u_w, alpha]`` and stores the new one in ``memory``; the log row gets ``e_p, e_v, e_R, e_w``,
    the commanded wrench and the new (undelayed) ``u_w``, ``alpha``. Equations: module docstring.
    """
    m, g, c_f = params[0], params[1], params[2]
    I_b = params[3:12].reshape((3, 3))
    K_p, K_v, K_R, K_w = params[12:15], params[15:18], params[18:21], params[21:24]
    alpha_max, w_max, w_min = params[72], params[73], params[74]
    p_d, v_d, a_d = vec(ref_row[0:3]), vec(ref_row[3:6]), vec(ref_row[6:9])
    R_d = ((ref_row[9], ref_row[12], ref_row[15]), (ref_row[10], ref_row[13], ref_row[16]),
           (ref_row[11], ref_row[14], ref_row[17]))           # columns of R_d (the row is row-major)
    w_d, w_d_dot = vec(ref_row[18:21]), vec(ref_row[21:24])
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
    tau_b = add(mat_vec(I_b, w_dot_c), cross(w, mat_vec(I_b, w)))
    wrench = (f_b[0], f_b[1], f_b[2], tau_b[0], tau_b[1], tau_b[2])

    # the Voliro allocation: [F_v; F_l] = A^+ wrench, u_w = |F| / c_f, alpha = atan2(F_l, F_v)
    status = 0
    for i in range(4):
        F_v = 0.0
        F_l = 0.0
        for j in range(6):
            F_v += params[24 + 6 * i + j] * wrench[j]
            F_l += params[24 + 6 * (4 + i) + j] * wrench[j]
        u_w = np.sqrt(F_v * F_v + F_l * F_l) / c_f
        alpha = np.arctan2(F_l, F_v)
        out_log[18 + i] = u_w
        out_log[22 + i] = alpha
        speed = np.sqrt(u_w)
        if abs(alpha) > alpha_max and status == 0:
            status = 1
        if speed > w_max and status == 0:
            status = 2
        if speed < w_min and status == 0:
            status = 3

    for i in range(3):
        out_log[i], out_log[3 + i], out_log[6 + i], out_log[9 + i] = e_p[i], e_v[i], e_R[i], e_w[i]
    for j in range(6):
        out_log[12 + j] = wrench[j]
    if status != 0:
        return status
    for i in range(8):                      # one-step delays on u_w and alpha
        out_cmd[i] = memory[i]
        memory[i] = out_log[18 + i]
    return 0


@njit(cache=True)
def tilting_actuator(cmd, params, out_wrench):
    """``[f_b; tau_b] = G(alpha) u_w`` of the plant (:func:`tilting.body_wrench_into`) for ``cmd = [u_w, alpha]``.

    ``params`` = ``[cos a_i (4), sin a_i (4), s_i (4), l, c_f, c_m, template (0 or 1)]``.
    """
    n = 4
    tilting_body_wrench(out_wrench, cmd[0:n], cmd[n:2 * n], params[0:4], params[4:8], params[8:12],
                        params[12], params[13], params[14], params[15] > 0.5)


tilting_body_wrench = njit(cache=True)(tilting.body_wrench_into)


def actuator_params(vehicle=TEMPLATE_VEHICLE, *, model="consistent"):
    """The plant's parameters for :func:`tilting_actuator`: arms, spins, ``l, c_f, c_m`` and the map's flag."""
    vehicle = tilting.check_template_layout(vehicle) if model == "template" else check_vehicle(vehicle)
    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS}, got {model!r}")
    if vehicle.n_rotors != 4:
        raise ValueError(f"the compiled Voliro kernel flies 4 rotors, the vehicle has {vehicle.n_rotors}")
    return np.concatenate([np.cos(vehicle.arm_angles), np.sin(vehicle.arm_angles), vehicle.spin_array,
                           [vehicle.arm_length, vehicle.c_f, vehicle.c_m, 1.0 if model == "template" else 0.0]])


def _limit(value, name, unit, none):
    if value is None:
        return none
    if isinstance(value, bool) or not np.isscalar(value) or not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be None (no limit) or a positive finite number [{unit}], got {value!r}")
    return float(value)


class VoliroController:
    """The template's controller block with the Voliro allocation, for the compiled loop.

    Parameters (keyword-only): ``vehicle`` (:class:`tilting.TiltingQuadrotor`, default the
    template's), ``gains`` (:class:`voliro.VoliroGains`, acceleration units), ``model`` the
    ``G(alpha)`` the allocation assumes (``"consistent"`` or ``"template"``), limits ``alpha_max``
    [rad], ``w_max``, ``w_min`` [rad/s] (None: none), checked, never clipped.
    """
    log_layout = LOG_LAYOUT
    command_layout = COMMAND_LAYOUT
    status_messages = STATUS_MESSAGES

    def __init__(self, *, vehicle=TEMPLATE_VEHICLE, gains=VoliroGains(), model="consistent",
                 alpha_max=None, w_max=None, w_min=None):
        vehicle = check_vehicle(vehicle)
        if vehicle.n_rotors != 4:
            raise ValueError(f"the compiled Voliro kernel flies 4 rotors, the vehicle has {vehicle.n_rotors}")
        if not isinstance(gains, VoliroGains):
            raise TypeError(f"gains must be a voliro.VoliroGains, got {type(gains).__name__}")
        if model not in MODELS:
            raise ValueError(f"model must be one of {MODELS}, got {model!r}")
        self.vehicle, self.gains, self.model = vehicle, gains, model
        self.alpha_max = _limit(alpha_max, "alpha_max", "rad", np.inf)
        self.w_max = _limit(w_max, "w_max", "rad/s", np.inf)
        self.w_min = 0.0 if w_min is None else _limit(w_min, "w_min", "rad/s", 0.0)
        if self.w_min >= self.w_max:
            raise ValueError(f"w_min must be below w_max, got w_min={w_min} and w_max={w_max} [rad/s]")
        self.mass, self.inertia, self.gravity = vehicle.mass, vehicle.I_b, vehicle.g
        self.name = f"Voliro ({model} allocation)"
        A_pinv = np.linalg.pinv(component_matrix(vehicle, model=model))
        self.params = np.concatenate([[vehicle.mass, vehicle.g, vehicle.c_f], vehicle.I_b.ravel(),
                                      gains.K_p, gains.K_v, gains.K_R, gains.K_w, A_pinv.ravel(),
                                      [self.alpha_max, self.w_max, self.w_min]])

    def initial_memory(self):
        """The template's delays: ``u_w = m g / (4 c_f)`` per rotor, ``alpha = 0``."""
        return np.concatenate([np.full(4, self.vehicle.hover_squared_speed), np.zeros(4)])

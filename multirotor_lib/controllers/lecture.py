"""The lecture's geometric controller between a noisy sensor and rotors with limits: exercise 5's
controller (:mod:`multirotor_lib.controllers.geometric`, its kernel called unchanged) wrapped by a
kernel that adds measurement noise before it and a yaw-last mixer with thrust limits after it, on
the lecture's X quadrotor. The tuning experiments (:mod:`multirotor_lib.experiments.tuning`) fly it
in their noise and rotor-limit scenarios.
"""
import numpy as np

from multirotor_lib import course
from multirotor_lib.compile_notice import announce
from multirotor_lib.controllers import geometric
from multirotor_lib.layout import Layout
from multirotor_lib.physics import airframe, allocation
from multirotor_lib.protocol import controller_kernel

announce(__file__)   # numba compiles this module's functions now, or loads them from its cache

#: The lecture quadrotor's rotors for the rotor-limit scenario: an X of arm 0.25 m, yaw moment
#: ``kappa T`` per rotor with ``kappa = c_m / c_f`` of the 2024/25 template (2.1792e-7 / 1.65776e-5 m).
QUAD_ARM = 0.25
YAW_MOMENT_PER_THRUST = course.TILTING_QUADROTOR.yaw_moment_per_thrust

def quad_x_allocation(arm=QUAD_ARM, kappa=YAW_MOMENT_PER_THRUST):
    """Matrix (4, 4) from rotor thrusts [N] to ``[u_T, tau_x, tau_y, tau_z]`` of the lecture's X
    quadrotor (FRD): :func:`~multirotor_lib.physics.allocation.allocation_matrix` of
    :func:`~multirotor_lib.physics.airframe.quadrotor_x` with ``c_T = 1``, ``c_Q = kappa`` [m].

    Rotor i at ``(x_i, y_i, 0)`` pushes ``-T_i e3``: torque ``(-y_i T_i, x_i T_i, s_i kappa T_i)``.

    >>> A = quad_x_allocation()
    >>> A[0].tolist(), bool(np.linalg.matrix_rank(A) == 4)
    ([1.0, 1.0, 1.0, 1.0], True)
    """
    return allocation.allocation_matrix(airframe.quadrotor_x(arm, labelling="clockwise", first_spin=-1), 1.0, kappa)


#: The lecture kernel's own parameters, before the geometric controller's.
LECTURE_PARAMS_LAYOUT = Layout(("noise_on", ()), ("sigma_p", ()), ("sigma_v", ()), ("sigma_R", ()),
                               ("sigma_w", ()), ("seed", ()), ("limits_on", ()), ("thrust_min", ()),
                               ("thrust_max", ()), ("allocation", (4, 4)), ("allocation_inv", (4, 4)))
#: Where the geometric controller's parameters start, and its log row's width.
_HEAD, _GEOMETRIC_LOG = LECTURE_PARAMS_LAYOUT.size, geometric.LOG_LAYOUT.size
#: The geometric controller's log row, then the rotor thrusts, a saturation flag and the command
#: before the rotor limits.
LECTURE_LOG_LAYOUT = geometric.LOG_LAYOUT + (("rotor_thrust", (4,)), ("saturated", ()), ("u_wanted", (4,)))
_P, _L = LECTURE_PARAMS_LAYOUT.offsets, LECTURE_LOG_LAYOUT.offsets


@controller_kernel(params=LECTURE_PARAMS_LAYOUT + geometric.PARAMS_LAYOUT, memory=geometric.MEMORY_LAYOUT,
                   log=LECTURE_LOG_LAYOUT)
def lecture_kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log):
    """The geometric controller of exercise 5 between a noisy sensor and rotors with limits.

    Noise (``noise_on``): Gaussian noise on the measured p, v, w and a random rotation on R
    (seeded at k = 0: a flight is repeatable). The controller's kernel is called unchanged. Limits
    (``limits_on``): the command is allocated to four rotors; thrust and roll/pitch come first, then
    as much yaw torque as the limits leave (a yaw-last mixer), then each thrust is clipped.
    Its readable twin, tested equal on flights: :func:`~multirotor_lib.controllers.lecture_numpy.lecture_numpy`.
    """
    if params[_P.noise_on] > 0.5:
        if k == 0:
            np.random.seed(int(params[_P.seed]))
        for i in range(3):
            p[i] += params[_P.sigma_p] * np.random.standard_normal()
            v[i] += params[_P.sigma_v] * np.random.standard_normal()
            w[i] += params[_P.sigma_w] * np.random.standard_normal()
        a0 = params[_P.sigma_R] * np.random.standard_normal()
        a1 = params[_P.sigma_R] * np.random.standard_normal()
        a2 = params[_P.sigma_R] * np.random.standard_normal()
        angle = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        if angle > 0.0:     # R <- R exp(S(a)), Rodrigues' formula
            s, c = np.sin(angle) / angle, (1.0 - np.cos(angle)) / (angle * angle)
            # E = I + s S(a) + c S(a)^2, with S(a)^2 = a a^T - |a|^2 I; written out (no allocation)
            E00, E11, E22 = 1.0 + c * (a0 * a0 - angle * angle), 1.0 + c * (a1 * a1 - angle * angle), \
                1.0 + c * (a2 * a2 - angle * angle)
            E01, E10 = c * a0 * a1 - s * a2, c * a0 * a1 + s * a2
            E02, E20 = c * a0 * a2 + s * a1, c * a0 * a2 - s * a1
            E12, E21 = c * a1 * a2 - s * a0, c * a1 * a2 + s * a0
            for i in range(3):
                r0, r1, r2 = R[i, 0], R[i, 1], R[i, 2]
                R[i, 0] = r0 * E00 + r1 * E10 + r2 * E20
                R[i, 1] = r0 * E01 + r1 * E11 + r2 * E21
                R[i, 2] = r0 * E02 + r1 * E12 + r2 * E22
    status = geometric.geometric_kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params[_HEAD:], memory,
                                        out_cmd, out_log[0:_GEOMETRIC_LOG])
    for i in range(4):
        out_log[_L.u_wanted + i] = out_cmd[i]
    out_log[_L.saturated] = 0.0
    if params[_P.limits_on] > 0.5:
        A = params[_P.allocation:_P.allocation + 16].reshape((4, 4))
        A_inv = params[_P.allocation_inv:_P.allocation_inv + 16].reshape((4, 4))
        t_min, t_max = params[_P.thrust_min], params[_P.thrust_max]
        thrust = np.empty(4)
        share = 1.0
        for i in range(4):
            thrust[i] = A_inv[i, 0] * out_cmd[0] + A_inv[i, 1] * out_cmd[1] + A_inv[i, 2] * out_cmd[2]
            yaw = A_inv[i, 3] * out_cmd[3]
            if yaw > 0.0 and thrust[i] + yaw > t_max:
                share = min(share, (t_max - thrust[i]) / yaw)
            elif yaw < 0.0 and thrust[i] + yaw < t_min:
                share = min(share, (t_min - thrust[i]) / yaw)
        share = max(share, 0.0)
        saturated = share < 1.0
        for i in range(4):
            thrust[i] += share * A_inv[i, 3] * out_cmd[3]
            if thrust[i] > t_max:
                thrust[i], saturated = t_max, True
            elif thrust[i] < t_min:
                thrust[i], saturated = t_min, True
        for i in range(4):
            out_cmd[i] = A[i, 0] * thrust[0] + A[i, 1] * thrust[1] + A[i, 2] * thrust[2] + A[i, 3] * thrust[3]
            out_log[_L.rotor_thrust + i] = thrust[i]
        out_log[_L.saturated] = 1.0 if saturated else 0.0
    return status


class LectureController:
    """A :class:`~multirotor_lib.controllers.geometric.GeometricController` run by :func:`lecture_kernel`
    (calling convention of :mod:`multirotor_lib.sim.simulation`): optional sensor noise and rotor limits.

    ``noise``: None or the standard deviations ``(p [m], v [m/s], R [rad], w [rad/s])``;
    ``rotor_limits``: None or ``(T_min, T_max)`` [N] per rotor of :func:`quad_x_allocation`.
    """
    kernel = lecture_kernel
    log_layout = LECTURE_LOG_LAYOUT
    status_messages = geometric.STATUS_MESSAGES

    def __init__(self, controller, *, noise=None, rotor_limits=None, seed=1):
        self.controller = controller
        self.mass, self.inertia, self.name = controller.mass, controller.inertia, controller.name
        A = quad_x_allocation()
        sigma = np.zeros(4) if noise is None else np.asarray(noise, dtype=float)
        low, high = 0.0, 0.0
        if rotor_limits is not None:
            low, high = (float(v) for v in rotor_limits)
            if not 0.0 <= low < high:
                raise ValueError(f"rotor_limits must be (T_min, T_max) with 0 <= T_min < T_max [N], got {rotor_limits}")
        head = LECTURE_PARAMS_LAYOUT.pack(
            noise_on=float(noise is not None), sigma_p=sigma[0], sigma_v=sigma[1], sigma_R=sigma[2],
            sigma_w=sigma[3], seed=float(seed) if noise is not None else 0.0,
            limits_on=float(rotor_limits is not None), thrust_min=low, thrust_max=high,
            allocation=A, allocation_inv=np.linalg.inv(A))
        self.params = np.concatenate([head, controller.params])

    def initial_memory(self):
        return self.controller.initial_memory()

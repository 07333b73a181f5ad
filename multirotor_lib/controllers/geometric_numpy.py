"""The course's geometric controller in plain numpy: the readable twin of
:func:`multirotor_lib.controllers.geometric.geometric_kernel`.

The compiled kernel writes the law in tuple algebra (``sub(scale(m, sub(a_d, g_e3)), ...)``) so that
a sample allocates nothing; :func:`geometric_numpy` is the same law, line for line as on the slide
(Lee, Leok, McClamroch, CDC 2010, in the course's NED form; :mod:`~multirotor_lib.controllers.geometric`
gives the equations).  ``tests/controllers/test_twins.py`` flies the compiled kernel on the course's trajectory and
feeds its recorded states to this twin, sample by sample: the commands and the logged quantities agree.

>>> from types import SimpleNamespace
>>> from multirotor_lib.controllers.geometric import GeometricController
>>> ctrl = GeometricController.course_template()
>>> state = SimpleNamespace(p=np.array([0.0, 0.0, -1.0]), v=np.zeros(3), R=np.eye(3), w=np.zeros(3))
>>> reference = SimpleNamespace(p_d=np.array([0.0, 0.0, -1.0]), v_d=np.zeros(3), a_d=np.zeros(3),
...                             j_d=np.zeros(3), s_d=np.zeros(3), psi_d=0.0, psi_d_dot=0.0, psi_d_ddot=0.0)
>>> memory = geometric_memory(ctrl)
>>> command, log = geometric_numpy(state, reference, ctrl, memory, Ts=1e-3)
>>> command.tolist(), round(float(log["u_T_now"]), 4)    # the template's delay: 12 N first, then m g
([12.0, 0.0, 0.0, 0.0], 11.772)
"""
import numpy as np

from multirotor_lib.physics.rotations import hat, vee
from multirotor_lib.controllers.geometric import (MEMORY_LAYOUT, STATUS_MESSAGES, STATUS_NO_HEADING,
                                                  STATUS_NO_THRUST_DIRECTION)
from multirotor_lib.controllers.numpy_common import E3, ControllerSingularity, unit

_TINY = 1e-9   # as the kernel's


def geometric_memory(gains):
    """A fresh memory for :func:`geometric_numpy`: the template's delayed command ``[u_T, tau]``
    (``initial_thrust`` and 0), ``R_d(-1) = I`` and ``w_d(-1) = 0`` (a dict of arrays)."""
    return {name: np.array(value) for name, value in MEMORY_LAYOUT.unpack(gains.initial_memory()).items()}


def unit_with_derivatives_numpy(n, n_dot, n_ddot):
    """``u = n/|n|`` and its first two time derivatives (twin of ``geometric.unit_with_derivatives``)."""
    r = np.linalg.norm(n)
    u = n / r
    r_dot = u @ n_dot
    u_dot = (n_dot - r_dot * u) / r
    r_ddot = u_dot @ n_dot + u @ n_ddot
    u_ddot = (n_ddot - r_ddot * u - 2 * r_dot * u_dot) / r
    return u, u_dot, u_ddot


def geometric_numpy(state, reference, gains, memory, *, Ts):
    """One sample of the geometric controller in numpy: ``(command [u_T, tau_x, tau_y, tau_z], log)``.

    ``state`` has ``p, v, R, w`` (NED, FRD); ``reference`` the reference row's entries by name
    (``p_d, v_d, a_d, j_d, s_d, psi_d, psi_d_dot, psi_d_ddot``); ``gains`` a
    :class:`~multirotor_lib.controllers.geometric.GeometricController` (``mass``, ``inertia``,
    ``gravity``, ``K_p, K_v, K_R, K_w``, ``mode``); ``memory`` from :func:`geometric_memory`,
    updated in place (the template's delays and backward differences); ``Ts`` [s].  ``log`` holds
    the kernel's log entries by name (``e_R``, ``R_d``, ``A``, ...).  Raises
    :class:`ControllerSingularity` where the kernel stops with a status.

    The readable twin of ``geometric.geometric_kernel``, which the simulator flies.
    """
    m, g, I_b = gains.mass, gains.gravity, gains.inertia
    K_p, K_v, K_R, K_w = gains.K_p, gains.K_v, gains.K_R, gains.K_w
    p, v, R, w = state.p, state.v, state.R, state.w
    p_d, v_d, a_d = reference.p_d, reference.v_d, reference.a_d
    psi_d, psi_d_dot, psi_d_ddot = reference.psi_d, reference.psi_d_dot, reference.psi_d_ddot

    # outer loop: A = -K_p e_p - K_v e_v - m g e3 + m p_ddot_d,  u_T = -A^T R e3
    e_p, e_v = p - p_d, v - v_d
    A = m * (a_d - g * E3) - (K_p @ e_p + K_v @ e_v)
    if np.linalg.norm(A) < _TINY:
        raise ControllerSingularity(STATUS_NO_THRUST_DIRECTION, STATUS_MESSAGES)
    z_b = R @ E3
    u_T = -A @ z_b

    # desired attitude R_d = [x_bd, y_bd, z_bd]: z_bd = -A/|A|, y_bd = z_bd x x_c / |z_bd x x_c|
    x_c = np.array([np.cos(psi_d), np.sin(psi_d), 0.0])
    if np.linalg.norm(np.cross(-A, x_c)) < _TINY * np.linalg.norm(A):
        raise ControllerSingularity(STATUS_NO_HEADING, STATUS_MESSAGES)
    if gains.mode == "template":
        z_bd = unit(-A)
        y_bd = unit(np.cross(-A, x_c))                     # S(z_bd) x_c / |S(z_bd) x_c|
        R_d = np.column_stack([np.cross(y_bd, z_bd), y_bd, z_bd])
        # backward differences through one-step delays (R_d(-1) = I, w_d(-1) = 0)
        R_d_dot = (R_d - memory["R_d_prev"]) / Ts
        w_d = vee(R_d.T @ R_d_dot)                         # (R_d^T R_d_dot)^v, as the template takes it
        w_d_dot = (w_d - memory["w_d_prev"]) / Ts
        memory["R_d_prev"], memory["w_d_prev"] = R_d, w_d
    else:
        R_d, w_d, w_d_dot = _analytic_attitude(A, x_c, state, reference, gains, u_T, z_b)

    # inner loop: e_R = 1/2 (R_d^T R - R^T R_d)^v,  e_w = w - R^T R_d w_d
    e_R = 0.5 * vee(R_d.T @ R - R.T @ R_d)
    e_w = w - R.T @ R_d @ w_d
    # tau = -K_R e_R - K_w e_w + S(w) I w - I (S(w) R^T R_d w_d - R^T R_d w_d_dot)
    tau = (-K_R @ e_R - K_w @ e_w + hat(w) @ I_b @ w
           - I_b @ (hat(w) @ R.T @ R_d @ w_d - R.T @ R_d @ w_d_dot))

    now = np.concatenate([[u_T], tau])
    if gains.mode == "template":                          # one-step delays on u_T and tau
        command, memory["command"] = memory["command"], now
    else:
        command = now
    log = {"e_R": e_R, "e_w": e_w, "R_d": R_d, "w_d": w_d, "w_d_dot": w_d_dot, "A": A, "u_T_now": u_T,
           "tau_now": tau, "Psi": 0.5 * np.trace(np.eye(3) - R_d.T @ R)}
    return np.array(command), log


def _analytic_attitude(A, x_c, state, reference, gains, u_T, z_b):
    """``(R_d, w_d, w_d_dot)`` from the time derivatives of the construction (modes "ideal", "reference")."""
    m, g, K_p, K_v = gains.mass, gains.gravity, gains.K_p, gains.K_v
    R, w = state.R, state.w
    j_d, s_d = reference.j_d, reference.s_d
    psi_d, psi_d_dot, psi_d_ddot = reference.psi_d, reference.psi_d_dot, reference.psi_d_ddot
    if gains.mode == "reference":
        # derivatives of A's feedforward part m (p_ddot_d - g e3) only
        A_dot, A_ddot = m * j_d, m * s_d
    else:
        # along the flight: model acceleration a = g e3 - (u_T/m) z_b, jerk -(u_T_dot/m) z_b - (u_T/m) z_b_dot
        e_v, a_d = state.v - reference.v_d, reference.a_d
        a = g * E3 - u_T / m * z_b
        A_dot = m * j_d - K_p @ e_v - K_v @ (a - a_d)
        z_b_dot = R @ hat(w) @ E3
        u_T_dot = -A_dot @ z_b - A @ z_b_dot
        jerk = -u_T_dot / m * z_b - u_T / m * z_b_dot
        A_ddot = m * s_d - K_p @ (a - a_d) - K_v @ (jerk - j_d)
    z_bd, z_bd_dot, z_bd_ddot = unit_with_derivatives_numpy(-A, -A_dot, -A_ddot)
    heading = np.array([-np.sin(psi_d), np.cos(psi_d), 0.0])
    x_c_dot = psi_d_dot * heading
    x_c_ddot = psi_d_ddot * heading - psi_d_dot ** 2 * x_c
    n = np.cross(z_bd, x_c)
    n_dot = np.cross(z_bd_dot, x_c) + np.cross(z_bd, x_c_dot)
    n_ddot = np.cross(z_bd_ddot, x_c) + 2 * np.cross(z_bd_dot, x_c_dot) + np.cross(z_bd, x_c_ddot)
    y_bd, y_bd_dot, y_bd_ddot = unit_with_derivatives_numpy(n, n_dot, n_ddot)
    x_bd = np.cross(y_bd, z_bd)
    x_bd_dot = np.cross(y_bd_dot, z_bd) + np.cross(y_bd, z_bd_dot)
    x_bd_ddot = np.cross(y_bd_ddot, z_bd) + 2 * np.cross(y_bd_dot, z_bd_dot) + np.cross(y_bd, z_bd_ddot)
    R_d = np.column_stack([x_bd, y_bd, z_bd])
    R_d_dot = np.column_stack([x_bd_dot, y_bd_dot, z_bd_dot])
    R_d_ddot = np.column_stack([x_bd_ddot, y_bd_ddot, z_bd_ddot])
    w_d = _vee_of_skew_part(R_d.T @ R_d_dot)               # (R_d^T R_d_dot)^v
    # R_d^T R_d_ddot = S(w_d_dot) + S(w_d)^2, whose skew part is S(w_d_dot)
    w_d_dot = _vee_of_skew_part(R_d.T @ R_d_ddot)
    return R_d, w_d, w_d_dot


def _vee_of_skew_part(M):
    """``(1/2 (M - M^T))^v``: exactly ``M^v`` when M is skew."""
    return vee(0.5 * (M - M.T))

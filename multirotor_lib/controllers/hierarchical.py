"""Hierarchical control of a multirotor on the RPY model (time-scale separation), course form in NED.

Outer loop (position), with ``e_p = p - p_d``, ``e_p_dot = v - v_d`` and the virtual
acceleration ``mu`` (the position loop asks ``p_ddot = mu``)::

    mu      = p_ddot_d - K_p e_p - K_v e_p_dot                                   [m/s^2]
    u_T     = m sqrt(mu_x^2 + mu_y^2 + (mu_z - g)^2)                              [N]
    phi_d   = asin(m (mu_y c_psi_d - mu_x s_psi_d) / u_T)
    theta_d = atan((mu_x c_psi_d + mu_y s_psi_d) / (mu_z - g))

These invert ``m mu = m g e3 - u_T R_b e3`` for ``R_b = Rz(psi_d) Ry(theta_d) Rx(phi_d)``:
``Rz(psi_d)^T R_b e3 = [s_theta c_phi, -s_phi, c_theta c_phi]``.  The inversion needs
``mu_z < g`` (``c_theta c_phi = -m (mu_z - g) / u_T > 0``): at ``mu_z = g`` theta_d is
undefined and beyond it the thrust would have to point downwards -- the planner limit.

Inner loop (attitude), feedback linearisation of ``M eta_ddot + C eta_dot = Q^T tau_b``::

    nu    = eta_ddot_d - K_e_dot e_eta_dot - K_e e_eta,      e_eta = eta - eta_d
    tau_b = I_b Q nu + Q^-T C eta_dot                        [N m]

so that ``eta_ddot = nu`` (``Q^T I_b Q = M``).  ``phi_d_dot, phi_d_ddot, theta_d_dot,
theta_d_ddot`` come from a second-order low-pass differentiating filter
``W(s) = w_f^2 / (s^2 + 2 zeta_f w_f s + w_f^2)`` acting on phi_d and theta_d (its state is
the filtered angle and rate; the rate and ``w_f^2 (u - x) - 2 zeta_f w_f x_dot`` are the
derivatives), discretised by the trapezoidal rule at the sample time.  The yaw
reference and its derivatives come from the plan.

Singularities stop the run with a status (never a NaN): ``mu_z >= g``; the desired pitch
or the measured pitch within ``90 deg - max_pitch`` of +-90 deg (``Q`` singular).

This module also holds the numba versions, for ONE sample, of the RPY model's ``Q``,
``Q_dot``, ``M`` and ``C`` that the RPY-based kernels (this one and
:mod:`~multirotor_lib.controllers.passivity`) use; the tests compare them with
:mod:`multirotor_lib.dynamics`.

>>> ctrl = HierarchicalController.tuned(mass=1.2, inertia=(1.2416, 1.2416, 2.4832))
>>> ctrl.name, round(float(ctrl.K_p[0, 0]), 3), round(float(ctrl.K_e[0, 0]), 3)
('hierarchical', 9.0, 225.0)
"""
import numpy as np
from numba import njit

from ..dynamics import GRAVITY, inertia_matrix
from ..layout import Layout
from ..planning import REFERENCE_LAYOUT
from ..simulation import controller_kernel
from ..checks import positive_number
from .geometric import gain_matrix
from .kernel_math import matrix_at, store_at, vector_at

# ---------------------------------------------------------------------------------------------
# Status codes shared by the RPY-based controllers
# ---------------------------------------------------------------------------------------------
STATUS_MU_Z_LIMIT = 1
STATUS_DESIRED_PITCH = 2
STATUS_PITCH_SINGULAR = 3
STATUS_MESSAGES = {
    STATUS_MU_Z_LIMIT: ("mu_z >= g: the position loop asks to fall at or faster than gravity; "
                        "theta_d = atan(.../(mu_z - g)) is undefined at mu_z = g and beyond it the "
                        "thrust would have to point down (the planner limit mu_z < g)"),
    STATUS_DESIRED_PITCH: ("|theta_d| reached max_pitch: the desired attitude is at the RPY "
                           "singularity theta = +-90 deg (thrust direction horizontal along the heading)"),
    STATUS_PITCH_SINGULAR: ("|theta| reached max_pitch: the vehicle is at the RPY singularity "
                            "theta = +-90 deg, where Q(eta) is singular and eta_dot = Q^-1 w, "
                            "Q^-T are unbounded"),
}
#: |mu_z - g| below this fraction of g counts as mu_z = g.
MU_Z_TOL = 1e-6


# ---------------------------------------------------------------------------------------------
# RPY model for one sample (numba); tested against multirotor_lib.dynamics
# ---------------------------------------------------------------------------------------------

@njit(cache=True)
def rpy_Q(eta):
    """``Q(eta)`` with ``omega_b = Q eta_dot`` (COURSE.md), eta (3,) -> (3, 3)."""
    sp, cp = np.sin(eta[0]), np.cos(eta[0])
    st, ct = np.sin(eta[1]), np.cos(eta[1])
    return np.array([[1.0, 0.0, -st], [0.0, cp, ct * sp], [0.0, -sp, ct * cp]])


@njit(cache=True)
def rpy_Q_inv(eta):
    """``Q(eta)^-1 = [[1, s_phi t_theta, c_phi t_theta], [0, c_phi, -s_phi], [0, s_phi/c_theta,
    c_phi/c_theta]]`` (``det Q = c_theta``); the caller keeps theta away from +-pi/2."""
    sp, cp = np.sin(eta[0]), np.cos(eta[0])
    st, ct = np.sin(eta[1]), np.cos(eta[1])
    return np.array([[1.0, sp * st / ct, cp * st / ct], [0.0, cp, -sp], [0.0, sp / ct, cp / ct]])


@njit(cache=True)
def rpy_Q_dot(eta, eta_dot):
    """Time derivative of :func:`rpy_Q` along ``eta_dot`` (3, 3)."""
    sp, cp = np.sin(eta[0]), np.cos(eta[0])
    st, ct = np.sin(eta[1]), np.cos(eta[1])
    dphi, dtheta = eta_dot[0], eta_dot[1]
    return np.array([[0.0, 0.0, -ct * dtheta],
                     [0.0, -sp * dphi, -st * sp * dtheta + ct * cp * dphi],
                     [0.0, -cp * dphi, -st * cp * dtheta - ct * sp * dphi]])


@njit(cache=True)
def skew(v):
    """``S(v)`` with ``S(v) w = v x w``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@njit(cache=True)
def rpy_M(eta, I_b):
    """``M(eta) = Q^T I_b Q`` [kg m^2] (3, 3)."""
    Q = rpy_Q(eta)
    return Q.T @ I_b @ Q


@njit(cache=True)
def rpy_C(eta, eta_dot, I_b, course_form):
    """Coriolis matrix (3, 3).  ``course_form=False``: ``Q^T I_b Q_dot - Q^T S(I_b Q eta_dot) Q``
    (``M_dot - 2C`` skew-symmetric, the default of :func:`multirotor_lib.dynamics.C_matrix`);
    True: the course's ``Q^T S(Q eta_dot) I_b Q + Q^T I_b Q_dot``.  Same ``C eta_dot``."""
    Q = rpy_Q(eta)
    Qd = rpy_Q_dot(eta, eta_dot)
    w = Q @ eta_dot
    if course_form:
        return Q.T @ skew(w) @ I_b @ Q + Q.T @ I_b @ Qd
    return Q.T @ I_b @ Qd - Q.T @ skew(I_b @ w) @ Q


@njit(cache=True)
def mv(A, x):
    """``A x`` for a 3x3 ``A`` (written out: no BLAS call inside the kernels)."""
    return np.array([A[0, 0] * x[0] + A[0, 1] * x[1] + A[0, 2] * x[2],
                     A[1, 0] * x[0] + A[1, 1] * x[1] + A[1, 2] * x[2],
                     A[2, 0] * x[0] + A[2, 1] * x[1] + A[2, 2] * x[2]])


@njit(cache=True)
def mtv(A, x):
    """``A^T x`` for a 3x3 ``A``."""
    return np.array([A[0, 0] * x[0] + A[1, 0] * x[1] + A[2, 0] * x[2],
                     A[0, 1] * x[0] + A[1, 1] * x[1] + A[2, 1] * x[2],
                     A[0, 2] * x[0] + A[1, 2] * x[1] + A[2, 2] * x[2]])


@njit(cache=True)
def cross(a, b):
    """``a x b``."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@njit(cache=True)
def M_times(Q, I_b, x):
    """``M x = Q^T I_b Q x`` from ``Q`` (kernels compute Q once per sample)."""
    return mtv(Q, mv(I_b, mv(Q, x)))


@njit(cache=True)
def C_times(Q, Q_dot, I_b, w, x, course_form):
    """``C x`` from ``Q``, ``Q_dot`` and ``w = Q eta_dot``: skew form ``Q^T [I_b Q_dot x - (I_b w) x (Q x)]``,
    course form ``Q^T [w x (I_b Q x) + I_b Q_dot x]``."""
    Qx = mv(Q, x)
    IQdx = mv(I_b, mv(Q_dot, x))
    if course_form:
        return mtv(Q, cross(w, mv(I_b, Qx)) + IQdx)
    return mtv(Q, IQdx - cross(mv(I_b, w), Qx))


@njit(cache=True)
def C_transpose_times(Q, Q_dot, I_b, w, y):
    """``C^T y`` of the skew form: ``Q_dot^T I_b Q y + Q^T [(I_b w) x (Q y)]``."""
    Qy = mv(Q, y)
    return mtv(Q_dot, mv(I_b, Qy)) + mtv(Q, cross(mv(I_b, w), Qy))


@njit(cache=True)
def rpy_M_times(eta, I_b, x):
    """``M(eta) x`` without forming M (same as ``rpy_M(eta, I_b) @ x``)."""
    return M_times(rpy_Q(eta), I_b, x)


@njit(cache=True)
def rpy_C_times(eta, eta_dot, I_b, x, course_form):
    """``C(eta, eta_dot) x`` without forming C (same as ``rpy_C(eta, eta_dot, I_b, course_form) @ x``)."""
    Q = rpy_Q(eta)
    return C_times(Q, rpy_Q_dot(eta, eta_dot), I_b, mv(Q, eta_dot), x, course_form)


@njit(cache=True)
def rpy_C_transpose_times(eta, eta_dot, I_b, y):
    """``C^T y`` of the skew form (the estimator's ``C^T eta_dot``; same as ``rpy_C(..., False).T @ y``)."""
    Q = rpy_Q(eta)
    return C_transpose_times(Q, rpy_Q_dot(eta, eta_dot), I_b, mv(Q, eta_dot), y)


@njit(cache=True)
def rpy_from_R(R):
    """``[phi, theta, psi]`` of ``R = Rz(psi) Ry(theta) Rx(phi)``, theta in [-pi/2, pi/2] (3,)."""
    s = min(1.0, max(-1.0, -R[2, 0]))
    return np.array([np.arctan2(R[2, 1], R[2, 2]), np.arcsin(s), np.arctan2(R[1, 0], R[0, 0])])


@njit(cache=True)
def R_from_rpy(eta):
    """``Rz(psi) Ry(theta) Rx(phi)`` (3, 3)."""
    sp, cp = np.sin(eta[0]), np.cos(eta[0])
    st, ct = np.sin(eta[1]), np.cos(eta[1])
    ss, cs = np.sin(eta[2]), np.cos(eta[2])
    return np.array([[cs * ct, cs * st * sp - ss * cp, cs * st * cp + ss * sp],
                     [ss * ct, ss * st * sp + cs * cp, ss * st * cp - cs * sp],
                     [-st, ct * sp, ct * cp]])


@njit(cache=True)
def wrap_angle(a):
    """``a`` wrapped to [-pi, pi) [rad]."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


@njit(cache=True)
def thrust_and_attitude(mu, psi_d, m, g):
    """Outer-loop inversion ``(u_T, phi_d, theta_d)`` of ``m mu = m g e3 - u_T R_b e3`` (mu_z < g)."""
    c, s = np.cos(psi_d), np.sin(psi_d)
    u_T = m * np.sqrt(mu[0] ** 2 + mu[1] ** 2 + (mu[2] - g) ** 2)
    ratio = min(1.0, max(-1.0, m * (mu[1] * c - mu[0] * s) / u_T))
    return u_T, np.arcsin(ratio), np.arctan((mu[0] * c + mu[1] * s) / (mu[2] - g))


@njit(cache=True)
def lowpass_differentiator_step(x, x_dot, u_prev, u, w_f, zeta_f, h):
    """One trapezoidal step of ``x_ddot = w_f^2 (u - x) - 2 zeta_f w_f x_dot`` over ``h`` [s].

    Returns ``(x, x_dot, x_ddot)`` at the end of the step (the input ramps from ``u_prev``
    to ``u``): the filtered signal and its first two derivatives.
    """
    a, b = w_f * w_f, 2.0 * zeta_f * w_f
    # state z = [x, x_dot], z_dot = A z + B u with A = [[0, 1], [-a, -b]], B = [0, a]
    # (I - hA/2) z+ = (I + hA/2) z + h B (u_prev + u)/2
    r0 = x + 0.5 * h * x_dot
    r1 = x_dot + 0.5 * h * (-a * x - b * x_dot) + 0.5 * h * a * (u_prev + u)
    m00, m01, m10, m11 = 1.0, -0.5 * h, 0.5 * h * a, 1.0 + 0.5 * h * b
    det = m00 * m11 - m01 * m10
    x_new = (m11 * r0 - m01 * r1) / det
    x_dot_new = (-m10 * r0 + m00 * r1) / det
    return x_new, x_dot_new, a * (u - x_new) - b * x_dot_new


#: Memory of the differentiating filter (desired_roll_pitch_derivatives): state, input, started flag;
#: the head of every RPY-based kernel's memory.
FILTER_MEMORY_LAYOUT = Layout(("x", (2,)), ("x_dot", (2,)), ("u_prev", (2,)), ("started", ()))
_F = FILTER_MEMORY_LAYOUT.offsets


@njit(cache=True)
def desired_roll_pitch_derivatives(phi_d, theta_d, w_f, zeta_f, Ts, memory):
    """Filter ``[phi_d, theta_d]``; ``memory`` starts with FILTER_MEMORY_LAYOUT ``[x (2), x_dot (2),
    u_prev (2), started]``.

    Starts at rest on the first sample's angles.  Returns ``(eta_d_dot[0:2], eta_d_ddot[0:2])``.
    """
    rates, accelerations = np.zeros(2), np.zeros(2)
    if memory[_F.started] < 0.5:
        memory[_F.x], memory[_F.x + 1] = phi_d, theta_d
        memory[_F.x_dot], memory[_F.x_dot + 1] = 0.0, 0.0
        memory[_F.u_prev], memory[_F.u_prev + 1] = phi_d, theta_d
        memory[_F.started] = 1.0
        return rates, accelerations
    angles = np.array([phi_d, theta_d])
    for i in range(2):
        u = angles[i]
        x, x_dot, x_ddot = lowpass_differentiator_step(memory[_F.x + i], memory[_F.x_dot + i],
                                                       memory[_F.u_prev + i], u, w_f, zeta_f, Ts)
        memory[_F.x + i], memory[_F.x_dot + i], memory[_F.u_prev + i] = x, x_dot, u
        rates[i], accelerations[i] = x_dot, x_ddot
    return rates, accelerations


# ---------------------------------------------------------------------------------------------
# The kernel
# ---------------------------------------------------------------------------------------------

#: The kernel's parameters (feedforward 0/1; matrices row-major).  Declared with the kernel: simulate
#: checks the sizes.
PARAMS_LAYOUT = Layout(("mass", ()), ("gravity", ()), ("w_f", ()), ("zeta_f", ()), ("max_pitch", ()),
                       ("feedforward", ()), ("I_b", (3, 3)), ("K_p", (3, 3)), ("K_v", (3, 3)), ("K_e", (3, 3)),
                       ("K_e_dot", (3, 3)))
PARAMS_SIZE = PARAMS_LAYOUT.size
MEMORY_SIZE = FILTER_MEMORY_LAYOUT.size

#: The attitude-tracking block that both RPY controllers log first (see log_attitude_tracking).
ATTITUDE_LOG_LAYOUT = Layout(("eta", (3,)), ("eta_d", (3,)), ("eta_d_dot", (3,)), ("eta_d_ddot", (3,)),
                             ("e_eta", (3,)), ("e_eta_dot", (3,)))
#: One log row: RPY angles and their desired values, rates and accelerations, errors, the virtual
#: acceleration mu, the desired attitude as a matrix, the thrust and torque just computed.
LOG_LAYOUT = ATTITUDE_LOG_LAYOUT + Layout(("mu", (3,)), ("R_d", (3, 3)), ("u_T_now", ()), ("tau_now", (3,)))

# offsets of the slots, frozen by numba as constants
_P, _L, _A, _REF = PARAMS_LAYOUT.offsets, LOG_LAYOUT.offsets, ATTITUDE_LOG_LAYOUT.offsets, REFERENCE_LAYOUT.offsets


@njit(cache=True)
def log_attitude_tracking(out_log, eta, eta_d, eta_d_dot, eta_d_ddot, e_eta, e_eta_dot):
    """Write the ATTITUDE_LOG_LAYOUT block (measured, desired and error RPY) at the head of ``out_log``."""
    store_at(out_log, _A.eta, eta)
    store_at(out_log, _A.eta_d, eta_d)
    store_at(out_log, _A.eta_d_dot, eta_d_dot)
    store_at(out_log, _A.eta_d_ddot, eta_d_ddot)
    store_at(out_log, _A.e_eta, e_eta)
    store_at(out_log, _A.e_eta_dot, e_eta_dot)


@njit(cache=True)
def measured_rpy(R, w, max_pitch):
    """``(eta, eta_dot, ok)`` of the measured attitude; ``ok`` False when ``|theta| >= max_pitch``."""
    eta = rpy_from_R(R)
    if abs(eta[1]) >= max_pitch:
        return eta, np.zeros(3), False
    return eta, mv(rpy_Q_inv(eta), w), True


@njit(cache=True)
def attitude_reference(mu, ref_row, m, g, max_pitch, w_f, zeta_f, Ts, memory, feedforward):
    """From the virtual acceleration ``mu``: ``(status, u_T, eta_d, eta_d_dot, eta_d_ddot)``.

    ``u_T`` and the desired roll/pitch by :func:`thrust_and_attitude`, their rates and
    accelerations by the low-pass differentiating filter (zero when ``feedforward`` is off),
    yaw and its derivatives from the reference row.  A non-zero status reports the planner
    limit ``mu_z >= g`` or a desired pitch beyond ``max_pitch``.
    """
    eta_d, eta_d_dot, eta_d_ddot = np.zeros(3), np.zeros(3), np.zeros(3)
    if mu[2] - g >= -MU_Z_TOL * g:
        return STATUS_MU_Z_LIMIT, 0.0, eta_d, eta_d_dot, eta_d_ddot
    u_T, phi_d, theta_d = thrust_and_attitude(mu, ref_row[_REF.psi_d], m, g)
    if abs(theta_d) >= max_pitch:
        return STATUS_DESIRED_PITCH, u_T, eta_d, eta_d_dot, eta_d_ddot
    rates, accelerations = desired_roll_pitch_derivatives(phi_d, theta_d, w_f, zeta_f, Ts, memory)
    eta_d[0], eta_d[1], eta_d[2] = phi_d, theta_d, ref_row[_REF.psi_d]
    if feedforward:
        eta_d_dot[0:2], eta_d_ddot[0:2] = rates, accelerations
    eta_d_dot[2], eta_d_ddot[2] = ref_row[_REF.psi_d_dot], ref_row[_REF.psi_d_ddot]
    return 0, u_T, eta_d, eta_d_dot, eta_d_ddot


@controller_kernel(params=PARAMS_LAYOUT, memory=FILTER_MEMORY_LAYOUT, log=LOG_LAYOUT)
def hierarchical_kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log):
    """One sample of the hierarchical controller (calling convention of multirotor_lib.simulation)."""
    m, g, w_f, zeta_f = params[_P.mass], params[_P.gravity], params[_P.w_f], params[_P.zeta_f]
    max_pitch, feedforward = params[_P.max_pitch], params[_P.feedforward] > 0.5
    I_b = matrix_at(params, _P.I_b)
    K_p, K_v = matrix_at(params, _P.K_p), matrix_at(params, _P.K_v)
    K_e, K_e_dot = matrix_at(params, _P.K_e), matrix_at(params, _P.K_e_dot)
    p_d, v_d, a_d = vector_at(ref_row, _REF.p_d), vector_at(ref_row, _REF.v_d), vector_at(ref_row, _REF.a_d)

    eta, eta_dot, ok = measured_rpy(R, w, max_pitch)
    if not ok:
        return STATUS_PITCH_SINGULAR

    # outer loop
    mu = a_d - mv(K_p, p - p_d) - mv(K_v, v - v_d)
    status, u_T, eta_d, eta_d_dot, eta_d_ddot = attitude_reference(
        mu, ref_row, m, g, max_pitch, w_f, zeta_f, Ts, memory, feedforward)
    if status != 0:
        return status

    # inner loop: feedback linearisation
    e_eta = np.empty(3)
    for i in range(3):
        e_eta[i] = wrap_angle(eta[i] - eta_d[i])
    e_eta_dot = eta_dot - eta_d_dot
    nu = eta_d_ddot - mv(K_e_dot, e_eta_dot) - mv(K_e, e_eta)
    Q = rpy_Q(eta)
    C_eta_dot = C_times(Q, rpy_Q_dot(eta, eta_dot), I_b, w, eta_dot, False)
    tau = mv(I_b, mv(Q, nu)) + mtv(rpy_Q_inv(eta), C_eta_dot)

    out_cmd[0] = u_T
    out_cmd[1:4] = tau
    log_attitude_tracking(out_log, eta, eta_d, eta_d_dot, eta_d_ddot, e_eta, e_eta_dot)
    store_at(out_log, _L.mu, mu)
    store_at(out_log, _L.R_d, R_from_rpy(eta_d).ravel())
    out_log[_L.u_T_now] = u_T
    store_at(out_log, _L.tau_now, tau)
    return 0


# ---------------------------------------------------------------------------------------------
# Parameter checks shared by the RPY-based controllers
# ---------------------------------------------------------------------------------------------

def check_flag(value, name):
    """``value`` if it is a bool (numpy bools accepted), else a TypeError naming ``name``."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def filter_and_limits(filter_frequency, filter_damping, max_pitch):
    """Checked ``(w_f [rad/s], zeta_f, max_pitch [rad])``; max_pitch must lie in (0, pi/2)."""
    w_f = positive_number(filter_frequency, "filter_frequency", "rad/s")
    zeta_f = positive_number(filter_damping, "filter_damping", "-")
    max_pitch = positive_number(max_pitch, "max_pitch", "rad")
    if max_pitch >= np.pi / 2:
        raise ValueError(f"max_pitch must be below pi/2 (the singularity itself), got {max_pitch}")
    return w_f, zeta_f, max_pitch


def second_order_gains(omega, zeta, name):
    """``(omega^2, 2 zeta omega)`` after checking the natural frequency and damping."""
    omega = positive_number(omega, f"{name} natural frequency", "rad/s")
    zeta = positive_number(zeta, f"{name} damping", "-")
    stiffness, damping = omega * omega, 2.0 * zeta * omega
    for gain, formula in ((stiffness, "omega^2"), (damping, "2 zeta omega")):
        if not (np.isfinite(gain) and gain > 0.0):
            raise ValueError(f"{name} natural frequency {omega!r} rad/s and damping {zeta!r} give the gain "
                             f"{formula} = {gain!r}, which is not a positive finite number (float "
                             f"{'overflow' if not np.isfinite(gain) else 'underflow'}): choose a frequency "
                             f"between about 1e-150 and 1e150 rad/s")
    return stiffness, damping


class HierarchicalController:
    """Hierarchical controller of the course (see the module docstring).

    Parameters (keyword-only): ``mass`` [kg] and ``inertia`` [kg m^2] of the controller's
    model; position gains ``K_p`` [1/s^2], ``K_v`` [1/s] and attitude gains ``K_e`` [1/s^2],
    ``K_e_dot`` [1/s] (acceleration units: the loops are linearised; scalar, 3 diagonal
    entries or 3x3); ``filter_frequency`` w_f [rad/s] and ``filter_damping`` zeta_f of the
    roll/pitch differentiating filter; ``max_pitch`` [rad], the pitch (measured or desired)
    at which the run stops as singular; ``attitude_feedforward``: False drops the filtered
    roll/pitch rates and accelerations from the inner loop (pure time-scale separation: the
    inner loop then regulates towards a moving set point); ``gravity`` [m/s^2].
    """
    kernel = hierarchical_kernel
    log_layout = LOG_LAYOUT
    status_messages = STATUS_MESSAGES

    def __init__(self, *, mass, inertia, K_p, K_v, K_e, K_e_dot, filter_frequency=50.0,
                 filter_damping=1.0, max_pitch=np.radians(88.0), attitude_feedforward=True,
                 gravity=GRAVITY):
        self.mass = positive_number(mass, "mass", "kg")
        self.inertia = inertia_matrix(inertia)
        self.gravity = positive_number(gravity, "gravity", "m/s^2")
        self.K_p, self.K_v = gain_matrix(K_p, "K_p"), gain_matrix(K_v, "K_v")
        self.K_e, self.K_e_dot = gain_matrix(K_e, "K_e"), gain_matrix(K_e_dot, "K_e_dot")
        self.filter_frequency, self.filter_damping, self.max_pitch = filter_and_limits(
            filter_frequency, filter_damping, max_pitch)
        self.attitude_feedforward = check_flag(attitude_feedforward, "attitude_feedforward")
        self.name = "hierarchical"
        self.params = PARAMS_LAYOUT.pack(
            mass=self.mass, gravity=self.gravity, w_f=self.filter_frequency, zeta_f=self.filter_damping,
            max_pitch=self.max_pitch, feedforward=1.0 if self.attitude_feedforward else 0.0, I_b=self.inertia,
            K_p=self.K_p, K_v=self.K_v, K_e=self.K_e, K_e_dot=self.K_e_dot)

    def initial_memory(self):
        """Differentiating filter not started (it starts at rest on the first desired angles)."""
        return np.zeros(MEMORY_SIZE)

    @classmethod
    def tuned(cls, *, mass, inertia, omega_p=3.0, zeta_p=1.0, omega_a=15.0, zeta_a=1.0, **options):
        """Gains for chosen closed loops: ``e_p_ddot + 2 zeta_p omega_p e_p_dot + omega_p^2 e_p = 0``
        and the same for ``e_eta`` with ``omega_a, zeta_a`` [rad/s]; other options as in the class."""
        K_p, K_v = second_order_gains(omega_p, zeta_p, "position loop")
        K_e, K_e_dot = second_order_gains(omega_a, zeta_a, "attitude loop")
        return cls(mass=mass, inertia=inertia, K_p=K_p, K_v=K_v, K_e=K_e, K_e_dot=K_e_dot, **options)

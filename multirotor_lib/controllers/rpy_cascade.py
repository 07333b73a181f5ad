"""What the RPY-based controllers share: the RPY model for one sample (numba), the attitude reference
from the virtual acceleration, the differentiating filter and the singularity reports.

The hierarchical (:mod:`~multirotor_lib.controllers.hierarchical`) and passivity-based
(:mod:`~multirotor_lib.controllers.passivity`) controllers both close a position loop on a
virtual acceleration ``mu`` and an attitude loop on ``eta = [phi, theta, psi]``; both import
this module, neither imports the other.  Their parameters start with the same head
(:data:`RPY_PARAMS_LAYOUT`: model, filter, limits) and their memory with the filter's
(:data:`FILTER_MEMORY_LAYOUT`), so a sample of either reads: :func:`cascade_inputs` (``e_p``,
``e_p_dot``, ``a_d`` and the measured ``eta``, ``eta_dot``), its own ``mu``,
:func:`attitude_reference` (``u_T``, ``eta_d`` and its derivatives), its own attitude law.

Outer-loop inversion, for ``R_b = Rz(psi_d) Ry(theta_d) Rx(phi_d)`` and ``m mu = m g e3 - u_T R_b e3``::

    u_T     = m sqrt(mu_x^2 + mu_y^2 + (mu_z - g)^2)                              [N]
    phi_d   = asin(m (mu_y c_psi_d - mu_x s_psi_d) / u_T)
    theta_d = atan((mu_x c_psi_d + mu_y s_psi_d) / (mu_z - g))

(``Rz(psi_d)^T R_b e3 = [s_theta c_phi, -s_phi, c_theta c_phi]``); it needs ``mu_z < g``.
``phi_d_dot, phi_d_ddot, theta_d_dot, theta_d_ddot`` come from a second-order low-pass
differentiating filter ``W(s) = w_f^2 / (s^2 + 2 zeta_f w_f s + w_f^2)`` on phi_d and theta_d,
discretised by the trapezoidal rule at the sample time; yaw and its derivatives come from the plan.

RPY model (COURSE.md): ``omega_b = Q(eta) eta_dot``, ``M(eta) = Q^T I_b Q``, and the Coriolis
matrix in the skew form ``C = Q^T I_b Q_dot - Q^T S(I_b Q eta_dot) Q`` (``M_dot - 2C`` skew) or
the course's ``Q^T S(Q eta_dot) I_b Q + Q^T I_b Q_dot``; the tests compare every function here
with :mod:`multirotor_lib.physics.dynamics`.  Vectors and matrices are tuples
(:mod:`~multirotor_lib.controllers.kernel_math`): the kernels allocate nothing for them.

Singularities stop a run with a status (never a NaN): ``mu_z >= g``; the desired pitch or the
measured pitch within ``90 deg - max_pitch`` of +-90 deg (``Q`` singular).

The same pieces in plain numpy, to read: :mod:`multirotor_lib.controllers.rpy_cascade_numpy`.
"""
import numpy as np
from numba import njit

from multirotor_lib.checks import positive_number
from multirotor_lib.layout import Layout
from multirotor_lib.physics.planning import REFERENCE_LAYOUT
from multirotor_lib.controllers.kernel_math import (add, cross, rows_of_columns, rows_times,
                                                    rows_transpose_times, store_at, sub, vec_at)
from multirotor_lib.compile_notice import announce

announce(__file__)   # numba compiles this module's functions now, or loads them from its cache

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

_REF = REFERENCE_LAYOUT.offsets


# ---------------------------------------------------------------------------------------------
# RPY model for one sample (numba); tested against multirotor_lib.physics.dynamics
# ---------------------------------------------------------------------------------------------

@njit(cache=True)
def rpy_Q(eta):
    """``Q(eta)`` with ``omega_b = Q eta_dot`` (COURSE.md), by rows."""
    sp, cp = np.sin(eta[0]), np.cos(eta[0])
    st, ct = np.sin(eta[1]), np.cos(eta[1])
    return ((1.0, 0.0, -st), (0.0, cp, ct * sp), (0.0, -sp, ct * cp))


@njit(cache=True)
def rpy_Q_inv(eta):
    """``Q(eta)^-1 = [[1, s_phi t_theta, c_phi t_theta], [0, c_phi, -s_phi], [0, s_phi/c_theta,
    c_phi/c_theta]]`` (``det Q = c_theta``) by rows; the caller keeps theta away from +-pi/2."""
    sp, cp = np.sin(eta[0]), np.cos(eta[0])
    st, ct = np.sin(eta[1]), np.cos(eta[1])
    return ((1.0, sp * st / ct, cp * st / ct), (0.0, cp, -sp), (0.0, sp / ct, cp / ct))


@njit(cache=True)
def rpy_Q_dot(eta, eta_dot):
    """Time derivative of :func:`rpy_Q` along ``eta_dot``, by rows."""
    sp, cp = np.sin(eta[0]), np.cos(eta[0])
    st, ct = np.sin(eta[1]), np.cos(eta[1])
    dphi, dtheta = eta_dot[0], eta_dot[1]
    return ((0.0, 0.0, -ct * dtheta),
            (0.0, -sp * dphi, -st * sp * dtheta + ct * cp * dphi),
            (0.0, -cp * dphi, -st * cp * dtheta - ct * sp * dphi))


@njit(cache=True)
def M_times(Q, I_b, x):
    """``M x = Q^T I_b Q x`` from ``Q`` (kernels compute Q once per sample)."""
    return rows_transpose_times(Q, rows_times(I_b, rows_times(Q, x)))


@njit(cache=True)
def C_times(Q, Q_dot, I_b, w, x, course_form):
    """``C x`` from ``Q``, ``Q_dot`` and ``w = Q eta_dot``: skew form ``Q^T [I_b Q_dot x - (I_b w) x (Q x)]``,
    course form ``Q^T [w x (I_b Q x) + I_b Q_dot x]``."""
    Qx = rows_times(Q, x)
    IQdx = rows_times(I_b, rows_times(Q_dot, x))
    if course_form:
        return rows_transpose_times(Q, add(cross(w, rows_times(I_b, Qx)), IQdx))
    return rows_transpose_times(Q, sub(IQdx, cross(rows_times(I_b, w), Qx)))


@njit(cache=True)
def C_transpose_times(Q, Q_dot, I_b, w, y):
    """``C^T y`` of the skew form: ``Q_dot^T I_b Q y + Q^T [(I_b w) x (Q y)]``."""
    Qy = rows_times(Q, y)
    return add(rows_transpose_times(Q_dot, rows_times(I_b, Qy)), rows_transpose_times(Q, cross(rows_times(I_b, w), Qy)))


@njit(cache=True)
def rpy_M(eta, I_b):
    """``M(eta) = Q^T I_b Q`` [kg m^2], by rows (column j is ``M e_j``)."""
    Q = rpy_Q(eta)
    return rows_of_columns(M_times(Q, I_b, (1.0, 0.0, 0.0)), M_times(Q, I_b, (0.0, 1.0, 0.0)),
                           M_times(Q, I_b, (0.0, 0.0, 1.0)))


@njit(cache=True)
def rpy_C(eta, eta_dot, I_b, course_form):
    """Coriolis matrix, by rows.  ``course_form=False``: ``Q^T I_b Q_dot - Q^T S(I_b Q eta_dot) Q``
    (``M_dot - 2C`` skew-symmetric, the default of :func:`multirotor_lib.physics.dynamics.C_matrix`);
    True: the course's ``Q^T S(Q eta_dot) I_b Q + Q^T I_b Q_dot``.  Same ``C eta_dot``."""
    Q, Qd = rpy_Q(eta), rpy_Q_dot(eta, eta_dot)
    w = rows_times(Q, eta_dot)
    return rows_of_columns(C_times(Q, Qd, I_b, w, (1.0, 0.0, 0.0), course_form),
                           C_times(Q, Qd, I_b, w, (0.0, 1.0, 0.0), course_form),
                           C_times(Q, Qd, I_b, w, (0.0, 0.0, 1.0), course_form))


@njit(cache=True)
def rpy_M_times(eta, I_b, x):
    """``M(eta) x`` without forming M."""
    return M_times(rpy_Q(eta), I_b, x)


@njit(cache=True)
def rpy_C_times(eta, eta_dot, I_b, x, course_form):
    """``C(eta, eta_dot) x`` without forming C."""
    Q = rpy_Q(eta)
    return C_times(Q, rpy_Q_dot(eta, eta_dot), I_b, rows_times(Q, eta_dot), x, course_form)


@njit(cache=True)
def rpy_C_transpose_times(eta, eta_dot, I_b, y):
    """``C^T y`` of the skew form (the estimator's ``C^T eta_dot``)."""
    Q = rpy_Q(eta)
    return C_transpose_times(Q, rpy_Q_dot(eta, eta_dot), I_b, rows_times(Q, eta_dot), y)


@njit(cache=True)
def rpy_from_R(R):
    """``(phi, theta, psi)`` of ``R = Rz(psi) Ry(theta) Rx(phi)`` (3, 3), theta in [-pi/2, pi/2]."""
    s = min(1.0, max(-1.0, -R[2, 0]))
    return (np.arctan2(R[2, 1], R[2, 2]), np.arcsin(s), np.arctan2(R[1, 0], R[0, 0]))


@njit(cache=True)
def R_from_rpy(eta):
    """``Rz(psi) Ry(theta) Rx(phi)``, by rows."""
    sp, cp = np.sin(eta[0]), np.cos(eta[0])
    st, ct = np.sin(eta[1]), np.cos(eta[1])
    ss, cs = np.sin(eta[2]), np.cos(eta[2])
    return ((cs * ct, cs * st * sp - ss * cp, cs * st * cp + ss * sp),
            (ss * ct, ss * st * sp + cs * cp, ss * st * cp - cs * sp),
            (-st, ct * sp, ct * cp))


@njit(cache=True)
def wrap_angle(a):
    """``a`` wrapped to [-pi, pi) [rad]."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


@njit(cache=True)
def angle_errors(eta, eta_d):
    """``eta - eta_d``, each wrapped to [-pi, pi)."""
    return (wrap_angle(eta[0] - eta_d[0]), wrap_angle(eta[1] - eta_d[1]), wrap_angle(eta[2] - eta_d[2]))


# ---------------------------------------------------------------------------------------------
# Attitude reference from the virtual acceleration
# ---------------------------------------------------------------------------------------------

@njit(cache=True)
def thrust_and_attitude(mu, psi_d, m, g):
    """Outer-loop inversion ``(u_T, phi_d, theta_d)`` of ``m mu = m g e3 - u_T R_b e3`` (mu_z < g).

    Readable twin: :func:`~multirotor_lib.controllers.rpy_cascade_numpy.thrust_and_attitude_numpy`.
    """
    c, s = np.cos(psi_d), np.sin(psi_d)
    u_T = m * np.sqrt(mu[0] ** 2 + mu[1] ** 2 + (mu[2] - g) ** 2)
    ratio = min(1.0, max(-1.0, m * (mu[1] * c - mu[0] * s) / u_T))
    return u_T, np.arcsin(ratio), np.arctan((mu[0] * c + mu[1] * s) / (mu[2] - g))


@njit(cache=True)
def lowpass_differentiator_step(x, x_dot, u_prev, u, w_f, zeta_f, h):
    """One trapezoidal step of ``x_ddot = w_f^2 (u - x) - 2 zeta_f w_f x_dot`` over ``h`` [s].

    Returns ``(x, x_dot, x_ddot)`` at the end of the step (the input ramps from ``u_prev``
    to ``u``): the filtered signal and its first two derivatives.  Readable twin (numpy, the 2x2
    system solved): :func:`~multirotor_lib.controllers.rpy_cascade_numpy.lowpass_differentiator_step_numpy`.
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
def _filter_channel(i, u, w_f, zeta_f, Ts, memory):
    """One step of channel ``i`` of the filter in ``memory``: ``(x_dot, x_ddot)``."""
    x, x_dot, x_ddot = lowpass_differentiator_step(memory[_F.x + i], memory[_F.x_dot + i],
                                                   memory[_F.u_prev + i], u, w_f, zeta_f, Ts)
    memory[_F.x + i], memory[_F.x_dot + i], memory[_F.u_prev + i] = x, x_dot, u
    return x_dot, x_ddot


@njit(cache=True)
def desired_roll_pitch_derivatives(phi_d, theta_d, w_f, zeta_f, Ts, memory):
    """Filter ``[phi_d, theta_d]``; ``memory`` starts with FILTER_MEMORY_LAYOUT ``[x (2), x_dot (2),
    u_prev (2), started]``.

    Starts at rest on the first sample's angles.  Returns ``((phi_d_dot, theta_d_dot),
    (phi_d_ddot, theta_d_ddot))``.  Readable twin:
    :func:`~multirotor_lib.controllers.rpy_cascade_numpy.desired_roll_pitch_derivatives_numpy`.
    """
    if memory[_F.started] < 0.5:
        memory[_F.x], memory[_F.x + 1] = phi_d, theta_d
        memory[_F.x_dot], memory[_F.x_dot + 1] = 0.0, 0.0
        memory[_F.u_prev], memory[_F.u_prev + 1] = phi_d, theta_d
        memory[_F.started] = 1.0
        return (0.0, 0.0), (0.0, 0.0)
    phi_dot, phi_ddot = _filter_channel(0, phi_d, w_f, zeta_f, Ts, memory)
    theta_dot, theta_ddot = _filter_channel(1, theta_d, w_f, zeta_f, Ts, memory)
    return (phi_dot, theta_dot), (phi_ddot, theta_ddot)


@njit(cache=True)
def measured_rpy(R, w, max_pitch):
    """``(eta, eta_dot, ok)`` of the measured attitude; ``ok`` False when ``|theta| >= max_pitch``.

    Readable twin: :func:`~multirotor_lib.controllers.rpy_cascade_numpy.measured_rpy_numpy`.
    """
    eta = rpy_from_R(R)
    if abs(eta[1]) >= max_pitch:
        return eta, (0.0, 0.0, 0.0), False
    return eta, rows_times(rpy_Q_inv(eta), w), True


#: The head of every RPY-based kernel's parameters: the controller's model (``mass`` [kg], ``gravity``
#: [m/s^2], ``I_b`` [kg m^2], row-major), the differentiating filter (``w_f`` [rad/s], ``zeta_f``), the pitch
#: limit ``max_pitch`` [rad] and the ``feedforward`` switch (0/1).  Each controller's own gains follow it.
RPY_PARAMS_LAYOUT = Layout(("mass", ()), ("gravity", ()), ("w_f", ()), ("zeta_f", ()), ("max_pitch", ()),
                           ("feedforward", ()), ("I_b", (3, 3)))
_RP = RPY_PARAMS_LAYOUT.offsets


@njit(cache=True)
def cascade_inputs(params, ref_row, p, v, R, w):
    """What both RPY cascades start a sample from: ``(ok, e_p, e_p_dot, a_d, eta, eta_dot)``.

    ``e_p = p - p_d`` [m], ``e_p_dot = v - v_d`` [m/s] and ``a_d = p_ddot_d`` [m/s^2] from the
    reference row; ``eta``, ``eta_dot`` of the measured ``R``, ``w`` (:func:`measured_rpy`, with the
    ``max_pitch`` of the parameters' head); ``ok`` False at the RPY singularity ``|theta| >= max_pitch``.
    """
    eta, eta_dot, ok = measured_rpy(R, w, params[_RP.max_pitch])
    e_p = sub(p, vec_at(ref_row, _REF.p_d))
    e_p_dot = sub(v, vec_at(ref_row, _REF.v_d))
    return ok, e_p, e_p_dot, vec_at(ref_row, _REF.a_d), eta, eta_dot


@njit(cache=True)
def attitude_reference(mu, ref_row, params, Ts, memory):
    """From the virtual acceleration ``mu``: ``(status, u_T, eta_d, eta_d_dot, eta_d_ddot)``.

    ``u_T`` and the desired roll/pitch by :func:`thrust_and_attitude`, their rates and
    accelerations by the low-pass differentiating filter (zero when ``feedforward`` is off),
    yaw and its derivatives from the reference row; the model, the filter and the limits are
    read from the head of ``params`` (:data:`RPY_PARAMS_LAYOUT`), the filter's state from the head
    of ``memory`` (:data:`FILTER_MEMORY_LAYOUT`).  A non-zero status reports the planner limit
    ``mu_z >= g`` or a desired pitch beyond ``max_pitch``.  Readable twin:
    :func:`~multirotor_lib.controllers.rpy_cascade_numpy.attitude_reference_numpy`.
    """
    m, g, max_pitch = params[_RP.mass], params[_RP.gravity], params[_RP.max_pitch]
    w_f, zeta_f, feedforward = params[_RP.w_f], params[_RP.zeta_f], params[_RP.feedforward] > 0.5
    zero = (0.0, 0.0, 0.0)
    if mu[2] - g >= -MU_Z_TOL * g:
        return STATUS_MU_Z_LIMIT, 0.0, zero, zero, zero
    psi_d = ref_row[_REF.psi_d]
    u_T, phi_d, theta_d = thrust_and_attitude(mu, psi_d, m, g)
    if abs(theta_d) >= max_pitch:
        return STATUS_DESIRED_PITCH, u_T, zero, zero, zero
    rates, accelerations = desired_roll_pitch_derivatives(phi_d, theta_d, w_f, zeta_f, Ts, memory)
    if not feedforward:
        rates, accelerations = (0.0, 0.0), (0.0, 0.0)
    eta_d = (phi_d, theta_d, psi_d)
    eta_d_dot = (rates[0], rates[1], ref_row[_REF.psi_d_dot])
    eta_d_ddot = (accelerations[0], accelerations[1], ref_row[_REF.psi_d_ddot])
    return 0, u_T, eta_d, eta_d_dot, eta_d_ddot


#: The attitude-tracking block that both RPY controllers log first (see log_attitude_tracking).
ATTITUDE_LOG_LAYOUT = Layout(("eta", (3,)), ("eta_d", (3,)), ("eta_d_dot", (3,)), ("eta_d_ddot", (3,)),
                             ("e_eta", (3,)), ("e_eta_dot", (3,)))
_A = ATTITUDE_LOG_LAYOUT.offsets


@njit(cache=True)
def log_attitude_tracking(out_log, eta, eta_d, eta_d_dot, eta_d_ddot, e_eta, e_eta_dot):
    """Write the ATTITUDE_LOG_LAYOUT block (measured, desired and error RPY) at the head of ``out_log``."""
    store_at(out_log, _A.eta, eta)
    store_at(out_log, _A.eta_d, eta_d)
    store_at(out_log, _A.eta_d_dot, eta_d_dot)
    store_at(out_log, _A.eta_d_ddot, eta_d_ddot)
    store_at(out_log, _A.e_eta, e_eta)
    store_at(out_log, _A.e_eta_dot, e_eta_dot)


# ---------------------------------------------------------------------------------------------
# Parameter checks shared by the RPY-based controllers
# ---------------------------------------------------------------------------------------------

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

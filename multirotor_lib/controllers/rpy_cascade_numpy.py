"""What the RPY-based controllers share, in plain numpy: the readable twins of
:mod:`multirotor_lib.controllers.rpy_cascade`'s compiled pieces.

* :func:`measured_rpy_numpy` -- ``eta`` of the measured ``R`` and ``eta_dot = Q(eta)^-1 w``
  (twin of ``rpy_cascade.measured_rpy``);
* :func:`thrust_and_attitude_numpy` -- the outer-loop inversion of ``m mu = m g e3 - u_T R_b e3``
  (twin of ``rpy_cascade.thrust_and_attitude``)::

      u_T     = m sqrt(mu_x^2 + mu_y^2 + (mu_z - g)^2)
      phi_d   = asin(m (mu_y c_psi_d - mu_x s_psi_d) / u_T)
      theta_d = atan((mu_x c_psi_d + mu_y s_psi_d) / (mu_z - g))

* :func:`lowpass_differentiator_step_numpy` -- one trapezoidal step of the differentiating filter
  ``W(s) = w_f^2 / (s^2 + 2 zeta_f w_f s + w_f^2)`` (twin of ``rpy_cascade.lowpass_differentiator_step``);
* :func:`attitude_reference_numpy` -- ``u_T`` and ``eta_d`` with its filtered rates and accelerations
  (twin of ``rpy_cascade.attitude_reference``).

The RPY model itself is :mod:`multirotor_lib.physics.rotations` (``Q_matrix``, ``Q_dot``, ``Q_inv``) and
:mod:`multirotor_lib.physics.dynamics` (``M_matrix``, ``C_matrix``), which the kernels' tuple forms are tested
against.  A singularity raises :class:`~multirotor_lib.controllers.numpy_common.ControllerSingularity`
with the kernel's status.
"""
import numpy as np

from multirotor_lib.physics.rotations import Q_inv
from multirotor_lib.controllers.numpy_common import ControllerSingularity
from multirotor_lib.controllers.rpy_cascade import (MU_Z_TOL, STATUS_DESIRED_PITCH, STATUS_MESSAGES,
                                                    STATUS_MU_Z_LIMIT, STATUS_PITCH_SINGULAR)


def wrap_angle_numpy(a):
    """``a`` wrapped to [-pi, pi) [rad] (twin of ``rpy_cascade.wrap_angle``)."""
    return (a + np.pi) % (2 * np.pi) - np.pi


def rpy_from_R_numpy(R):
    """``eta = [phi, theta, psi]`` of ``R = Rz(psi) Ry(theta) Rx(phi)``, theta in [-pi/2, pi/2]
    (twin of ``rpy_cascade.rpy_from_R``; ``rotations.R_to_rpy`` with its checks)."""
    return np.array([np.arctan2(R[2, 1], R[2, 2]), np.arcsin(np.clip(-R[2, 0], -1.0, 1.0)),
                     np.arctan2(R[1, 0], R[0, 0])])


def measured_rpy_numpy(R, w, max_pitch, messages=STATUS_MESSAGES):
    """``(eta, eta_dot)`` of the measured attitude, ``eta_dot = Q(eta)^-1 w``; raises at ``|theta| >= max_pitch``
    (twin of ``rpy_cascade.measured_rpy``)."""
    eta = rpy_from_R_numpy(R)
    if abs(eta[1]) >= max_pitch:
        raise ControllerSingularity(STATUS_PITCH_SINGULAR, messages)
    return eta, Q_inv(eta) @ w


def thrust_and_attitude_numpy(mu, psi_d, m, g):
    """Outer-loop inversion ``(u_T, phi_d, theta_d)`` of ``m mu = m g e3 - u_T R_b e3`` (mu_z < g)
    (twin of ``rpy_cascade.thrust_and_attitude``)."""
    c, s = np.cos(psi_d), np.sin(psi_d)
    u_T = m * np.sqrt(mu[0] ** 2 + mu[1] ** 2 + (mu[2] - g) ** 2)
    phi_d = np.arcsin(np.clip(m * (mu[1] * c - mu[0] * s) / u_T, -1.0, 1.0))
    theta_d = np.arctan((mu[0] * c + mu[1] * s) / (mu[2] - g))
    return u_T, phi_d, theta_d


def lowpass_differentiator_step_numpy(z, u_prev, u, w_f, zeta_f, h):
    """One trapezoidal step over ``h`` [s] of ``x_ddot = w_f^2 (u - x) - 2 zeta_f w_f x_dot``, the input
    ramping from ``u_prev`` to ``u``: the new state ``z = [x, x_dot]`` and ``x_ddot``.

    State space ``z_dot = A z + B u``, ``A = [[0, 1], [-w_f^2, -2 zeta_f w_f]]``, ``B = [0, w_f^2]``;
    the trapezoidal rule ``(I - h A/2) z+ = (I + h A/2) z + h B (u_prev + u)/2``.  The twin of
    ``rpy_cascade.lowpass_differentiator_step`` (which solves the 2x2 system by hand).
    """
    a, b = w_f ** 2, 2 * zeta_f * w_f
    A, B, I = np.array([[0.0, 1.0], [-a, -b]]), np.array([0.0, a]), np.eye(2)
    z_new = np.linalg.solve(I - h / 2 * A, (I + h / 2 * A) @ z + h * B * (u_prev + u) / 2)
    x, x_dot = z_new
    return z_new, a * (u - x) - b * x_dot


def rpy_filter_memory():
    """A fresh memory of the differentiating filter: not started (it starts at rest on the first angles)."""
    return {"started": False, "z": np.zeros((2, 2)), "u_prev": np.zeros(2)}


def desired_roll_pitch_derivatives_numpy(phi_d, theta_d, w_f, zeta_f, Ts, memory):
    """Filter ``[phi_d, theta_d]`` (``memory`` from :func:`rpy_filter_memory`, updated):
    ``(rates (2,), accelerations (2,))``, zero at the first sample (twin of
    ``rpy_cascade.desired_roll_pitch_derivatives``)."""
    u = np.array([phi_d, theta_d])
    if not memory["started"]:
        memory.update(started=True, z=np.column_stack([u, np.zeros(2)]), u_prev=u)
        return np.zeros(2), np.zeros(2)
    rates, accelerations = np.zeros(2), np.zeros(2)
    for i in range(2):                  # one filter per angle: z[i] = [x_i, x_i_dot]
        memory["z"][i], accelerations[i] = lowpass_differentiator_step_numpy(
            memory["z"][i], memory["u_prev"][i], u[i], w_f, zeta_f, Ts)
        rates[i] = memory["z"][i][1]
    memory["u_prev"] = u
    return rates, accelerations


def attitude_reference_numpy(mu, reference, gains, Ts, memory, messages=STATUS_MESSAGES):
    """From the virtual acceleration ``mu``: ``(u_T, eta_d, eta_d_dot, eta_d_ddot)``.

    ``u_T``, ``phi_d``, ``theta_d`` by :func:`thrust_and_attitude_numpy`, their rates and accelerations
    by the differentiating filter (zero without ``feedforward``), yaw from the reference.  The model
    (``m``, ``g``), the filter (``w_f``, ``zeta_f``), ``max_pitch`` and the feedforward switch are the
    RPY controller ``gains``' own.  Raises :class:`ControllerSingularity` at ``mu_z >= g`` or a desired
    pitch beyond ``max_pitch``.  The twin of ``rpy_cascade.attitude_reference``.
    """
    m, g, max_pitch = gains.mass, gains.gravity, gains.max_pitch
    w_f, zeta_f, feedforward = gains.filter_frequency, gains.filter_damping, gains.attitude_feedforward
    if mu[2] - g >= -MU_Z_TOL * g:
        raise ControllerSingularity(STATUS_MU_Z_LIMIT, messages)
    u_T, phi_d, theta_d = thrust_and_attitude_numpy(mu, reference.psi_d, m, g)
    if abs(theta_d) >= max_pitch:
        raise ControllerSingularity(STATUS_DESIRED_PITCH, messages)
    rates, accelerations = desired_roll_pitch_derivatives_numpy(phi_d, theta_d, w_f, zeta_f, Ts, memory)
    if not feedforward:
        rates, accelerations = np.zeros(2), np.zeros(2)
    eta_d = np.array([phi_d, theta_d, reference.psi_d])
    eta_d_dot = np.array([rates[0], rates[1], reference.psi_d_dot])
    eta_d_ddot = np.array([accelerations[0], accelerations[1], reference.psi_d_ddot])
    return u_T, eta_d, eta_d_dot, eta_d_ddot


def attitude_log(eta, eta_d, eta_d_dot, eta_d_ddot, e_eta, e_eta_dot):
    """The attitude-tracking entries both RPY kernels log first (``rpy_cascade.ATTITUDE_LOG_LAYOUT``)."""
    return {"eta": eta, "eta_d": eta_d, "eta_d_dot": eta_d_dot, "eta_d_ddot": eta_d_ddot, "e_eta": e_eta,
            "e_eta_dot": e_eta_dot}


"""The passivity-based controller in plain numpy: the readable twin of
:func:`multirotor_lib.controllers.passivity.passivity_kernel`.

The law (:mod:`~multirotor_lib.controllers.passivity` gives it in full, with the passivity proof)::

    nu_p      = e_p_dot + sigma_p e_p
    mu_d      = a_d - sigma_p e_p_dot - (D_p nu_p + K_p e_p) / m  - f_e_hat / m
    u_T, phi_d, theta_d   from  m mu_d = m g e3 - u_T R_b e3      (rpy_cascade_numpy)
    eta_r_dot = eta_d_dot - sigma e_eta,   eta_r_ddot = eta_d_ddot - sigma e_eta_dot
    nu_eta    = e_eta_dot + sigma e_eta
    tau_b     = Q^-T (M eta_r_ddot + C eta_r_dot - D_0 nu_eta - K_0 e_eta - tau_e_hat)

With an estimator (``gains.estimator``), ``w_hat = [f_e_hat, tau_e_hat]`` is the course's discrete
momentum-based estimator (:func:`multirotor_lib.physics.estimation.observer_step_numpy`) run on
``q = [m v ; M(eta) eta_dot]`` and ``L = [m g e3 - u_T R e3 ; C^T eta_dot + Q^T tau_b]`` of the
controller's own model and last command.  ``tests/controllers/test_twins.py`` feeds the compiled kernel's
recorded flight to :func:`passivity_numpy` sample by sample: the commands agree.
"""
import numpy as np

from multirotor_lib.physics.dynamics import C_matrix, M_matrix
from multirotor_lib.physics.estimation import observer_step_numpy
from multirotor_lib.physics.rotations import Q_inv, Q_matrix, rpy_to_R
from multirotor_lib.controllers.numpy_common import E3, ControllerSingularity
from multirotor_lib.controllers.passivity import (ESTIMATE_DIVERGENCE_FACTOR,
                                                  STATUS_ESTIMATE_PAST_LIMIT, STATUS_ESTIMATOR_DIVERGED)
from multirotor_lib.controllers.rpy_cascade import MU_Z_TOL
from multirotor_lib.controllers.rpy_cascade_numpy import (attitude_log, attitude_reference_numpy,
                                                          measured_rpy_numpy, rpy_filter_memory,
                                                          thrust_and_attitude_numpy, wrap_angle_numpy)


def passivity_memory(gains):
    """A fresh memory for :func:`passivity_numpy`: the differentiating filter not started and the
    estimator's ``gamma = 0`` (r, 6), not started (the course's zero start)."""
    r = 0 if gains.estimator is None else gains.estimator.order
    return {**rpy_filter_memory(), "estimator_started": False, "q_prev": np.zeros(6), "L_prev": np.zeros(6),
            "residual_peak": 0.0, "gamma": np.zeros((r, 6))}


def passivity_numpy(state, reference, gains, memory, *, Ts):
    """One sample of the passivity-based controller in numpy: ``(command [u_T, tau_x, tau_y, tau_z], log)``.

    ``state`` has ``p, v, R, w``; ``reference`` the reference row's entries by name; ``gains`` a
    :class:`~multirotor_lib.controllers.passivity.PassivityController`; ``memory`` from
    :func:`passivity_memory`, updated in place; ``Ts`` [s].  ``log`` holds the kernel's log entries by
    name.  Raises :class:`~multirotor_lib.controllers.numpy_common.ControllerSingularity` where the
    kernel stops (``gains.status_messages`` words it).

    The readable twin of ``passivity.passivity_kernel``, which the simulator flies.
    """
    m, g, I_b = gains.mass, gains.gravity, gains.inertia
    K_p, D_p, K_0, D_0, sigma_p, sigma = gains.K_p, gains.D_p, gains.K_0, gains.D_0, gains.sigma_p, gains.sigma
    messages, form = gains.status_messages, gains.coriolis_form
    p, v, R = state.p, state.v, state.R
    eta, eta_dot = measured_rpy_numpy(R, state.w, gains.max_pitch, messages)
    Q = Q_matrix(eta)
    M = M_matrix(eta, I_b)

    # the estimator of exercise 4: gamma(k) from q(k) - q(k-1) and L(k-1), q = [m v ; M eta_dot]
    q = np.concatenate([m * v, M @ eta_dot])
    w_hat = np.zeros(6)
    if gains.estimator is not None:
        if memory["estimator_started"]:
            delta_q, L_prev = q - memory["q_prev"], memory["L_prev"]
            memory["gamma"] = observer_step_numpy(memory["gamma"], gains.estimator.K, Ts, delta_q, L_prev)
            residual = delta_q / Ts - L_prev                 # the momentum residual: the estimator's input
            memory["residual_peak"] = max(memory["residual_peak"], np.abs(residual).max())
        w_hat = memory["gamma"][-1]
        if not np.all(np.abs(w_hat) <= ESTIMATE_DIVERGENCE_FACTOR * (memory["residual_peak"] + 1.0)):
            raise ControllerSingularity(STATUS_ESTIMATOR_DIVERGED, messages)
    f_hat, tau_hat = w_hat[:3], w_hat[3:]

    # linear part: reference velocity, virtual acceleration, thrust and desired roll/pitch
    e_p, e_p_dot = p - reference.p_d, v - reference.v_d
    nu_p = e_p_dot + sigma_p * e_p
    mu = reference.a_d - sigma_p * e_p_dot - (D_p @ nu_p + K_p @ e_p) / m - f_hat / m
    try:
        u_T, eta_d, eta_d_dot, eta_d_ddot = attitude_reference_numpy(mu, reference, gains, Ts, memory, messages)
    except ControllerSingularity:
        if gains.estimator is not None and _within_position_limits(mu + f_hat / m, reference.psi_d, m, g,
                                                                   gains.max_pitch):
            raise ControllerSingularity(STATUS_ESTIMATE_PAST_LIMIT, messages) from None
        raise

    # angular part: tau_tilde = M eta_r_ddot + C eta_r_dot - D_0 nu_eta - K_0 e_eta,  tau_b = Q^-T tau_tilde
    e_eta = wrap_angle_numpy(eta - eta_d)
    e_eta_dot = eta_dot - eta_d_dot
    eta_r_dot, eta_r_ddot = eta_d_dot - sigma * e_eta, eta_d_ddot - sigma * e_eta_dot
    nu_eta = e_eta_dot + sigma * e_eta
    C = C_matrix(eta, eta_dot, I_b, form=form)
    tau_tilde = M @ eta_r_ddot + C @ eta_r_dot - D_0 @ nu_eta - K_0 @ e_eta
    tau = Q_inv(eta).T @ (tau_tilde - tau_hat)

    if gains.estimator is not None:   # keep q(k) and L(k) = [m g e3 - u_T R e3 ; C^T eta_dot + Q^T tau_b]
        C_skew = C_matrix(eta, eta_dot, I_b)
        memory["q_prev"] = q
        memory["L_prev"] = np.concatenate([m * g * E3 - u_T * R @ E3, C_skew.T @ eta_dot + Q.T @ tau])
        memory["estimator_started"] = True

    log = attitude_log(eta, eta_d, eta_d_dot, eta_d_ddot, e_eta, e_eta_dot)
    log.update(nu_eta=nu_eta, mu=mu, R_d=rpy_to_R(eta_d), w_hat=w_hat,
               V_angular=0.5 * nu_eta @ M @ nu_eta + 0.5 * e_eta @ K_0 @ e_eta,
               V_linear=0.5 * m * nu_p @ nu_p + 0.5 * e_p @ K_p @ e_p, u_T_now=u_T, tau_now=tau)
    return np.concatenate([[u_T], tau]), log


def _within_position_limits(mu, psi_d, m, g, max_pitch):
    """Whether ``mu`` passes the checks of the attitude reference: ``mu_z < g``, ``|theta_d| < max_pitch``."""
    if mu[2] - g >= -MU_Z_TOL * g:
        return False
    return abs(thrust_and_attitude_numpy(mu, psi_d, m, g)[2]) < max_pitch

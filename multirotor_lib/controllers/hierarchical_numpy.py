"""The hierarchical controller in plain numpy: the readable twin of
:func:`multirotor_lib.controllers.hierarchical.hierarchical_kernel`.

The law (:mod:`~multirotor_lib.controllers.hierarchical` gives it in full), with ``e_p = p - p_d``::

    mu    = p_ddot_d - K_p e_p - K_v e_p_dot                  (outer loop: virtual acceleration)
    u_T, phi_d, theta_d   from  m mu = m g e3 - u_T R_b e3    (rpy_cascade_numpy.thrust_and_attitude_numpy)
    nu    = eta_ddot_d - K_e_dot e_eta_dot - K_e e_eta        (inner loop: feedback linearisation)
    tau_b = I_b Q nu + Q^-T C eta_dot

``tests/controllers/test_twins.py`` feeds the compiled kernel's recorded flight to :func:`hierarchical_numpy`
sample by sample: the commands agree.
"""
import numpy as np

from multirotor_lib.physics.dynamics import C_matrix
from multirotor_lib.physics.rotations import Q_inv, Q_matrix, rpy_to_R
from multirotor_lib.controllers.rpy_cascade_numpy import (attitude_log, attitude_reference_numpy,
                                                          measured_rpy_numpy, rpy_filter_memory,
                                                          wrap_angle_numpy)

hierarchical_memory = rpy_filter_memory     # the kernel's memory is the differentiating filter's


def hierarchical_numpy(state, reference, gains, memory, *, Ts):
    """One sample of the hierarchical controller in numpy: ``(command [u_T, tau_x, tau_y, tau_z], log)``.

    ``state`` has ``p, v, R, w``; ``reference`` the reference row's entries by name (``p_d, v_d, a_d,
    psi_d, psi_d_dot, psi_d_ddot``); ``gains`` a
    :class:`~multirotor_lib.controllers.hierarchical.HierarchicalController`; ``memory`` from
    :func:`hierarchical_memory` (the differentiating filter), updated in place; ``Ts`` [s].  ``log``
    holds the kernel's log entries by name.  Raises
    :class:`~multirotor_lib.controllers.numpy_common.ControllerSingularity` where the kernel stops.

    The readable twin of ``hierarchical.hierarchical_kernel``, which the simulator flies.
    """
    I_b = gains.inertia
    K_p, K_v, K_e, K_e_dot = gains.K_p, gains.K_v, gains.K_e, gains.K_e_dot
    eta, eta_dot = measured_rpy_numpy(state.R, state.w, gains.max_pitch)

    # outer loop: virtual acceleration, thrust and desired roll and pitch
    mu = reference.a_d - K_p @ (state.p - reference.p_d) - K_v @ (state.v - reference.v_d)
    u_T, eta_d, eta_d_dot, eta_d_ddot = attitude_reference_numpy(mu, reference, gains, Ts, memory)

    # inner loop: tau_b = I_b Q nu + Q^-T C eta_dot, so that eta_ddot = nu
    e_eta = wrap_angle_numpy(eta - eta_d)
    e_eta_dot = eta_dot - eta_d_dot
    nu = eta_d_ddot - K_e_dot @ e_eta_dot - K_e @ e_eta
    Q = Q_matrix(eta)
    tau = I_b @ Q @ nu + Q_inv(eta).T @ C_matrix(eta, eta_dot, I_b) @ eta_dot

    log = attitude_log(eta, eta_d, eta_d_dot, eta_d_ddot, e_eta, e_eta_dot)
    log.update(mu=mu, R_d=rpy_to_R(eta_d), u_T_now=u_T, tau_now=tau)
    return np.concatenate([[u_T], tau]), log

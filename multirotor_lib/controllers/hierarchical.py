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

The RPY model in numba, the parameters' head, the outer-loop inversion, the filter and the status
codes live in :mod:`~multirotor_lib.controllers.rpy_cascade`, shared with the passivity-based
controller (the outer-loop inversion ``thrust_and_attitude`` and the status codes are also
reachable from this module).

>>> from multirotor_lib.course import TEMPLATE_QUADROTOR as vehicle
>>> ctrl = HierarchicalController.tuned(mass=vehicle.mass, inertia=vehicle.inertia)
>>> ctrl.name, round(float(ctrl.K_p[0, 0]), 3), round(float(ctrl.K_e[0, 0]), 3)
('hierarchical', 9.0, 225.0)
"""
import numpy as np

from multirotor_lib.checks import check_flag, gain_matrix, positive_number
from multirotor_lib.physics.dynamics import GRAVITY, inertia_matrix
from multirotor_lib.layout import Layout
from multirotor_lib.protocol import THRUST_TORQUE, controller_kernel
from multirotor_lib.controllers.kernel_math import (add, rows_at, rows_times, rows_transpose_times,
                                                    store_at, store_rows_at, sub)
# the shared RPY pieces (thrust_and_attitude and the status codes are also part of this controller's API)
from multirotor_lib.controllers.rpy_cascade import (ATTITUDE_LOG_LAYOUT, FILTER_MEMORY_LAYOUT, RPY_PARAMS_LAYOUT,
                                                    STATUS_DESIRED_PITCH, STATUS_MESSAGES, STATUS_MU_Z_LIMIT,
                                                    STATUS_PITCH_SINGULAR, C_times, R_from_rpy,
                                                    angle_errors, attitude_reference, cascade_inputs,
                                                    filter_and_limits, log_attitude_tracking, rpy_Q, rpy_Q_dot,
                                                    rpy_Q_inv, second_order_gains, thrust_and_attitude)
from multirotor_lib.compile_notice import announce

announce(__file__)   # numba compiles this module's functions now, or loads them from its cache

#: The kernel's parameters: the RPY cascades' head (model, filter, limits), then the gains (matrices
#: row-major).  Declared with the kernel: simulate checks the sizes.
PARAMS_LAYOUT = RPY_PARAMS_LAYOUT + Layout(("K_p", (3, 3)), ("K_v", (3, 3)), ("K_e", (3, 3)), ("K_e_dot", (3, 3)))
PARAMS_SIZE = PARAMS_LAYOUT.size
MEMORY_SIZE = FILTER_MEMORY_LAYOUT.size

#: One log row: RPY angles and their desired values, rates and accelerations, errors, the virtual
#: acceleration mu, the desired attitude as a matrix, the thrust and torque just computed.
LOG_LAYOUT = ATTITUDE_LOG_LAYOUT + Layout(("mu", (3,)), ("R_d", (3, 3)), ("u_T_now", ()), ("tau_now", (3,)))

# offsets of the slots, frozen by numba as constants
_P, _L, _U = PARAMS_LAYOUT.offsets, LOG_LAYOUT.offsets, THRUST_TORQUE.offsets


@controller_kernel(params=PARAMS_LAYOUT, memory=FILTER_MEMORY_LAYOUT, log=LOG_LAYOUT)
def hierarchical_kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log):
    """One sample of the hierarchical controller (calling convention of multirotor_lib.sim.simulation).

    Readable twin (numpy): :func:`multirotor_lib.controllers.hierarchical_numpy.hierarchical_numpy`.
    """
    ok, e_p, e_p_dot, a_d, eta, eta_dot = cascade_inputs(params, ref_row, p, v, R, w)
    if not ok:
        return STATUS_PITCH_SINGULAR

    # outer loop: mu = p_ddot_d - K_p e_p - K_v e_p_dot, then u_T and the desired roll and pitch
    K_p, K_v = rows_at(params, _P.K_p), rows_at(params, _P.K_v)      # matrices by rows, vectors as tuples
    mu = sub(sub(a_d, rows_times(K_p, e_p)), rows_times(K_v, e_p_dot))
    status, u_T, eta_d, eta_d_dot, eta_d_ddot = attitude_reference(mu, ref_row, params, Ts, memory)
    if status != 0:
        return status

    # inner loop: feedback linearisation, tau_b = I_b Q nu + Q^-T C eta_dot
    I_b, K_e, K_e_dot = rows_at(params, _P.I_b), rows_at(params, _P.K_e), rows_at(params, _P.K_e_dot)
    e_eta = angle_errors(eta, eta_d)
    e_eta_dot = sub(eta_dot, eta_d_dot)
    nu = sub(sub(eta_d_ddot, rows_times(K_e_dot, e_eta_dot)), rows_times(K_e, e_eta))
    Q = rpy_Q(eta)
    C_eta_dot = C_times(Q, rpy_Q_dot(eta, eta_dot), I_b, w, eta_dot, False)
    tau = add(rows_times(I_b, rows_times(Q, nu)), rows_transpose_times(rpy_Q_inv(eta), C_eta_dot))

    out_cmd[_U.u_T] = u_T
    store_at(out_cmd, _U.tau, tau)
    log_attitude_tracking(out_log, eta, eta_d, eta_d_dot, eta_d_ddot, e_eta, e_eta_dot)
    store_at(out_log, _L.mu, mu)
    store_rows_at(out_log, _L.R_d, R_from_rpy(eta_d))
    out_log[_L.u_T_now] = u_T
    store_at(out_log, _L.tau_now, tau)
    return 0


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

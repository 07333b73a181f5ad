"""Passivity-based control of a multirotor on the RPY model (after Ruggiero et al., RAS 2015).

Reference velocities replace the desired ones inside the model terms.  Angular part,
with ``e_eta = eta - eta_d`` and the coupling gain ``sigma`` [1/s]::

    eta_r_dot  = eta_d_dot - sigma e_eta,         eta_r_ddot = eta_d_ddot - sigma e_eta_dot
    nu_eta     = eta_dot - eta_r_dot = e_eta_dot + sigma e_eta
    tau_tilde  = M eta_r_ddot + C eta_r_dot - D_0 nu_eta - K_0 e_eta   (- tau_e_hat)
    tau_b      = Q^-T tau_tilde                                                  [N m]

Closed loop (``M eta_ddot + C eta_dot = Q^T tau_b + tau_e``, ``C eta_dot - C eta_r_dot = C nu``)::

    M nu_eta_dot + C nu_eta + D_0 nu_eta + K_0 e_eta = tau_e     (- tau_e_hat)

With the storage function ``V = 1/2 nu^T M nu + 1/2 e^T K_0 e`` and ``M_dot = C + C^T``
(true for the skew-symmetric factorisation of C, :mod:`multirotor_lib.physics.dynamics`)::

    V_dot = -nu^T D_0 nu - sigma e^T K_0 e + nu^T tau_e

so the map ``tau_e -> nu`` is passive and, without disturbance, V decreases strictly
(the tests check this identity).  With the course's factorisation ``C_course`` the term
``nu^T (M_dot/2 - C_course) nu`` does not vanish (only its value at ``nu = eta_dot`` does)
and the proof fails; ``coriolis_form="course"`` builds the controller with it, for comparison
(tests/controllers/test_passivity.py shows the identity failing).

Linear part, ``e_p = p - p_d``, ``sigma_p`` [1/s]::

    p_r_dot = v_d - sigma_p e_p,   p_r_ddot = a_d - sigma_p e_p_dot,   nu_p = e_p_dot + sigma_p e_p
    mu_d    = p_r_ddot - (D_p nu_p + K_p e_p) / m     (- f_e_hat / m)

(closed loop ``m nu_p_dot + D_p nu_p + K_p e_p = f_e - f_e_hat`` when the attitude is tracked),
then ``u_T`` and ``phi_d, theta_d`` as in the hierarchical controller
(:func:`~multirotor_lib.controllers.rpy_cascade.thrust_and_attitude`), with the same
differentiating filter and the same singularity reports.

Estimator in the loop (optional): the momentum-based estimator of exercise 4 in the
course's discrete form (:func:`multirotor_lib.physics.estimation.observer_step`, updated in place by
:func:`~multirotor_lib.physics.estimation.observer_update`) runs inside the kernel on
``q = [m v ; M(eta) eta_dot]`` and ``L = [m g e3 - u_T R e3 ; C^T eta_dot + Q^T tau_b]``
built from the controller's own model and its last command; its estimate
``w_hat = [f_e_hat (world), tau_e_hat (eta space)]`` is subtracted as shown above.
With a wrong model mass the force estimate also absorbs ``(m - m_true)(p_ddot - g e3)``,
so the compensation corrects the mass error too.

>>> from multirotor_lib.course import TEMPLATE_QUADROTOR as vehicle
>>> ctrl = PassivityController.tuned(mass=vehicle.mass, inertia=vehicle.inertia)
>>> ctrl.name, ctrl.sigma, ctrl.estimator is None
('passivity', 7.5, True)
"""
import numpy as np
from numba import njit

from multirotor_lib.checks import check_flag, gain_matrix, positive_number
from multirotor_lib.physics.dynamics import GRAVITY, inertia_matrix
from multirotor_lib.physics.estimation import observer_update
from multirotor_lib.physics.estimator_discretization import euler_limits
from multirotor_lib.physics.estimator_filters import EstimatorFilter
from multirotor_lib.layout import Layout
from multirotor_lib.physics.planning import REFERENCE_LAYOUT
from multirotor_lib.protocol import THRUST_TORQUE, controller_kernel
from multirotor_lib.controllers.kernel_math import (add, div, dot, rows_at, rows_times,
                                                    rows_transpose_times, scale, store_at,
                                                    store_rows_at, sub, vec_at)
from multirotor_lib.controllers.rpy_cascade import (ATTITUDE_LOG_LAYOUT, FILTER_MEMORY_LAYOUT, MU_Z_TOL,
                                                    RPY_PARAMS_LAYOUT, STATUS_MESSAGES, STATUS_PITCH_SINGULAR,
                                                    C_times, C_transpose_times, M_times, R_from_rpy,
                                                    angle_errors, attitude_reference, cascade_inputs,
                                                    filter_and_limits, log_attitude_tracking, rpy_Q,
                                                    rpy_Q_dot, rpy_Q_inv, thrust_and_attitude)
from multirotor_lib.compile_notice import announce

announce(__file__)   # numba compiles this module's functions now, or loads them from its cache

CORIOLIS_FORMS = ("skew", "course")

#: The kernel's parameters: the RPY cascades' head (model, filter, limits), then the passivity-based
#: gains (course_form 0/1, r the estimator's order, 0: none; matrices row-major), then the estimator
#: gains K_1..K_r.
PARAMS_HEAD_LAYOUT = RPY_PARAMS_LAYOUT + Layout(("sigma_p", ()), ("sigma", ()), ("course_form", ()),
                                                ("estimator_order", ()), ("K_p", (3, 3)), ("D_p", (3, 3)),
                                                ("K_0", (3, 3)), ("D_0", (3, 3)))
#: The kernel's memory: the differentiating filter, the estimator's started flag, q(k-1), L(k-1) and
#: the largest momentum residual so far, then gamma (r, 6) row-major.
MEMORY_HEAD_LAYOUT = FILTER_MEMORY_LAYOUT + Layout(("estimator_started", ()), ("q_prev", (6,)),
                                                   ("L_prev", (6,)), ("residual_peak", ()))
# offsets of the slots, frozen by numba as constants; the estimator gains and gamma follow the heads
_P, _M, _REF, _U = PARAMS_HEAD_LAYOUT.offsets, MEMORY_HEAD_LAYOUT.offsets, REFERENCE_LAYOUT.offsets, THRUST_TORQUE.offsets
_HEAD = PARAMS_HEAD_LAYOUT.size
_GAMMA = MEMORY_HEAD_LAYOUT.size

#: The in-loop estimator is declared diverged when |w_hat| passes this multiple of (the largest momentum
#: residual + 1), the test of the offline cascade (estimation.cascade_estimate): a stable filter's
#: output stays within ||g||_1 (< 10 for Butterworth filters up to order 150) times its input's bound.
ESTIMATE_DIVERGENCE_FACTOR = 1e3
STATUS_ESTIMATOR_DIVERGED = 4
STATUS_ESTIMATE_PAST_LIMIT = 5
STATUS_MESSAGES = {
    **STATUS_MESSAGES,
    STATUS_ESTIMATOR_DIVERGED: (f"the in-loop estimator diverged: |w_hat| passed {ESTIMATE_DIVERGENCE_FACTOR:g} x "
                                "the largest momentum residual (or turned non-finite); its course cascade "
                                "(forward Euler at Ts) is unstable or too ill-conditioned here: lower its "
                                "cut-off or order, or shorten Ts"),
    STATUS_ESTIMATE_PAST_LIMIT: ("the force estimate f_hat of the in-loop estimator drove the position loop "
                                 "past its limit (mu_z >= g or the desired pitch at max_pitch), which it was within "
                                 "without the estimate: the estimator has probably diverged (check its "
                                 "discrete poles at Ts: lower its cut-off or shorten Ts)"),
}


def _estimator_order(params):
    """r from the parameters (-1 if they are too short or r is not a non-negative count)."""
    r = params[_P.estimator_order] if params.size > _P.estimator_order else np.nan
    if not np.isfinite(r) or r < 0 or r > 1e6:
        return -1
    return int(r)


def _params_size(params):
    """Parameters the kernel reads: the head and r estimator gains."""
    return _HEAD + max(_estimator_order(params), 0)


def _memory_size(params):
    """Memory the kernel uses: the head and gamma (r, 6)."""
    return _GAMMA + 6 * max(_estimator_order(params), 0)

#: One log row: as the hierarchical controller's, plus nu_eta, the estimate w_hat = [f_hat, tau_hat
#: (eta space)], and the storage functions of the angular and linear closed loops.
LOG_LAYOUT = ATTITUDE_LOG_LAYOUT + Layout(("nu_eta", (3,)), ("mu", (3,)), ("R_d", (3, 3)), ("w_hat", (6,)),
                                         ("V_angular", ()), ("V_linear", ()), ("u_T_now", ()), ("tau_now", (3,)))
_L = LOG_LAYOUT.offsets


@njit(cache=True)
def attitude_torque(eta, eta_dot, eta_d, eta_d_dot, eta_d_ddot, I_b, K_0, D_0, sigma, course_form):
    """``(tau_tilde, e_eta, e_eta_dot, nu_eta)``: the angular passivity-based law in eta space [N m].

    ``tau_tilde = M eta_r_ddot + C eta_r_dot - D_0 nu_eta - K_0 e_eta`` (module docstring); the
    body torque is ``Q^-T tau_tilde``.  Angle errors are wrapped to [-pi, pi).  (Arrays, for
    Python callers; the kernel uses the tuple form :func:`_attitude_torque`.)
    """
    Q = rpy_Q(eta)
    tau_tilde, e_eta, e_eta_dot, nu_eta = _attitude_torque(Q, rpy_Q_dot(eta, eta_dot), rows_times(Q, eta_dot), eta,
                                                           eta_dot, eta_d, eta_d_dot, eta_d_ddot, I_b, K_0, D_0,
                                                           sigma, course_form)
    return np.array(tau_tilde), np.array(e_eta), np.array(e_eta_dot), np.array(nu_eta)


@njit(cache=True)
def _attitude_torque(Q, Q_dot, w, eta, eta_dot, eta_d, eta_d_dot, eta_d_ddot, I_b, K_0, D_0, sigma,
                     course_form):
    """:func:`attitude_torque` from ``Q``, ``Q_dot`` and ``w = Q eta_dot`` computed once per sample."""
    e_eta = angle_errors(eta, eta_d)
    e_eta_dot = sub(eta_dot, eta_d_dot)
    eta_r_dot = sub(eta_d_dot, scale(sigma, e_eta))
    eta_r_ddot = sub(eta_d_ddot, scale(sigma, e_eta_dot))
    nu_eta = add(e_eta_dot, scale(sigma, e_eta))
    tau_tilde = sub(sub(add(M_times(Q, I_b, eta_r_ddot), C_times(Q, Q_dot, I_b, w, eta_r_dot, course_form)),
                        rows_times(D_0, nu_eta)), rows_times(K_0, e_eta))
    return tau_tilde, e_eta, e_eta_dot, nu_eta


@njit(cache=True)
def _within_position_limits(mu, psi_d, m, g, max_pitch):
    """Whether ``mu`` passes the checks of ``attitude_reference``: ``mu_z < g``, ``|theta_d| < max_pitch``."""
    if mu[2] - g >= -MU_Z_TOL * g:
        return False
    _, _, theta_d = thrust_and_attitude(mu, psi_d, m, g)
    return abs(theta_d) < max_pitch


@controller_kernel(params=_params_size, memory=_memory_size, log=LOG_LAYOUT)
def passivity_kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log):
    """One sample of the passivity-based controller (calling convention of multirotor_lib.sim.simulation).

    In the module docstring's order: the in-loop estimator's update (when its order r > 0), the linear
    part (``mu_d``, then ``u_T`` and the desired roll and pitch), the angular part (``tau_b``).
    Readable twin (numpy): :func:`multirotor_lib.controllers.passivity_numpy.passivity_numpy`.
    """
    ok, e_p, e_p_dot, a_d, eta, eta_dot = cascade_inputs(params, ref_row, p, v, R, w)
    if not ok:
        return STATUS_PITCH_SINGULAR
    m, g, r = params[_P.mass], params[_P.gravity], int(params[_P.estimator_order])
    I_b = rows_at(params, _P.I_b)                  # matrices by rows, vectors as tuples

    # estimator of exercise 4 (course's discrete cascade): gamma(k) from q(k) - q(k-1) and L(k-1),
    # q = [m v ; M eta_dot]
    Q, Q_dot = rpy_Q(eta), rpy_Q_dot(eta, eta_dot)
    q_linear, q_angular = scale(m, v), M_times(Q, I_b, eta_dot)
    f_hat, tau_hat = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    if r > 0:
        gamma = memory[_GAMMA:_GAMMA + 6 * r].reshape((r, 6))      # updated in place
        if memory[_M.estimator_started] > 0.5:
            delta_q = sub(q_linear, vec_at(memory, _M.q_prev)) + sub(q_angular, vec_at(memory, _M.q_prev + 3))
            L_prev = vec_at(memory, _M.L_prev) + vec_at(memory, _M.L_prev + 3)
            observer_update(gamma, params[_HEAD:_HEAD + r], Ts, delta_q, L_prev)
            for i in range(6):   # the momentum residual (q(k) - q(k-1))/Ts - L(k-1): the estimator's input
                memory[_M.residual_peak] = max(memory[_M.residual_peak], abs(delta_q[i] / Ts - L_prev[i]))
        w_hat = _GAMMA + 6 * (r - 1)                               # gamma_r = w_hat, in memory
        f_hat, tau_hat = vec_at(memory, w_hat), vec_at(memory, w_hat + 3)
        limit = ESTIMATE_DIVERGENCE_FACTOR * (memory[_M.residual_peak] + 1.0)
        for i in range(6):
            if not abs(memory[w_hat + i]) <= limit:     # also catches NaN
                return STATUS_ESTIMATOR_DIVERGED

    # linear part: reference velocity, virtual acceleration, thrust and desired roll/pitch
    sigma_p, K_p, D_p = params[_P.sigma_p], rows_at(params, _P.K_p), rows_at(params, _P.D_p)
    nu_p = add(e_p_dot, scale(sigma_p, e_p))
    mu = sub(sub(sub(a_d, scale(sigma_p, e_p_dot)), div(add(rows_times(D_p, nu_p), rows_times(K_p, e_p)), m)),
             div(f_hat, m))
    status, u_T, eta_d, eta_d_dot, eta_d_ddot = attitude_reference(mu, ref_row, params, Ts, memory)
    if status != 0:
        if r > 0 and _within_position_limits(add(mu, div(f_hat, m)), ref_row[_REF.psi_d], m, g,
                                             params[_P.max_pitch]):
            return STATUS_ESTIMATE_PAST_LIMIT
        return status

    # angular part
    sigma, course_form = params[_P.sigma], params[_P.course_form] > 0.5
    K_0, D_0 = rows_at(params, _P.K_0), rows_at(params, _P.D_0)
    tau_tilde, e_eta, e_eta_dot, nu_eta = _attitude_torque(Q, Q_dot, w, eta, eta_dot, eta_d, eta_d_dot,
                                                           eta_d_ddot, I_b, K_0, D_0, sigma, course_form)
    tau = rows_transpose_times(rpy_Q_inv(eta), sub(tau_tilde, tau_hat))

    if r > 0:   # keep q(k) and L(k) = [m g e3 - u_T R e3 ; C^T eta_dot + Q^T tau_b] for the next update
        store_at(memory, _M.q_prev, q_linear)
        store_at(memory, _M.q_prev + 3, q_angular)
        store_at(memory, _M.L_prev, (-u_T * R[0, 2], -u_T * R[1, 2], -u_T * R[2, 2] + m * g))
        store_at(memory, _M.L_prev + 3, add(C_transpose_times(Q, Q_dot, I_b, w, eta_dot), rows_transpose_times(Q, tau)))
        memory[_M.estimator_started] = 1.0

    out_cmd[_U.u_T] = u_T
    store_at(out_cmd, _U.tau, tau)
    log_attitude_tracking(out_log, eta, eta_d, eta_d_dot, eta_d_ddot, e_eta, e_eta_dot)
    store_at(out_log, _L.nu_eta, nu_eta)
    store_at(out_log, _L.mu, mu)
    store_rows_at(out_log, _L.R_d, R_from_rpy(eta_d))
    store_at(out_log, _L.w_hat, f_hat)
    store_at(out_log, _L.w_hat + 3, tau_hat)
    out_log[_L.V_angular] = 0.5 * dot(nu_eta, M_times(Q, I_b, nu_eta)) + 0.5 * dot(e_eta, rows_times(K_0, e_eta))
    out_log[_L.V_linear] = 0.5 * m * dot(nu_p, nu_p) + 0.5 * dot(e_p, rows_times(K_p, e_p))
    out_log[_L.u_T_now] = u_T
    store_at(out_log, _L.tau_now, tau)
    return 0


def passivity_gains(omega, zeta, sigma, inertia, name):
    """``(K, D)`` that give the loop ``J nu_dot + D nu + K e = 0`` (``nu = e_dot + sigma e``, J a 3x3
    inertia or a mass times I) the characteristic polynomial ``s^2 + 2 zeta omega s + omega^2``
    per axis: ``D = J (2 zeta omega - sigma)``, ``K = J (omega^2 - sigma (2 zeta omega - sigma))``.

    Needs ``0 < sigma < 2 zeta omega`` (then K > 0 too).
    """
    omega = positive_number(omega, f"{name} natural frequency", "rad/s")
    zeta = positive_number(zeta, f"{name} damping", "-")
    sigma = positive_number(sigma, f"{name} sigma", "1/s")
    if sigma >= 2.0 * zeta * omega:
        raise ValueError(f"{name} sigma must be below 2 zeta omega = {2 * zeta * omega:g} 1/s for a "
                         f"positive damping D, got {sigma:g}")
    J = np.asarray(inertia, dtype=float)
    try:
        square = omega ** 2
    except OverflowError:
        square = np.inf
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        K, D = J * (square - sigma * (2 * zeta * omega - sigma)), J * (2 * zeta * omega - sigma)
    for gain, label in ((K, "K"), (D, "D")):
        matrix = np.atleast_2d(gain)
        if not (np.all(np.isfinite(matrix)) and np.linalg.eigvalsh(0.5 * (matrix + matrix.T)).min() > 0.0):
            raise ValueError(f"{name} natural frequency {omega!r} rad/s, damping {zeta!r}, sigma {sigma!r} 1/s and its "
                             f"inertia give the gain {label} = {gain.tolist()}, which is not positive definite and "
                             f"finite (float overflow or underflow): choose values of ordinary size")
    return K, D


class PassivityController:
    """Passivity-based controller (see the module docstring).

    Parameters (keyword-only): ``mass`` [kg], ``inertia`` [kg m^2] of the controller's model;
    linear gains ``K_p`` [N/m], ``D_p`` [N s/m], ``sigma_p`` [1/s]; angular gains ``K_0`` [N m],
    ``D_0`` [N m s], ``sigma`` [1/s] (matrices: scalar, 3 diagonal entries or 3x3; sigmas scalar);
    ``estimator``: None (no compensation) or an :class:`~multirotor_lib.physics.estimator_filters.EstimatorFilter`
    (e.g. ``estimator_filters.butterworth(2, 5.0)``) run in the loop in the course's discrete form;
    ``coriolis_form`` "skew" (default, passive) or "course"; ``filter_frequency``,
    ``filter_damping``, ``max_pitch`` [rad], ``attitude_feedforward`` and ``gravity`` as in the
    hierarchical controller.
    """
    kernel = passivity_kernel
    log_layout = LOG_LAYOUT
    status_messages = STATUS_MESSAGES

    def __init__(self, *, mass, inertia, K_p, D_p, sigma_p, K_0, D_0, sigma, estimator=None,
                 coriolis_form="skew", filter_frequency=50.0, filter_damping=1.0,
                 max_pitch=np.radians(88.0), attitude_feedforward=True, gravity=GRAVITY):
        if coriolis_form not in CORIOLIS_FORMS:
            raise ValueError(f"coriolis_form must be one of {CORIOLIS_FORMS}, got {coriolis_form!r}")
        if estimator is not None and not isinstance(estimator, EstimatorFilter):
            raise TypeError("estimator must be None or an estimator_filters.EstimatorFilter (e.g. "
                            f"estimator_filters.butterworth(2, 5.0)), got {type(estimator).__name__}")
        self.mass = positive_number(mass, "mass", "kg")
        self.inertia = inertia_matrix(inertia)
        self.gravity = positive_number(gravity, "gravity", "m/s^2")
        self.K_p, self.D_p = gain_matrix(K_p, "K_p"), gain_matrix(D_p, "D_p")
        self.K_0, self.D_0 = gain_matrix(K_0, "K_0"), gain_matrix(D_0, "D_0")
        self.sigma_p = positive_number(sigma_p, "sigma_p", "1/s")
        self.sigma = positive_number(sigma, "sigma", "1/s")
        self.filter_frequency, self.filter_damping, self.max_pitch = filter_and_limits(
            filter_frequency, filter_damping, max_pitch)
        self.estimator, self.coriolis_form = estimator, coriolis_form
        self.attitude_feedforward = check_flag(attitude_feedforward, "attitude_feedforward")
        gains = np.zeros(0) if estimator is None else np.asarray(estimator.K, dtype=float)
        self.name = "passivity" if estimator is None else "passivity + estimator"
        if estimator is not None:   # the messages name the estimator
            self.status_messages = {**STATUS_MESSAGES, **{
                code: STATUS_MESSAGES[code].replace("the in-loop estimator",
                                                    f"the in-loop estimator ({estimator.label})", 1)
                for code in (STATUS_ESTIMATOR_DIVERGED, STATUS_ESTIMATE_PAST_LIMIT)}}
        self.params = np.concatenate([PARAMS_HEAD_LAYOUT.pack(
            mass=self.mass, gravity=self.gravity, w_f=self.filter_frequency, zeta_f=self.filter_damping,
            max_pitch=self.max_pitch, sigma_p=self.sigma_p, sigma=self.sigma,
            course_form=1.0 if coriolis_form == "course" else 0.0, estimator_order=float(gains.size),
            feedforward=1.0 if self.attitude_feedforward else 0.0, I_b=self.inertia, K_p=self.K_p,
            D_p=self.D_p, K_0=self.K_0, D_0=self.D_0), gains])

    def initial_memory(self):
        """Filter not started, estimator not started, ``gamma = 0`` (the course's zero start)."""
        r = 0 if self.estimator is None else self.estimator.order
        return np.zeros(_GAMMA + 6 * r)

    def check_sample_time(self, Ts):
        """Refuse a sample time at which the in-loop estimator is unstable (ValueError naming it).

        The course's cascade is forward Euler: each pole ``p`` of the estimator's filter becomes
        ``z = 1 + p Ts``, stable only inside the unit circle, i.e. for ``Ts < -2 Re(p) / |p|^2``;
        scaling the filter's cut-off by ``s`` scales its poles, so the largest stable cut-off is
        ``min(-2 Re(p) / (|p|^2 Ts))`` times the present one (COURSE.md, exercise 4;
        :func:`multirotor_lib.physics.estimator_discretization.euler_limits`).  The test is on ``Ts``, not on a rounded
        ``|1 + p Ts|``.

        >>> from multirotor_lib import course
        >>> from multirotor_lib.physics import estimator_filters
        >>> vehicle = course.TEMPLATE_QUADROTOR
        >>> PassivityController.tuned(mass=vehicle.mass, inertia=vehicle.inertia,
        ...     estimator=estimator_filters.butterworth(2, 1500.0)).check_sample_time(1e-3)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
            ...
        ValueError: the in-loop estimator (Butterworth r=2, ωc=1500 rad/s) is unstable at Ts = 0.001 s: ...
        """
        if self.estimator is None:
            return
        Ts = positive_number(Ts, "Ts", "s")
        scale, Ts_max = euler_limits(self.estimator, Ts)
        if Ts < Ts_max:
            return
        with np.errstate(over="ignore", invalid="ignore"):
            radius = float(np.abs(1.0 + Ts * np.asarray(self.estimator.poles, dtype=complex)).max())
        family, parameter = self.estimator.family, self.estimator.parameter
        if family in ("butterworth", "binomial") and parameter is not None:
            name = "cut-off wc" if family == "butterworth" else "c0"
            limit = f"the largest stable {name} at this Ts is {scale * parameter:.4g} rad/s"
        else:
            limit = f"its poles would have to shrink by a factor {scale:.4g} at this Ts"
        raise ValueError(
            f"the in-loop estimator ({self.estimator.label}) is unstable at Ts = {Ts:g} s: its course cascade "
            f"(forward Euler, z = 1 + p Ts) has a discrete pole of modulus {radius:.6g} >= 1, so w_hat would "
            f"diverge; {limit}; or fly with Ts below {Ts_max:.4g} s")

    @classmethod
    def tuned(cls, *, mass, inertia, omega_p=3.0, zeta_p=1.0, omega_a=15.0, zeta_a=1.0,
              sigma_ratio=0.5, **options):
        """Gains for closed loops with the characteristic polynomials of
        :meth:`HierarchicalController.tuned` (``omega_p, zeta_p``, ``omega_a, zeta_a`` [rad/s]), with
        ``sigma = sigma_ratio omega`` in each loop (:func:`passivity_gains`, linearised at hover
        where ``M = I_b``); other options as in the class."""
        ratio = positive_number(sigma_ratio, "sigma_ratio", "-")
        mass, I_b = positive_number(mass, "mass", "kg"), inertia_matrix(inertia)
        K_p, D_p = passivity_gains(omega_p, zeta_p, ratio * omega_p, mass * np.eye(3), "position loop")
        K_0, D_0 = passivity_gains(omega_a, zeta_a, ratio * omega_a, I_b, "attitude loop")
        return cls(mass=mass, inertia=I_b, K_p=K_p, D_p=D_p, sigma_p=ratio * omega_p, K_0=K_0, D_0=D_0,
                   sigma=ratio * omega_a, **options)

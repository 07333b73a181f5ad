"""Geometric tracking control on SE(3) (Lee, Leok, McClamroch, CDC 2010), the course's NED form.

Outer loop (position), with ``e_p = p - p_d``, ``e_v = v - v_d``::

    A    = -K_p e_p - K_v e_v - m g e3 + m p_ddot_d        (desired force, world)
    u_T  = -A^T R e3 = |A| z_bd^T z_b                     (shrinks with the attitude error)
    z_bd = -A / |A|,  x_c = [cos psi_d, sin psi_d, 0]
    y_bd = S(z_bd) x_c / |S(z_bd) x_c|,  R_d = [S(y_bd) z_bd, y_bd, z_bd]   (the template's R_bd)

Inner loop (attitude)::

    e_R = 1/2 (R_d^T R - R^T R_d)^v,   e_w = w - R^T R_d w_d
    tau = -K_R e_R - K_w e_w + S(w) I w - I (S(w) R^T R_d w_d - R^T R_d w_d_dot)

(Lee et al. 2010's position-tracking controller, written for z down and thrust along -z_b.)

Three ways to get ``w_d = (R_d^T R_d_dot)^v`` and ``w_d_dot``:

* ``mode="template"`` -- the course's Simulink template: ``R_d_dot`` and ``w_d_dot`` are
  backward differences through a one-step delay, ``R_d_dot(k) = (R_d(k) - R_d(k-1)) / Ts``
  with ``R_d(-1) = I``, ``w_d = (R_d^T R_d_dot)^v``, ``w_d_dot(k) = (w_d(k) - w_d(k-1)) / Ts``
  with ``w_d(-1) = 0``; and the outputs go through one-step delays starting at
  ``u_T = initial_thrust`` (12 N in the template) and ``tau = 0``.  (Because ``R_d(-1) = I``,
  a flight must start where ``R_d(0)`` is close to I -- on the trajectory, level, yaw 0 --
  or the first difference is a huge ``w_d``.)
* ``mode="ideal"`` -- analytic feedforward: ``R_d_dot`` and ``R_d_ddot`` are the time
  derivatives of the construction above along the flight, from the trajectory's derivatives
  (``p_ddot_d``, jerk, snap, ``psi_d_dot``, ``psi_d_ddot``) and the model's acceleration
  ``g e3 - (u_T/m) R e3`` and jerk (``A_dot = -K_p e_v - K_v (a - a_d) + m j_d``, ...);
  no output delay.  Exact for a perfect model; a model error (mass, external force)
  enters the feedforward and biases the equilibrium (see the tests).
* ``mode="reference"`` -- feedforward from the reference alone (``A_dot = m j_d``,
  ``A_ddot = m s_d``): it ignores the rate of ``R_d`` caused by the feedback terms.
  With the template's gains this destabilises the loop (the attitude loop then damps
  the very rotation it should follow) -- kept to show why ``w_d`` matters.

The kernel is written in tuple algebra, to allocate nothing; the same law in plain numpy, to read,
is :func:`multirotor_lib.controllers.geometric_numpy.geometric_numpy` (tests/controllers/test_twins.py checks
them equal on the course's flight).

>>> ctrl = GeometricController.course_template()
>>> ctrl.mass, ctrl.mode
(1.2, 'template')
"""
import numpy as np
from numba import njit

from multirotor_lib import course
from multirotor_lib.checks import gain_matrix, non_negative_number, positive_number  # noqa: F401 (gain_matrix: old path)
from multirotor_lib.physics.dynamics import GRAVITY, inertia_matrix
from multirotor_lib.layout import Layout
from multirotor_lib.physics.planning import REFERENCE_LAYOUT
from multirotor_lib.protocol import controller_kernel
from multirotor_lib.controllers.kernel_math import (add, columns_at, columns_of, cross, dot, mat_vec,
                                                    norm, rows_at, rows_times, scale, sub,
                                                    transpose_times, vec, vec_at, vee_of_skew_part)
from multirotor_lib.compile_notice import announce

announce(__file__)   # numba compiles this module's functions now, or loads them from its cache

MODES = ("template", "ideal", "reference")

#: The kernel's parameters: mode 0 template / 1 ideal / 2 reference; matrices row-major.
#: Declared with the kernel: simulate checks the sizes.
PARAMS_LAYOUT = Layout(("mass", ()), ("gravity", ()), ("mode", ()), ("initial_thrust", ()), ("I_b", (3, 3)),
                       ("K_p", (3, 3)), ("K_v", (3, 3)), ("K_R", (3, 3)), ("K_w", (3, 3)))
PARAMS_SIZE = PARAMS_LAYOUT.size
#: The kernel's memory: the template's delayed command, R_d(k-1) row-major, w_d(k-1).
MEMORY_LAYOUT = Layout(("command", (4,)), ("R_d_prev", (3, 3)), ("w_d_prev", (3,)))
MEMORY_SIZE = MEMORY_LAYOUT.size

#: One log row: attitude and angular-velocity errors, desired attitude and rates, desired
#: force A, the undelayed thrust and torque, and the attitude error function Psi.
LOG_LAYOUT = Layout(("e_R", (3,)), ("e_w", (3,)), ("R_d", (3, 3)), ("w_d", (3,)), ("w_d_dot", (3,)),
                    ("A", (3,)), ("u_T_now", ()), ("tau_now", (3,)), ("Psi", ()))

# offsets of the slots, frozen by numba as constants
_P, _M, _L, _REF = PARAMS_LAYOUT.offsets, MEMORY_LAYOUT.offsets, LOG_LAYOUT.offsets, REFERENCE_LAYOUT.offsets

STATUS_NO_THRUST_DIRECTION = 1
STATUS_NO_HEADING = 2
STATUS_MESSAGES = {
    STATUS_NO_THRUST_DIRECTION: "|A| = 0: the desired force vanishes (free fall asked), z_bd is undefined",
    STATUS_NO_HEADING: "z_bd is parallel to x_c = [cos psi_d, sin psi_d, 0]: the desired heading is undefined",
}
_TINY = 1e-9


@njit(cache=True)
def unit_with_derivatives(n, n_dot, n_ddot):
    """``u = n/|n|`` and its first two time derivatives, from those of ``n``.

    With ``r = |n|``: ``r_dot = u.n_dot``, ``u_dot = (n_dot - r_dot u)/r``,
    ``r_ddot = u_dot.n_dot + u.n_ddot``, ``u_ddot = (n_ddot - r_ddot u - 2 r_dot u_dot)/r``.
    Readable twin: :func:`~multirotor_lib.controllers.geometric_numpy.unit_with_derivatives_numpy`.
    """
    r = norm(n)
    u = scale(1.0 / r, n)
    r_dot = dot(u, n_dot)
    u_dot = scale(1.0 / r, sub(n_dot, scale(r_dot, u)))
    r_ddot = dot(u_dot, n_dot) + dot(u, n_ddot)
    u_ddot = scale(1.0 / r, sub(sub(n_ddot, scale(r_ddot, u)), scale(2.0 * r_dot, u_dot)))
    return u, u_dot, u_ddot


@controller_kernel(params=PARAMS_LAYOUT, memory=MEMORY_LAYOUT, log=LOG_LAYOUT)
def geometric_kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log):
    """One sample of the geometric controller (calling convention of multirotor_lib.sim.simulation).

    Readable twin (numpy): :func:`multirotor_lib.controllers.geometric_numpy.geometric_numpy`.
    """
    m, g = params[_P.mass], params[_P.gravity]
    analytic, reference_only = params[_P.mode] > 0.5, params[_P.mode] > 1.5
    I_b = rows_at(params, _P.I_b)                  # matrices by rows (tuples)
    K_p, K_v = rows_at(params, _P.K_p), rows_at(params, _P.K_v)
    K_R, K_w = rows_at(params, _P.K_R), rows_at(params, _P.K_w)
    p_d, v_d, a_d = vec_at(ref_row, _REF.p_d), vec_at(ref_row, _REF.v_d), vec_at(ref_row, _REF.a_d)
    psi_d, psi_d_dot, psi_d_ddot = ref_row[_REF.psi_d], ref_row[_REF.psi_d_dot], ref_row[_REF.psi_d_ddot]
    w = vec(w)
    g_e3 = (0.0, 0.0, g)

    # outer loop: A = -K_p e_p - K_v e_v - m g e3 + m p_ddot_d;  u_T = -A^T R e3
    e_p, e_v = sub(vec(p), p_d), sub(vec(v), v_d)
    A = sub(scale(m, sub(a_d, g_e3)), add(rows_times(K_p, e_p), rows_times(K_v, e_v)))
    if norm(A) < _TINY:
        return STATUS_NO_THRUST_DIRECTION
    R_cols = columns_of(R)
    z_b = R_cols[2]
    u_T = -dot(A, z_b)

    # desired attitude R_d = [x_bd, y_bd, z_bd]: z_bd = -A/|A|, y_bd = z_bd x x_c / |.|
    x_c = (np.cos(psi_d), np.sin(psi_d), 0.0)
    minus_A = scale(-1.0, A)
    n = cross(minus_A, x_c)
    if norm(n) < _TINY * norm(A):
        return STATUS_NO_HEADING
    if analytic:
        j_d, s_d = vec_at(ref_row, _REF.j_d), vec_at(ref_row, _REF.s_d)
        if reference_only:
            # derivatives of A's feedforward part m (p_ddot_d - g e3) only
            A_dot, A_ddot = scale(m, j_d), scale(m, s_d)
        else:
            # time derivatives of A along the flight: model acceleration a = g e3 - (u_T/m) z_b,
            # jerk -(u_T_dot/m) z_b - (u_T/m) z_b_dot with z_b_dot = R S(w) e3
            a = sub(g_e3, scale(u_T / m, z_b))
            A_dot = sub(scale(m, j_d), add(rows_times(K_p, e_v), rows_times(K_v, sub(a, a_d))))
            z_b_dot = mat_vec(R, cross(w, (0.0, 0.0, 1.0)))
            u_T_dot = -dot(A_dot, z_b) - dot(A, z_b_dot)
            jerk = sub(scale(-u_T_dot / m, z_b), scale(u_T / m, z_b_dot))
            A_ddot = sub(scale(m, s_d), add(rows_times(K_p, sub(a, a_d)), rows_times(K_v, sub(jerk, j_d))))
        z_bd, z_bd_dot, z_bd_ddot = unit_with_derivatives(minus_A, scale(-1.0, A_dot), scale(-1.0, A_ddot))
        heading = (-np.sin(psi_d), np.cos(psi_d), 0.0)
        x_c_dot = scale(psi_d_dot, heading)
        x_c_ddot = sub(scale(psi_d_ddot, heading), scale(psi_d_dot ** 2, x_c))
        n = cross(z_bd, x_c)
        n_dot = add(cross(z_bd_dot, x_c), cross(z_bd, x_c_dot))
        n_ddot = add(add(cross(z_bd_ddot, x_c), scale(2.0, cross(z_bd_dot, x_c_dot))), cross(z_bd, x_c_ddot))
        y_bd, y_bd_dot, y_bd_ddot = unit_with_derivatives(n, n_dot, n_ddot)
        x_bd = cross(y_bd, z_bd)
        x_bd_dot = add(cross(y_bd_dot, z_bd), cross(y_bd, z_bd_dot))
        x_bd_ddot = add(add(cross(y_bd_ddot, z_bd), scale(2.0, cross(y_bd_dot, z_bd_dot))),
                        cross(y_bd, z_bd_ddot))
        R_d = (x_bd, y_bd, z_bd)
        w_d = vee_of_skew_part(transpose_times(R_d, (x_bd_dot, y_bd_dot, z_bd_dot)))   # (R_d^T R_d_dot)^v
        # R_d^T R_d_ddot = S(w_d_dot) + S(w_d)^2, whose skew part is S(w_d_dot)
        w_d_dot = vee_of_skew_part(transpose_times(R_d, (x_bd_ddot, y_bd_ddot, z_bd_ddot)))
    else:
        z_bd = scale(1.0 / norm(A), minus_A)
        y_bd = scale(1.0 / norm(n), n)
        R_d = (cross(y_bd, z_bd), y_bd, z_bd)
        # backward differences through one-step delays (R_d(-1) = I, w_d(-1) = 0)
        R_d_prev = columns_at(memory, _M.R_d_prev)
        R_d_dot = (scale(1.0 / Ts, sub(R_d[0], R_d_prev[0])), scale(1.0 / Ts, sub(R_d[1], R_d_prev[1])),
                   scale(1.0 / Ts, sub(R_d[2], R_d_prev[2])))
        D = transpose_times(R_d, R_d_dot)                  # R_d^T R_d_dot
        w_d = (D[2][1], D[0][2], D[1][0])                  # its vee, as in the template
        w_d_dot = scale(1.0 / Ts, sub(w_d, vec_at(memory, _M.w_d_prev)))
        for i in range(3):
            for j in range(3):
                memory[_M.R_d_prev + 3 * i + j] = R_d[j][i]   # store R_d(k) row-major
            memory[_M.w_d_prev + i] = w_d[i]

    # inner loop: e_R = 1/2 (R_d^T R - R^T R_d)^v, e_w = w - R^T R_d w_d
    RtRd = transpose_times(R_cols, R_d)
    e_R = vee_of_skew_part(transpose_times(R_d, R_cols))
    w_d_body = rows_times(RtRd, w_d)
    e_w = sub(w, w_d_body)
    # tau = -K_R e_R - K_w e_w + S(w) I w - I (S(w) R^T R_d w_d - R^T R_d w_d_dot)
    feedforward = sub(cross(w, w_d_body), rows_times(RtRd, w_d_dot))
    tau = sub(sub(cross(w, rows_times(I_b, w)), add(rows_times(K_R, e_R), rows_times(K_w, e_w))),
              rows_times(I_b, feedforward))

    if analytic:
        out_cmd[0] = u_T
        for i in range(3):
            out_cmd[1 + i] = tau[i]
    else:                                   # one-step delays on u_T and tau
        for i in range(4):
            out_cmd[i] = memory[_M.command + i]
        memory[_M.command] = u_T
        for i in range(3):
            memory[_M.command + 1 + i] = tau[i]

    for i in range(3):
        out_log[_L.e_R + i], out_log[_L.e_w + i] = e_R[i], e_w[i]
        for j in range(3):
            out_log[_L.R_d + 3 * i + j] = R_d[j][i]          # R_d row-major
        out_log[_L.w_d + i], out_log[_L.w_d_dot + i], out_log[_L.A + i] = w_d[i], w_d_dot[i], A[i]
        out_log[_L.tau_now + i] = tau[i]
    out_log[_L.u_T_now] = u_T
    out_log[_L.Psi] = 0.5 * (3.0 - RtRd[0][0] - RtRd[1][1] - RtRd[2][2])   # Psi = 1/2 tr(I - R_d^T R)
    return 0


class GeometricController:
    """Geometric controller of the course (see the module docstring).

    Parameters (keyword-only): ``mass`` [kg] and ``inertia`` [kg m^2] of the controller's
    model; gains ``K_p`` [N/m], ``K_v`` [N s/m], ``K_R`` [N m], ``K_w`` [N m s] (scalar, 3
    diagonal entries or 3x3); ``mode`` "template", "ideal" or "reference"; ``initial_thrust`` [N]
    of the template's delay (unused otherwise); ``gravity`` [m/s^2].
    """
    kernel = geometric_kernel
    log_layout = LOG_LAYOUT
    status_messages = STATUS_MESSAGES

    def __init__(self, *, mass, inertia, K_p, K_v, K_R, K_w, mode="template",
                 initial_thrust=course.GEOMETRIC_TEMPLATE.initial_thrust,
                 gravity=GRAVITY):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        mass = positive_number(mass, "mass", "kg")
        initial_thrust = non_negative_number(initial_thrust, "initial_thrust", "N")
        self.mass, self.inertia, self.mode = mass, inertia_matrix(inertia), mode
        self.gravity, self.initial_thrust = positive_number(gravity, "gravity", "m/s^2"), initial_thrust
        self.K_p, self.K_v = gain_matrix(K_p, "K_p"), gain_matrix(K_v, "K_v")
        self.K_R, self.K_w = gain_matrix(K_R, "K_R"), gain_matrix(K_w, "K_w")
        self.name = f"geometric ({mode})"
        self.params = PARAMS_LAYOUT.pack(
            mass=mass, gravity=self.gravity, mode=float(MODES.index(mode)), initial_thrust=initial_thrust,
            I_b=self.inertia, K_p=self.K_p, K_v=self.K_v, K_R=self.K_R, K_w=self.K_w)

    def initial_memory(self):
        """Template delays: command ``[initial_thrust, 0, 0, 0]``, ``R_d(-1) = I``, ``w_d(-1) = 0``."""
        return MEMORY_LAYOUT.pack(command=[self.initial_thrust, 0.0, 0.0, 0.0], R_d_prev=np.eye(3),
                                  w_d_prev=np.zeros(3))

    @classmethod
    def course_template(cls, *, mode="template", mass=course.TEMPLATE_QUADROTOR.mass,
                        inertia=course.TEMPLATE_QUADROTOR.inertia, K_p=course.SEED_GAINS.K_p,
                        K_v=course.SEED_GAINS.K_v, K_R=course.SEED_GAINS.K_R, K_w=course.SEED_GAINS.K_w,
                        initial_thrust=course.GEOMETRIC_TEMPLATE.initial_thrust):
        """Exercise 5's vehicle (1.2 kg, I_b = diag(1.2416, 1.2416, 2.4832)) and the seed's gains
        (:data:`multirotor_lib.course.GEOMETRIC_TEMPLATE`)."""
        return cls(mass=mass, inertia=inertia, K_p=K_p, K_v=K_v, K_R=K_R, K_w=K_w, mode=mode,
                   initial_thrust=initial_thrust)

    @classmethod
    def tuned(cls, *, mass, inertia, omega_p=3.0, zeta_p=1.0, omega_a=15.0, zeta_a=1.0, **options):
        """Gains for chosen closed loops, as :meth:`HierarchicalController.tuned`: linearised at hover,
        ``m e_p_ddot + K_v e_p_dot + K_p e_p = 0`` and ``I_b e_R_ddot + K_w e_R_dot + K_R e_R = 0`` have the
        characteristic polynomials ``s^2 + 2 zeta omega s + omega^2`` per axis, i.e.
        ``K_p = m omega_p^2``, ``K_v = 2 m zeta_p omega_p``, ``K_R = I_b omega_a^2``,
        ``K_w = 2 I_b zeta_a omega_a`` [rad/s]; other options as in the class (default mode "ideal",
        whose feedforward makes the linearisation exact on the reference)."""
        from multirotor_lib.controllers.rpy_cascade import second_order_gains
        mass, I_b = positive_number(mass, "mass", "kg"), inertia_matrix(inertia)
        stiffness_p, damping_p = second_order_gains(omega_p, zeta_p, "position loop")
        stiffness_a, damping_a = second_order_gains(omega_a, zeta_a, "attitude loop")
        options.setdefault("mode", "ideal")
        options.setdefault("initial_thrust", mass * options.get("gravity", GRAVITY))
        return cls(mass=mass, inertia=I_b, K_p=mass * stiffness_p, K_v=mass * damping_p, K_R=I_b * stiffness_a,
                   K_w=I_b * damping_a, **options)

    @classmethod
    def lee_2010(cls, *, mode="ideal"):
        """Lee, Leok, McClamroch (CDC 2010) example: m = 4.34 kg, J = diag(0.0820, 0.0845, 0.1377),
        k_x = 16 m, k_v = 5.6 m, k_R = 8.81, k_w = 2.54 (:data:`multirotor_lib.course.LEE_2010_VEHICLE`);
        template delay thrust = hover thrust."""
        vehicle = course.LEE_2010_VEHICLE
        return cls(mass=vehicle.mass, inertia=vehicle.inertia, K_p=course.LEE_2010_K_X, K_v=course.LEE_2010_K_V,
                   K_R=course.LEE_2010_K_R, K_w=course.LEE_2010_K_OMEGA, mode=mode,
                   initial_thrust=vehicle.mass * GRAVITY)

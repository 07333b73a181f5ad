"""The Voliro allocation and the full-pose feedback-linearising controller of the 2024/25 exercise 5.

Allocation (Kamel et al., "The Voliro omniorientational hexacopter", IEEE RAM 2018). Each
rotor's force is split, in its own arm frame, into a vertical and a lateral component [N]

    F_v,i = c_f u_w,i cos(alpha_i),    F_l,i = c_f u_w,i sin(alpha_i)

(``u_w,i = w_i^2`` [rad^2/s^2], ``c_f`` [N s^2]). Every entry of ``G(alpha)`` is
``A cos(alpha_i) + B sin(alpha_i)`` (:mod:`tilting`), so the body wrench is LINEAR in the 2n
components through a constant 6 x 2n matrix (:func:`component_matrix`):

    [f_b; tau_b] = A [F_v; F_l],     A = [G(0), G(pi/2)] / c_f

Solving with the pseudo-inverse, ``[F_v; F_l] = A^+ [f_b; tau_b]``, then

    u_w,i = sqrt(F_v,i^2 + F_l,i^2) / c_f,     alpha_i = atan2(F_l,i, F_v,i)

gives back the rotor commands. ``A`` has rank 6 (full actuation) and a 2-D null space for the
quadrotor: the pseudo-inverse picks the MINIMUM-NORM components, the ones with no part in the
null space, i.e. the least ``sum_i |F_i|^2 = c_f^2 sum_i u_w,i^2`` (:func:`component_null_space`).

Controller (full-pose feedback linearisation, :func:`body_wrench_command`): desired accelerations
by PD + feedforward, mapped through ``diag(m I, I_b)`` with gravity and the gyroscopic term:

    a_c     = a_d - K_p e_p - K_v e_v                                     (world, m/s^2)
    w_dot_c = R^T R_d w_d_dot - S(w) R^T R_d w_d - K_R e_R - K_w e_w      (body, rad/s^2)
    f_b     = m R^T (a_c - g e3),      tau_b = I_b w_dot_c + S(w) I_b w

with the plant ``m p_ddot = m g e3 + R f_b``, ``I_b w_dot = -S(w) I_b w + tau_b`` (COURSE.md) and
the template's errors ``e_p = p - p_d``, ``e_v = v - v_d``, ``e_R = 1/2 (R_d^T R - R^T R_d)^v``,
``e_w = w - R^T R_d w_d``; the closed loop is then ``e_p_ddot = -K_p e_p - K_v e_v`` and, to first
order in the attitude error, ``e_R_ddot = -K_R e_R - K_w e_w``.

Model mismatch (the template's ``G(alpha)`` against the consistent one, :mod:`tilting`): both
allocations make yaw mostly by a common swirl of the lateral forces (``l`` is 34 times
``c_m / c_f``), and in the template's map rotors 2 and 4 swirl-yaw the other way. So an allocation
computed with one map and flown on the other plant keeps only 0.09 % of a commanded yaw torque,
and leaks ``2 c_m / c_f = 0.026`` N m of roll per newton of body-x force. Each plant must be flown
with the allocation of its own map.

>>> from multirotor_lib.physics.tilting import TEMPLATE_VEHICLE as V
>>> sol = allocate([0, 0, -V.mass * V.g, 0, 0, 0], V)           # level hover
>>> sol.feasible, bool(np.allclose(sol.u_w, V.hover_squared_speed)), bool(np.allclose(sol.alpha, 0))
(True, True, True)
"""
import warnings
from dataclasses import dataclass

import numpy as np
import sympy as sp

from multirotor_lib.checks import positive_number, real_array
from multirotor_lib.physics.rotations import hat, vee, check_rotation
from multirotor_lib.physics.tilting import (MODELS, TEMPLATE_VEHICLE, WRENCH_ROWS, body_wrench,
                                            check_template_layout, check_vehicle, plant_wrench_map,
                                            template_wrench_map_symbolic, wrench_map_symbolic)


def _wrench(value, name="wrench"):
    w = real_array(value, name, unit="N, N m")
    if w.shape != (6,) or not np.all(np.isfinite(w)):
        raise ValueError(f"{name} must be a finite 6-vector [f_b; tau_b] [N, N m], got shape {w.shape}: {w}")
    return w


# ---------------------------------------------------------------------------------------------
# the constant component map

def component_matrix(vehicle=TEMPLATE_VEHICLE, *, model="consistent"):
    """The constant 6 x 2n ``A`` with ``[f_b; tau_b] = A [F_v; F_l]`` (components in N; columns F_v,1..n, F_l,1..n).

    ``A = [G(0), G(pi/2)] / c_f``: column ``i`` is rotor i's wrench per newton of vertical force,
    column ``n + i`` per newton of lateral force (along ``t_i``). ``model="template"`` gives the
    template's matrix (its lateral columns 2 and 4 carry the reversed torques).

    >>> A = component_matrix()
    >>> A.shape, int(np.linalg.matrix_rank(A))
    ((6, 8), 6)
    """
    vehicle = check_vehicle(vehicle)
    n = vehicle.n_rotors
    return np.hstack([plant_wrench_map(np.zeros(n), vehicle, model=model),
                      plant_wrench_map(np.full(n, np.pi / 2), vehicle, model=model)]) / vehicle.c_f + 0.0


def component_null_space(vehicle=TEMPLATE_VEHICLE, *, model="consistent"):
    """Orthonormal basis (2n, 2n - rank) of the component changes that change no wrench.

    For the consistent quadrotor (rank 6) it is 2-D, spanned by

    * ``F_l = (1, -1, 1, -1)``, ``F_v = 0``: the pairs lean in opposite senses, a swirl whose forces
      and yaw moments cancel;
    * ``F_v = (1, -1, 1, -1)`` with ``F_l = (c_m / (c_f l)) (1, 1, 1, 1)``: the drag yaw of a
      vertical differential traded for the arm yaw of a common lateral swirl.

    The pseudo-inverse's solution is orthogonal to both (minimum norm).

    >>> from multirotor_lib.physics.tilting import TEMPLATE_VEHICLE as V
    >>> N = component_null_space()
    >>> N.shape, bool(np.allclose(component_matrix() @ N, 0))
    ((8, 2), True)
    >>> k = V.c_m / (V.c_f * V.arm_length)
    >>> named = np.array([[0, 0, 0, 0, 1, -1, 1, -1], [1, -1, 1, -1, k, k, k, k]]).T
    >>> bool(np.allclose(N @ (N.T @ named), named))     # the two named directions span it
    True
    """
    A = component_matrix(vehicle, model=model)
    U, sv, Vt = np.linalg.svd(A)
    rank = int(np.sum(sv > 1e-9 * sv[0]))
    return Vt[rank:].T.copy()


def component_matrix_symbolic(vehicle=TEMPLATE_VEHICLE, *, model="consistent"):
    """The component map ``A`` (6 x 2n) as sympy, from the symbolic ``G(alpha)`` of ``model``.

    ``A = [G(0), G(pi/2)] / c_f`` read off the derivation (:func:`tilting.wrench_map_symbolic`, or the
    template's matrix): the coefficients of ``cos(alpha_i)`` and ``sin(alpha_i)`` in column ``i``.

    >>> component_matrix_symbolic()[:, [0, 4]].T      # rotor 1: per newton of F_v, per newton of F_l
    Matrix([
    [0, 0, -1, 0,       l, -c_m/c_f],
    [0, 1,  0, 0, c_m/c_f,        l]])
    """
    vehicle = check_vehicle(vehicle)
    d = wrench_map_symbolic(vehicle)
    if model == "consistent":
        G = d.G
    elif model == "template":
        check_template_layout(vehicle)
        G = template_wrench_map_symbolic()
    else:
        raise ValueError(f"model must be one of {MODELS}, got {model!r}")
    vertical = G.subs({a: 0 for a in d.alpha})
    lateral = G.subs({a: sp.pi / 2 for a in d.alpha})
    return (vertical.row_join(lateral) / d.c_f).applyfunc(sp.expand)


def allocate_into(u_w, alpha, wrench, A_pinv, c_f):
    """Loop form of :func:`allocate` without the limit checks, for a compiled controller.

    ``A_pinv`` (2n, 6) is ``np.linalg.pinv(component_matrix(...))``, computed once; writes the squared
    speeds ``u_w`` (n,) [rad^2/s^2] and tilts ``alpha`` (n,) [rad]. Only float arithmetic and
    ``np.sqrt``/``np.arctan2``: ``numba.njit(allocate_into)`` compiles it unchanged.

    >>> from multirotor_lib.physics.tilting import TEMPLATE_VEHICLE as V
    >>> u, a = np.empty(4), np.empty(4)
    >>> allocate_into(u, a, np.array([0, 2.0, -V.mass * V.g, 0, 0, 0]), np.linalg.pinv(component_matrix(V)), V.c_f)
    >>> np.degrees(a).round(2) + 0.0
    array([ 17.31,   0.  , -17.02,   0.  ])
    """
    n = u_w.shape[0]
    for i in range(n):
        F_v = 0.0
        F_l = 0.0
        for k in range(6):
            F_v += A_pinv[i, k] * wrench[k]
            F_l += A_pinv[n + i, k] * wrench[k]
        u_w[i] = np.sqrt(F_v * F_v + F_l * F_l) / c_f
        alpha[i] = np.arctan2(F_l, F_v)


# ---------------------------------------------------------------------------------------------
# allocation

@dataclass(frozen=True, eq=False)
class VoliroAllocation:
    """Result of :func:`allocate`. Nothing is clipped: limits broken are listed, ``feasible`` is False."""
    wrench: np.ndarray       #: (6,) requested [f_b; tau_b] [N, N m]
    F_v: np.ndarray          #: (n,) vertical components [N]
    F_l: np.ndarray          #: (n,) lateral components [N]
    u_w: np.ndarray          #: (n,) squared rotor speeds [rad^2/s^2]
    speeds: np.ndarray       #: (n,) rotor speeds w = sqrt(u_w) [rad/s]
    alpha: np.ndarray        #: (n,) tilts [rad], in (-pi, pi]
    achieved: np.ndarray     #: (6,) G(alpha) u_w of the plant model
    residual: np.ndarray     #: achieved - wrench
    reachable: bool          #: the wrench lies in A's column space (always, at rank 6)
    feasible: bool           #: reachable and within every limit
    violations: tuple        #: one message per broken limit, naming rotor and limit
    message: str

    @property
    def components(self):
        """``[F_v; F_l]`` (2n,) [N]."""
        return np.concatenate([self.F_v, self.F_l])


def _limit(value, name, unit):
    if value is None:
        return None
    try:
        return positive_number(value, name, unit)
    except (TypeError, ValueError) as error:   # the same class, and the message says None is allowed too
        raise type(error)(f"{name} must be None (no limit) or a positive finite number [{unit}], "
                          f"got {value!r}") from None


def _tilt_limit(alpha_max):
    """``alpha_max`` [rad] checked; a limit above pi/2 limits nothing a rotor reaches in hover-like
    flight and is most likely degrees given as radians: warned."""
    alpha_max = _limit(alpha_max, "alpha_max", "rad")
    if alpha_max is not None and alpha_max > np.pi / 2:
        warnings.warn(f"alpha_max = {alpha_max:g} rad is {np.degrees(alpha_max):.0f} deg, above pi/2 (90 deg): "
                      f"alpha_max is in radians (np.radians({alpha_max:g}) = {np.radians(alpha_max):.4g} rad, "
                      f"if degrees were meant); None means no limit", stacklevel=3)
    return alpha_max


def allocate(wrench, vehicle=TEMPLATE_VEHICLE, *, model="consistent", w_max=None, w_min=None, alpha_max=None,
             strict=False):
    """The Voliro allocation: rotor squared speeds and tilts producing the body ``wrench``.

    ``wrench`` = ``[f_b; tau_b]`` (6,) [N, N m]. ``[F_v; F_l] = A^+ wrench`` (:func:`component_matrix`
    of ``model``), then ``u_w = |F_i| / c_f`` [rad^2/s^2] and ``alpha = atan2(F_l, F_v)`` [rad].
    Limits (None: none): rotor speed ``w_min <= sqrt(u_w) <= w_max`` [rad/s] and tilt
    ``|alpha| <= alpha_max`` [rad]. A broken limit is reported (``feasible=False``, a message per
    rotor and limit), never clipped; ``strict=True`` raises ``ValueError`` with that message.

    >>> from multirotor_lib.physics.tilting import TEMPLATE_VEHICLE as V
    >>> sol = allocate([0, 2.0, -V.mass * V.g, 0, 0, 0], V, alpha_max=np.radians(10))   # 2 N to the right
    >>> sol.feasible, np.degrees(sol.alpha).round(2) + 0.0     # rotors 1, 3 (x arm) lean, 2, 4 stay
    (False, array([ 17.31,   0.  , -17.02,   0.  ]))
    >>> for line in sol.violations: print(line)
    rotor 1: alpha = +17.31 deg beyond the tilt limit +-10 deg
    rotor 3: alpha = -17.02 deg beyond the tilt limit +-10 deg

    Rotors 1 and 3 each give 1 N sideways; their drag torques (``c_m / c_f`` per newton, about
    ``+y`` for both) are balanced by a vertical differential ``F_v,1 - F_v,3 = -2 c_m / (c_f l)``,
    hence the slightly different tilts.
    """
    vehicle = check_vehicle(vehicle)
    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS}, got {model!r}")
    b = _wrench(wrench)
    w_max, w_min = _limit(w_max, "w_max", "rad/s"), _limit(w_min, "w_min", "rad/s")
    alpha_max = _tilt_limit(alpha_max)
    if w_max is not None and w_min is not None and w_min >= w_max:
        raise ValueError(f"w_min must be below w_max, got w_min={w_min} and w_max={w_max} [rad/s]")
    n = vehicle.n_rotors
    A = component_matrix(vehicle, model=model)
    x = np.linalg.pinv(A) @ b
    F_v, F_l = x[:n] + 0.0, x[n:] + 0.0
    with np.errstate(over="ignore", invalid="ignore"):     # an overflow is refused just below
        u_w = np.hypot(F_v, F_l) / vehicle.c_f
    if not np.all(np.isfinite(u_w)):
        raise ValueError(f"wrench {b.tolist()} [N, N m] is too large to allocate: the rotor forces it needs "
                         f"overflow float64 (|F_i| / c_f = inf); wrench must be a finite 6-vector of a size "
                         f"rotors can give")
    alpha = np.arctan2(F_l, F_v) + 0.0
    achieved = body_wrench(u_w, alpha, vehicle, model=model)
    residual = achieved - b
    scale = max(np.linalg.norm(b), np.linalg.norm(A, 2) * np.linalg.norm(x), 1e-12)
    reachable = bool(np.linalg.norm(A @ x - b) <= 1e-9 * scale)
    speeds = np.sqrt(u_w)
    violations = []
    for i in range(n):
        if w_max is not None and speeds[i] > w_max:
            violations.append(f"rotor {i + 1}: w = {speeds[i]:.1f} rad/s above w_max = {w_max:g} rad/s")
        if w_min is not None and speeds[i] < w_min:
            violations.append(f"rotor {i + 1}: w = {speeds[i]:.1f} rad/s below w_min = {w_min:g} rad/s")
        if alpha_max is not None and abs(alpha[i]) > alpha_max:
            violations.append(f"rotor {i + 1}: alpha = {np.degrees(alpha[i]):+.2f} deg beyond the tilt limit "
                              f"+-{np.degrees(alpha_max):g} deg")
    parts = []
    if not reachable:
        off = ", ".join(f"{name} off by {r:+.3g}" for name, r in zip(WRENCH_ROWS, A @ x - b) if abs(r) > 1e-9 * scale)
        parts.append(f"wrench not in the reachable space (closest: {off})")
    if violations:
        parts.append("; ".join(violations))
    feasible = reachable and not violations
    message = "ok" if feasible else "infeasible: " + "; ".join(parts)
    if strict and not feasible:
        raise ValueError(message)
    return VoliroAllocation(wrench=b, F_v=F_v, F_l=F_l, u_w=u_w, speeds=speeds, alpha=alpha, achieved=achieved,
                            residual=residual, reachable=reachable, feasible=feasible,
                            violations=tuple(violations), message=message)


# ---------------------------------------------------------------------------------------------
# full-pose feedback linearisation

@dataclass(frozen=True)
class VoliroGains:
    """Diagonal gains of the full-pose controller, in ACCELERATION units (they act before ``diag(m I, I_b)``).

    ``K_p`` [1/s^2], ``K_v`` [1/s] on the position; ``K_R`` [1/s^2], ``K_w`` [1/s] on the attitude.
    The defaults (critically damped, 4 rad/s in position and 10 rad/s in attitude) are
    illustrative, not the template's.
    """
    K_p: tuple = (16.0, 16.0, 16.0)
    K_v: tuple = (8.0, 8.0, 8.0)
    K_R: tuple = (100.0, 100.0, 100.0)
    K_w: tuple = (20.0, 20.0, 20.0)

    def __post_init__(self):
        for name in ("K_p", "K_v", "K_R", "K_w"):
            value = real_array(getattr(self, name), name)
            if value.shape == ():
                value = np.full(3, float(value))
            if value.shape != (3,) or not np.all(np.isfinite(value)) or np.any(value < 0):
                raise ValueError(f"{name} must be 3 non-negative finite diagonal gains (or one number), "
                                 f"got {getattr(self, name)!r}")
            object.__setattr__(self, name, tuple(float(v) for v in value))


@dataclass(frozen=True)
class PoseErrors:
    """The template's errors: ``e_p`` [m], ``e_v`` [m/s] (world), ``e_R`` [1], ``e_w`` [rad/s] (body)."""
    e_p: np.ndarray
    e_v: np.ndarray
    e_R: np.ndarray
    e_w: np.ndarray


def pose_errors(p, v, R, w, p_d, v_d, R_d, w_d):
    """``e_p = p - p_d``, ``e_v = v - v_d``, ``e_R = 1/2 (R_d^T R - R^T R_d)^v``, ``e_w = w - R^T R_d w_d``.

    >>> from multirotor_lib.physics.rotations import Rx
    >>> z = np.zeros(3)
    >>> e = pose_errors(z, z, Rx(0.1), z, z, z, np.eye(3), z)
    >>> e.e_R.round(4)                # sin(0.1) about x
    array([0.0998, 0.    , 0.    ])
    """
    R, R_d = check_rotation(R, "R"), check_rotation(R_d, "R_d")
    p, v, w, p_d, v_d, w_d = (real_array(x, name, (3,), finite=True) for x, name in zip((p, v, w, p_d, v_d, w_d),
                                                                        ("p", "v", "w", "p_d", "v_d", "w_d")))
    e_R = 0.5 * vee(R_d.T @ R - R.T @ R_d)
    return PoseErrors(e_p=p - p_d, e_v=v - v_d, e_R=e_R, e_w=w - R.T @ R_d @ w_d)


def desired_accelerations(errors, R, w, a_d, R_d, w_d, w_d_dot, gains=VoliroGains()):
    """PD + feedforward: ``a_c = a_d - K_p e_p - K_v e_v`` [m/s^2] (world) and
    ``w_dot_c = R^T R_d w_d_dot - S(w) R^T R_d w_d - K_R e_R - K_w e_w`` [rad/s^2] (body).

    The feedforward is the derivative of ``R^T R_d w_d`` along the motion, so ``e_w_dot = w_dot - that``.
    """
    R, R_d = real_array(R, "R", (3, 3)), real_array(R_d, "R_d", (3, 3))
    w, a_d, w_d, w_d_dot = (real_array(x, name, (3,), finite=True) for x, name in zip((w, a_d, w_d, w_d_dot),
                                                                       ("w", "a_d", "w_d", "w_d_dot")))
    K_p, K_v, K_R, K_w = (np.asarray(k) for k in (gains.K_p, gains.K_v, gains.K_R, gains.K_w))
    a_c = a_d - K_p * errors.e_p - K_v * errors.e_v
    relative = R.T @ R_d
    w_dot_c = relative @ w_d_dot - hat(w) @ (relative @ w_d) - K_R * errors.e_R - K_w * errors.e_w
    return a_c, w_dot_c


def body_wrench_command(a_c, w_dot_c, R, w, vehicle=TEMPLATE_VEHICLE):
    """``[f_b; tau_b] = [m R^T (a_c - g e3); I_b w_dot_c + S(w) I_b w]`` [N, N m]: the plant inverted.

    >>> from multirotor_lib.physics.tilting import TEMPLATE_VEHICLE as V
    >>> body_wrench_command(np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3), V).round(4)   # hover: -m g along z_b
    array([  0.    ,   0.    , -12.9492,   0.    ,   0.    ,   0.    ])
    """
    vehicle = check_vehicle(vehicle)
    R, w = real_array(R, "R", (3, 3)), real_array(w, "w", (3,))
    I_b = vehicle.I_b
    f_b = vehicle.mass * R.T @ (real_array(a_c, "a_c", (3,)) - vehicle.g * np.array([0.0, 0.0, 1.0]))
    tau_b = I_b @ real_array(w_dot_c, "w_dot_c", (3,)) + np.cross(w, I_b @ w)
    return np.concatenate([f_b, tau_b]) + 0.0


@dataclass(frozen=True, eq=False)
class VoliroCommand:
    """What the template's controller block returns, plus the wrench asked for and its allocation."""
    u_w: np.ndarray          #: (n,) squared rotor speeds [rad^2/s^2]
    alpha: np.ndarray        #: (n,) tilts [rad]
    errors: PoseErrors
    wrench: np.ndarray       #: (6,) commanded [f_b; tau_b]
    allocation: VoliroAllocation


def voliro_control(p, v, R, w, p_d, v_d, a_d, R_d, w_d, w_d_dot, vehicle=TEMPLATE_VEHICLE, *,
                   gains=VoliroGains(), model="consistent", w_max=None, w_min=None, alpha_max=None):
    """The template's controller block, one sample: errors -> desired accelerations -> wrench -> allocation.

    Inputs as the block gets them (world ``p, v, p_d, v_d, a_d``; ``R, R_d``; body ``w, w_d, w_d_dot``);
    ``model`` is the ``G(alpha)`` the allocation assumes. An infeasible allocation is returned as
    computed (``command.allocation.feasible`` is False), never clipped.

    >>> from multirotor_lib.physics.tilting import TEMPLATE_VEHICLE as V
    >>> z = np.zeros(3)
    >>> cmd = voliro_control(z, z, np.eye(3), z, z, z, z, np.eye(3), z, z, V)
    >>> bool(np.allclose(cmd.u_w, V.hover_squared_speed)), bool(np.allclose(cmd.alpha, 0))
    (True, True)

    The template's last 10 s, hovering at roll = pitch = 45 deg, yaw = 180 deg:

    >>> from multirotor_lib.physics.attitude_planning import TEMPLATE_FINAL_ATTITUDE as R_f
    >>> p = np.array([1.0, 1.0, -4.0])
    >>> cmd = voliro_control(p, z, R_f, z, p, z, z, R_f, z, z, V)
    >>> np.degrees(cmd.alpha).round(1), np.sqrt(cmd.u_w).round(0)        # tilts [deg], speeds [rad/s]
    (array([-62.1, -72. ,  64.8,  69.1]), array([470., 539., 465., 544.]))
    >>> (R_f @ cmd.allocation.achieved[:3]).round(4) + 0.0                 # total thrust: vertical, = m g
    array([  0.    ,   0.    , -12.9492])
    """
    errors = pose_errors(p, v, R, w, p_d, v_d, R_d, w_d)
    a_c, w_dot_c = desired_accelerations(errors, R, w, a_d, R_d, w_d, w_d_dot, gains)
    wrench = body_wrench_command(a_c, w_dot_c, R, w, vehicle)
    sol = allocate(wrench, vehicle, model=model, w_max=w_max, w_min=w_min, alpha_max=alpha_max)
    return VoliroCommand(u_w=sol.u_w, alpha=sol.alpha, errors=errors, wrench=wrench, allocation=sol)

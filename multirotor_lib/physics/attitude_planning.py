"""Full-pose rest-to-rest planning: the attitude about a fixed axis, and the 2024/25 template's plan.

The 2024/25 template (COURSE.md, "The 2024/25 edition") moves the position from
(0, 0, -1) to (1, 1, -4) m and the attitude from ``R_0 = I`` to
``R_f = Rz(pi) Ry(pi/4) Rx(pi/4)`` (roll = pitch = 45 deg, yaw = 180 deg), both on the same
7th-order rest-to-rest law ``s(tau)`` of :mod:`planning` over 20 s, then holds for 10 s.
The attitude turns about the FIXED axis ``k`` of ``R_0^T R_f = Rot(k, theta_f)`` (axis-angle):

    theta(t) = theta_f s(t),    R_d(t) = R_0 Rot(k, theta(t))
    w_d      = R_d^T R_0 k theta_dot,    w_d_dot = R_d^T R_0 k theta_ddot      (body frame, rad/s, rad/s^2)

Both equal ``k theta_dot`` and ``k theta_ddot``: ``Rot(k, theta)`` leaves its own axis fixed.

>>> plan = tilted_hover_trajectory()
>>> ref = plan.sample(np.array([0.0, 10.0, 20.0, 30.0]))
>>> ref.p[-1], np.degrees(ref.rpy[-1]).round(6) + 0.0
(array([ 1.,  1., -4.]), array([ 45.,  45., 180.]))
>>> round(float(np.degrees(plan.attitude.angle)), 3)     # the rotation angle of R_0^T R_f [deg]
163.158
"""
from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.spatial.transform import Rotation

from multirotor_lib.layout import Layout
from multirotor_lib.physics.planning import RestToRest, polynomial_time_law
from multirotor_lib.physics.rotations import Rx, Ry, Rz, check_rotation, hat
from multirotor_lib.checks import real_array

#: The row of :meth:`PoseReference.table` a full-pose controller kernel reads at each sample
#: (``R_d`` row-major: ``R_d[0, 0], R_d[0, 1], ..., R_d[2, 2]``).
POSE_REFERENCE_LAYOUT = Layout(("p_d", (3,)), ("v_d", (3,)), ("a_d", (3,)), ("R_d", (3, 3)), ("w_d", (3,)),
                               ("w_d_dot", (3,)))
#: Columns of :meth:`PoseReference.table`, by name.
POSE_REFERENCE_COLUMNS = POSE_REFERENCE_LAYOUT.columns
#: Width of one pose reference row.
POSE_REFERENCE_WIDTH = POSE_REFERENCE_LAYOUT.size
#: Below this angle [rad] ``R_0^T R_f`` counts as the identity (no attitude motion, axis undefined).
IDENTITY_ANGLE = 1e-12


def axis_angle(R):
    """Unit axis ``k`` and angle ``theta`` in [0, pi] [rad] with ``R = Rot(k, theta)``.

    The axis of the identity is undefined: ``k = e1`` is returned with ``theta = 0``. At
    ``theta = pi`` the axis is defined only up to its sign (scipy's choice is kept).

    >>> k, theta = axis_angle(Rz(0.5))
    >>> k, round(theta, 6)
    (array([0., 0., 1.]), 0.5)
    """
    R = check_rotation(R, "R")
    rotvec = Rotation.from_matrix(R).as_rotvec()
    theta = float(np.linalg.norm(rotvec))
    if theta < IDENTITY_ANGLE:
        return np.array([1.0, 0.0, 0.0]), 0.0
    return rotvec / theta + 0.0, theta


def rotation_about(axis, angle):
    """``Rot(k, theta) = I + sin(theta) S(k) + (1 - cos(theta)) S(k)^2`` (Rodrigues); ``angle`` (N,) gives (N, 3, 3)."""
    k = real_array(axis, "axis")
    if k.shape != (3,) or not np.isclose(np.linalg.norm(k), 1.0):
        raise ValueError(f"axis must be a unit 3-vector, got {axis!r}")
    theta = real_array(angle, "angle")
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    s, c = np.sin(theta)[..., None, None], np.cos(theta)[..., None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


@dataclass(frozen=True)
class AttitudeReference:
    """A fixed-axis attitude reference on a time grid: ``R`` (N, 3, 3), body ``omega`` [rad/s] and
    ``omega_dot`` [rad/s^2] (N, 3), the angle ``theta`` [rad] and its rates (N,)."""
    t: np.ndarray
    R: np.ndarray
    omega: np.ndarray
    omega_dot: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    theta_ddot: np.ndarray


def _rotation_tuple(R, name):
    R = check_rotation(R, name, tol=1e-9)
    return tuple(tuple(float(x) for x in row) for row in R)


@dataclass(frozen=True)
class FixedAxisAttitude:
    """Plan of a rest-to-rest rotation ``R_start -> R_end`` about the fixed axis of ``R_start^T R_end``.

    The angle follows :func:`planning.polynomial_time_law` of ``order`` over ``duration`` [s] from
    ``t_start`` [s]; ``R_end`` is held afterwards. The rotations are stored as tuples (hashable).
    """
    R_start: tuple
    R_end: tuple
    duration: float
    order: int = 7
    t_start: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "R_start", _rotation_tuple(self.R_start, "R_start"))
        object.__setattr__(self, "R_end", _rotation_tuple(self.R_end, "R_end"))
        RestToRest((0, 0, 0), (0, 0, 0), self.duration, self.order, t_start=self.t_start)   # same checks
        object.__setattr__(self, "duration", float(self.duration))
        object.__setattr__(self, "t_start", float(self.t_start))

    @cached_property
    def _axis_angle(self):
        return axis_angle(np.array(self.R_start).T @ np.array(self.R_end))

    @property
    def axis(self):
        """The unit axis ``k`` of ``R_start^T R_end`` (in the ``R_start`` frame, = body frame along the motion)."""
        return self._axis_angle[0]

    @property
    def angle(self):
        """The angle ``theta_f`` [rad] of ``R_start^T R_end``, in [0, pi]."""
        return self._axis_angle[1]

    def sample(self, t):
        """The :class:`AttitudeReference` at times ``t`` (1-D array) [s]."""
        t = real_array(t, "t")
        law = polynomial_time_law(t, duration=self.duration, order=self.order, t_start=self.t_start)
        k, theta_f = self.axis, self.angle
        theta, theta_dot, theta_ddot = theta_f * law[:, 0], theta_f * law[:, 1], theta_f * law[:, 2]
        R_0 = np.array(self.R_start)
        K = hat(k)
        # R_d = R_0 Rot(k, theta) = R_0 + sin(theta) R_0 S(k) + (1 - cos(theta)) R_0 S(k)^2 (Rodrigues):
        # two constant matrices scaled per sample, no product per sample
        R = (R_0 + np.sin(theta)[:, None, None] * (R_0 @ K)
             + (1.0 - np.cos(theta))[:, None, None] * (R_0 @ K @ K))
        # body rates: R_d^T dR_d/dt = theta_dot S(k), since Rot(k, theta) commutes with S(k), so the
        # axis is fixed in the body too: omega_d = theta_dot k, omega_d_dot = theta_ddot k
        return AttitudeReference(t=t, R=R, omega=np.outer(theta_dot, k), omega_dot=np.outer(theta_ddot, k),
                                 theta=theta, theta_dot=theta_dot, theta_ddot=theta_ddot)


@dataclass(frozen=True)
class PoseReference:
    """Position (world, NED) and attitude references on one time grid, SI units.

    ``p`` [m], ``v`` [m/s], ``a`` [m/s^2] (N, 3); ``R`` (N, 3, 3); body ``omega`` [rad/s],
    ``omega_dot`` [rad/s^2] (N, 3).
    """
    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    R: np.ndarray
    omega: np.ndarray
    omega_dot: np.ndarray

    @property
    def rpy(self):
        """Roll-pitch-yaw ``[phi, theta, psi]`` [rad] of ``R`` (N, 3), for plots (``R = Rz Ry Rx``).

        At the RPY singularity (pitch +-90 deg) roll is set to 0, as scipy does; use ``R`` there.
        """
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)     # scipy's gimbal-lock warning
            psi, theta, phi = Rotation.from_matrix(self.R).as_euler("ZYX").T
        return np.column_stack([phi, theta, psi])

    def table(self):
        """(N, 24) rows ``[p_d, v_d, a_d, R_d (row-major), w_d, w_d_dot]`` (see :data:`POSE_REFERENCE_COLUMNS`);
        read-only, made once per reference."""
        return self._table

    @cached_property
    def _table(self):
        table = np.ascontiguousarray(np.column_stack([self.p, self.v, self.a, self.R.reshape(-1, 9),
                                                      self.omega, self.omega_dot]))
        table.flags.writeable = False
        return table


@dataclass(frozen=True)
class PosePlan:
    """A rest-to-rest position plan (:class:`planning.RestToRest`) and a :class:`FixedAxisAttitude`."""
    position: RestToRest
    attitude: FixedAxisAttitude

    def __post_init__(self):
        if not isinstance(self.position, RestToRest):
            raise TypeError(f"position must be a planning.RestToRest, got {type(self.position).__name__}")
        if not isinstance(self.attitude, FixedAxisAttitude):
            raise TypeError(f"attitude must be an attitude_planning.FixedAxisAttitude, "
                            f"got {type(self.attitude).__name__}")

    def sample(self, t):
        """The :class:`PoseReference` at times ``t`` (1-D array) [s].

        The last :data:`POSE_SAMPLE_CACHE_ENTRIES` samplings are kept (read-only arrays), so flying the
        same plan again does not plan it again.
        """
        t = real_array(t, "t")
        key = (self, t.tobytes(), t.shape)
        if key in _POSE_SAMPLE_CACHE:
            _POSE_SAMPLE_CACHE.move_to_end(key)
            return _POSE_SAMPLE_CACHE[key]
        reference = self._sample(t)
        for name in ("t", "p", "v", "a", "R", "omega", "omega_dot"):
            getattr(reference, name).flags.writeable = False
        _POSE_SAMPLE_CACHE[key] = reference
        while len(_POSE_SAMPLE_CACHE) > POSE_SAMPLE_CACHE_ENTRIES:
            _POSE_SAMPLE_CACHE.popitem(last=False)
        return reference

    def _sample(self, t):
        t = np.array(t, dtype=float)
        position = self.position.sample(t)
        attitude = self.attitude.sample(t)
        return PoseReference(t=t, p=position.p, v=position.v, a=position.a, R=attitude.R,
                             omega=attitude.omega, omega_dot=attitude.omega_dot)


#: Samplings of :meth:`PosePlan.sample` kept (a 30 s flight at 1 kHz holds about 6 MB with its table).
POSE_SAMPLE_CACHE_ENTRIES = 4
_POSE_SAMPLE_CACHE = OrderedDict()     # (plan, t bytes, shape) -> PoseReference


#: The template's final attitude: roll = pitch = 45 deg, yaw = 180 deg.
TEMPLATE_FINAL_ATTITUDE = Rz(np.pi) @ Ry(np.pi / 4) @ Rx(np.pi / 4)


def tilted_hover_trajectory(*, duration=20.0, order=7, p_start=(0.0, 0.0, -1.0), p_end=(1.0, 1.0, -4.0),
                            R_start=np.eye(3), R_end=TEMPLATE_FINAL_ATTITUDE):
    """The 2024/25 template's plan: (0, 0, -1) -> (1, 1, -4) m and I -> Rz(pi) Ry(pi/4) Rx(pi/4) in 20 s, order 7.

    Sampled to 30 s it holds the tilted pose for the last 10 s.
    """
    return PosePlan(RestToRest(p_start, p_end, duration, order),
                    FixedAxisAttitude(R_start, R_end, duration, order))

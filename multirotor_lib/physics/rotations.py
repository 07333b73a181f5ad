"""Rotations and attitude kinematics in the course's conventions.

* World frame NED, body frame FRD.
* ``eta = [phi, theta, psi]`` roll-pitch-yaw, ``R_b = Rz(psi) Ry(theta) Rx(phi)``
  (scipy's intrinsic ``"ZYX"`` sequence with the angles in the order psi, theta, phi).
* ``omega_b = Q(eta) eta_dot`` with
  ``Q = [[1, 0, -s_theta], [0, c_phi, c_theta s_phi], [0, -s_phi, c_theta c_phi]]``,
  singular at ``theta = +-pi/2``.

>>> import numpy as np
>>> R = rpy_to_R([0.1, -0.2, 0.3])
>>> np.allclose(R_to_rpy(R), [0.1, -0.2, 0.3])
True
>>> vee(hat([1.0, 2.0, 3.0]))
array([1., 2., 3.])
"""
import numpy as np

from multirotor_lib.checks import real_array

#: |cos(theta)| below this is treated as the RPY singularity theta = +-pi/2.
SINGULARITY_TOL = 1e-6


class SingularAttitudeError(ValueError):
    """Raised when roll-pitch-yaw is used at (or numerically at) theta = +-pi/2."""


def _vector3(v, name):
    v = real_array(v, name)
    if v.shape != (3,):
        raise ValueError(f"{name} must be a 3-vector, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite, got {v}")
    return v


def hat(v):
    """Skew-symmetric matrix ``S(v)`` such that ``S(v) @ w = v x w``: ``v`` (3,) -> (3, 3), or a stack
    (N, 3) -> (N, 3, 3); a sympy 3-vector gives the sympy matrix (the one skew of the library)."""
    if type(v).__module__.startswith("sympy"):
        import sympy as sp
        x, y, z = v
        return sp.Matrix([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    v = _angles(v, "v")
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    zero = np.zeros_like(x)
    return np.stack([np.stack([zero, -z, y], axis=-1), np.stack([z, zero, -x], axis=-1),
                     np.stack([-y, x, zero], axis=-1)], axis=-2)


def vee(S):
    """Inverse of :func:`hat`: the vector of a (numerically) skew-symmetric 3x3 matrix."""
    S = real_array(S, "S")
    if S.shape != (3, 3):
        raise ValueError(f"S must be 3x3, got shape {S.shape}")
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def Rx(phi):
    """Elementary rotation about x by ``phi`` [rad]."""
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def Ry(theta):
    """Elementary rotation about y by ``theta`` [rad]."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def Rz(psi):
    """Elementary rotation about z by ``psi`` [rad]."""
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_to_R(eta):
    """``R_b = Rz(psi) Ry(theta) Rx(phi)`` for ``eta = [phi, theta, psi]`` [rad]."""
    phi, theta, psi = _vector3(eta, "eta")
    from scipy.spatial.transform import Rotation   # here, not at the top: scipy.spatial takes 0.5 s to import
    return Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()


def R_to_rpy(R, *, allow_singular=False):
    """Roll-pitch-yaw ``[phi, theta, psi]`` of a rotation matrix, ``theta`` in [-pi/2, pi/2].

    At ``theta = +-pi/2`` roll and yaw are not separable; this raises
    :class:`SingularAttitudeError` unless ``allow_singular=True`` (then roll is
    set to 0, as scipy does).
    """
    R = check_rotation(R, "R")
    cos_theta = np.hypot(R[0, 0], R[1, 0])
    if cos_theta < SINGULARITY_TOL and not allow_singular:
        raise SingularAttitudeError(
            f"R is at the RPY singularity (theta = {np.degrees(np.arcsin(np.clip(-R[2, 0], -1.0, 1.0))):+.1f} deg): "
            "roll and yaw cannot be told apart; use the rotation matrix, or pass allow_singular=True"
        )
    import warnings
    from scipy.spatial.transform import Rotation
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # scipy's gimbal-lock warning
        psi, theta, phi = Rotation.from_matrix(R).as_euler("ZYX")
    return np.array([phi, theta, psi])


def check_rotation(R, name="R", tol=1e-6):
    """Return ``R`` as an array after checking that it is in SO(3) to ``tol`` (real: complex refused)."""
    R = real_array(R, name)
    if R.shape != (3, 3):
        raise ValueError(f"{name} must be 3x3, got shape {R.shape}")
    if not np.all(np.isfinite(R)):
        raise ValueError(f"{name} must be finite")
    if np.abs(R.T @ R - np.eye(3)).max() > tol or abs(np.linalg.det(R) - 1.0) > tol:
        raise ValueError(f"{name} is not a rotation matrix (R^T R != I or det R != 1)")
    return R


def project_to_SO3(A):
    """Closest rotation to ``A``: ``U diag(1, 1, det(U V^T)) V^T`` from the SVD ``A = U S V^T``."""
    A = real_array(A, "A", (3, 3), finite=True)
    U, _, Vt = np.linalg.svd(A)
    return U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt


def _angles(a, name):
    a = real_array(a, name)
    if a.shape[-1:] != (3,):
        raise ValueError(f"{name} must have shape (3,) or (N, 3), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    return a


def Q_matrix(eta):
    """``Q(eta)`` with ``omega_b = Q(eta) eta_dot``; ``eta`` of shape (3,) or (N, 3) -> (..., 3, 3)."""
    eta = _angles(eta, "eta")
    phi, theta = eta[..., 0], eta[..., 1]
    sp, cp, st, ct = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
    one, zero = np.ones_like(phi), np.zeros_like(phi)
    return np.stack([
        np.stack([one, zero, -st], axis=-1),
        np.stack([zero, cp, ct * sp], axis=-1),
        np.stack([zero, -sp, ct * cp], axis=-1),
    ], axis=-2)


def Q_dot(eta, eta_dot):
    """Time derivative of :func:`Q_matrix` along ``eta_dot`` (shapes as in :func:`Q_matrix`)."""
    eta, eta_dot = _angles(eta, "eta"), _angles(eta_dot, "eta_dot")
    phi, theta = eta[..., 0], eta[..., 1]
    dphi, dtheta = eta_dot[..., 0], eta_dot[..., 1]
    sp, cp, st, ct = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
    zero = np.zeros_like(phi * dphi)
    return np.stack([
        np.stack([zero, zero, -ct * dtheta], axis=-1),
        np.stack([zero, -sp * dphi, -st * sp * dtheta + ct * cp * dphi], axis=-1),
        np.stack([zero, -cp * dphi, -st * cp * dtheta - ct * sp * dphi], axis=-1),
    ], axis=-2)


def check_not_singular(eta, name="eta"):
    """Raise :class:`SingularAttitudeError` if ``theta`` is at +-pi/2 (``Q`` not invertible)."""
    theta = _vector3(eta, name)[1]
    if abs(np.cos(theta)) < SINGULARITY_TOL:
        raise SingularAttitudeError(
            f"{name} has theta = {np.degrees(theta):+.4f} deg, the RPY singularity: Q(eta) is not invertible"
        )


def Q_inv(eta, *, singular="raise"):
    """``Q(eta)^{-1} = [[1, s_phi t_theta, c_phi t_theta], [0, c_phi, -s_phi], [0, s_phi/c_theta,
    c_phi/c_theta]]`` (``det Q = c_theta``; RPY rates from body angular velocity); ``eta`` (3,) or
    (N, 3) -> (..., 3, 3).  At theta = +-pi/2 it raises :class:`SingularAttitudeError`, or with
    ``singular="nan"`` gives NaN for those samples."""
    eta = _angles(eta, "eta")
    near = np.abs(np.cos(eta[..., 1])) < SINGULARITY_TOL
    if singular == "raise":
        if np.any(near):
            theta = np.degrees(np.atleast_1d(eta[..., 1])[np.atleast_1d(near)][0])
            raise SingularAttitudeError(f"eta has theta = {theta:+.4f} deg, the RPY singularity: Q(eta) is not invertible")
    elif singular != "nan":
        raise ValueError(f"singular must be 'raise' or 'nan', got {singular!r}")
    phi, theta = eta[..., 0], np.where(near, 0.0, eta[..., 1])
    sp, cp, st, ct = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
    one, zero = np.ones_like(phi), np.zeros_like(phi)
    inverse = np.stack([np.stack([one, sp * st / ct, cp * st / ct], axis=-1),
                        np.stack([zero, cp, -sp], axis=-1),
                        np.stack([zero, sp / ct, cp / ct], axis=-1)], axis=-2)
    return np.where(near[..., None, None], np.nan, inverse)


def omega_to_eta_dot(eta, omega_b):
    """``eta_dot = Q(eta)^{-1} omega_b``; raises :class:`SingularAttitudeError` at theta = +-pi/2."""
    check_not_singular(eta)
    return Q_inv(eta) @ _vector3(omega_b, "omega_b")


def attitude_error_angle(R, R_d):
    """Angle [rad] of the rotation ``R_d^T R`` (0 when the attitudes agree, pi when opposite)."""
    c = (np.trace(real_array(R_d, "R_d", (3, 3)).T @ real_array(R, "R", (3, 3))) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def attitude_error_angles(R, R_d):
    """Angle [rad] of ``R_d^T R`` per sample, ``R``, ``R_d`` of shape (N, 3, 3): ``arccos((tr(R_d^T R) - 1) / 2)``."""
    R, R_d = real_array(R, "R"), real_array(R_d, "R_d")
    if R.ndim != 3 or R.shape[1:] != (3, 3) or R_d.shape != R.shape:
        raise ValueError(f"R and R_d must be stacks of rotations of one shape (N, 3, 3), got {R.shape} and {R_d.shape}")
    cosine = (np.einsum("nij,nij->n", R_d, R) - 1.0) / 2.0
    return np.arccos(np.clip(cosine, -1.0, 1.0))

"""Multirotor dynamics in NED: the RPY (Euler-Lagrange) model of the course.

    m p_ddot = m g e3 - u_T R_b e3 + f_e
    M(eta) eta_ddot + C(eta, eta_dot) eta_dot = Q^T tau_b + tau_e

with ``M = Q^T I_b Q``. Two factorisations of the Coriolis term give the same
``C eta_dot`` (because ``S(w) I_b w = -S(I_b w) w``):

* the course's ``C_course = Q^T S(Q eta_dot) I_b Q + Q^T I_b Q_dot``;
* ``C = Q^T I_b Q_dot - Q^T S(I_b Q eta_dot) Q`` (the default here).

Only the second makes ``M_dot - 2C`` skew-symmetric (equivalently
``M_dot = C + C^T``) for a non-spherical inertia; the course's form satisfies
only ``eta_dot^T (M_dot - 2C) eta_dot = 0``. The momentum-based estimator
(``q_dot = Q^T tau_b + tau_e + C^T eta_dot``) and the passivity-based
controller rely on ``M_dot = C + C^T``, so they need the default form.
:func:`rpy_model_symbolic` derives all of this with sympy;
:func:`M_matrix` and :func:`C_matrix` are the numeric versions (vectorised
over samples), checked against the symbolic ones in the tests.
"""
import numpy as np

from multirotor_lib.checks import real_array
from multirotor_lib.physics.rotations import Q_matrix, Q_dot, hat

GRAVITY = 9.81  #: [m/s^2], the course's value
E3 = np.array([0.0, 0.0, 1.0])


def inertia_matrix(I_b):
    """``I_b`` as a validated 3x3 symmetric positive-definite matrix [kg m^2] (3 moments or 3x3)."""
    I_b = real_array(I_b, "I_b", unit="kg m^2")
    if I_b.shape == (3,):
        I_b = np.diag(I_b)
    if I_b.shape != (3, 3):
        raise ValueError(f"I_b must be a 3x3 matrix or 3 principal moments [kg m^2], got shape {I_b.shape}")
    if not (np.all(np.isfinite(I_b)) and np.allclose(I_b, I_b.T) and np.all(np.linalg.eigvalsh(I_b) > 0)):
        raise ValueError("I_b must be a finite symmetric positive definite matrix [kg m^2]")
    return I_b


def rpy_model_symbolic():
    """Symbolic ``Q``, ``Q_dot``, ``M`` and ``C`` of the RPY model (sympy).

    Returns a dict with the symbols ``eta``, ``eta_dot``, ``I`` (diagonal inertia
    ``Ixx, Iyy, Izz``) and the matrices ``Q``, ``Q_dot``, ``M``, ``C`` (the
    skew-symmetric form) and ``C_course`` (the course's form).
    ``Q_dot`` is obtained by differentiating ``Q`` along time, not typed in.
    """
    import sympy as sp   # here, not at the top: sympy takes 1.6 s to import, and only this derivation needs it
    t = sp.symbols("t")
    phi_f, theta_f, psi_f = (sp.Function(n)(t) for n in ("phi", "theta", "psi"))
    phi, theta, psi = sp.symbols("phi theta psi")
    dphi, dtheta, dpsi = sp.symbols("phi_dot theta_dot psi_dot")
    Ixx, Iyy, Izz = sp.symbols("I_xx I_yy I_zz", positive=True)
    Q_t = sp.Matrix([
        [1, 0, -sp.sin(theta_f)],
        [0, sp.cos(phi_f), sp.cos(theta_f) * sp.sin(phi_f)],
        [0, -sp.sin(phi_f), sp.cos(theta_f) * sp.cos(phi_f)],
    ])
    to_symbols = {
        phi_f.diff(t): dphi, theta_f.diff(t): dtheta, psi_f.diff(t): dpsi,
    }
    Qd = Q_t.diff(t).subs(to_symbols).subs({phi_f: phi, theta_f: theta, psi_f: psi})
    Q = Q_t.subs({phi_f: phi, theta_f: theta, psi_f: psi})
    I_b = sp.diag(Ixx, Iyy, Izz)
    eta_dot = sp.Matrix([dphi, dtheta, dpsi])
    w = Q * eta_dot
    S_w = hat(w)
    h = I_b * w
    S_h = hat(h)
    M = sp.simplify(Q.T * I_b * Q)
    C = Q.T * I_b * Qd - Q.T * S_h * Q
    C_course = Q.T * S_w * I_b * Q + Q.T * I_b * Qd
    return {"eta": sp.Matrix([phi, theta, psi]), "eta_dot": eta_dot, "I": (Ixx, Iyy, Izz),
            "Q": Q, "Q_dot": Qd, "M": M, "C": C, "C_course": C_course}


def M_matrix(eta, I_b):
    """Inertia matrix of the RPY model ``M(eta) = Q^T I_b Q`` [kg m^2]; eta (3,) or (N, 3)."""
    Q = Q_matrix(eta)
    return np.swapaxes(Q, -1, -2) @ inertia_matrix(I_b) @ Q


def C_matrix(eta, eta_dot, I_b, *, form="skew"):
    """Coriolis matrix of the RPY model; ``eta``, ``eta_dot`` of shape (3,) or (N, 3).

    ``form="skew"`` (default): ``C = Q^T I_b Q_dot - Q^T S(I_b Q eta_dot) Q``, with
    ``M_dot - 2C`` skew-symmetric. ``form="course"``:
    ``C = Q^T S(Q eta_dot) I_b Q + Q^T I_b Q_dot``. Both give the same ``C eta_dot``.
    """
    if form not in ("skew", "course"):
        raise ValueError(f"form must be 'skew' or 'course', got {form!r}")
    I_b = inertia_matrix(I_b)
    Q = Q_matrix(eta)
    Qd = Q_dot(eta, eta_dot)
    w = (Q @ real_array(eta_dot, "eta_dot", unit="rad/s")[..., None])[..., 0]
    QT = np.swapaxes(Q, -1, -2)
    if form == "course":
        return QT @ hat(w) @ I_b @ Q + QT @ I_b @ Qd
    return QT @ I_b @ Qd - QT @ hat(w @ I_b.T) @ Q


def generalized_momentum(m, I_b, eta, p_dot, eta_dot):
    """``q = [m p_dot ; M(eta) eta_dot]`` (N, 6) — the momentum of the exercise 4 estimator."""
    p_dot = real_array(p_dot, "p_dot", unit="m/s")
    eta_dot = real_array(eta_dot, "eta_dot", unit="rad/s")
    angular = (M_matrix(eta, I_b) @ eta_dot[..., None])[..., 0]
    return np.concatenate([m * p_dot, angular], axis=-1)


def coriolis_form_difference(eta, eta_dot, I_b):
    """``(C - C_course)^T eta_dot`` [N m] (eta space): how much the torque rows of the estimator's
    ``L = [... ; C^T eta_dot + Q^T tau_b]`` change if the course's factorisation replaces the
    skew-symmetric one (the default, which ``estimation.momentum_terms`` uses).

    Both forms give the same ``C eta_dot``, not the same ``C^T eta_dot``: with ``w = Q eta_dot``,
    ``C^T eta_dot = Q_dot^T I_b w + Q^T S(I_b w) w`` while ``C_course^T eta_dot = Q_dot^T I_b w``, so
    the difference is ``Q^T S(I_b w) w = -Q^T (w x I_b w)``, the gyroscopic torque seen in eta space.
    It vanishes for a spherical inertia.  ``eta``, ``eta_dot`` (3,) or (N, 3) [rad], [rad/s].

    >>> d = coriolis_form_difference([0.1, 0.2, 0.0], [0.0, 0.0, 1.0], (1.0, 1.0, 2.0))
    >>> bool(np.allclose(d, -Q_matrix([0.1, 0.2, 0.0]).T @ np.cross(Q_matrix([0.1, 0.2, 0.0]) @ [0, 0, 1.0],
    ...                                                            np.diag([1.0, 1.0, 2.0]) @ Q_matrix([0.1, 0.2, 0.0]) @ [0, 0, 1.0])))
    True
    >>> float(np.abs(coriolis_form_difference([0.1, 0.2, 0.0], [0.3, 0.0, 1.0], (1.0, 1.0, 1.0))).max()) < 1e-15
    True
    """
    eta_dot = real_array(eta_dot, "eta_dot", unit="rad/s")
    difference = C_matrix(eta, eta_dot, I_b) - C_matrix(eta, eta_dot, I_b, form="course")
    return (np.swapaxes(difference, -1, -2) @ eta_dot[..., None])[..., 0]

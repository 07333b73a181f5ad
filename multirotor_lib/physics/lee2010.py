"""Lee, Leok and McClamroch (CDC 2010), "Geometric tracking control of a quadrotor UAV on SE(3)":
the paper's numerical example, case I, and the bounds of its stability analysis.

The paper's frames are those of the course: the inertial third axis ``e3`` points down (along
gravity) and the thrust acts along ``-R e3``, so its equations are the course's NED equations.
Its example (vehicle, gains, case I; as reproduced by several independent public
implementations, see notebook 05 for what was and was not checked against the paper itself):

* vehicle: ``J = diag(0.0820, 0.0845, 0.1377)`` kg m^2, ``m = 4.34`` kg, arm ``d = 0.315`` m,
  drag-to-thrust ratio ``c_tau_f = 8.004e-4`` m;
* gains: ``k_x = 16 m``, ``k_v = 5.6 m``, ``k_R = 8.81``, ``k_Omega = 2.54``;
* case I: the elliptic helix ``x_d(t) = [0.4 t, 0.4 sin(pi t), 0.6 cos(pi t)]`` m with the
  heading ``b1_d(t) = [cos(pi t), sin(pi t), 0]``, from ``x(0) = 0``, ``v(0) = 0``, ``R(0) = I``,
  ``Omega(0) = 0``.

The heading ``b1_d = [cos psi_d, sin psi_d, 0]`` is the course's ``x_c`` with ``psi_d = pi t``,
so :class:`EllipticHelix` is an ordinary plan for :func:`multirotor_lib.sim.simulation.simulate`.

>>> import numpy as np
>>> ref = EllipticHelix().sample(np.array([0.0, 0.5]))
>>> np.round(ref.p, 6) + 0.0
array([[0. , 0. , 0.6],
       [0.2, 0.4, 0. ]])
>>> round(attractiveness_rate_bound(np.radians(178.0)), 3)       # rad/s, the paper's vehicle and k_R
0.279
"""
from dataclasses import dataclass

import numpy as np

from multirotor_lib import course
from multirotor_lib.checks import real_array
from multirotor_lib.physics.planning import Reference

#: The paper's vehicle: mass [kg], inertia [kg m^2], arm [m], drag-to-thrust ratio [m].
MASS = course.LEE_2010_VEHICLE.mass
INERTIA = course.LEE_2010_VEHICLE.I_b
ARM = course.LEE_2010_ARM
C_TAU_F = course.LEE_2010_C_TAU_F
#: The paper's gains: k_x [N/m], k_v [N s/m], k_R [N m], k_Omega [N m s].
K_X, K_V, K_R, K_OMEGA = course.LEE_2010_K_X, course.LEE_2010_K_V, course.LEE_2010_K_R, course.LEE_2010_K_OMEGA


@dataclass(frozen=True)
class EllipticHelix:
    """Case I's reference: ``x_d = [v_x t, a_y sin(w t), a_z cos(w t)]``, heading ``psi_d = w t``.

    Defaults are the paper's (``v_x = 0.4`` m/s, ``a_y = 0.4`` m, ``a_z = 0.6`` m, ``w = pi`` rad/s).
    All derivatives up to the snap are analytic (the ideal controller's feedforward needs them).
    """
    speed_x: float = 0.4
    amplitude_y: float = 0.4
    amplitude_z: float = 0.6
    rate: float = np.pi

    def sample(self, t):
        """The :class:`~multirotor_lib.physics.planning.Reference` at the times ``t`` (1-D) [s]."""
        t = real_array(t, "t")
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise ValueError(f"t must be a finite 1-D array of times, got shape {t.shape}")
        w = self.rate
        zero = np.zeros_like(t)
        # k-th derivative of sin is w^k sin(wt + k pi/2), of cos w^k cos(wt + k pi/2)
        y = [self.amplitude_y * w ** k * np.sin(w * t + k * np.pi / 2) for k in range(5)]
        z = [self.amplitude_z * w ** k * np.cos(w * t + k * np.pi / 2) for k in range(5)]
        x = [self.speed_x * t, self.speed_x + zero, zero, zero, zero]
        p, v, a, j, snap = (np.column_stack([x[k], y[k], z[k]]) for k in range(5))
        return Reference(t=t, p=p, v=v, a=a, j=j, s=snap, psi=w * t, psi_dot=w + zero, psi_ddot=zero)


def rotor_allocation(arm=ARM, c_tau_f=C_TAU_F):
    """The paper's map from the four rotor thrusts to ``[f, M]`` (its eq. (2)-(3) form).

    Rotors 1 and 3 on the body x axis, 2 and 4 on the y axis; rows ``f, M1, M2, M3``::

        [[1, 1, 1, 1], [0, -d, 0, d], [d, 0, -d, 0], [-c, c, -c, c]]

    >>> rotor_allocation() @ np.full(4, 10.0)      # equal thrusts: 40 N, no moment
    array([40.,  0.,  0.,  0.])
    """
    d, c = float(arm), float(c_tau_f)
    return np.array([[1.0, 1.0, 1.0, 1.0], [0.0, -d, 0.0, d], [d, 0.0, -d, 0.0], [-c, c, -c, c]])


def rotor_thrusts(result, arm=ARM, c_tau_f=C_TAU_F):
    """Rotor thrusts ``f_i`` [N], (N, 4), that realise a flight's commanded ``[u_T, tau]``."""
    return np.linalg.solve(rotor_allocation(arm, c_tau_f), np.asarray(result.u_cmd).T).T


def attractiveness_rate_bound(angle, *, k_R=K_R, inertia=INERTIA):
    """Largest ``|e_Omega(0)|`` [rad/s] of Lee et al.'s attractiveness condition at an attitude error.

    ``|e_Omega(0)|^2 < 2 k_R (2 - Psi(0)) / lambda_max(J)`` with ``Psi(0) = 1 - cos(angle)``
    (``angle`` [rad] of the rotation ``R_d^T R``); zero at 180 deg, where no initial rate is allowed.
    """
    psi0 = 1.0 - np.cos(float(angle))
    lam = float(np.linalg.eigvalsh(real_array(inertia, "inertia")).max())
    return float(np.sqrt(max(0.0, 2.0 * float(k_R) * (2.0 - psi0) / lam)))

"""What a flight returns: :class:`SimulationResult`, the time series of a closed-loop flight, and
the two ways a flight ends early with the flight so far (:class:`SimulationDiverged`,
:class:`ControllerError`)."""
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from multirotor_lib.layout import as_layout
from multirotor_lib.physics.rotations import Q_inv
from multirotor_lib.protocol import THRUST_TORQUE


def _first_samples(reference, n_samples, n_keep):
    """The sampled reference cut to its first ``n_keep`` samples (every array field of length ``n_samples``)."""
    import dataclasses
    if n_keep == n_samples or not dataclasses.is_dataclass(reference):
        return reference
    cut = {f.name: getattr(reference, f.name)[:n_keep] for f in dataclasses.fields(reference)
           if isinstance(getattr(reference, f.name), np.ndarray) and getattr(reference, f.name).shape[:1] == (n_samples,)}
    return dataclasses.replace(reference, **cut)


class SimulationDiverged(RuntimeError):
    """The simulated state (or a command) left its bounds; ``result`` holds the flight up to then.

    Attributes: ``t`` [s] when it was detected, ``quantity`` (text), ``result``.
    """

    def __init__(self, message, *, t, quantity, result):
        super().__init__(message)
        self.t, self.quantity, self.result = t, quantity, result


class ControllerError(RuntimeError):
    """The controller failed during the flight: it raised, or (a controller function) returned a command
    of the wrong shape or not finite.  The message names the function, the sample ``k`` and the time
    ``t`` [s]; ``result`` holds the flight before that sample (``__cause__`` the original exception)."""

    def __init__(self, message, *, k, t, result):
        super().__init__(message)
        self.k, self.t, self.result = k, t, result


@dataclass
class SimulationResult:
    """Time series of a closed-loop flight (N samples at ``t = k Ts``), SI units, NED/FRD.

    Arrays: ``t`` (N,), ``p, v, w`` (N, 3), ``R`` (N, 3, 3), ``u_cmd`` (N, n_u) the controller's
    output as it issued it (``[u_T, tau]`` for the default :data:`THRUST_TORQUE`; its entries by
    name in ``command``), ``body_wrench`` (N, 6) the plant's input ``[f_b; tau_b]`` (body frame:
    what the rotors delivered, through the rotor hook or the actuator map), ``u_applied`` (N, 4)
    its ``[u_T, tau_b]`` with ``u_T = -f_b,z`` (equal to ``u_cmd`` for a ``[u_T, tau]``
    controller without the rotor hook), ``wrench`` (N, 6) external ``[f_e (world), tau_e (body)]``,
    ``reference`` (the plan sampled on ``t``, e.g. :class:`~multirotor_lib.physics.planning.Reference`),
    ``log`` (dict of the controller's diagnostics, each (N, ...)); the log entries are also
    attributes (``result.e_R``).  ``completed`` is False when the controller stopped the run;
    ``reason`` says why.
    """
    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    R: np.ndarray
    w: np.ndarray
    u_cmd: np.ndarray
    body_wrench: np.ndarray
    wrench: np.ndarray
    reference: Any
    log: dict
    mass: float
    inertia: np.ndarray
    gravity: float
    Ts: float
    status: int = 0
    reason: str = "completed"
    controller_name: str = ""
    output_layout: tuple = THRUST_TORQUE
    _cache: dict = field(default_factory=dict, repr=False)

    def __getattr__(self, name):
        if name.startswith("_") or name == "log":
            raise AttributeError(name)
        if name in self.log:
            return self.log[name]
        raise AttributeError(f"SimulationResult has no attribute {name!r} (the controller logs "
                             f"{sorted(self.log)})")

    @property
    def completed(self):
        return self.status == 0

    def until(self, t_end):
        """The same flight cut at ``t <= t_end`` [s] (e.g. to plot or animate the first seconds)."""
        from dataclasses import replace
        n_keep = int(np.searchsorted(self.t, float(t_end) + 1e-12, side="right"))
        keep = slice(0, n_keep)
        arrays = {name: getattr(self, name)[keep] for name in ("t", "p", "v", "R", "w", "u_cmd", "body_wrench", "wrench")}
        return replace(self, **arrays, reference=_first_samples(self.reference, self.t.size, n_keep),
                       log={k: v[keep] for k, v in self.log.items()}, _cache={})

    # reference and errors
    @property
    def p_d(self):
        return self.reference.p

    @property
    def v_d(self):
        return self.reference.v

    @property
    def a_d(self):
        return self.reference.a

    @property
    def psi_d(self):
        return self.reference.psi

    @property
    def e_p(self):
        """Position error ``p - p_d`` [m]."""
        return self.p - self.reference.p

    @property
    def e_v(self):
        """Velocity error ``v - v_d`` [m/s]."""
        return self.v - self.reference.v

    # inputs
    @property
    def command(self):
        """The controller's commands by name (``output_layout``), e.g. ``command["u_T"]`` (N,)."""
        return as_layout(self.output_layout, "output_layout").unpack(self.u_cmd)

    @property
    def u_applied(self):
        """``[u_T, tau_b]`` of the plant's input, ``u_T = -f_b,z`` [N, N m] (N, 4)."""
        return np.column_stack([-self.body_wrench[:, 2], self.body_wrench[:, 3:6]])

    @property
    def u_T(self):
        """Commanded thrust [N] (of a ``[u_T, tau]`` controller; else ``-f_b,z`` of the plant's input)."""
        return self.u_cmd[:, 0] if self._thrust_torque else -self.body_wrench[:, 2]

    @property
    def tau(self):
        """Commanded body torque [N m] (of a ``[u_T, tau]`` controller; else ``tau_b`` of the plant's input)."""
        return self.u_cmd[:, 1:4] if self._thrust_torque else self.body_wrench[:, 3:6]

    @property
    def _thrust_torque(self):
        return tuple(self.output_layout) == tuple(THRUST_TORQUE)

    @property
    def u_T_applied(self):
        return -self.body_wrench[:, 2]

    @property
    def tau_applied(self):
        return self.body_wrench[:, 3:6]

    @property
    def f_b(self):
        """Body force of the plant's input [N] (body frame)."""
        return self.body_wrench[:, 0:3]

    @property
    def tau_b(self):
        """Body torque of the plant's input [N m]."""
        return self.body_wrench[:, 3:6]

    @property
    def f_e(self):
        """External force, world frame [N]."""
        return self.wrench[:, 0:3]

    @property
    def tau_e(self):
        """External torque, body frame [N m]."""
        return self.wrench[:, 3:6]

    # derived kinematics
    @property
    def eta(self):
        """Roll-pitch-yaw ``[phi, theta, psi]`` [rad] of R, unwrapped in time."""
        if "eta" not in self._cache:
            from scipy.spatial.transform import Rotation
            import warnings
            if len(self.t) == 0:
                return np.zeros((0, 3))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)   # gimbal lock, flagged in eta_dot
                zyx = Rotation.from_matrix(self.R).as_euler("ZYX")
            self._cache["eta"] = np.unwrap(zyx[:, ::-1], axis=0)
        return self._cache["eta"]

    @property
    def eta_dot(self):
        """RPY rates ``Q(eta)^-1 w`` [rad/s]; NaN where theta is at +-pi/2 (Q singular)."""
        return (Q_inv(self.eta, singular="nan") @ self.w[..., None])[..., 0]

    @property
    def a(self):
        """Linear acceleration ``g e3 + (R f_b + f_e)/m`` [m/s^2] (plant model, applied inputs; for
        ``f_b = [0, 0, -u_T]`` the familiar ``g e3 - (u_T/m) R e3 + f_e/m``)."""
        f_b = self.body_wrench[:, 0:3] / self.mass
        return (self.gravity * np.array([0.0, 0.0, 1.0]) + f_b[:, 2:3] * self.R[:, :, 2]
                + f_b[:, 0:1] * self.R[:, :, 0] + f_b[:, 1:2] * self.R[:, :, 1] + self.f_e / self.mass)

    @property
    def w_dot(self):
        """Angular acceleration ``I^-1 (-w x I w + tau + tau_e)`` [rad/s^2] (body)."""
        Iw = self.w @ self.inertia.T
        net = self.tau_applied + self.tau_e - np.cross(self.w, Iw)
        return np.linalg.solve(self.inertia, net.T).T

    @property
    def orthonormality_error(self):
        """``max |R^T R - I|`` per sample."""
        RtR = np.swapaxes(self.R, 1, 2) @ self.R
        return np.abs(RtR - np.eye(3)).max(axis=(1, 2))

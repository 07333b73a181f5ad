"""Flights of the tilting quadrotor with the Voliro controller (the 2024/25 exercise 5): the
compiled loop of :mod:`multirotor_lib.sim` flying :class:`~multirotor_lib.controllers.voliro_kernel.VoliroController`
along a pose plan, returned by name as a :class:`TiltingFlight`.

A limit the allocation breaks stops the flight (nothing is clipped): :func:`fly_tilting` says when,
which rotor and how much the allocation asked.
"""
import warnings
from dataclasses import dataclass

import numpy as np

from multirotor_lib.controllers.voliro_kernel import LOG_LAYOUT, STATUS_MESSAGES, VoliroController, _tilt_limit
from multirotor_lib.physics import attitude_planning, tilting, voliro
from multirotor_lib.physics.tilting import TEMPLATE_VEHICLE
from multirotor_lib.physics.voliro import VoliroGains
from multirotor_lib.sim.simulation import simulate


@dataclass(frozen=True, eq=False)
class TiltingFlight:
    """A flight of the tilting quadrotor (N samples at ``t = k Ts``), SI units, NED/FRD.

    ``p, v`` (N, 3) world, ``R`` (N, 3, 3), ``w`` (N, 3) body; references ``p_d`` (N, 3),
    ``R_d`` (N, 3, 3); the template's errors ``e_p, e_v, e_R, e_w`` (N, 3); the APPLIED rotor
    commands ``u_w`` [rad^2/s^2] and ``alpha`` [rad] (N, 4) (after the one-step delays) and the ones
    computed at each sample, ``u_w_now``, ``alpha_now``; the commanded body wrench ``wrench_cmd``
    (N, 6). ``plant`` and ``allocation`` name the ``G(alpha)`` of the plant and of the controller;
    ``reason`` says how the flight ended (``completed`` is False when a limit stopped it).
    """
    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    R: np.ndarray
    w: np.ndarray
    p_d: np.ndarray
    R_d: np.ndarray
    e_p: np.ndarray
    e_v: np.ndarray
    e_R: np.ndarray
    e_w: np.ndarray
    u_w: np.ndarray
    alpha: np.ndarray
    u_w_now: np.ndarray
    alpha_now: np.ndarray
    wrench_cmd: np.ndarray
    vehicle: tilting.TiltingQuadrotor
    plant: str
    allocation: str
    reason: str
    completed: bool
    Ts: float

    @property
    def label(self):
        """E.g. ``"consistent plant, consistent allocation"``."""
        return f"{self.plant} plant, {self.allocation} allocation"

    @property
    def speeds(self):
        """Applied rotor speeds ``sqrt(u_w)`` [rad/s] (N, 4)."""
        return np.sqrt(self.u_w)

    @property
    def wrench_applied(self):
        """``G(alpha) u_w`` of the plant for the applied commands, [f_b; tau_b] (N, 6)."""
        return tilting.body_wrench(self.u_w, self.alpha, self.vehicle, model=self.plant)

    def until(self, t_end):
        """The same flight cut at ``t <= t_end`` [s]."""
        from dataclasses import replace, fields
        keep = slice(0, int(np.searchsorted(self.t, float(t_end) + 1e-12, side="right")))
        arrays = {f.name: getattr(self, f.name)[keep] for f in fields(self)
                  if isinstance(getattr(self, f.name), np.ndarray)}
        return replace(self, **arrays)


def _flight(result, vehicle, plant, allocation, reason, completed, n=None):
    """A :class:`TiltingFlight` from the first ``n`` samples (default all) of a :func:`simulation.simulate` result."""
    n = len(result.t) if n is None else n
    keep = slice(0, n)
    reference = result.reference
    return TiltingFlight(
        t=result.t[keep], p=result.p[keep], v=result.v[keep], R=result.R[keep], w=result.w[keep],
        p_d=reference.p[keep], R_d=reference.R[keep],
        **{name: result.log[name][keep] for name, _ in LOG_LAYOUT},
        vehicle=vehicle, plant=plant, allocation=allocation, reason=reason, completed=bool(completed),
        Ts=float(result.Ts))


def fly_tilting(plan=None, *, vehicle=TEMPLATE_VEHICLE, plant="consistent", allocation=None, gains=VoliroGains(),
                alpha_max=None, w_max=None, w_min=None, t_final=30.0, Ts=1e-3):
    """Fly the Voliro controller along the pose ``plan`` in the compiled loop; returns a :class:`TiltingFlight`.

    ``plan`` defaults to the template's (:func:`attitude_planning.tilted_hover_trajectory`);
    ``plant`` names the plant's ``G(alpha)`` (``"consistent"`` or ``"template"``), ``allocation``
    the one the controller assumes (default: the plant's own). ``Ts`` [s] is the controller's sample
    time (the template's 1 ms); the plant starts at the plan's first pose, at rest.

    A limit the allocation breaks stops the flight: ``completed`` is False, ``reason`` names the
    time, the rotor and the limit, and the flight's last sample is the one whose allocation broke
    it (its ``alpha_now``, ``u_w_now`` hold what was asked; nothing was applied from it).

    >>> flight = fly_tilting(t_final=1.0)
    >>> flight.completed, flight.u_w.shape, round(float(flight.u_w[0, 0]), 2)
    (True, (1001, 4), 195281.58)
    """
    allocation = plant if allocation is None else allocation
    plan = attitude_planning.tilted_hover_trajectory() if plan is None else plan
    _tilt_limit(alpha_max)                # checked and warned here, where the caller sees it
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="alpha_max = ", category=UserWarning)
        controller = VoliroController(vehicle=vehicle, gains=gains, model=allocation, alpha_max=alpha_max,
                                      w_max=w_max, w_min=w_min, plant=plant)
    result = simulate(controller, plan, t_final=t_final, Ts=Ts)
    if result.status == 0:
        return _flight(result, vehicle, plant, allocation, "completed", True)
    # The loop keeps the samples before the stop. The stopping sample itself: the same flight without
    # limits (limits only stop it, they change no command) up to that sample.
    n = len(result.t)
    free = VoliroController(vehicle=vehicle, gains=gains, model=allocation, plant=plant)
    to_stop = simulate(free, plan, t_final=max(n, 1) * Ts, Ts=Ts)
    stop = _flight(to_stop, vehicle, plant, allocation, "", False, n + 1)
    with warnings.catch_warnings():       # a tilt limit above pi/2 was warned of already
        warnings.filterwarnings("ignore", message="alpha_max = ", category=UserWarning)
        asked = voliro.allocate(stop.wrench_cmd[-1], vehicle, model=allocation, alpha_max=alpha_max, w_max=w_max,
                                w_min=w_min)
    detail = "; ".join(asked.violations) if asked.violations else STATUS_MESSAGES.get(result.status, result.reason)
    reason = f"infeasible at t = {stop.t[-1]:.3f} s: {detail} (nothing clipped: the flight stops here)"
    flight = _flight(to_stop, vehicle, plant, allocation, reason, False, n + 1)
    return flight

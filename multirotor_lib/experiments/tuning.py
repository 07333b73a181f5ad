"""The exercise 5 template flight with its gains split into ``xy`` and ``z`` parts, and the lecture's scenarios.

:func:`template_flight` flies the template (1.2 kg quadrotor, ``Ts`` = 1 ms, the course's
rest-to-rest trajectory) with the settings of :data:`DEFAULTS`. :func:`lecture_flight` flies it
in one of :data:`SCENARIOS`, where the gains matter (model errors, an external wrench, sensor
noise, rotor limits, an aggressive trajectory), and :func:`lecture_metrics` measures what a
gain change does. The panels drawing them live in :mod:`multirotor_lib.panels.tuning_panel`.
A flight that the simulator flies to its end but that leaves its plan by more than
:data:`LOST_ERROR` is reported lost, not completed (:func:`lost_status`).

>>> flight, status = template_flight(duration=4.0, t_final=6.0)
>>> status.startswith("completed")
True
"""
import dataclasses

import numpy as np

from multirotor_lib import course
from multirotor_lib.physics import planning
from multirotor_lib.sim import simulation
from multirotor_lib.controllers.geometric import GeometricController
from multirotor_lib.physics.rotations import Rz, hat
from multirotor_lib.controllers.lecture import LectureController

#: The seed report's gains, split into xy and z parts, and the template's trajectory
#: (:data:`~multirotor_lib.course.SEED_GAINS`, :data:`~multirotor_lib.course.TEMPLATE_TRAJECTORY`).
_SEED, _PLAN = course.SEED_GAINS, course.TEMPLATE_TRAJECTORY
#: ``start_tilt`` [deg] is an initial attitude error (:func:`start_state`); the template starts on
#: its path at rest, so it is 0 here.
DEFAULTS = {"K_p_xy": _SEED.K_p[0], "K_p_z": _SEED.K_p[2], "K_v_xy": _SEED.K_v[0], "K_v_z": _SEED.K_v[2],
            "K_R_xy": _SEED.K_R[0], "K_R_z": _SEED.K_R[2], "K_w_xy": _SEED.K_w[0], "K_w_z": _SEED.K_w[2],
            "x_end": _PLAN.p_end[0], "y_end": _PLAN.p_end[1], "z_end": _PLAN.p_end[2], "duration": _PLAN.duration,
            "start_tilt": 0.0}
#: The initial error the tuning panels start from. From rest on its path the template's errors are
#: the start-up spike (1.5e-5 m) and the numerical feedforward (2e-6 m in motion), which the gains
#: barely change: their moves were invisible. Started 20 deg off its attitude, the vehicle's thrust
#: points sideways for a moment, and each gain shapes a transient one can see, in attitude and in
#: position. (A start OFF the path would not do: R_bd jumps in the first sample, and the template's
#: backward differences turn the jump into an angular velocity beyond 100 rad/s.)
PANEL_START = {"start_tilt": 20.0}
#: Axis of the start tilt, ``R(0) = R_d(0) Rot(axis, start_tilt)``: it has roll, pitch and yaw parts,
#: so every attitude gain acts.
START_TILT_AXIS = tuple(np.array([1.0, -1.0, 1.0]) / np.sqrt(3.0))


def start_state(start_tilt, *, psi_start=_PLAN.psi_start):
    """``R0 = Rz(psi_start) Rot(START_TILT_AXIS, start_tilt [deg])`` for :func:`simulation.simulate`;
    None (the simulator's own start, on the path) when ``start_tilt`` is 0.

    >>> R0 = start_state(20.0)
    >>> round(float(np.degrees(np.arccos((np.trace(R0) - 1) / 2))), 6)
    20.0
    """
    if start_tilt == 0.0:
        return None
    K, angle = hat(np.asarray(START_TILT_AXIS)), np.radians(float(start_tilt))
    tilt = np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)      # Rodrigues' formula
    return Rz(psi_start) @ tilt


#: A flight farther than this from its plan, ``|e_p| = |p - p_d|`` [m], is lost (:func:`lost_status`):
#: twice the largest error the sliders' gains give a flight that keeps to its plan (the mass error's
#: sag ``Δm g / K_p,z`` = 2.9 m at K_p,z = 1 N/m, overshooting to 4.5 m at K_v,z = 0.5 N s/m), three
#: times the course plan's size (|(1, 1, -3)| = 3.3 m), a lecture room's size. A flight lost to the rotor
#: limits passes it within seconds and falls hundreds of metres, inside :func:`simulation.simulate`'s
#: divergence bound (1 km), which is the vehicle's, not the lesson's.
LOST_ERROR = 10.0


def lost_status(flight, bound=LOST_ERROR):
    """``"lost: ..."`` when ``|e_p|`` passes ``bound`` [m] in ``flight``: when it did, why if a rotor
    limit acted before then, the largest and the final error; None when the flight kept within it.

    >>> flight, status = lecture_flight("rotor-speed limits", duration=10.0, start_tilt=20.0)
    >>> flight.completed, status[:44]                  # flown to its end, 875 m below its plan
    (True, 'lost: |e_p| passed 10 m at t = 3.535 s, with')
    """
    error = np.linalg.norm(flight.e_p, axis=1)
    beyond = np.flatnonzero(error > bound)
    if beyond.size == 0:
        return None
    k, peak = beyond[0], int(np.argmax(error))
    saturated = getattr(flight, "saturated", None)
    held = 0.0 if saturated is None else float(np.sum(saturated[:k + 1]) * flight.Ts)
    why = f", with a rotor at its thrust limit {held:.2f} s of the first {flight.t[k]:.2f} s" if held > 0 else ""
    return (f"lost: |e_p| passed {bound:g} m at t = {flight.t[k]:.3f} s{why}; largest {error[peak]:.3g} m "
            f"at t = {flight.t[peak]:.2f} s, {error[-1]:.3g} m at the end ({flight.t[-1]:.1f} s)")


def template_flight(*, t_final=None, **settings):
    """Fly the template with ``settings`` (names of :data:`DEFAULTS`); returns ``(result, status text)``.

    ``t_final`` defaults to 10 s after the end of the motion (30 s for the course's 20 s).
    A diverging setting is not an error here: the flight up to the divergence is returned
    and the status says when and why; so does a flight lost from its plan (:func:`lost_status`).
    """
    unknown = set(settings) - set(DEFAULTS)
    if unknown:
        raise TypeError(f"unknown tuning settings {sorted(unknown)}; expected some of {list(DEFAULTS)}")
    s = {**DEFAULTS, **settings}
    controller = GeometricController.course_template(
        K_p=(s["K_p_xy"], s["K_p_xy"], s["K_p_z"]), K_v=(s["K_v_xy"], s["K_v_xy"], s["K_v_z"]),
        K_R=(s["K_R_xy"], s["K_R_xy"], s["K_R_z"]), K_w=(s["K_w_xy"], s["K_w_xy"], s["K_w_z"]))
    plan = planning.course_trajectory(p_end=(s["x_end"], s["y_end"], s["z_end"]), duration=s["duration"])
    t_final = s["duration"] + 10.0 if t_final is None else t_final
    try:
        flight = simulation.simulate(controller, plan, t_final=t_final, R0=start_state(s["start_tilt"]))
    except simulation.SimulationDiverged as error:
        return error.result, f"diverged: {error}"
    lost = lost_status(flight) if flight.completed else None
    if lost is not None:
        return flight, lost
    return flight, (f"{flight.reason}: at {flight.t[-1]:.1f} s |e_p| = {np.abs(flight.e_p[-1]).max():.1e} m, "
                    f"|e_R| = {np.abs(flight.e_R[-1]).max():.1e}; largest |e_p| {np.abs(flight.e_p).max():.1e} m")


# ---------------------------------------------------------------------------------------------
# The lecture's scenarios: where the gains matter
# ---------------------------------------------------------------------------------------------

#: Thrust limits per rotor [N] of the rotor-speed-limit scenario (hover needs 2.94 N per rotor).
ROTOR_THRUST_LIMITS = (0.5, 4.0)
#: Standard deviations of the measurement noise scenario: p [m], v [m/s], R [rad], w [rad/s].
MEASUREMENT_NOISE = (1e-4, 1e-3, 1e-4, 1e-3)
#: Start-up window [s]: the template's delayed 12 N (hover needs 11.772 N) and R_bd(-1) = I make a
#: spike here; the metrics report it apart from the motion.
STARTUP = 1.0
#: When the disturbances of the wrench scenarios begin [s] (after the start-up).
DISTURBANCE_ONSET = 2.0


def _gusts(t):
    """Gusty wind from ``DISTURBANCE_ONSET``: sums of sines [N] along x, y, z, ramped in over 1 s."""
    on = np.clip(t - DISTURBANCE_ONSET, 0.0, 1.0)
    table = np.zeros((t.size, 6))
    table[:, 0] = on * (1.0 + 1.2 * np.sin(2 * np.pi * 0.3 * t) + 0.6 * np.sin(2 * np.pi * 1.1 * t + 1.0))
    table[:, 1] = on * (0.8 * np.sin(2 * np.pi * 0.45 * t + 2.0) + 0.4 * np.sin(2 * np.pi * 1.7 * t))
    table[:, 2] = on * 0.8 * np.sin(2 * np.pi * 0.7 * t + 0.5)
    return table


def _constant_wrench(t):
    """1 N along world x and y and -0.4 N m about yaw (the 2024/25 homework's wrench), from the onset."""
    return np.outer(t >= DISTURBANCE_ONSET, [1.0, 1.0, 0.0, 0.0, 0.0, -0.4])


@dataclasses.dataclass(frozen=True)
class Scenario:
    """What a scenario changes: the plant (``mass`` [kg], ``inertia_scale``), the ``wrench`` (a
    function of t as :func:`simulation.simulate` takes it), ``noise``, ``rotor_limits``, and the
    trajectory sliders it moves to when chosen (``trajectory``); ``note`` is what the panel says."""
    title: str
    note: str
    mass: float = None
    inertia_scale: float = None
    wrench: object = None
    noise: tuple = None
    rotor_limits: tuple = None
    trajectory: tuple = ()

    @property
    def disturbance(self):
        return self.wrench is not None or self.mass is not None


SCENARIOS = {
    "nominal": Scenario("nominal", "The controller's model is the plant: errors are the start tilt set below, "
                        "the start-up spike and rounding."),
    "mass error": Scenario("mass error: plant 1.5 kg, model 1.2 kg",
                           "0.3 kg the controller does not know: a static error Δm g / K_p,z, no integral action.",
                           mass=1.5),
    "inertia error": Scenario("inertia error: plant I_b × 1.5",
                              "The feedforward torque I_b ω̇_d is 1/3 short; a 6 s motion makes it matter.",
                              inertia_scale=1.5, trajectory=(("duration", 6.0),)),
    "constant wrench": Scenario("constant wrench from t = 2 s",
                                "1 N along x and y, −0.4 N m about yaw (the 2024/25 homework's wrench): "
                                "an offset e_p = f / K_p.", wrench=_constant_wrench),
    "gusty wrench": Scenario("gusty wind from t = 2 s", "Forces up to about 2.8 N at 0.3-1.7 Hz: stiffer, "
                             "better damped loops follow closer.", wrench=_gusts),
    "measurement noise": Scenario("measurement noise", "σ = 0.1 mm, 1 mm/s, 0.1 mrad, 1 mrad/s. The template "
                                  "differentiates R_bd twice over Ts = 1 ms: the noise reaches τ as 1/Ts².",
                                  noise=MEASUREMENT_NOISE),
    "rotor-speed limits": Scenario("rotor-speed limits: 0.5-4.0 N per rotor",
                                   "An X quadrotor (arm 0.25 m): yaw needs thrust differences of I_zz ψ̈ / (4 κ), "
                                   "κ = 13 mm; the mixer gives yaw last. Red: saturated.",
                                   rotor_limits=ROTOR_THRUST_LIMITS,
                                   trajectory=(("duration", 10.0), ("start_tilt", 0.0))),
    "aggressive trajectory": Scenario("aggressive trajectory: to (3, 3, −6) m in 4 s",
                                      "Peak acceleration about 3 m/s²: the template's one-step delays and the "
                                      "backward differences now cost tracking.",
                                      trajectory=(("x_end", 3.0), ("y_end", 3.0), ("z_end", -6.0), ("duration", 4.0))),
}


def lecture_flight(scenario="nominal", *, t_final=None, seed=1, **settings):
    """Fly the template in ``scenario`` (a key of :data:`SCENARIOS`) with ``settings`` (names of
    :data:`DEFAULTS`); returns ``(result, status text)`` like :func:`template_flight`: "completed",
    the controller's reason for stopping, "diverged: ..." or "lost: ..." (:func:`lost_status`).

    >>> flight, status = lecture_flight("mass error", duration=4.0, t_final=8.0)
    >>> round(float(flight.e_p[-1, 2]), 3)          # 0.3 kg * 9.81 m/s^2 / K_p,z = 100 N/m, downwards
    0.029
    """
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; expected one of {list(SCENARIOS)}")
    unknown = set(settings) - set(DEFAULTS)
    if unknown:
        raise TypeError(f"unknown tuning settings {sorted(unknown)}; expected some of {list(DEFAULTS)}")
    sc = SCENARIOS[scenario]
    s = {**DEFAULTS, **settings}
    base = GeometricController.course_template(
        K_p=(s["K_p_xy"], s["K_p_xy"], s["K_p_z"]), K_v=(s["K_v_xy"], s["K_v_xy"], s["K_v_z"]),
        K_R=(s["K_R_xy"], s["K_R_xy"], s["K_R_z"]), K_w=(s["K_w_xy"], s["K_w_xy"], s["K_w_z"]))
    controller = LectureController(base, noise=sc.noise, rotor_limits=sc.rotor_limits, seed=seed)
    plan = planning.course_trajectory(p_end=(s["x_end"], s["y_end"], s["z_end"]), duration=s["duration"])
    t_final = s["duration"] + 10.0 if t_final is None else t_final
    inertia = None if sc.inertia_scale is None else sc.inertia_scale * base.inertia
    try:
        flight = simulation.simulate(controller, plan, t_final=t_final, R0=start_state(s["start_tilt"]),
                                     plant=simulation.Plant(mass=sc.mass, inertia=inertia), wrench=sc.wrench)
    except simulation.SimulationDiverged as error:
        return error.result, f"diverged: {error}"
    if not flight.completed:
        return flight, flight.reason
    return flight, lost_status(flight) or "completed"


def attitude_error_deg(flight):
    """The attitude error angle [deg] from ``Psi = 1/2 tr(I - R_d^T R) = 1 - cos(angle)``."""
    return np.degrees(np.arccos(np.clip(1.0 - flight.Psi, -1.0, 1.0)))


def lecture_metrics(flight, *, duration, startup=STARTUP):
    """Metrics of a flight that respond to the gains, by name (SI units, angles in deg).

    The start-up spike (``t < startup``) is reported apart; the motion is ``startup <= t <= duration``;
    peaks of attitude error, thrust and torque are taken after the start-up; ``time saturated`` [s]
    counts the samples where a rotor limit acted (0 without limits).
    """
    t = flight.t
    error = np.linalg.norm(flight.e_p, axis=1)
    first, motion, after = t < startup, (t >= startup) & (t <= duration), t >= startup
    def peak(values, where):
        return float(values[where].max()) if np.any(where) else float("nan")
    return {
        "start-up peak |e_p| [m]": peak(error, first),
        "RMS |e_p| in motion [m]": float(np.sqrt(np.mean(error[motion] ** 2))) if np.any(motion) else float("nan"),
        "peak |e_p| in motion [m]": peak(error, motion),
        "final |e_p| [m]": float(error[-1]) if len(t) else float("nan"),
        "peak attitude error [deg]": peak(attitude_error_deg(flight), after),
        "peak u_T [N]": peak(flight.u_T, after),
        "peak |τ| [N m]": peak(np.linalg.norm(flight.tau, axis=1), after),
        "time saturated [s]": float(np.sum(flight.saturated) * flight.Ts),
    }

"""The course's facts, written once: each edition's vehicles, gains, trajectories, workspace
conditions and template constants, named after the edition and the exercise.

Two editions of the homework are covered (the year is the one in the workspace's file name):

* **2024** (a.y. 2023/24): 1 allocation, 2 three controllers, 3 ground/ceiling effect,
  4 wrench estimator on ``ws_homework_3_2024.mat``, 5 geometric-control template;
* **2025** (a.y. 2024/25): 1 allocation, 2 ground/ceiling effect, 3 wrench estimator on
  ``ws_homework_3_2025.mat``, 4 geometric-control template, 5 tilting-rotor quadrotor (Voliro).

:data:`EDITIONS` maps each year to its :class:`Edition`; ``EDITIONS[y].exercise(n)`` is the facts of
exercise ``n``.  The same facts have direct names after edition and exercise, e.g.
:data:`EXERCISE_4_2024` (the 2024 workspace flight) or :data:`EXERCISE_5_2025` (the tilting
template).  Only numbers live here: the modules that build plans, controllers and plants from
them (``planning``, ``controllers``, ``flightlog``, ``tilting``) import this one, never the reverse.

>>> TEMPLATE_QUADROTOR.mass, TEMPLATE_QUADROTOR.inertia
(1.2, (1.2416, 1.2416, 2.4832))
>>> EDITIONS[2025].exercise(3) is EXERCISE_3_2025 is WORKSPACE_2025
True
>>> round(EXERCISE_5_2025.vehicle.mass * 9.81 / (4 * EXERCISE_5_2025.vehicle.c_f), 2)  # template's hover u_w
195281.58
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


# ---------------------------------------------------------------------------------------------
# Kinds of facts
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Quadrotor:
    """A rigid multirotor as a controller or a plant sees it: ``mass`` [kg] and the principal
    moments ``inertia`` (3,) of ``I_b`` [kg m^2] (body FRD axes)."""
    mass: float
    inertia: tuple

    @property
    def I_b(self):
        """``diag(inertia)`` (3, 3) [kg m^2], a new array each time."""
        return np.diag(np.array(self.inertia, dtype=float))


@dataclass(frozen=True)
class GeometricGains:
    """Diagonal gains of the geometric controller: ``K_p`` [N/m], ``K_v`` [N s/m], ``K_R`` [N m],
    ``K_w`` [N m s], each the 3 diagonal entries."""
    K_p: tuple
    K_v: tuple
    K_R: tuple
    K_w: tuple

    def as_dict(self):
        """``{"K_p": ..., "K_v": ..., "K_R": ..., "K_w": ...}``, for a controller's keywords."""
        return {"K_p": self.K_p, "K_v": self.K_v, "K_R": self.K_R, "K_w": self.K_w}


@dataclass(frozen=True)
class RestToRestFacts:
    """A rest-to-rest plan: ``p_start`` -> ``p_end`` [m] (NED) and yaw ``psi_start`` -> ``psi_end``
    [rad] on the polynomial law of ``order`` over ``duration`` [s], then holding the end point."""
    p_start: tuple
    p_end: tuple
    duration: float
    order: int = 7
    psi_start: float = 0.0
    psi_end: float = 0.0


@dataclass(frozen=True)
class PoseFacts:
    """A full-pose rest-to-rest plan: the position of ``position`` and the attitude from
    ``R_start = I`` to ``R_end = Rz(yaw) Ry(pitch) Rx(roll)``, ``rpy_end = (roll, pitch, yaw)`` [rad],
    about a fixed axis on the same law."""
    position: RestToRestFacts
    rpy_end: tuple


@dataclass(frozen=True)
class WorkspaceFlight:
    """The recorded flight of a wrench-estimator exercise (the students' ``file``).

    ``model_mass`` [kg]: the controller's and the estimator's model; ``true_mass`` [kg]: the plant's;
    ``vehicle``: the model's inertia; ``f_e`` [N] (world) and ``tau_e`` [N m] (body) applied from
    t = 0; ``Ts`` [s] and ``t_final`` [s] of the log; ``trajectory``: the plan flown.
    """
    file: str
    vehicle: Quadrotor
    true_mass: float
    f_e: tuple
    tau_e: tuple
    trajectory: RestToRestFacts
    Ts: float = 1e-3
    t_final: float = 30.0

    @property
    def model_mass(self):
        return self.vehicle.mass

    @property
    def wrench(self):
        """``[f_e, tau_e]`` (6,) as a tuple [N, N m]."""
        return tuple(self.f_e) + tuple(self.tau_e)


@dataclass(frozen=True)
class GeometricTemplate:
    """The geometric-control Simulink template: its ``vehicle``, ``trajectory``, sampling ``Ts`` [s],
    stop time ``t_final`` [s], the thrust delay's ``initial_thrust`` [N] and the seed report's gains."""
    vehicle: Quadrotor
    trajectory: RestToRestFacts
    seed_gains: GeometricGains
    other_gains: GeometricGains
    initial_thrust: float
    Ts: float = 1e-3
    t_final: float = 30.0


@dataclass(frozen=True)
class TiltingVehicleFacts:
    """The 2024/25 template's tilting quadrotor: ``mass`` [kg], ``inertia`` (3,) [kg m^2], thrust
    ``c_f`` [N s^2] and drag-torque ``c_m`` [N m s^2] per squared rotor speed, ``arm_length`` [m];
    rotors 1..4 on the body +x, +y, -x, -y arms, each tilting about its own arm."""
    mass: float
    inertia: tuple
    c_f: float
    c_m: float
    arm_length: float

    @property
    def yaw_moment_per_thrust(self):
        """``c_m / c_f`` [m]: a rotor's drag torque per newton of its thrust."""
        return self.c_m / self.c_f


@dataclass(frozen=True)
class TiltingTemplate:
    """The tilting-rotor Simulink template (Voliro approach): vehicle, full-pose plan, ``Ts`` [s],
    ``t_final`` [s]; the delays start at hover speeds ``m g / (4 c_f)`` and zero tilts."""
    vehicle: TiltingVehicleFacts
    trajectory: PoseFacts
    Ts: float = 1e-3
    t_final: float = 30.0


@dataclass(frozen=True)
class Edition:
    """One edition of the homework: ``year`` of its workspace file, ``academic_year``, and
    ``exercises`` (number -> (topic, facts or None))."""
    year: int
    academic_year: str
    exercises: dict = field(default_factory=dict)

    def exercise(self, number):
        """The facts of exercise ``number`` (None for an exercise without numbers)."""
        if number not in self.exercises:
            raise ValueError(f"number must be one of {sorted(self.exercises)} (the {self.academic_year} "
                             f"edition's exercises), got {number!r}")
        return self.exercises[number][1]

    def topic(self, number):
        """What exercise ``number`` asks, in a few words."""
        self.exercise(number)
        return self.exercises[number][0]

    def number_of(self, topic):
        """The number of the exercise on ``topic`` in this edition (e.g. "wrench estimator")."""
        for number, (name, _) in self.exercises.items():
            if name == topic:
                return number
        raise ValueError(f"topic must be one of {[name for name, _ in self.exercises.values()]}, got {topic!r}")


# ---------------------------------------------------------------------------------------------
# The facts (COURSE.md)
# ---------------------------------------------------------------------------------------------

#: The course's quadrotor inertia moment about body x and y [kg m^2]; about z it is twice this.
_I_XY = 1.2416

#: The geometric-control template's quadrotor (2024 exercise 5, 2025 exercise 4): 1.2 kg,
#: ``I_b = diag(1.2416, 1.2416, 2 * 1.2416)`` kg m^2.
TEMPLATE_QUADROTOR = Quadrotor(mass=1.2, inertia=(_I_XY, _I_XY, 2 * _I_XY))
#: The workspace flights' model (both editions): the same inertia, a supposed mass of 1.5 kg.
WORKSPACE_MODEL = Quadrotor(mass=1.5, inertia=TEMPLATE_QUADROTOR.inertia)
#: The plant's true mass in the workspace flights [kg] (what the estimator should recover).
WORKSPACE_TRUE_MASS = 1.25

#: The template's plan: order 7, (0, 0, -1) -> (1, 1, -4) m in 20 s, yaw 0 -> 20 deg.
TEMPLATE_TRAJECTORY = RestToRestFacts(p_start=(0.0, 0.0, -1.0), p_end=(1.0, 1.0, -4.0), duration=20.0,
                                      order=7, psi_start=0.0, psi_end=float(np.radians(20.0)))
#: The workspace flights' plan: the same path at constant yaw 0.
WORKSPACE_TRAJECTORY = RestToRestFacts(p_start=TEMPLATE_TRAJECTORY.p_start, p_end=TEMPLATE_TRAJECTORY.p_end,
                                       duration=TEMPLATE_TRAJECTORY.duration, order=7)

#: The seed report's gains: K_p = diag(50, 50, 100), K_v = 5 I, K_R = diag(100, 100, 200), K_w = diag(30, 30, 5).
SEED_GAINS = GeometricGains(K_p=(50.0, 50.0, 100.0), K_v=(5.0, 5.0, 5.0), K_R=(100.0, 100.0, 200.0),
                            K_w=(30.0, 30.0, 5.0))
#: Other students' gains: K_p = diag(100, 100, 1000), K_v = diag(10, 10, 50), K_R = diag(100, 100, 700),
#: K_w = diag(10, 10, 30).
OTHER_STUDENT_GAINS = GeometricGains(K_p=(100.0, 100.0, 1000.0), K_v=(10.0, 10.0, 50.0),
                                     K_R=(100.0, 100.0, 700.0), K_w=(10.0, 10.0, 30.0))

#: The geometric-control template: Ts = 1 ms, stop 30 s, the thrust delay starting at 12 N.
GEOMETRIC_TEMPLATE = GeometricTemplate(vehicle=TEMPLATE_QUADROTOR, trajectory=TEMPLATE_TRAJECTORY,
                                       seed_gains=SEED_GAINS, other_gains=OTHER_STUDENT_GAINS,
                                       initial_thrust=12.0)

#: The 2024 workspace: 0.5 N along world x and y, 0.2 N m about body yaw.
WORKSPACE_2024 = WorkspaceFlight(file="ws_homework_3_2024.mat", vehicle=WORKSPACE_MODEL,
                                 true_mass=WORKSPACE_TRUE_MASS, f_e=(0.5, 0.5, 0.0), tau_e=(0.0, 0.0, 0.2),
                                 trajectory=WORKSPACE_TRAJECTORY)
#: The 2025 workspace: 1 N along world x and y, -0.4 N m about body yaw.
WORKSPACE_2025 = WorkspaceFlight(file="ws_homework_3_2025.mat", vehicle=WORKSPACE_MODEL,
                                 true_mass=WORKSPACE_TRUE_MASS, f_e=(1.0, 1.0, 0.0), tau_e=(0.0, 0.0, -0.4),
                                 trajectory=WORKSPACE_TRAJECTORY)

#: The 2024/25 tilting quadrotor: 1.32 kg, I_b = diag(0.0154, 0.0154, 0.0263) kg m^2,
#: c_f = 1.65776e-5 N s^2, c_m = 2.1792e-7 N m s^2, arm 0.45 m.
TILTING_QUADROTOR = TiltingVehicleFacts(mass=1.32, inertia=(0.0154, 0.0154, 0.0263), c_f=1.65776e-5,
                                        c_m=2.1792e-7, arm_length=0.45)
#: The tilting template's plan: the template's path, and the attitude I -> Rz(pi) Ry(pi/4) Rx(pi/4)
#: (roll = pitch = 45 deg, yaw = 180 deg) on the same law, then 10 s hovering tilted.
TILTED_HOVER_TRAJECTORY = PoseFacts(
    position=RestToRestFacts(p_start=TEMPLATE_TRAJECTORY.p_start, p_end=TEMPLATE_TRAJECTORY.p_end,
                             duration=TEMPLATE_TRAJECTORY.duration, order=7),
    rpy_end=(np.pi / 4, np.pi / 4, np.pi))
#: The tilting-rotor template (2025 exercise 5).
TILTING_TEMPLATE = TiltingTemplate(vehicle=TILTING_QUADROTOR, trajectory=TILTED_HOVER_TRAJECTORY)

#: Lee, Leok, McClamroch (CDC 2010)'s example, the course's second geometric scenario (recovery
#: from a 178 deg attitude error): m = 4.34 kg, J = diag(0.0820, 0.0845, 0.1377) kg m^2.
LEE_2010_VEHICLE = Quadrotor(mass=4.34, inertia=(0.0820, 0.0845, 0.1377))
#: Its arm [m] and drag-to-thrust ratio c_tau_f [m].
LEE_2010_ARM = 0.315
LEE_2010_C_TAU_F = 8.004e-4
#: Its gains, written in the paper as k_x = 16 m [N/m], k_v = 5.6 m [N s/m], k_R = 8.81 [N m],
#: k_Omega = 2.54 [N m s] (scalars: each gain times the identity).
LEE_2010_K_X = 16.0 * LEE_2010_VEHICLE.mass
LEE_2010_K_V = 5.6 * LEE_2010_VEHICLE.mass
LEE_2010_K_R = 8.81
LEE_2010_K_OMEGA = 2.54

# -- by edition and exercise ------------------------------------------------------------------

EXERCISE_4_2024 = WORKSPACE_2024       #: 2023/24 exercise 4: the wrench estimator's flight
EXERCISE_5_2024 = GEOMETRIC_TEMPLATE   #: 2023/24 exercise 5: the geometric-control template
EXERCISE_3_2025 = WORKSPACE_2025       #: 2024/25 exercise 3: the wrench estimator's flight
EXERCISE_4_2025 = GEOMETRIC_TEMPLATE   #: 2024/25 exercise 4: the geometric-control template
EXERCISE_5_2025 = TILTING_TEMPLATE     #: 2024/25 exercise 5: the tilting-rotor quadrotor

#: The editions by the year of their workspace file.
EDITIONS = {
    2024: Edition(2024, "2023/24", {1: ("allocation", None), 2: ("three controllers", None),
                                    3: ("ground and ceiling effect", None), 4: ("wrench estimator", EXERCISE_4_2024),
                                    5: ("geometric control", EXERCISE_5_2024)}),
    2025: Edition(2025, "2024/25", {1: ("allocation", None), 2: ("ground and ceiling effect", None),
                                    3: ("wrench estimator", EXERCISE_3_2025), 4: ("geometric control", EXERCISE_4_2025),
                                    5: ("tilting rotors", EXERCISE_5_2025)}),
}


def workspace_flight(year):
    """The :class:`WorkspaceFlight` of the edition ``year`` (2024 or 2025)."""
    if year not in EDITIONS:
        raise ValueError(f"edition must be one of {sorted(EDITIONS)}, got {year!r}")
    edition = EDITIONS[year]
    return edition.exercise(edition.number_of("wrench estimator"))

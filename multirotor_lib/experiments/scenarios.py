"""Exercise 2: the seven scenarios in which the hierarchical, passivity-based and geometric
controllers are compared, and their figures.

Each scenario shows one of the course's claims (COURSE.md, exercise 2) in simulation, flown by
the harness of :mod:`~multirotor_lib.experiments.comparison` (the same :class:`~multirotor_lib.experiments.comparison.Flight`
with each controller, the same closed loops :class:`~multirotor_lib.experiments.comparison.LoopDesign`).
The scenarios are the functions ``scenario_1_nominal`` ... ``scenario_7_inertia_error``
(:data:`SCENARIOS`, flights from :func:`scenario_flight`); each returns a :class:`ScenarioResult`
(runs, metrics table and the figures its claim is checked on).  ``plot_*`` draw them.

>>> result = scenario_4_attitude_error(angles=(30.0,), fast=True)
>>> [run.metrics.outcome for run in result.runs]
['completed', 'completed', 'completed']
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from multirotor_lib import config, course
from multirotor_lib.physics import planning
from multirotor_lib.experiments.comparison import (THREE, Flight, LoopDesign, MetricsTable, compare,
                                                   make_controller, run)
from multirotor_lib.physics.dynamics import GRAVITY
from multirotor_lib.physics.rotations import attitude_error_angles
from multirotor_lib.checks import real_array

#: line styles of :func:`plot_runs`: the hierarchical and passivity flights often coincide,
#: so the wide pale solid line stays visible under the dashed one
RUN_STYLES = {"hierarchical": dict(linestyle="-", linewidth=3.0, alpha=0.55),
              "passivity": dict(linestyle="--", linewidth=1.6),
              "passivity+estimator": dict(linestyle="-.", linewidth=1.6),
              "geometric": dict(linestyle=":", linewidth=2.2)}


def tilt_angle(R):
    """Angle [rad] between the body z axis and the world's down axis e3, per sample (0 = level)."""
    return np.arccos(np.clip(R[:, 2, 2], -1.0, 1.0))


@dataclass
class ScenarioResult:
    """The runs of one scenario, their table, and the figures the scenario's claim is checked on
    (``facts``, a dict: e.g. the time the plan's acceleration reaches g)."""
    number: int
    title: str
    claim: str
    runs: list
    facts: dict = field(default_factory=dict)

    @property
    def table(self):
        return MetricsTable(r.metrics for r in self.runs)

    def get(self, kind, variant=None):
        """The :class:`~multirotor_lib.experiments.comparison.Run` of controller ``kind`` (and ``variant``, if the scenario has several)."""
        for r in self.runs:
            if r.kind == kind and (variant is None or r.variant == variant):
                return r
        raise KeyError(f"scenario {self.number} has no run of {kind!r}"
                       + ("" if variant is None else f" with variant {variant!r}")
                       + f"; runs: {[(r.kind, r.variant) for r in self.runs]}")

    @property
    def variants(self):
        seen = []
        for r in self.runs:
            if r.variant not in seen:
                seen.append(r.variant)
        return seen

    @property
    def runtime(self):
        """Total simulation time of the scenario's runs [s]."""
        return sum(r.metrics.runtime for r in self.runs)

    def _repr_html_(self):
        return f"<h4>Scenario {self.number}: {self.title}</h4><p>{self.claim}</p>" + self.table._repr_html_()

    def __str__(self):
        return f"Scenario {self.number}: {self.title}\n{self.claim}\n{self.table}"


def _fast(fast):
    return config.FAST_MODE if fast is None else bool(fast)


def first_time(t, condition):
    """First ``t`` where ``condition`` holds, or None."""
    index = np.flatnonzero(condition)
    return None if index.size == 0 else float(t[index[0]])


def _sample_plan(plan, t_final, Ts=1e-3):
    t = np.arange(int(round(t_final / Ts)) + 1) * Ts
    return t, plan.sample(t)


# ---------------------------------------------------------------------------------------------
# The seven scenarios
# ---------------------------------------------------------------------------------------------

#: Exercise 4's flight conditions (:data:`~multirotor_lib.course.EXERCISE_4_2024`): model 1.5 kg, true 1.25 kg,
#: 0.5 N along world x and y, 0.2 N m about body z.
EXERCISE_4_CONDITIONS = dict(controller_mass=course.EXERCISE_4_2024.model_mass,
                             plant_mass=course.EXERCISE_4_2024.true_mass, wrench=course.EXERCISE_4_2024.wrench)
#: Initial roll errors [deg] of scenario 4 (full and fast form).
ATTITUDE_ERRORS = (30.0, 60.0, 90.0, 120.0, 150.0, 178.0)
ATTITUDE_ERRORS_FAST = (30.0, 90.0, 150.0, 178.0)
#: Peak downward accelerations [g] of scenario 5's two plans: faster than free fall, and within the limit.
DESCENT_PEAKS = (1.25, 0.8)
DESCENT_DISTANCE = 8.0
#: Ratios omega_a / omega_p of scenario 6 (full and fast form).
BANDWIDTH_RATIOS = (10.0, 5.0, 3.0, 2.0, 1.0)
BANDWIDTH_RATIOS_FAST = (5.0, 2.0, 1.0)
#: Initial pitches [deg] of :func:`singularity_sweep` (the RPY-based guard stops at 88 deg).
SINGULARITY_PITCHES = (30.0, 60.0, 75.0, 80.0, 84.0, 86.0, 87.0, 87.5)
#: Scenario 3's second hierarchical flight: the pitch guard moved close to 90 deg [deg].
UNGUARDED_PITCH = 89.9


#: The course quadrotor's principal moments [kg m^2] (the plant of every scenario).
_INERTIA = course.TEMPLATE_QUADROTOR.inertia


def products_of_inertia(inertia, fraction):
    """``inertia`` (3 principal moments [kg m^2]) with every product of inertia set to
    ``fraction * sqrt(I_ii I_jj)`` (a 3x3 matrix; positive definite for ``|fraction| < 0.5``)."""
    I_b = np.diag(real_array(inertia, "inertia"))
    scale = np.sqrt(np.outer(np.diag(I_b), np.diag(I_b)))
    return I_b + float(fraction) * scale * (1.0 - np.eye(3))


#: Scenario 7's controller models of the course vehicle: (label, inertia [kg m^2]).
INERTIA_MODELS = (
    ("exact model", _INERTIA),
    ("model +30 %", tuple(1.3 * np.array(_INERTIA))),
    ("model -30 %", tuple(0.7 * np.array(_INERTIA))),
    ("model with products of inertia 0.3", tuple(map(tuple, products_of_inertia(_INERTIA, 0.3)))),
)


def _descent(peak, t_final):
    duration = planning.minimum_duration(DESCENT_DISTANCE, peak * GRAVITY)
    plan = planning.RestToRest((0.0, 0.0, -10.0), (0.0, 0.0, -10.0 + DESCENT_DISTANCE), duration)
    return Flight(name=f"descent, a_max = {peak:g} g in {duration:.2f} s", plan=plan, t_final=t_final)


def scenario_flight(number, *, fast=None, roll_error=150.0, descent_peak=DESCENT_PEAKS[0],
                    model_inertia=INERTIA_MODELS[2][1]):
    """The :class:`~multirotor_lib.experiments.comparison.Flight` of scenario ``number`` (1..7); scenario 4 takes
    the initial ``roll_error`` [deg], scenario 5 the plan's peak downward acceleration ``descent_peak``
    [g], scenario 7 the controllers' ``model_inertia`` [kg m^2] (the plant keeps the course's)."""
    fast = _fast(fast)
    if number == 1:
        return Flight(name="template trajectory", plan=planning.course_trajectory(),
                      t_final=22.0 if fast else course.GEOMETRIC_TEMPLATE.t_final)
    if number == 2:
        return Flight(name="mass error and disturbances", plan=planning.course_trajectory(),
                      t_final=22.0 if fast else course.EXERCISE_4_2024.t_final, **EXERCISE_4_CONDITIONS)
    if number == 3:
        return Flight(name="dive", plan=planning.RestToRest((0.0, 0.0, -10.0), (3.0, 3.0, -2.0), 2.0),
                      t_final=4.0 if fast else 6.0)
    if number == 4:
        return Flight(name=f"hover, roll error {roll_error:g} deg", plan=planning.hover((0.0, 0.0, -1.0)),
                      t_final=4.0 if fast else 6.0, initial_rpy=(np.radians(roll_error), 0.0, 0.0))
    if number == 5:
        return _descent(descent_peak, 5.0 if fast else 6.0)
    if number == 6:
        return Flight(name="3 s move", plan=planning.RestToRest((0.0, 0.0, -1.0), (2.0, 2.0, -2.0), 3.0),
                      t_final=6.0 if fast else 8.0)
    if number == 7:
        plan = planning.RestToRest((0.0, 0.0, -1.0), (2.0, 2.0, -2.0), 2.0, 7, 0.0, np.pi)
        return Flight(name="2 s move with a half turn of yaw", plan=plan, t_final=3.0 if fast else 4.0,
                      inertia=tuple(real_array(model_inertia, "model_inertia").tolist()),
                      plant_inertia=_INERTIA)
    raise ValueError(f"number must be one of {sorted(SCENARIOS)}, got {number!r}")


def scenario_1_nominal(*, tuning=None, fast=None):
    """Scenario 1: the template trajectory (exercise 5) with the nominal model: all three track."""
    return ScenarioResult(1, "template trajectory, nominal model",
                          "With an exact model and no disturbance all three controllers track the "
                          "template trajectory, to a few micrometres.",
                          compare(scenario_flight(1, fast=fast), tuning=tuning))


def scenario_2_model_errors(*, tuning=None, fast=None):
    """Scenario 2: mass error and constant disturbances (exercise 4's conditions).

    The mass enters only the outer loop's thrust inversion, which the three controllers share, so
    this scenario tells nothing about feedback linearisation (the inertia error of
    :func:`scenario_7_inertia_error` does): it shows the lack of integral action.
    Without compensation every controller ends with the static error of its position loop,
    ``e_ss = [f_x, f_y, f_z - (m - m_true) g] / (m omega_p^2)`` (``facts["predicted_error"]``); the
    passivity-based controller with the estimator in the loop removes it, its force estimate
    reaching ``facts["expected_estimate"]`` (``[0.5, 0.5, -2.4525]`` N, COURSE.md exercise 4).  The
    geometric controller is flown in both of its modes (the "ideal" feedforward uses the model's
    acceleration, which the wrong mass biases).
    """
    tuning = LoopDesign() if tuning is None else tuning
    flight = scenario_flight(2, fast=fast)
    runs = compare(flight, kinds=("hierarchical", "passivity", "passivity+estimator", "geometric"),
                   tuning=tuning)
    other_mode = "template" if tuning.geometric_mode == "ideal" else "ideal"
    runs.append(run(flight, "geometric", tuning=replace(tuning, geometric_mode=other_mode),
                    variant=f"{other_mode} mode"))
    m, m_true = flight.controller_mass, flight.plant_mass
    f = np.array(flight.wrench[:3])
    expected = np.array([f[0], f[1], f[2] - (m - m_true) * GRAVITY])
    with_estimator = next(r for r in runs if r.kind == "passivity+estimator").result
    facts = {"predicted_error": expected / (m * tuning.omega_p ** 2), "expected_estimate": expected,
             "final_estimate": with_estimator.w_hat[-1]}
    return ScenarioResult(2, "mass error and constant disturbances: no integral action",
                          "Model 1.5 kg (true 1.25 kg), 0.5 N along world x and y, 0.2 N m about body "
                          "z: the mass enters only the shared outer loop, and none of the three laws "
                          "has an integral action, so all end at the same static error of their "
                          "position loops; the exercise 4 estimator in the passivity loop removes it.",
                          runs, facts)


def scenario_3_steep_manoeuvre(*, tuning=None, fast=None):
    """Scenario 3: a dive along the diagonal, 8 m down and (3, 3) m across in 2 s.

    The plan's downward acceleration exceeds g (``facts["t_cross"]`` is when it reaches g), so the
    thrust direction ``-(a_d - g e3)`` turns through the horizontal: the required pitch passes 90 deg.
    The RPY-based controllers stop at their singularity; the geometric one flies through
    (the vehicle inverts, ``facts["geometric_max_tilt"]`` [deg]) with positive thrust and recovers.

    Scenario 5's planner limit has the same cause: the desired thrust direction ``-(mu - g e3)``
    reaching the horizontal, ``mu_z -> g`` in ``theta_d = atan(.../(mu_z - g))``.  To show it, the
    hierarchical controller flies the dive once more with its pitch guard moved from 88 deg to
    :data:`UNGUARDED_PITCH`: it then stops with scenario 5's ``mu_z >= g`` report, a few samples
    later (``facts["unguarded_status"]``, ``facts["unguarded_t_stop"]`` [s]).
    """
    tuning = LoopDesign() if tuning is None else tuning
    flight = scenario_flight(3, fast=fast)
    runs = compare(flight, tuning=tuning)
    t, ref = _sample_plan(flight.plan, flight.t_final)
    geometric = next(r for r in runs if r.kind == "geometric").result
    from multirotor_lib.sim.simulation import simulate   # here: it loads numba (see comparison.run)
    unguarded = simulate(make_controller("hierarchical", tuning=tuning, max_pitch=np.radians(UNGUARDED_PITCH)),
                         flight.plan, t_final=flight.t_final, Ts=flight.Ts)
    facts = {"t_cross": first_time(t, ref.a[:, 2] >= GRAVITY),
             "peak_planned_acceleration": float(ref.a[:, 2].max()),
             "geometric_max_tilt": float(np.degrees(tilt_angle(geometric.R).max())),
             "unguarded_status": unguarded.status, "unguarded_t_stop": len(unguarded.t) * flight.Ts,
             "unguarded_reason": unguarded.reason}
    return ScenarioResult(3, "steep manoeuvre: pitch through 90 deg",
                          "A dive faster than gravity with a horizontal dash asks for pitch through "
                          "90 deg: the RPY-based controllers hit their singularity, the geometric one "
                          "inverts and recovers.", runs, facts)


def scenario_4_attitude_error(*, angles=None, tuning=None, fast=None):
    """Scenario 4: hover with a large initial roll error ``angles`` [deg] (variants "roll0 = ...").

    The RPY-based thrust ``u_T = m |g e3 - mu|`` ignores the attitude: it starts at ``m g`` whatever
    the error and grows with the position error the tilted thrust causes.  The geometric thrust
    ``u_T = -A^T R e3 = |A| z_bd^T z_b`` starts at ``m g cos(error)`` and stays below ``|A|``.
    ``facts``: the angles, and per controller the peak thrust and the first computed thrust.
    """
    angles = (ATTITUDE_ERRORS_FAST if _fast(fast) else ATTITUDE_ERRORS) if angles is None else tuple(angles)
    runs = []
    for angle in angles:
        runs += compare(scenario_flight(4, fast=fast, roll_error=angle), tuning=tuning,
                        variant=f"roll0 = {angle:g} deg")
    facts = {"angles": np.array(angles)}
    for kind in THREE:
        own = [r for r in runs if r.kind == kind]
        facts[f"{kind}_peak_thrust"] = np.array([r.metrics.peak_thrust for r in own])
        facts[f"{kind}_first_thrust"] = np.array([r.result.u_T_now[0] for r in own])
    return ScenarioResult(4, "large initial attitude error",
                          "The hierarchical and passivity thrust starts at m g whatever the attitude "
                          "and grows with the error; the geometric thrust is |A| z_bd^T z_b: it "
                          "starts at m g cos(error) and is bounded by |A|.", runs, facts)


def scenario_5_fast_descent(*, tuning=None, fast=None):
    """Scenario 5: a vertical descent of :data:`DESCENT_DISTANCE` m planned with a peak downward
    acceleration above g, then re-planned with :func:`~multirotor_lib.physics.planning.minimum_duration` below g
    (:data:`DESCENT_PEAKS`).  The RPY-based controllers stop at ``mu_z >= g`` on the first plan (the
    planner limit); the geometric one completes it only by commanding negative thrust
    (``min u_T < 0``: upside down, pushing down).  All three fly the re-planned descent.
    ``facts[variant]``: the plan's duration and the time its acceleration reaches g (None: never).
    """
    runs, facts = [], {}
    for peak in DESCENT_PEAKS:
        flight = scenario_flight(5, fast=fast, descent_peak=peak)
        label = ("faster than gravity" if peak > 1.0 else "planner-limited") + f": {flight.name}"
        runs += compare(flight, tuning=tuning, variant=label)
        t, ref = _sample_plan(flight.plan, flight.t_final)
        facts[label] = {"duration": flight.plan.duration, "t_cross": first_time(t, ref.a[:, 2] >= GRAVITY)}
    return ScenarioResult(5, "descent faster than gravity",
                          "The hierarchical inversion needs mu_z < g: a descent planned faster than "
                          "free fall stops it; the same descent re-planned within the limit flies.",
                          runs, facts)


def scenario_6_inner_loop_bandwidth(*, ratios=None, tuning=None, fast=None):
    """Scenario 6: attitude loop ``omega_a = ratio * omega_p`` on a 3 s move (0, 0, -1) -> (2, 2, -2).

    Flown by the hierarchical controller with and without the feedforward of the filtered
    roll/pitch rates and accelerations ("no feedforward" is the textbook time-scale-separation
    design), and by the geometric controller.  Without feedforward the cascade needs the inner
    loop clearly faster than the outer one; with it (and in the geometric controller, whose
    feedforward is analytic) a slow inner loop costs accuracy, not stability.
    """
    tuning = LoopDesign() if tuning is None else tuning
    ratios = (BANDWIDTH_RATIOS_FAST if _fast(fast) else BANDWIDTH_RATIOS) if ratios is None else tuple(ratios)
    flight = scenario_flight(6, fast=fast)
    runs = []
    for ratio in ratios:
        loop = replace(tuning, omega_a=ratio * tuning.omega_p)
        variant = f"omega_a/omega_p = {ratio:g}"
        runs.append(run(flight, "hierarchical", tuning=loop, variant=variant))
        runs.append(run(flight, "hierarchical", tuning=replace(loop, attitude_feedforward=False),
                        variant=variant + ", no feedforward"))
        runs.append(run(flight, "geometric", tuning=loop, variant=variant))
    return ScenarioResult(6, "inner-loop bandwidth",
                          "Time-scale separation: without the attitude reference's derivatives the "
                          "hierarchical loop needs omega_a well above omega_p; with them a slow inner "
                          "loop costs accuracy only.", runs, {"ratios": np.array(ratios)})


def attitude_deviation(run, reference):
    """Angle [deg] between the attitudes flown in ``run`` and in ``reference`` (two :class:`~multirotor_lib.experiments.comparison.Run` of the
    same plan), per sample over the samples both flew."""
    n = min(len(run.result.t), len(reference.result.t))
    return np.degrees(attitude_error_angles(run.result.R[:n], reference.result.R[:n]))


def scenario_7_inertia_error(*, models=INERTIA_MODELS, tuning=None, fast=None):
    """Scenario 7: the controllers' model of the inertia is wrong, the plant is the course's vehicle.

    A 2 s move (0, 0, -1) -> (2, 2, -2) m with a half turn of yaw (roll, pitch and yaw rates together,
    so the Coriolis terms matter), flown by the three controllers with each model of ``models``
    (label, inertia: :data:`INERTIA_MODELS`, the variants).  With a model ``M^, C^`` the cancellation
    of feedback linearisation is inexact; the passivity-based law uses the same ``M^, C^`` in its
    feedforward.  The metric that decides is the deviation the model error causes: the angle between
    the attitude flown with the wrong model and the one flown with the exact model, per controller
    (``facts[kind][label]`` = (RMS, peak) [deg]); the common tracking error of each law (the filter
    lag of the RPY-based ones) cancels out of it.
    """
    runs = []
    for label, inertia in models:
        runs += compare(scenario_flight(7, fast=fast, model_inertia=inertia), tuning=tuning, variant=label)
    exact_label = models[0][0]
    facts = {"labels": [label for label, _ in models]}
    for kind in THREE:
        exact = next(r for r in runs if r.kind == kind and r.variant == exact_label)
        facts[kind] = {}
        for label, _ in models[1:]:
            deviation = attitude_deviation(next(r for r in runs if r.kind == kind and r.variant == label), exact)
            facts[kind][label] = (float(np.sqrt(np.mean(deviation ** 2))), float(deviation.max()))
    return ScenarioResult(7, "inertia error: inexact cancellation of M and C",
                          "The controllers' inertia is off by +-30 %, or has products of inertia the "
                          "vehicle does not have. Feedback linearisation no longer cancels M and C; "
                          "the claim to test is that the passivity-based law, which does not cancel "
                          "them, deviates less.", runs, facts)


def singularity_sweep(*, pitches=SINGULARITY_PITCHES, yaw_rate=2.0, tuning=None):
    """The RPY singularity itself: hover with an initial pitch ``pitches`` [deg] (towards 90 deg) and a
    body yaw rate ``yaw_rate`` [rad/s]; each controller's first command is recorded.

    Returns a dict: ``pitches`` [deg]; ``eta_dot`` (N, 3): the measured RPY rates ``Q(eta)^-1 w``
    the hierarchical controller computes at t = 0 [rad/s] (kinematics: ``phi_dot = r tan theta``,
    ``psi_dot = r / cos theta``); and per controller kind its first torque (N, 3) [N m, body].
    """
    pitches = real_array(pitches, "pitches")
    out = {"pitches": pitches, "yaw_rate": float(yaw_rate), "eta_dot": np.empty((pitches.size, 3))}
    for kind in THREE:
        out[kind] = np.empty((pitches.size, 3))
    for i, pitch in enumerate(pitches):
        flight = Flight(name=f"hover, pitch {pitch:g} deg, yaw rate {yaw_rate:g} rad/s",
                        plan=planning.hover((0.0, 0.0, -1.0)), t_final=0.002,
                        initial_rpy=(0.0, np.radians(pitch), 0.0), initial_rate=(0.0, 0.0, yaw_rate))
        for kind in THREE:
            result = run(flight, kind, tuning=tuning).result
            out[kind][i] = result.tau_now[0]
            if kind == "hierarchical":
                out["eta_dot"][i] = result.e_eta_dot[0]   # e_eta_dot = eta_dot: eta_d_dot = 0 at the start
    return out


#: Short titles of the seven scenarios, by number (the widget's menu).
SCENARIO_TITLES = {1: "template trajectory, nominal", 2: "mass error and disturbances", 3: "steep dive",
                   4: "large attitude error", 5: "descent faster than g", 6: "3 s move (bandwidth)",
                   7: "inertia model -30 %"}

#: The seven scenarios by number.
SCENARIOS = {1: scenario_1_nominal, 2: scenario_2_model_errors, 3: scenario_3_steep_manoeuvre,
             4: scenario_4_attitude_error, 5: scenario_5_fast_descent, 6: scenario_6_inner_loop_bandwidth,
             7: scenario_7_inertia_error}


def run_scenario(number, *, tuning=None, fast=None):
    """Run scenario ``number`` (1..7) of :data:`SCENARIOS`."""
    if number not in SCENARIOS:
        raise ValueError(f"number must be one of {sorted(SCENARIOS)}, got {number!r}")
    return SCENARIOS[number](tuning=tuning, fast=fast)


# ---------------------------------------------------------------------------------------------
# Figures
# ---------------------------------------------------------------------------------------------

def _norm(a):
    return np.linalg.norm(a, axis=1)


#: Quantities :func:`plot_runs` can draw: label -> function of a SimulationResult (N,).
QUANTITIES = {
    "|e_p| [m]": lambda r: _norm(r.e_p),
    "attitude error [deg]": lambda r: np.degrees(attitude_error_angles(r.R, r.log["R_d"])),
    "u_T [N]": lambda r: r.u_T,
    "|tau| [N m]": lambda r: _norm(r.tau),
    "tilt [deg]": lambda r: np.degrees(tilt_angle(r.R)),
    "height -z [m]": lambda r: -r.p[:, 2],
}
DEFAULT_QUANTITIES = ("|e_p| [m]", "attitude error [deg]", "u_T [N]", "|tau| [N m]")


def plot_runs(runs, *, quantities=DEFAULT_QUANTITIES, title=None, log_error=False, show_variant=True):
    """One panel per quantity (:data:`QUANTITIES`), one line per run (labelled by controller, and by
    variant if ``show_variant``); a cross marks where a run stopped (singularity or divergence).
    Returns the matplotlib figure."""
    import matplotlib.pyplot as plt
    for q in quantities:
        if q not in QUANTITIES:
            raise ValueError(f"quantities must be among {list(QUANTITIES)}, got {q!r}")
    n = len(quantities)
    columns = 2 if n > 1 else 1
    rows = (n + columns - 1) // columns
    fig, axes = plt.subplots(rows, columns, figsize=(11, 3.0 * rows), squeeze=False, sharex=True)
    for ax, q in zip(axes.flat, quantities):
        for r in runs:
            if len(r.result.t) == 0:
                continue
            y = QUANTITIES[q](r.result)
            label = r.kind + (f" ({r.variant})" if r.variant and show_variant else "")
            line, = ax.plot(r.result.t, y, label=label, **RUN_STYLES.get(r.kind, {}))
            if r.metrics.outcome != "completed":
                ax.plot(r.result.t[-1], y[-1], "x", color=line.get_color(), markersize=10, mew=2)
        ax.set_ylabel(q)
        ax.grid(True, alpha=0.3)
        if log_error and q == "|e_p| [m]":
            ax.set_yscale("log")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_scenario(result, *, variant=None, quantities=DEFAULT_QUANTITIES, log_error=False):
    """:func:`plot_runs` of a :class:`ScenarioResult` (only ``variant``'s runs if given)."""
    runs = [r for r in result.runs if variant is None or r.variant == variant]
    title = f"Scenario {result.number}: {result.title}" + (f" — {variant}" if variant else "")
    return plot_runs(runs, quantities=quantities, title=title, log_error=log_error,
                     show_variant=variant is None)


def plot_thrust_versus_attitude_error(result):
    """Scenario 4: peak thrust and first thrust against the initial attitude error, per controller,
    with the geometric bound ``m g cos(error)`` at the start."""
    import matplotlib.pyplot as plt
    angles = result.facts["angles"]
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 3.5))
    for kind in THREE:
        left.plot(angles, result.facts[f"{kind}_peak_thrust"], "o-", label=kind)
        right.plot(angles, result.facts[f"{kind}_first_thrust"], "o-", label=kind)
    fine = np.linspace(0.0, 180.0, 181)
    mg = result.runs[0].flight.controller_mass * GRAVITY
    right.plot(fine, mg * np.cos(np.radians(fine)), "k:", label="m g cos(error)")
    left.set_ylabel("peak u_T [N]")
    right.set_ylabel("u_T at t = 0 [N]")
    for ax in (left, right):
        ax.set_xlabel("initial roll error [deg]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_bandwidth_sweep(result):
    """Scenario 6: RMS position error against ``omega_a / omega_p``; a cross marks a failed run."""
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 3.8))
    ratios = result.facts["ratios"]
    for kind, suffix, label in (("hierarchical", "", "hierarchical"),
                                ("hierarchical", ", no feedforward", "hierarchical, no feedforward"),
                                ("geometric", "", "geometric")):
        rows = [result.get(kind, f"omega_a/omega_p = {ratio:g}{suffix}").metrics for ratio in ratios]
        rms = np.array([m.rms_position_error for m in rows])
        line, = ax.plot(ratios, rms, "o-", label=label)
        failed = np.array([m.outcome != "completed" for m in rows])
        if failed.any():
            ax.plot(ratios[failed], rms[failed], "x", color=line.get_color(), markersize=12, mew=2)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("omega_a / omega_p")
    ax.set_ylabel("RMS |e_p| [m]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_inertia_deviation(result, *, variant=None):
    """Scenario 7: left, the attitude deviation from the exact-model flight against time for ``variant``
    (default: the second model, e.g. "model +30 %"), one line per controller; right, its RMS per
    model error and controller (the metric that decides)."""
    import matplotlib.pyplot as plt
    labels = result.facts["labels"]
    variant = labels[1] if variant is None else variant
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 3.6))
    for kind in THREE:
        flown = result.get(kind, variant)
        left.plot(flown.result.t, attitude_deviation(flown, result.get(kind, labels[0])), label=kind)
    left.set(xlabel="t [s]", ylabel="deviation from exact model [deg]", title=variant)
    width = 0.8 / len(THREE)
    x = np.arange(len(labels) - 1)
    for j, kind in enumerate(THREE):
        right.bar(x + (j - 1) * width, [result.facts[kind][label][0] for label in labels[1:]], width, label=kind)
    right.set_xticks(x, [label.replace("model ", "").replace("with products of inertia", "products")
                         for label in labels[1:]])
    right.set(ylabel="RMS deviation [deg]", title="the metric that decides")
    for ax in (left, right):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig

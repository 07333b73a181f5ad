"""The comparison harness of exercise 2: one :class:`Flight` flown by each controller, a table of
:class:`RunMetrics`.

The three controllers get the SAME linearised closed loops (:class:`LoopDesign`): position error
``s^2 + 2 zeta_p omega_p s + omega_p^2`` and attitude error
``s^2 + 2 zeta_a omega_a s + omega_a^2``, so what differs in a flight is structure,
not tuning:

* hierarchical: ``K_p = omega_p^2``, ``K_v = 2 zeta_p omega_p`` (accelerations),
  ``K_e = omega_a^2``, ``K_e_dot = 2 zeta_a omega_a``;
* passivity: :func:`~multirotor_lib.controllers.passivity.passivity_gains` with
  ``sigma = sigma_ratio * omega`` in each loop;
* geometric: ``K_p = m omega_p^2``, ``K_v = 2 zeta_p omega_p m``, ``K_R = omega_a^2 I_b``,
  ``K_w = 2 zeta_a omega_a I_b``; by default in its "ideal" mode (analytic feedforward, no
  output delays); in "template" mode the delay's initial thrust is the model's ``m g``.

The flights of the course's claims are in :mod:`~multirotor_lib.experiments.scenarios`.

>>> from multirotor_lib.physics import planning
>>> flight = Flight(name="hover", plan=planning.hover((0.0, 0.0, -1.0)), t_final=1.0)
>>> row = run(flight, "hierarchical").metrics
>>> row.outcome, round(row.peak_thrust, 3)        # hover thrust m g = 1.2 * 9.81
('completed', 11.772)
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from multirotor_lib import course
from multirotor_lib.physics import estimator_filters
from multirotor_lib.physics.rotations import attitude_error_angles, rpy_to_R
# The controllers and the simulator are imported where a flight is made (make_controller, run):
# they load numba and its compiled code, about 1.5 s that a notebook's imports cell need not wait.

#: Controllers the harness knows; "passivity+estimator" is the passivity-based controller with the
#: exercise 4 estimator in the loop.
CONTROLLERS = ("hierarchical", "passivity", "passivity+estimator", "geometric")
#: The three-way comparison.
THREE = ("hierarchical", "passivity", "geometric")
#: The controllers' model and the plant unless a flight says otherwise: the course's quadrotor.
VEHICLE = course.TEMPLATE_QUADROTOR


# ---------------------------------------------------------------------------------------------
# Closed-loop design and controller construction
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class LoopDesign:
    """Closed-loop design shared by the three controllers.

    ``omega_p`` [rad/s], ``zeta_p``: position loop; ``omega_a`` [rad/s], ``zeta_a``: attitude
    loop; ``sigma_ratio``: passivity coupling gain as a fraction of each loop's omega;
    ``filter_frequency`` [rad/s], ``filter_damping``: roll/pitch differentiating filter of the
    RPY-based controllers; ``estimator_order``, ``estimator_cutoff`` [rad/s]: the Butterworth
    estimator run in the loop by "passivity+estimator"; ``geometric_mode``: "ideal" (analytic
    feedforward, no delays: like the RPY-based controllers) or "template" (exercise 5's backward
    differences and one-step delays); ``attitude_feedforward``: the RPY-based controllers' use of the
    filtered roll/pitch rates and accelerations.
    """
    omega_p: float = 3.0
    zeta_p: float = 1.0
    omega_a: float = 15.0
    zeta_a: float = 1.0
    sigma_ratio: float = 0.5
    filter_frequency: float = 50.0
    filter_damping: float = 1.0
    estimator_order: int = 2
    estimator_cutoff: float = 5.0
    geometric_mode: str = "ideal"
    attitude_feedforward: bool = True


def make_controller(kind, *, mass=VEHICLE.mass, inertia=VEHICLE.inertia, tuning=None, **options):
    """The controller ``kind`` (one of :data:`CONTROLLERS`) for a model of ``mass`` [kg] and
    ``inertia`` [kg m^2], with the gains of ``tuning`` (:class:`LoopDesign`, default ``LoopDesign()``):
    every controller is built by its ``tuned(...)`` from the same loops. ``options`` go to an
    RPY-based controller's constructor (e.g. ``max_pitch`` [rad])."""
    tuning = LoopDesign() if tuning is None else tuning
    if not isinstance(tuning, LoopDesign):
        raise TypeError(f"tuning must be a comparison.LoopDesign, got {type(tuning).__name__}")
    loops = dict(omega_p=tuning.omega_p, zeta_p=tuning.zeta_p, omega_a=tuning.omega_a,
                 zeta_a=tuning.zeta_a)
    rpy_filter = dict(filter_frequency=tuning.filter_frequency, filter_damping=tuning.filter_damping,
                      attitude_feedforward=tuning.attitude_feedforward, **options)
    if kind == "geometric" and options:
        raise TypeError(f"the geometric controller takes no RPY options, got {sorted(options)}")
    from multirotor_lib.controllers.geometric import GeometricController
    from multirotor_lib.controllers.hierarchical import HierarchicalController
    from multirotor_lib.controllers.passivity import PassivityController
    if kind == "hierarchical":
        return HierarchicalController.tuned(mass=mass, inertia=inertia, **loops, **rpy_filter)
    if kind in ("passivity", "passivity+estimator"):
        estimator = None
        if kind == "passivity+estimator":
            estimator = estimator_filters.butterworth(tuning.estimator_order, tuning.estimator_cutoff)
        return PassivityController.tuned(mass=mass, inertia=inertia, **loops, sigma_ratio=tuning.sigma_ratio,
                                         estimator=estimator, **rpy_filter)
    if kind == "geometric":
        return GeometricController.tuned(mass=mass, inertia=inertia, **loops, mode=tuning.geometric_mode)
    raise ValueError(f"kind must be one of {CONTROLLERS}, got {kind!r}")


# ---------------------------------------------------------------------------------------------
# A flight and its metrics
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Flight:
    """What is flown: a plan for ``t_final`` [s] at ``Ts`` [s]; the controllers' model
    (``controller_mass`` [kg], ``inertia`` [kg m^2]); the plant's mass ``plant_mass`` [kg] (None:
    the model's) and inertia ``plant_inertia`` [kg m^2] (None: the model's); a constant external
    ``wrench`` ``[f_e world N, tau_e body N m]`` (None: none); the initial attitude ``initial_rpy``
    [rad] (None: level at the plan's yaw) and body rate ``initial_rate`` [rad/s]."""
    name: str
    plan: object
    t_final: float
    Ts: float = 1e-3
    controller_mass: float = VEHICLE.mass
    inertia: tuple = VEHICLE.inertia
    plant_mass: float | None = None
    wrench: tuple | None = None
    initial_rpy: tuple | None = None
    initial_rate: tuple = (0.0, 0.0, 0.0)
    plant_inertia: tuple | np.ndarray | None = None


@dataclass(frozen=True)
class RunMetrics:
    """One row of a comparison table (SI units; angles in degrees).

    ``outcome``: "completed", "singularity" (the controller stopped the run: its
    status message is in ``reason``) or "diverged"; ``t_stop`` [s] when it stopped (None if
    completed).  Errors and inputs are over the samples flown: RMS, peak and final position
    error |p - p_d| [m]; peak attitude error [deg] = angle of ``R_d^T R``; peak, minimum and
    total thrust (``integral u_T dt`` [N s]); peak torque ``|tau|`` [N m]; ``runtime`` [s] of
    the simulation.
    """
    controller: str
    variant: str
    outcome: str
    t_stop: float | None
    reason: str
    rms_position_error: float
    peak_position_error: float
    final_position_error: float
    peak_attitude_error: float
    peak_thrust: float
    min_thrust: float
    total_thrust: float
    peak_torque: float
    runtime: float


@dataclass
class Run:
    """A flight of one controller: its :class:`RunMetrics` and the :class:`~multirotor_lib.sim.result.SimulationResult`."""
    kind: str
    variant: str
    flight: Flight
    result: object
    metrics: RunMetrics


def flight_metrics(result, *, kind, variant="", outcome=None, runtime=0.0):
    """:class:`RunMetrics` of a :class:`~multirotor_lib.sim.result.SimulationResult`."""
    if outcome is None:
        outcome = "completed" if result.completed else "singularity"
    n = len(result.t)
    t_stop = None if outcome == "completed" else n * result.Ts
    if n == 0:
        nan = float("nan")
        return RunMetrics(kind, variant, outcome, t_stop, result.reason, nan, nan, nan, nan, nan, nan, 0.0,
                       nan, runtime)
    error = np.linalg.norm(result.e_p, axis=1)
    attitude = attitude_error_angles(result.R, result.log["R_d"])
    u_T = result.u_T
    return RunMetrics(
        controller=kind, variant=variant, outcome=outcome, t_stop=t_stop, reason=result.reason,
        rms_position_error=float(np.sqrt(np.mean(error ** 2))), peak_position_error=float(error.max()),
        final_position_error=float(error[-1]), peak_attitude_error=float(np.degrees(attitude.max())),
        peak_thrust=float(u_T.max()), min_thrust=float(u_T.min()),
        total_thrust=float(np.sum(u_T) * result.Ts),          # each command is held for Ts
        peak_torque=float(np.linalg.norm(result.tau, axis=1).max()), runtime=float(runtime))


def run(flight, kind, *, tuning=None, variant=""):
    """Fly ``flight`` with the controller ``kind`` (:func:`make_controller`); returns a :class:`Run`.

    A divergence is caught and recorded (``outcome = "diverged"``), as is a controller's stop.
    """
    if not isinstance(flight, Flight):
        raise TypeError(f"flight must be a comparison.Flight, got {type(flight).__name__}")
    controller = make_controller(kind, mass=flight.controller_mass, inertia=flight.inertia, tuning=tuning)
    from multirotor_lib.sim.simulation import Plant, SimulationDiverged, simulate
    R0 = None if flight.initial_rpy is None else rpy_to_R(flight.initial_rpy)
    plant = Plant(mass=flight.plant_mass,
                  inertia=flight.inertia if flight.plant_inertia is None else flight.plant_inertia)
    start = time.perf_counter()
    try:
        result = simulate(controller, flight.plan, t_final=flight.t_final, Ts=flight.Ts, R0=R0,
                          w0=flight.initial_rate, plant=plant, wrench=flight.wrench)
        outcome = None
    except SimulationDiverged as diverged:
        result, outcome = diverged.result, "diverged"
    runtime = time.perf_counter() - start
    return Run(kind, variant, flight, result,
               flight_metrics(result, kind=kind, variant=variant, outcome=outcome, runtime=runtime))


def compare(flight, *, kinds=THREE, tuning=None, variant=""):
    """The same ``flight`` with each controller in ``kinds``: a list of :class:`Run`."""
    return [run(flight, kind, tuning=tuning, variant=variant) for kind in kinds]


# ---------------------------------------------------------------------------------------------
# Tables
# ---------------------------------------------------------------------------------------------

#: (header, attribute, format) of the comparison table's columns.
COLUMNS = (
    ("controller", "controller", "{}"), ("variant", "variant", "{}"), ("outcome", "outcome", "{}"),
    ("t_stop [s]", "t_stop", "{:.3f}"), ("RMS e_p [m]", "rms_position_error", "{:.3g}"),
    ("peak e_p [m]", "peak_position_error", "{:.3g}"), ("final e_p [m]", "final_position_error", "{:.3g}"),
    ("peak e_R [deg]", "peak_attitude_error", "{:.3g}"), ("peak u_T [N]", "peak_thrust", "{:.4g}"),
    ("min u_T [N]", "min_thrust", "{:.4g}"), ("∫u_T dt [N s]", "total_thrust", "{:.4g}"),
    ("peak |tau| [N m]", "peak_torque", "{:.3g}"), ("runtime [s]", "runtime", "{:.3f}"),
)


def _cell(row, attribute, fmt):
    value = getattr(row, attribute)
    if value is None:
        return "-"
    return fmt.format(value)


class MetricsTable:
    """A list of :class:`RunMetrics` shown as a text table (``str``) or HTML (in a notebook)."""

    def __init__(self, rows):
        self.rows = list(rows)

    def _columns(self):
        return [c for c in COLUMNS if c[1] != "variant" or any(r.variant for r in self.rows)]

    def __str__(self):
        columns = self._columns()
        cells = [[header for header, _, _ in columns]]
        cells += [[_cell(r, a, f) for _, a, f in columns] for r in self.rows]
        widths = [max(len(line[j]) for line in cells) for j in range(len(columns))]
        lines = ["  ".join(text.rjust(w) for text, w in zip(line, widths)) for line in cells]
        lines.insert(1, "  ".join("-" * w for w in widths))
        return "\n".join(lines)

    def _repr_html_(self):
        """An HTML table: text columns left-aligned, numbers right-aligned, each header's unit on a
        line of its own, no number wrapped; a variant label wraps at spaces when the cell is too narrow,
        in a column at least 9 em wide (two or three lines, not five). 13 columns then fit a 1,000 px cell (a table
        that scrolls hides its right columns); narrower still, it scrolls sideways."""
        import html
        columns = self._columns()
        text = {"controller", "variant", "outcome"}
        nowrap = "white-space:nowrap;padding:2px 4px;"
        align = {a: "left" if a in text else "right" for _, a, _ in columns}
        wrap = {a: "white-space:normal;min-width:9em;padding:2px 4px;" if a == "variant" else nowrap
                for _, a, _ in columns}

        def header(title):
            name, bracket, unit = title.partition(" [")
            return html.escape(name) + (f"<br>[{html.escape(unit)}" if bracket else "")
        head = "".join(f"<th style='{nowrap}text-align:{align[a]};vertical-align:bottom;line-height:1.25'>{header(h)}</th>"
                       for h, a, _ in columns)
        body = "".join("<tr>" + "".join(f"<td style='{wrap[a]}text-align:{align[a]}'>{html.escape(_cell(r, a, f))}</td>"
                                        for _, a, f in columns) + "</tr>" for r in self.rows)
        return (f"<div style='overflow-x:auto;max-width:100%'><table style='border-collapse:collapse;font-size:90%'>"
                f"<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>")

    def __len__(self):
        return len(self.rows)

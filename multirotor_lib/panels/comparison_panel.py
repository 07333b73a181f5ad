"""The exercise 2 explorer: one scenario flown by one controller with the tuning the sliders set.

:class:`ComparisonPanel` flies :func:`~multirotor_lib.experiments.scenarios.scenario_flight` with
:func:`~multirotor_lib.experiments.comparison.run`, shows the run's row of the comparison table and four
quantities of :data:`~multirotor_lib.experiments.scenarios.QUANTITIES` against time; a cross marks where a
run stopped (singularity or divergence). The figure is a :class:`~multirotor_lib.panels.widgets.LiveFigure`:
a gain change costs one flight and a redraw of four lines.

Controls that do nothing for the controller chosen are disabled, and a note under them says why
(:data:`APPLIES_TO`, :data:`WHY_NOT`): the geometric law has no Euler-angle reference to filter
(ω_f, attitude feedforward) and no reference-velocity coupling (σ/ω); the hierarchical one has no σ.

>>> panel = ComparisonPanel(number=3, kind="hierarchical")
>>> panel.run.metrics.outcome
'singularity'
>>> panel.update(kind="geometric").metrics.outcome
'completed'
>>> sorted(name for name in TUNING_FIELDS if panel.controls[name].disabled)
['attitude_feedforward', 'filter_frequency', 'sigma_ratio']
"""
import dataclasses

import numpy as np

from multirotor_lib.experiments import comparison, scenarios
from multirotor_lib.plotting.flight import stride
from multirotor_lib.panels.widgets import LivePanel, dropdown, log_slider, slider

#: What the panel plots, one axis each.
PANEL_QUANTITIES = ("|e_p| [m]", "attitude error [deg]", "u_T [N]", "tilt [deg]")
#: The sliders' names that are fields of :class:`~multirotor_lib.experiments.comparison.LoopDesign`.
TUNING_FIELDS = ("omega_p", "omega_a", "sigma_ratio", "filter_frequency", "attitude_feedforward")
_RPY_BASED = ("hierarchical", "passivity", "passivity+estimator")
#: The controllers each tuning control acts on (the loop frequencies act on all).
APPLIES_TO = {"omega_p": comparison.CONTROLLERS, "omega_a": comparison.CONTROLLERS,
              "sigma_ratio": ("passivity", "passivity+estimator"),
              "filter_frequency": _RPY_BASED, "attitude_feedforward": _RPY_BASED}
#: Why a control does nothing for a controller it does not apply to (the panel's note).
WHY_NOT = {
    "sigma_ratio": "σ/ω is the passivity-based law's coupling gain in η̇_r = η̇_d − σ e_η (and in the "
                   "position loop); the hierarchical and geometric laws have no reference velocity.",
    "filter_frequency": "ω_f is the RPY-based laws' filter that differentiates φ_d, θ_d; the geometric law "
                        "takes ω_d and ω̇_d from the plan's jerk and snap, with no filter.",
    "attitude_feedforward": "the feedforward switch drops the filtered η̇_d, η̈_d of the RPY-based laws; "
                            "the geometric law has no Euler-angle reference.",
}


class ComparisonPanel(LivePanel):
    """Scenario and controller menus, the loop-design sliders, the metrics row and a 2x2 figure.

    ``panel.widget`` is what the notebook displays; ``panel.update(**settings)`` (names ``number``,
    ``kind`` and :data:`TUNING_FIELDS`) moves the controls, flies and redraws, and returns the
    :class:`~multirotor_lib.experiments.comparison.Run`; the controls call it when released.
    """

    def __init__(self, *, number=3, kind="geometric", tuning=None, max_points=2000,
                 figsize=(11.0, 5.0), dpi=80):
        start = comparison.LoopDesign() if tuning is None else tuning
        self.base_tuning = start
        self.max_points = int(max_points)
        self.run = None
        super().__init__({
            "number": dropdown([(f"{n}. {title}", n) for n, title in scenarios.SCENARIO_TITLES.items()],
                               number, "scenario"),
            "kind": dropdown(list(comparison.CONTROLLERS), kind, "controller"),
            "omega_p": slider(start.omega_p, 1.0, 6.0, 0.25, "ω_p", "rad/s"),
            "omega_a": slider(start.omega_a, 2.0, 40.0, 1.0, "ω_a", "rad/s"),
            "sigma_ratio": slider(start.sigma_ratio, 0.1, 1.9, 0.1, "σ/ω"),
            "filter_frequency": log_slider(start.filter_frequency, 10.0, 400.0, "ω_f", "rad/s"),
            "attitude_feedforward": dropdown([("on", True), ("off", False)], start.attitude_feedforward,
                                             "attitude feedforward"),
        }, figsize=figsize, dpi=dpi, texts=("note", "status", "table"),
            columns=(("number", "kind", "attitude_feedforward"), ("omega_p", "omega_a", "sigma_ratio", "filter_frequency")))
        # four of the seven scenarios' labels outgrow the start's room: their first visit would
        # solve the layout again (up to ~270 ms); made now, while the panel is built (~0.5 s)
        self.make_room_for("number")

    def _build_figure(self):
        self.axes = self.live.figure.subplots(2, 2, sharex=True).ravel()
        self.lines, self.stops = [], []
        for ax, quantity in zip(self.axes, PANEL_QUANTITIES):
            self.lines.append(self.live.plot(ax, [], [], color="tab:blue"))
            self.stops.append(self.live.plot(ax, [], [], "x", color="tab:red", markersize=10, mew=2))
            ax.set_ylabel(quantity)
            ax.grid(True, alpha=0.3)
        for ax in self.axes[2:]:
            ax.set_xlabel("t [s]")

    def redraw(self, s):
        """Fly scenario ``s["number"]`` with controller ``s["kind"]`` and the tuning in ``s``; returns the run."""
        self._enable_for(s["kind"])
        tuning = dataclasses.replace(self.base_tuning, **{name: s[name] for name in TUNING_FIELDS})
        flight = scenarios.scenario_flight(s["number"])
        self.run = comparison.run(flight, s["kind"], tuning=tuning)
        metrics = self.run.metrics
        outcome = metrics.outcome if metrics.t_stop is None else f"{metrics.outcome} at t = {metrics.t_stop:.3f} s"
        self.status.value = f"<b>scenario {s['number']}: {flight.name} — {s['kind']}: {outcome}</b>"
        self.table.value = comparison.MetricsTable([metrics])._repr_html_()
        self._draw(flight, self.run)
        return self.run

    def _enable_for(self, kind):
        """Disable the controls that do nothing for ``kind`` and say why in the note."""
        idle = [name for name in TUNING_FIELDS if kind not in APPLIES_TO[name]]
        for name in TUNING_FIELDS:
            self.controls[name].disabled = name in idle
        self.note.value = "" if not idle else (
            f"<small>Greyed out: no effect on the {kind} controller. "
            + " ".join(WHY_NOT[name] for name in idle) + "</small>")

    def _draw(self, flight, flown):
        result = flown.result
        t = result.t
        k = stride(len(t), self.max_points)
        self.live.fit_limits(self.axes[0], "x", 0.0, flight.t_final, exact=True)
        for ax, line, stop, quantity in zip(self.axes, self.lines, self.stops, PANEL_QUANTITIES):
            if len(t) == 0:
                line.set_data([], [])
                stop.set_data([], [])
                continue
            y = scenarios.QUANTITIES[quantity](result)
            line.set_data(t[k], y[k])
            stopped = flown.metrics.outcome != "completed"
            stop.set_data([t[-1]] if stopped else [], [y[-1]] if stopped else [])
            finite = y[np.isfinite(y)]
            if finite.size:
                self.live.fit_limits(ax, "y", finite.min(), finite.max(), margin=0.15,
                                     min_span=1e-3 * max(1.0, np.abs(finite).max()))
        self.live.show()


def format_facts(facts, *, digits=4, indent=""):
    """A scenario's ``facts`` (nested dicts of numbers, arrays, text) as readable lines: numbers with
    ``digits`` significant digits (``0.41`` rather than ``0.41000000000000003``), one entry a line.

    >>> print(format_facts({"fast": {"duration": 2.213949054683392, "t_cross": 0.41000000000000003},
    ...                     "limited": {"t_cross": None}, "angles": np.array([30.0, 150.0])}))
    fast:
      duration: 2.214
      t_cross: 0.41
    limited:
      t_cross: None
    angles: [30, 150]
    """
    def number(value):
        return f"{value:.{digits}g}"

    def text(value):
        if isinstance(value, (bool, np.bool_)) or value is None or isinstance(value, str):
            return str(value)
        if isinstance(value, (int, float, np.integer, np.floating)):
            return number(value)
        if isinstance(value, (list, tuple, np.ndarray)):
            return "[" + ", ".join(text(v) for v in np.asarray(value, dtype=object).ravel()) + "]"
        return str(value)

    lines = []
    for key, value in facts.items():
        if isinstance(value, dict):
            lines.append(f"{indent}{key}:")
            lines.append(format_facts(value, digits=digits, indent=indent + "  "))
        else:
            lines.append(f"{indent}{key}: {text(value)}")
    return "\n".join(lines)


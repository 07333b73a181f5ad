"""Live tuning of the course's geometric controller (exercise 5) and the instructor's view of it.

:class:`TuningPanel` draws :func:`~multirotor_lib.experiments.tuning.template_flight` in a figure made once
and, when a slider is released, re-simulates and only updates the lines (a
:class:`~multirotor_lib.panels.widgets.LiveFigure`), so a slider move costs one simulation
(about 30 ms) and one redraw of the lines, not a new figure each time. :class:`InstructorPanel`
is the same panel laid out for a projector, with the lecture's scenarios
(:data:`~multirotor_lib.experiments.tuning.SCENARIOS`), metrics, a reset and a ghost.

>>> panel = TuningPanel()
>>> panel.update(K_p_z=300.0).completed
True
"""
import math

import ipywidgets
import numpy as np

from multirotor_lib.experiments.tuning import (DEFAULTS, PANEL_START, SCENARIOS, STARTUP,
                                               attitude_error_deg, lecture_flight, lecture_metrics,
                                               template_flight)
from multirotor_lib.plotting.flight import envelope, stride
from multirotor_lib.panels.flight_panel import AXIS_COLORS, FlightPanel, log_axis
from multirotor_lib.panels.widgets import set_controls, slider

#: Line styles of the x, y, z curves: y dashed, since on the course's flight x and y both go 0 -> 1 m
#: together and a solid y line would hide x under it.
AXIS_LINESTYLES = ("-", (0, (4.0, 2.5)), "-")


#: The panels' start: the course's settings and an initial attitude error (:data:`~multirotor_lib.experiments.tuning.PANEL_START`)
#: that makes every gain's effect visible (from rest on the path the errors are 1e-5 m and below, whatever the gains).
START = {**DEFAULTS, **PANEL_START}
#: What choosing a scenario moves back to its start (then to the scenario's own ``trajectory``).
SCENARIO_SETTINGS = ("x_end", "y_end", "z_end", "duration", "start_tilt")


#: The panels fly the motion and about this long [s] after it (as long as
#: :func:`~multirotor_lib.experiments.tuning.template_flight` does by default) ...
HOLD = 10.0
#: ... so that the flight ends on a multiple of this [s]: the time axis then stays put through ten
#: 0.5 s steps of T, and such a step redraws the lines only, not the whole figure (~45 ms, not ~140 ms).
SPAN_STEP = 5.0


def flight_span(duration):
    """How long [s] the panels fly a motion of ``duration`` [s]: ``duration`` + :data:`HOLD` to the
    nearest multiple of :data:`SPAN_STEP` (halves up), so the hold lasts 7.5 to 12.5 s and the course's
    20 s motion, in the middle of its step, is flown for 30 s, as the course does.

    >>> flight_span(20.0), flight_span(22.0), flight_span(22.5), flight_span(2.0)
    (30.0, 30.0, 35.0, 10.0)
    """
    return SPAN_STEP * math.floor((duration + HOLD) / SPAN_STEP + 0.5)


def _trajectory_of(scenario):
    """The trajectory settings (:data:`SCENARIO_SETTINGS`) a scenario flies: the start's, with the
    scenario's own ``trajectory`` over them."""
    return {**{name: START[name] for name in SCENARIO_SETTINGS}, **dict(SCENARIOS[scenario].trajectory)}


def sliders():
    """The panel's sliders (course notation, SI units), at :data:`START`; ranges keep gains > 0."""
    d = START
    return {
        "K_p_xy": slider(d["K_p_xy"], 1, 300, 1, "K_p,xy", "N/m"),
        "K_p_z": slider(d["K_p_z"], 1, 1000, 1, "K_p,z", "N/m"),
        "K_v_xy": slider(d["K_v_xy"], 0.5, 60, 0.5, "K_v,xy", "N s/m"),
        "K_v_z": slider(d["K_v_z"], 0.5, 60, 0.5, "K_v,z", "N s/m"),
        "K_R_xy": slider(d["K_R_xy"], 1, 800, 1, "K_R,xy", "N m"),
        "K_R_z": slider(d["K_R_z"], 1, 800, 1, "K_R,z", "N m"),
        "K_w_xy": slider(d["K_w_xy"], 0.5, 100, 0.5, "K_ω,xy", "N m s"),
        "K_w_z": slider(d["K_w_z"], 0.5, 100, 0.5, "K_ω,z", "N m s"),
        "x_end": slider(d["x_end"], -5, 5, 0.1, "x_end", "m"),
        "y_end": slider(d["y_end"], -5, 5, 0.1, "y_end", "m"),
        "z_end": slider(d["z_end"], -10, -0.5, 0.1, "z_end (NED, up < 0)", "m"),
        "duration": slider(d["duration"], 2.0, 40.0, 0.5, "T (motion)", "s"),
        "start_tilt": slider(d["start_tilt"], 0.0, 60.0, 1.0, "start tilt ϑ₀", "deg"),
    }


def bulk_range(values, width=5):
    """``(low, high)`` of ``values`` (N, k) without spikes narrower than ``width // 2 + 1`` samples:
    the range of their running median over ``width`` samples (the 20 deg start makes a one-sample
    torque of about 1200 N m, the template's backward difference of ``w_d``; the rest is below 50)."""
    values = np.asarray(values, dtype=float).reshape(len(values), -1)
    if len(values) < width:
        return float(values.min()), float(values.max())
    half = width // 2
    padded = np.pad(values, ((half, half), (0, 0)), mode="edge")
    median = np.sort(np.lib.stride_tricks.sliding_window_view(padded, width, axis=0), axis=-1)[..., half]
    return float(median.min()), float(median.max())


def off_scale(t, values, low, high, names, unit=""):
    """The text for the samples of ``values`` (N, k) outside ``[low, high]``: the largest, by
    channel name, value [``unit``] and time [s], and how many there are; "" when none."""
    outside = (values < low) | (values > high)
    count = int(outside.any(axis=1).sum())
    if count == 0:
        return ""
    k, i = np.unravel_index(np.argmax(np.where(outside, np.abs(values), -np.inf)), values.shape)
    many = "one sample" if count == 1 else f"{count} samples"
    return f"off scale ({many}): {names[i]} = {values[k, i]:.4g} {unit} at t = {t[k]:.3f} s"


class TuningPanel(FlightPanel):
    """Sliders, a status line and a 2x2 figure (position, |e_p|, |e_R|, inputs) of the template flight.

    ``panel.widget`` is what the notebook displays; ``panel.update(**settings)`` re-simulates,
    redraws and returns the flight (the sliders call it on release); ``panel.picture`` holds the
    current picture.
    """

    setting_kind = "tuning settings"

    def __init__(self, *, max_points=800, dpi=80, figsize=(10.5, 5.2)):
        self.sliders = sliders()
        names = list(self.sliders)
        super().__init__(self.sliders, max_points=max_points, figsize=figsize, dpi=dpi,
                         columns=(names[:6], names[6:]))

    def _build_figure(self):
        live, axes, colors = self.live, self._time_axes(2), AXIS_COLORS
        for i, axis in enumerate("xyz"):
            c = colors[i]
            # the reference as a wide pale band under the flight: it stays visible where they coincide
            self.lines["p_d", i] = live.plot(axes[0, 0], [], [], color=c, lw=6, alpha=0.25, solid_capstyle="butt")
            ls = AXIS_LINESTYLES[i]
            self.lines["p", i] = live.plot(axes[0, 0], [], [], color=c, ls=ls, lw=1.2, label=f"{axis}: p, e_p, e_R, τ")
            self.lines["e_p", i] = live.plot(axes[0, 1], [], [], color=c, ls=ls)
            self.lines["e_R", i] = live.plot(axes[1, 0], [], [], color=c, ls=ls)
            self.lines["tau", i] = live.plot(axes[1, 1], [], [], color=c, ls=ls)
        # the torque's one-sample spikes (start tilt, template's backward differences) are kept off its
        # axis, which fits the rest: this line names the largest and when it came
        self.tau_note = live.track(axes[1, 1].text(0.01, 0.97, "", transform=axes[1, 1].transAxes, va="top",
                                                   fontsize="small", color="0.25"))[0]
        self.thrust_axis = axes[1, 1].twinx()
        self.lines["u_T"] = live.plot(self.thrust_axis, [], [], color="k", lw=0.8, label="u_T")
        axes[0, 0].set(ylabel="p [m] (pale band: p_d)")
        axes[0, 1].set(ylabel="|e_p| [m]")
        axes[1, 0].set(ylabel="|e_R| [-]", xlabel="t [s]")
        axes[1, 1].set(ylabel="τ [N m]", xlabel="t [s]")
        self.thrust_axis.set_ylabel("u_T [N] (black)")
        log_axis(axes[0, 1], 1e-14, 10.0, every=4)
        log_axis(axes[1, 0], 1e-16, 10.0, every=4)
        for ax in axes.flat:
            ax.grid(alpha=0.3)
        # one legend for the figure, above the axes: the colours mean the same axis in every panel
        self.pale = axes[0, 0].plot([], [], color="0.5", lw=6, alpha=0.25, label="reference p_d (pale band)")[0]
        live.figure.legend(loc="outside upper center", ncol=5, frameon=False)

    def fly(self, settings):
        """:func:`template_flight` with ``settings`` (names of :data:`DEFAULTS`), flown for
        :func:`flight_span`: ``(flight, status)``."""
        return template_flight(t_final=flight_span(settings["duration"]), **settings)

    def _draw(self, flight, settings=None):
        t, k = flight.t, stride(len(flight.t), self.max_points)
        for i in range(3):
            self.lines["p", i].set_data(t[k], flight.p[k, i])
            self.lines["p_d", i].set_data(t[k], flight.p_d[k, i])
            self.lines["tau", i].set_data(t[k], flight.tau[k, i])
        t_env, e_p = envelope(t, flight.e_p, self.max_points)
        _, e_R = envelope(t, flight.e_R, self.max_points)
        for i in range(3):
            self.lines["e_p", i].set_data(t_env, e_p[:, i] + 1e-18)
            self.lines["e_R", i].set_data(t_env, e_R[:, i] + 1e-18)
        self.lines["u_T"].set_data(t[k], flight.u_T[k])
        # every subplot spans exactly this flight, so a new T leaves no empty tail on the time axes
        self.live.fit_limits(self.axes[0, 0], "x", 0.0, t[-1], exact=True)
        for ax, data in ((self.axes[0, 0], (flight.p, flight.p_d)), (self.thrust_axis, (flight.u_T,))):
            values = np.concatenate([np.ravel(d) for d in data])
            self.live.fit_limits(ax, "y", values.min(), values.max())
        self.live.fit_limits(self.axes[1, 1], "y", *bulk_range(flight.tau), min_span=1e-3)
        low, high = self.axes[1, 1].get_ylim()
        self.tau_note.set_text(off_scale(t, flight.tau, low, high, ("τ_x", "τ_y", "τ_z"), "N m"))
        self.live.show()


#: The geometric controller takes no estimate: the panel says so where a scenario has a disturbance.
NO_ESTIMATOR = ("Estimator in the loop: not available here. The geometric controller of exercise 5 "
                "has no input for an estimated wrench; the momentum-based "
                "estimator compensates in the loop of exercise 2's passivity controller "
                "(passivity + estimator).")

#: What the page adds to a scenario's note: why its numbers look as they do (tests/experiments/test_tuning.py checks each).
SCENARIO_REMARKS = {
    "constant wrench": "Peak |τ| is one sample at the step: ω_d steps by K_v Δf/(m|A|), and the template's "
                       "backward difference gives τ = I_b Δω_d/Ts.",
}

#: How the panel's table heads each metric of :func:`lecture_metrics`: a short title and the unit.
METRIC_HEADS = {"start-up peak |e_p| [m]": ("start-up |e_p|", "m"), "RMS |e_p| in motion [m]": ("RMS |e_p|, motion", "m"),
                "peak |e_p| in motion [m]": ("peak |e_p|, motion", "m"), "final |e_p| [m]": ("final |e_p|", "m"),
                "peak attitude error [deg]": ("peak att. error", "°"), "peak u_T [N]": ("peak u_T", "N"),
                "peak |τ| [N m]": ("peak |τ|", "N m"), "time saturated [s]": ("saturated", "s")}


def _metrics_html(current, ghost=None):
    def cells(values):
        return "".join(f"<td>{values[name]:.3g}&nbsp;{METRIC_HEADS[name][1]}</td>" for name in current)
    head = "".join(f"<th title='{name}'>{METRIC_HEADS[name][0]}</th>" for name in current)
    rows = f"<tr><th>now</th>{cells(current)}</tr>"
    if ghost is not None:
        rows += f"<tr class='mr-ghost'><th>ghost</th>{cells(ghost)}</tr>"
    return f"<table class='mr-metrics'><thead><tr><th></th>{head}</tr></thead><tbody>{rows}</tbody></table>"


_PROJECTOR_CSS = """<style>
.mr-instructor { font-size: 16px; }
.mr-instructor .widget-label, .mr-instructor .widget-readout, .mr-instructor .widget-dropdown select,
.mr-instructor .widget-button, .mr-instructor .widget-toggle-button, .mr-instructor .widget-html-content
  { font-size: 15px; }
.mr-instructor .widget-readout { min-width: 3.5em; }
.mr-metrics { border-collapse: collapse; font-size: 15px; white-space: nowrap; }
.mr-metrics th, .mr-metrics td { padding: 1px 6px; text-align: right; border-bottom: 1px solid #ddd; }
.mr-metrics thead th { font-weight: normal; font-size: 13px; color: #333; }
.mr-metrics .mr-ghost td, .mr-metrics .mr-ghost th { color: #888; }
</style>"""


#: Width of the instructor panel's labels: its longest, "z_end [m, NED]", is about 117 px at 15 px in
#: DejaVu Sans (Debian's default sans-serif, among the widest), so every label reads in full with room.
LABEL_WIDTH = "135px"


#: The instructor view's log axes: (bottom, top, decades per tick) of |e_p| [m], the attitude error
#: [deg] and |τ| [N m]; the top grows when a flight goes beyond it.
LOG_RANGES = {"e_p": (1e-7, 10.0, 2), "att": (1e-6, 100.0, 2), "tau": (1e-3, 1e4, 1)}


#: Fraction of the inputs' axis above u_T kept for the saturation bar (drawn in the middle of it).
SATURATION_BAND = 0.12


class InstructorPanel(TuningPanel):
    """The tuning panel laid out for a projector, with scenarios, metrics, a reset and a ghost.

    Left column: the scenario menu and what it does, the gain and trajectory sliders, *reset
    gains* (the seed's), *pin* (the current flight becomes the ghost) and the ghost menu (off, the
    previous setting, the pinned one). Right: the status, the metrics of the flight and of the
    ghost (:func:`lecture_metrics`) and a 2x2 figure that fills the column's width. The ghost is
    drawn faintly under the current flight; like the current lines it is redrawn over the saved
    background, so a slider release costs one flight and one quick redraw.

    ``panel.update(scenario=..., **settings)`` moves the controls and redraws; it returns the flight.
    """

    def __init__(self, *, scenario="nominal", max_points=900, dpi=80, figsize=(11.0, 5.6), font=15):
        self.font = font
        self.sliders = sliders()
        for control in self.sliders.values():
            # "auto": as wide as the column less the widget's margins (100% overflowed it by 4 px)
            control.layout = ipywidgets.Layout(width="auto")
            control.style.description_width = LABEL_WIDTH
        self.sliders["z_end"].description = "z_end [m, NED]"
        # the menu shows the scenarios' short names (a title is up to 330 px at 15 px, the menu 210 px);
        # the status line above the figure starts with the whole title
        self.scenario = ipywidgets.Dropdown(options=[(name, name) for name in SCENARIOS],
                                            value=scenario, description="scenario",
                                            style={"description_width": LABEL_WIDTH},
                                            layout=ipywidgets.Layout(width="auto"))
        self.note = ipywidgets.HTML()
        self.estimator = ipywidgets.HTML()
        # icons from Font Awesome 5, which Voila's own bundle carries (no network needed)
        self.reset_button = ipywidgets.Button(description="reset gains", tooltip="the seed's gains",
                                              icon="undo", layout=ipywidgets.Layout(width="49%"))
        self.pin_button = ipywidgets.Button(description="pin as ghost", tooltip="draw this flight faintly",
                                            icon="thumbtack", layout=ipywidgets.Layout(width="49%"))
        self.ghost_mode = ipywidgets.Dropdown(options=[("off", "off"), ("the previous setting", "previous"),
                                                       ("the pinned flight", "pinned")], value="previous",
                                              description="ghost", style={"description_width": LABEL_WIDTH},
                                              layout=ipywidgets.Layout(width="auto"))
        self.metrics = self.ghost = self.pinned = self._previous = None
        self._describe(scenario)
        for name, value in _trajectory_of(scenario).items():    # not yet connected: nothing flies
            self.sliders[name].value = value
        FlightPanel.__init__(self, {"scenario": self.scenario, **self.sliders}, max_points=max_points,
                             figsize=figsize, dpi=dpi, texts=("status", "table"))

    def _connect(self):
        super()._connect()
        self.reset_button.on_click(lambda _: self.reset())
        self.pin_button.on_click(lambda _: self.pin())
        self.ghost_mode.observe(lambda _: self._show_ghost(), names="value")
        self.scenario.unobserve(self._on_change, names="value")
        self.scenario.observe(self._on_scenario, names="value")

    def _layout(self):
        """Controls in a left column, the status, metrics and figure on the right, filling its width."""
        # no margin: with the widgets' 2 px each side, 100% overflowed the column by 4 px
        self.live.image.layout = ipywidgets.Layout(width="100%", height="auto", margin="0")
        gains = [self.sliders[name] for name in DEFAULTS if name.startswith("K_")]
        path = [self.sliders[name] for name in DEFAULTS if not name.startswith("K_")]
        left = ipywidgets.VBox([self.scenario, self.note, *gains, *path,
                                ipywidgets.HBox([self.reset_button, self.pin_button]), self.ghost_mode,
                                self.estimator], layout=ipywidgets.Layout(width="360px", min_width="300px"))
        right = ipywidgets.VBox([self.status, self.table, self.live.image],
                                layout=ipywidgets.Layout(flex="1 1 auto", width="auto", margin="0 0 0 12px"))
        widget = ipywidgets.VBox([ipywidgets.HTML(_PROJECTOR_CSS), ipywidgets.HBox([left, right])])
        widget.add_class("mr-instructor")
        return widget

    # -- figure ------------------------------------------------------------------------------------
    def _build_figure(self):
        live, size, axes, colors = self.live, self.font, self._time_axes(2), AXIS_COLORS
        ghost = {"color": "0.55", "lw": 2.0, "alpha": 0.45}
        self.ghost_lines = {}
        ax_p, ax_e, ax_R, ax_u = axes[0, 0], axes[0, 1], axes[1, 0], axes[1, 1]
        for i, axis in enumerate("xyz"):
            self.ghost_lines["p", i] = live.plot(ax_p, [], [], **ghost)
            # the reference as a wide pale band under the flight: visible even where they coincide
            self.lines["p_d", i] = live.plot(ax_p, [], [], color=colors[i], lw=7, alpha=0.25, solid_capstyle="butt")
            self.lines["p", i] = live.plot(ax_p, [], [], color=colors[i], ls=AXIS_LINESTYLES[i], lw=1.6, label=axis)
        self.ghost_lines["e_p"] = live.plot(ax_e, [], [], **ghost)
        self.lines["e_p"] = live.plot(ax_e, [], [], color="k", lw=1.4)
        self.ghost_lines["att"] = live.plot(ax_R, [], [], **ghost)
        self.lines["att"] = live.plot(ax_R, [], [], color="tab:purple", lw=1.4)
        self.ghost_lines["u_T"] = live.plot(ax_u, [], [], **ghost)
        self.lines["u_T"] = live.plot(ax_u, [], [], color="k", lw=1.4, label="u_T")
        self.torque_axis = ax_u.twinx()
        self.lines["tau"] = live.plot(self.torque_axis, [], [], color="tab:orange", lw=1.2, label="|τ|")
        # saturated samples: a red bar along the top of the inputs' axis (x in data, y in axes units)
        self.lines["saturated"] = live.plot(ax_u, [], [], color="tab:red", lw=6, solid_capstyle="butt",
                                            transform=ax_u.get_xaxis_transform(), label="saturated")
        for ax in (ax_e, ax_R, ax_u):
            ax.axvspan(0.0, STARTUP, color="0.9", zorder=0)
        ax_e.text(0.005, 0.9, "start-up", transform=ax_e.transAxes, fontsize=size - 2, color="0.4")
        ax_p.set_ylabel("p [m]", fontsize=size)
        ax_e.set_ylabel("|e_p| [m]", fontsize=size)
        ax_R.set_ylabel("attitude error [deg]", fontsize=size)
        ax_u.set_ylabel("u_T [N]", fontsize=size)
        self.torque_axis.set_ylabel("|τ| [N m] (orange)", fontsize=size, color="tab:orange")
        for ax in axes[1]:
            ax.set_xlabel("t [s]", fontsize=size)
        for ax, key in ((ax_e, "e_p"), (ax_R, "att"), (self.torque_axis, "tau")):
            low, high, every = LOG_RANGES[key]
            log_axis(ax, low, high, every=every, label="{:g}")
        ax_p.set_title("position (wide pale: reference; grey: ghost)", fontsize=size - 1, loc="left")
        ax_e.set_title("position error", fontsize=size - 1, loc="left")
        ax_R.set_title("attitude error", fontsize=size - 1, loc="left")
        ax_u.set_title("inputs (red bar: a rotor at its limit)", fontsize=size - 1, loc="left")
        for ax in (*axes.flat, self.torque_axis):
            ax.tick_params(labelsize=size - 1)
        for ax in axes.flat:
            ax.grid(alpha=0.3)
        ax_p.legend(fontsize=size - 1, loc="upper left", bbox_to_anchor=(1.0, 1.0), borderaxespad=0.2,
                    handlelength=1.2, frameon=False)

    def _series(self, flight):
        """What is drawn of a flight: thinned, in the figure's units."""
        t, k = flight.t, stride(len(flight.t), self.max_points)
        t_env, e_p = envelope(t, np.linalg.norm(flight.e_p, axis=1)[:, None], self.max_points)
        _, att = envelope(t, attitude_error_deg(flight)[:, None], self.max_points)
        _, tau = envelope(t, np.linalg.norm(flight.tau, axis=1)[:, None], self.max_points)
        saturated = np.where(envelope(t, flight.saturated[:, None], self.max_points)[1][:, 0] > 0.5,
                             1.0 - 0.3 * SATURATION_BAND, np.nan)
        return {"t": t[k], "p": flight.p[k], "p_d": flight.p_d[k], "u_T": flight.u_T[k],
                "t_env": t_env, "e_p": e_p[:, 0] + 1e-12, "att": att[:, 0] + 1e-12, "tau": tau[:, 0] + 1e-12,
                "saturated": saturated, "t_end": t[-1]}

    def _draw(self, flight, settings=None):
        data = self._series(flight)
        t, t_env = data["t"], data["t_env"]
        for i in range(3):
            self.lines["p", i].set_data(t, data["p"][:, i])
            self.lines["p_d", i].set_data(t, data["p_d"][:, i])
        self.lines["e_p"].set_data(t_env, data["e_p"])
        self.lines["att"].set_data(t_env, data["att"])
        self.lines["tau"].set_data(t_env, data["tau"])
        self.lines["saturated"].set_data(t_env, data["saturated"])
        self.lines["u_T"].set_data(t, data["u_T"])
        self.drawn = data
        self._set_ghost_lines()
        self._fit(flight)
        self.live.show()

    def _fit(self, flight):
        series = [self.drawn] + ([self.ghost] if self.ghost is not None else [])
        t_end = max(s["t_end"] for s in series if len(s["t"]))
        # the flight's (and the ghost's) whole time span, exactly: a new T leaves no empty tail
        self.live.fit_limits(self.axes[0, 0], "x", 0.0, t_end, exact=True)
        for ax, key in ((self.axes[0, 0], ("p", "p_d")), (self.axes[1, 1], ("u_T",))):
            values = np.concatenate([np.ravel(s[k]) for s in series for k in key])
            values = values[np.isfinite(values)]
            low, high = values.min(), values.max()
            if key == ("u_T",):
                # the top band is the saturation bar's: u_T keeps below it
                high += SATURATION_BAND * max(high - low, 0.5)
            self.live.fit_limits(ax, "y", low, high, min_span=0.5)
        # the log axes keep their decades, and grow to the next decade above a lost flight's errors
        for ax, key in ((self.axes[0, 1], "e_p"), (self.axes[1, 0], "att"), (self.torque_axis, "tau")):
            low, high, every = LOG_RANGES[key]
            shown = series if key in self.ghost_lines else [self.drawn]        # the ghost has no |τ| line
            top = max(float(np.nanmax(s[key])) for s in shown if len(s[key]))
            if top > high:
                high = 10.0 ** np.ceil(np.log10(top * 1.05))
            if ax.get_ylim()[1] != high:
                self.live.fit_limits(ax, "y", low, high, exact=True)
                log_axis(ax, low, high, every=every, label="{:g}")

    def _set_ghost_lines(self):
        g = self.ghost if self.ghost_mode.value != "off" else None
        empty = ([], [])
        for i in range(3):
            self.ghost_lines["p", i].set_data(*((g["t"], g["p"][:, i]) if g else empty))
        self.ghost_lines["e_p"].set_data(*((g["t_env"], g["e_p"]) if g else empty))
        self.ghost_lines["att"].set_data(*((g["t_env"], g["att"]) if g else empty))
        self.ghost_lines["u_T"].set_data(*((g["t"], g["u_T"]) if g else empty))

    # -- behaviour ---------------------------------------------------------------------------------
    def fly(self, settings):
        """Fly ``settings["scenario"]`` with the sliders' gains and trajectory and measure it (the last
        flight becomes the previous one, the ghost is chosen); ``(flight, status)``, the status headed
        by the scenario's title."""
        scenario = settings.pop("scenario")
        if self.flight is not None:
            self._previous = (self.drawn, self.metrics)
        flight, status = lecture_flight(scenario, t_final=flight_span(settings["duration"]), **settings)
        self.metrics = lecture_metrics(flight, duration=settings["duration"])
        self._choose_ghost()
        return flight, f"{SCENARIOS[scenario].title}: {status}"

    def redraw(self, settings):
        """Fly and draw (:meth:`fly`), then the metrics' table; returns the flight."""
        flight = super().redraw(settings)
        self._write_table()
        return flight

    def _choose_ghost(self):
        mode = self.ghost_mode.value
        chosen = self._previous if mode == "previous" else self.pinned if mode == "pinned" else None
        self.ghost, self.ghost_metrics = chosen if chosen is not None else (None, None)

    def _write_table(self):
        self.table.value = _metrics_html(self.metrics, self.ghost_metrics)

    def _show_ghost(self):
        if self.ghost_mode.value == "previous" and self._previous is None:
            self._previous = (self.drawn, self.metrics)
        self._choose_ghost()
        self._set_ghost_lines()
        self._fit(self.flight)
        self.live.show()
        self._write_table()

    def pin(self):
        """Keep the current flight as the ghost (the ghost menu switches to *pinned*)."""
        self.pinned = (self.drawn, self.metrics)
        if self.ghost_mode.value == "pinned":
            self._show_ghost()
        else:
            self.ghost_mode.value = "pinned"

    def reset(self):
        """Back to the seed's gains (the trajectory and the scenario stay); returns the flight."""
        return self.update(**{name: value for name, value in DEFAULTS.items() if name.startswith("K_")})

    def _describe(self, scenario):
        sc = SCENARIOS[scenario]
        remark = f" {SCENARIO_REMARKS[scenario]}" if scenario in SCENARIO_REMARKS else ""
        self.note.value = f"<div style='line-height:1.25'>{sc.note}{remark}</div>"
        self.estimator.value = (f"<div style='font-size:13px;color:#555;line-height:1.2'>{NO_ESTIMATOR}</div>"
                                if sc.disturbance else "")

    def _on_scenario(self, change):
        """A new scenario: say what it does, move the trajectory sliders to its own, fly once."""
        if self._reverting:
            return
        self._describe(change["new"])
        set_controls(self.sliders, _trajectory_of(change["new"]), self._on_change, what=self.setting_kind)
        try:
            self.update()
        except Exception:       # shown in the status line (LivePanel._recompute)
            pass

    def update(self, **settings):
        """Move the controls (``scenario`` and names of :data:`DEFAULTS`) and redraw; returns the flight."""
        scenario = settings.pop("scenario", None)
        if scenario is not None and scenario != self.scenario.value:
            self.scenario.unobserve(self._on_scenario, names="value")
            try:
                self.scenario.value = scenario
            finally:
                self.scenario.observe(self._on_scenario, names="value")
            self._describe(scenario)
            settings = {**_trajectory_of(scenario), **settings}
        set_controls(self.sliders, settings, self._on_change, what=self.setting_kind)
        return self._recompute()

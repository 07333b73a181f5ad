"""Live tuning of the course's geometric controller (exercise 5): the instructor's panel.

:func:`template_flight` flies the template (1.2 kg quadrotor, ``Ts`` = 1 ms, the
course's rest-to-rest trajectory) with the gains split into their ``xy`` and ``z``
parts. :class:`TuningPanel` draws the flight in a figure made once and, when a slider
is released, re-simulates and only updates the lines (a :class:`~multirotor_lib.widgets.LiveFigure`),
so a slider move costs one simulation (about 30 ms) and one redraw of the lines (tens of
milliseconds), not a new figure each time.

>>> flight, status = template_flight(duration=4.0, t_final=6.0)
>>> status.startswith("completed")
True
"""
import ipywidgets
import numpy as np
from matplotlib import ticker

from . import planning, simulation
from .controllers.geometric import GeometricController
from .widgets import LiveFigure, LivePanel, slider

#: The seed report's gains, split into xy and z parts, and the template's trajectory.
DEFAULTS = {"K_p_xy": 50.0, "K_p_z": 100.0, "K_v_xy": 5.0, "K_v_z": 5.0,
            "K_R_xy": 100.0, "K_R_z": 200.0, "K_w_xy": 30.0, "K_w_z": 5.0,
            "x_end": 1.0, "y_end": 1.0, "z_end": -4.0, "duration": 20.0}


def template_flight(*, t_final=None, **settings):
    """Fly the template with ``settings`` (names of :data:`DEFAULTS`); returns ``(result, status text)``.

    ``t_final`` defaults to 10 s after the end of the motion (30 s for the course's 20 s).
    A diverging setting is not an error here: the flight up to the divergence is returned
    and the status says when and why.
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
        flight = simulation.simulate(controller, plan, t_final=t_final)
    except simulation.SimulationDiverged as error:
        return error.result, f"diverged: {error}"
    return flight, (f"{flight.reason}: at {flight.t[-1]:.1f} s |e_p| = {np.abs(flight.e_p[-1]).max():.1e} m, "
                    f"|e_R| = {np.abs(flight.e_R[-1]).max():.1e}; largest |e_p| {np.abs(flight.e_p).max():.1e} m")


def sliders():
    """The panel's sliders (course notation, SI units), at :data:`DEFAULTS`; ranges keep gains > 0."""
    d = DEFAULTS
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
    }


def _envelope(t, values, max_points):
    """Thin ``values`` (N, k) to about ``max_points`` samples, keeping each window's largest |value|.

    Errors spanning many decades stay honest on a log axis: peaks are never thinned away.
    """
    n = len(t)
    step = max(1, int(np.ceil(n / max_points)))
    if step == 1:
        return t, values
    usable = (n // step) * step
    windows = np.abs(values[:usable]).reshape(n // step, step, -1)
    return t[:usable:step], windows.max(axis=1)


class TuningPanel(LivePanel):
    """Sliders, a status line and a 2x2 figure (position, |e_p|, |e_R|, inputs) of the template flight.

    ``panel.widget`` is what the notebook displays; ``panel.update(**settings)`` re-simulates,
    redraws and returns the flight (the sliders call it on release); ``panel.png`` holds the
    current picture.
    """

    setting_kind = "tuning settings"

    def __init__(self, *, max_points=1500, dpi=80, figsize=(10.5, 5.2)):
        self.max_points = int(max_points)
        self.controls = self.sliders = sliders()
        self.status = ipywidgets.HTML()
        self.live = LiveFigure(figsize=figsize, dpi=dpi)
        self._build_figure()
        self._connect()
        self.widget = ipywidgets.VBox([
            ipywidgets.HBox([ipywidgets.VBox(list(self.sliders.values())[:6]),
                             ipywidgets.VBox(list(self.sliders.values())[6:])]),
            self.status, self.live.image])
        self.flight = None
        self.update()

    def _build_figure(self):
        live = self.live
        axes = live.figure.subplots(2, 2, sharex=True)
        self.axes = axes
        colors = ("tab:red", "tab:green", "tab:blue")
        self.lines = {}
        for i, axis in enumerate("xyz"):
            c = colors[i]
            self.lines["p", i] = live.plot(axes[0, 0], [], [], color=c, label=axis)
            self.lines["p_d", i] = live.plot(axes[0, 0], [], [], color=c, ls="--", lw=0.8)
            self.lines["e_p", i] = live.plot(axes[0, 1], [], [], color=c, label=f"|e_p,{axis}|")
            self.lines["e_R", i] = live.plot(axes[1, 0], [], [], color=c, label=f"|e_R,{axis}|")
            self.lines["tau", i] = live.plot(axes[1, 1], [], [], color=c, label=f"τ_{axis}")
        self.thrust_axis = axes[1, 1].twinx()
        self.lines["u_T"] = live.plot(self.thrust_axis, [], [], color="k", lw=0.8, label="u_T")
        axes[0, 0].set(ylabel="p [m] (dashed: p_d)")
        axes[0, 1].set(ylabel="|e_p| [m]")
        axes[1, 0].set(ylabel="|e_R| [-]", xlabel="t [s]")
        axes[1, 1].set(ylabel="τ [N m]", xlabel="t [s]")
        self.thrust_axis.set_ylabel("u_T [N] (black)")
        for ax, (low, high) in ((axes[0, 1], (1e-14, 10.0)), (axes[1, 0], (1e-16, 10.0))):
            # log axes with fixed decades and plain labels (mathtext tick labels are slow to draw)
            ax.set_yscale("log")
            ax.set_ylim(low, high)
            ax.yaxis.set_major_locator(ticker.FixedLocator(10.0 ** np.arange(np.log10(low), 1.5, 4)))
            ax.yaxis.set_major_formatter(ticker.FuncFormatter(lambda value, _: f"{value:.0e}"))
            ax.yaxis.set_minor_locator(ticker.NullLocator())
        for ax in axes.flat:
            ax.legend(fontsize="small", loc="upper right")
            ax.grid(alpha=0.3)

    def redraw(self, settings):
        """Fly the template with ``settings`` (names of :data:`DEFAULTS`), draw it; returns the flight."""
        flight, status = template_flight(**settings)
        self.flight = flight
        self._draw(flight)
        self.status.value = f"<b>{status}</b>"
        return flight

    def _draw(self, flight):
        t, step = flight.t, max(1, len(flight.t) // self.max_points)
        for i in range(3):
            self.lines["p", i].set_data(t[::step], flight.p[::step, i])
            self.lines["p_d", i].set_data(t[::step], flight.p_d[::step, i])
            self.lines["tau", i].set_data(t[::step], flight.tau[::step, i])
        t_env, e_p = _envelope(t, flight.e_p, self.max_points)
        _, e_R = _envelope(t, flight.e_R, self.max_points)
        for i in range(3):
            self.lines["e_p", i].set_data(t_env, e_p[:, i] + 1e-18)
            self.lines["e_R", i].set_data(t_env, e_R[:, i] + 1e-18)
        self.lines["u_T"].set_data(t[::step], flight.u_T[::step])
        self.live.fit_limits(self.axes[0, 0], "x", t[0], t[-1], exact=True)
        for ax, data in ((self.axes[0, 0], (flight.p, flight.p_d)), (self.axes[1, 1], (flight.tau,)),
                         (self.thrust_axis, (flight.u_T,))):
            values = np.concatenate([np.ravel(d) for d in data])
            self.live.fit_limits(ax, "y", values.min(), values.max())
        self.live.show()

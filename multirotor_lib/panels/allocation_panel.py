"""The exercise 1 explorers: an airframe's top view and allocation matrix, and the inverse allocation.

:class:`AirframePanel` draws the chosen preset (labelling, tilt) from above and shows its
thrust-mode allocation matrix and the rank analysis; :class:`RotorSpeedPanel` turns a commanded
thrust and torques into squared rotor speeds by the pseudo-inverse and says which the rotors
cannot deliver. Both draw into a :class:`~multirotor_lib.panels.widgets.LiveFigure`.

>>> from multirotor_lib.physics import airframe
>>> panel = AirframePanel(arm_length=0.3, kappa=0.0167)
>>> panel.update(name="tilted_hexarotor", tilt_deg=20.0).rank
6
>>> speeds = RotorSpeedPanel(airframe.octocopter(0.3), c_T=1.2e-5, c_Q=2e-7, mass=2.0)
>>> bool(speeds.update(u_T=30.0).feasible)
True
"""
import ipywidgets
import numpy as np
from matplotlib.legend import Legend

from multirotor_lib.physics import airframe as airframes
from multirotor_lib.physics import allocation
from multirotor_lib.plotting import drawing
from multirotor_lib.checks import positive_number
from multirotor_lib.physics.dynamics import GRAVITY
from multirotor_lib.panels.widgets import LivePanel, dropdown, slider


class AirframePanel(LivePanel):
    """Airframe, labelling and tilt controls; the matrix (:func:`matrix_html`), the analysis line, the top view and
    rotors 1 and 2 seen along their arms (:class:`~multirotor_lib.plotting.drawing.ArmViews`, tilt also exaggerated).

    ``panel.update(name=..., labelling=..., tilt_deg=...)`` returns the
    :func:`~multirotor_lib.physics.allocation.analyse` result of the airframe it draws.
    """

    def __init__(self, *, arm_length, kappa, name="octocopter", labelling="clockwise", tilt_deg=0.0,
                 figsize=(7.4, 5.2), dpi=80):
        self.arm_length = positive_number(arm_length, "arm_length", "m")
        self.kappa = positive_number(kappa, "kappa", "m")
        self.matrix = ipywidgets.HTML()
        super().__init__({
            "name": dropdown(list(airframes.PRESETS), name, "airframe"),
            "labelling": dropdown(["clockwise", "counterclockwise"], labelling, "labelling"),
            "tilt_deg": slider(tilt_deg, -60.0, 60.0, 1.0, "tilt β", "deg"),
        }, figsize=figsize, dpi=dpi, texts=("matrix", "status"))

    def _build_figure(self):
        self.axes, side = self.live.figure.subplots(1, 2, gridspec_kw={"width_ratios": (5.2, 2.2)})
        # a tilt of a few degrees hardly shows from above: rotors 1 and 2 seen along their arms
        self.arm_views = drawing.ArmViews(side)
        self._top_artists = []

    def redraw(self, s):
        """Build preset ``s["name"]`` with ``s["labelling"]`` and tilt ``s["tilt_deg"]`` [deg]; draw and analyse it."""
        frame = airframes.preset(s["name"], self.arm_length, labelling=s["labelling"], tilt=np.radians(s["tilt_deg"]))
        self.airframe = frame
        result = allocation.analyse(frame, 1.0, self.kappa)
        # the airframe's artists are the live ones: a new tilt keeps the axes (same preset, same
        # limits, labels, legend and title) and redraws only them over the saved background; a new
        # preset or labelling draws the top view again (new limits, title, legend; the arm views kept)
        shape = (s["name"], s["labelling"])
        live = self.live
        full = shape != getattr(self, "_shape", None)
        # the airframe's artists go, the axes stay: clearing them made their ticks anew (15-20 ms)
        for artist in self._top_artists:
            artist.remove()
        if full:
            live.mark_changed(self.axes)     # only the top view is drawn again, the arm views kept
        before = set(self.axes.get_children())
        drawing.draw_airframe(frame, ax=self.axes, legend=full)
        self._top_artists = [a for a in self.axes.get_children() if a not in before and not isinstance(a, Legend)]
        live.live_artists = [*self._top_artists, *self.arm_views.artists]
        self.tilts = self.arm_views.draw(frame)
        live.show()
        self._shape = shape
        # the texts after the picture, the browser shows the new top view first
        self.matrix.value = matrix_html(allocation.allocation_matrix(frame, 1.0, self.kappa))
        self.status.value = f"<code>{result} | smallest singular value {result.singular_values[-1]:.3g}</code>"
        return result


def matrix_html(matrix, *, name="A", digits=3):
    """``name = [matrix]`` as an HTML table, entries to ``digits`` significant figures.

    Not typeset math: each tilt step changes the entries, and the browser typesetting the matrix
    again with MathJax held up the new picture's paint by about 20 ms a move (notebook 01, issue 28);
    a table is laid out in well under a millisecond. The entries are
    :func:`~multirotor_lib.physics.allocation.rounded_matrix`'s, as in its ``matrix_latex``.

    >>> print(matrix_html([[1.0, -0.5]]))  # doctest: +ELLIPSIS
    <div ...><i>A</i>&nbsp;=&nbsp;...<td ...>1</td><td ...>−0.5</td>...
    """
    def entry(x):
        if np.isnan(x):
            return "NaN"
        if np.isinf(x):
            return "∞" if x > 0 else "−∞"
        return f"{x:.{digits}g}".replace("-", "−") if x != 0 else "0"

    cell = "<td style='padding:1px 0.55em;text-align:right'>"
    rows = "".join("<tr>" + "".join(f"{cell}{entry(x)}</td>" for x in row) + "</tr>"
                   for row in allocation.rounded_matrix(matrix, digits=digits))
    bracket = "border:1.5px solid currentColor;width:5px;align-self:stretch;"
    return ("<div style='display:flex;align-items:center;font-variant-numeric:tabular-nums;margin:4px 0'>"
            f"<i>{name}</i>&nbsp;=&nbsp;<span style='{bracket}border-right:none'></span>"
            f"<table style='border-collapse:collapse;margin:0'>{rows}</table>"
            f"<span style='{bracket}border-left:none'></span></div>")


class RotorSpeedPanel(LivePanel):
    """Sliders for ``[u_T, tau_x, tau_y, tau_z]``; the squared rotor speeds as bars against hover.

    ``panel.update(u_T=..., tau_x=..., tau_y=..., tau_z=...)`` [N, N m] returns the
    :func:`~multirotor_lib.physics.allocation.rotor_speeds_for` solution it draws.
    """

    def __init__(self, airframe, *, c_T, c_Q, mass, figsize=(7.0, 3.6), dpi=80):
        self.airframe = airframe
        self.c_T, self.c_Q = allocation.check_coefficients(c_T, c_Q)    # c_T > 0 (the hover speed divides by it)
        self.hover_thrust = positive_number(mass, "mass", "kg") * GRAVITY
        super().__init__({
            "u_T": slider(self.hover_thrust, 1.0, 60.0, 0.5, "u_T", "N"),
            "tau_x": slider(0.0, -2.0, 2.0, 0.05, "τ_x", "N m"),
            "tau_y": slider(0.0, -2.0, 2.0, 0.05, "τ_y", "N m"),
            "tau_z": slider(0.0, -0.5, 0.5, 0.01, "τ_z", "N m"),
        }, figsize=figsize, dpi=dpi, columns=(("u_T", "tau_x"), ("tau_y", "tau_z")))

    def _build_figure(self):
        airframe, c_T = self.airframe, self.c_T
        ax = self.axes = self.live.figure.subplots()
        numbers = np.arange(1, airframe.n_rotors + 1)
        colours = [drawing.CLOCKWISE_COLOUR if spin == 1 else drawing.COUNTERCLOCKWISE_COLOUR
                   for spin in airframe.spins]
        self.bars = self.live.track(*ax.bar(numbers, np.zeros(airframe.n_rotors), color=colours))
        self.hover_speed = self.hover_thrust / (airframe.n_rotors * c_T)
        ax.axhline(self.hover_speed, color="0.4", ls="--", label="hover")
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_xticks(numbers)
        ax.set(xlabel="rotor (red: clockwise, blue: counter-clockwise)", ylabel="ω² [rad²/s²]")
        # above the axes, right: inside, it covered rotor 8's bar at hover
        ax.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), frameon=False, borderaxespad=0.1)

    def redraw(self, s):
        """Solve the inverse allocation for the command in ``s`` and draw the squared speeds."""
        solution = allocation.rotor_speeds_for([s["u_T"], s["tau_x"], s["tau_y"], s["tau_z"]],
                                               self.airframe, self.c_T, self.c_Q)
        for bar, value in zip(self.bars, solution.squared_speeds):
            bar.set_height(value)
        values = [0.0, self.hover_speed, *solution.squared_speeds]
        self.live.fit_limits(self.axes, "y", min(values), max(values), margin=0.15)
        self.status.value = f"<b>{solution.message}</b>"
        self.live.show()
        return solution

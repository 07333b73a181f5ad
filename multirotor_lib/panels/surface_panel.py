"""The exercise 3 explorer: ground and ceiling effect at a chosen distance, for a chosen rotor.

:class:`SurfacePanel` draws the thrust gains against the distance to the surface (one rotor
over the ground, the whole airframe over the ground, the ceiling), marks the chosen distance,
and shows what the surface does to the hovering vehicle there: the extra lift and the roll
moment of a 5° tilt (negative: restoring). The figure is a :class:`~multirotor_lib.panels.widgets.LiveFigure`.

>>> from multirotor_lib.physics import airframe
>>> panel = SurfacePanel(airframe.octocopter(0.4), mass=4.34)
>>> forces = panel.update(height=0.2)
>>> bool(forces["ground lift"] > 0 and forces["ground roll moment"] < 0 < forces["ceiling roll moment"])
True
"""
import numpy as np

from multirotor_lib.physics import aero
from multirotor_lib.physics.dynamics import GRAVITY
from multirotor_lib.checks import positive_number
from multirotor_lib.panels.widgets import LivePanel, slider

#: The tilt at which the surface's roll moment is shown [rad].
TILT = np.radians(5.0)
#: Gap between a bar's end and its value [points].
LABEL_GAP = 3.0
#: A bar axis keeps its limits while the bars (and their room) fill more than 1/BAR_FILL of it.
BAR_FILL = 8.0


class SurfacePanel(LivePanel):
    """Sliders for the distance, the rotor radius and the ceiling constants; a status line and two axes.

    ``panel.update(**settings)`` (names ``height`` [m], ``rho`` [m], ``k1`` [-], ``k2`` [m]) moves
    the sliders, recomputes and redraws; it returns the lifts [N] and roll moments [N m] at the
    chosen distance, by name. The slider ranges keep every rotor out of the models' singular zones
    (the ground's rho/4, the ceiling's rho/sqrt(k1) - k2), even with the 5° tilt.
    """

    def __init__(self, airframe, *, mass, height=0.3, rho=0.12, k1=aero.CEILING_K1_ILLUSTRATIVE,
                 k2=aero.CEILING_K2_ILLUSTRATIVE, figsize=(11.0, 3.8), dpi=80):
        self.airframe = airframe
        self.mass = positive_number(mass, "mass", "kg")
        super().__init__({
            "height": slider(height, 0.15, 1.0, 0.01, "distance to the surface", "m"),
            "rho": slider(rho, 0.05, 0.15, 0.005, "ρ (rotor radius)", "m"),
            "k1": slider(k1, 2.5, 8.0, 0.1, "k1", "-"),
            "k2": slider(k2, 0.0, 0.1, 0.005, "k2", "m"),
        }, figsize=figsize, dpi=dpi, columns=(("height", "rho"), ("k1", "k2")))

    def _build_figure(self):
        live = self.live
        self.curves_axis, self.lift_axis, self.moment_axis = live.figure.subplots(
            1, 3, gridspec_kw={"width_ratios": (2.2, 1.0, 1.0)})
        ax = self.curves_axis
        self.curves = {label: live.plot(ax, [], [], label=label)
                       for label in ("ground, one rotor", f"ground, {self.airframe.n_rotors} rotors", "ceiling")}
        self.marker = live.plot(ax, [], [], color="k", ls=":")
        ax.set(xlabel="distance to the surface [m]", ylabel="thrust gain [%]", yscale="log")
        ax.set_xlim(0.0, 1.0)
        ax.legend(loc="upper right")
        ax.grid(True, which="both", alpha=0.3)
        # one axis per unit: the lift [N] is a hundred times the roll moment [N m]
        x = np.arange(2)
        colors = ("tab:brown", "tab:purple")
        lift = self.lift_axis.bar(x, [0.0, 0.0], 0.6, color=colors)
        moment = self.moment_axis.bar(x, [0.0, 0.0], 0.6, color=colors)
        self.bars = {"ground lift": lift[0], "ceiling lift": lift[1],
                     "ground roll moment": moment[0], "ceiling roll moment": moment[1]}
        # each value is written LABEL_GAP points beyond its bar's end (above a positive bar, below a
        # negative one): placed at the end itself, its text touched and covered the bar
        self.values = {name: bar.axes.annotate("", (0.0, 0.0), xytext=(0.0, LABEL_GAP), textcoords="offset points",
                                               ha="center", fontsize="small")
                       for name, bar in self.bars.items()}
        live.track(*self.bars.values(), *self.values.values())
        for axis, label, title in ((self.lift_axis, "extra lift in hover [N]", "lift"),
                                   (self.moment_axis, "τ_x at 5° roll [N m]", "roll moment (< 0: restoring)")):
            axis.axhline(0.0, color="k", lw=0.5)
            axis.set_xticks(x, ["ground", "ceiling"])
            axis.set_ylabel(label)
            axis.set_title(title, fontsize="medium")
            axis.grid(True, axis="y", alpha=0.3)

    def redraw(self, s):
        """Curves for ``s["rho"]``, ``s["k1"]``, ``s["k2"]`` and the forces at ``s["height"]``; returns the forces."""
        height, rho, k1, k2 = s["height"], s["rho"], s["k1"], s["k2"]
        heights = np.linspace(max(0.3 * rho, rho / np.sqrt(k1) - k2) + 0.01, 1.0, 300)
        ground = aero.ground_plane(rho)
        gains = (aero.ground_effect_ratio(heights, rho), aero.level_thrust_ratio(self.airframe, ground, -heights),
                 aero.ceiling_effect_ratio(heights, rho, k1=k1, k2=k2))
        for line, ratio in zip(self.curves.values(), gains):
            line.set_data(heights, 100.0 * (ratio - 1.0))
        all_gains = 100.0 * (np.concatenate(gains) - 1.0)
        # whole decades on the log axis, kept while the curves fit and leave at most 30x spare
        # each side: a new ρ or k1 keeps them (and the quick redraw) unless the curves move a lot
        low, high = max(all_gains.min(), 1e-3), all_gains.max() * 3.0
        current = self.curves_axis.get_ylim()
        if not (low / 30.0 <= current[0] <= low and high <= current[1] <= 30.0 * high):
            self.live.fit_limits(self.curves_axis, "y", 10.0 ** np.floor(np.log10(low)),
                                 10.0 ** np.ceil(np.log10(3.0 * high)), exact=True)   # room to grow
        low, high = self.curves_axis.get_ylim()
        self.marker.set_data([height, height], [low, high])

        forces = self.forces(height, rho, k1, k2)
        for name, bar in self.bars.items():
            bar.set_height(forces[name])
        # each bar axis spans its own quantity (and zero), with room for the value written beyond
        # each bar; it keeps its limits while the bars fill over 1/BAR_FILL of it (then only the bars
        # redraw): 0.2 m away from the surface the moments shrink fivefold, and a refit at a third
        # made every such drag a full redraw (330 ms of 357 ms, issue 28)
        for axis, kind in ((self.lift_axis, "lift"), (self.moment_axis, "moment")):
            values = [0.0] + [v for name, v in forces.items() if kind in name]
            low, high = min(values), max(values)
            span = max(high - low, 1e-6)
            want = (low - 0.2 * span, high + 0.4 * span)
            current = axis.get_ylim()
            if not (current[0] <= want[0] and want[1] <= current[1]
                    and want[1] - want[0] > (current[1] - current[0]) / BAR_FILL):
                self.live.fit_limits(axis, "y", *want, exact=True)
        for name, bar in self.bars.items():
            value, label = forces[name], self.values[name]
            label.set_text(f"{value:+.3f}" if "moment" in name else f"{value:+.2f}")
            label.xy = (bar.get_x() + 0.5 * bar.get_width(), value)
            label.set_position((0.0, LABEL_GAP if value >= 0 else -LABEL_GAP))
            label.set_va("bottom" if value >= 0 else "top")
        self.live.show()
        self.status.value = (f"<b>ρ = {rho:.3f} m, {height:.2f} m from the surface, {self.mass:g} kg:</b> "
                             + ", ".join(f"{name} {value:+.3f} {'N' if 'lift' in name else 'N m'}"
                                         for name, value in forces.items()))
        return forces

    def forces(self, height, rho, k1, k2):
        """Extra lift [N] under the ground and the ceiling effect at ``height`` [m] for the hovering
        vehicle, and the roll moment [N m] of the surface at a 5° tilt, by name."""
        weight = self.mass * GRAVITY
        per_rotor = weight / self.airframe.n_rotors
        ground = aero.ground_plane(rho)
        return {
            "ground lift": weight * (aero.level_thrust_ratio(self.airframe, ground, -height) - 1.0),
            "ceiling lift": weight * (aero.ceiling_effect_ratio(height, rho, k1=k1, k2=k2) - 1.0),
            "ground roll moment": aero.tilt_moment(self.airframe, (TILT, 0.0, 0.0), height, rho=rho,
                                                   thrust_per_rotor=per_rotor, neighbour_images=True).tau_b[0],
            "ceiling roll moment": aero.tilt_moment(self.airframe, (TILT, 0.0, 0.0), height, rho=rho,
                                                    surface="ceiling", thrust_per_rotor=per_rotor,
                                                    k1=k1, k2=k2).tau_b[0],
        }

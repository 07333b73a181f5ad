"""Top view of an airframe: arms, rotor numbers, spin arrows, body axes.

The view is from ABOVE in NED: body x (forward) points UP the page and body y
(right) points to the RIGHT, so z (down) points into the page. In this view
a rotor with ``spin = +1`` (positive rotation about +z_b) turns clockwise on the
page, exactly as seen from above.

>>> import matplotlib
>>> matplotlib.use("Agg")
>>> from multirotor_lib.physics.airframe import octocopter
>>> ax = draw_airframe(octocopter(0.3))
>>> ax.get_xlabel()
'y_b (right) [m]'

A tilt about the arm barely shows from above (sin 3° = 0.05): :class:`ArmViews` draws each
rotor's axis seen along its arm, true and exaggerated :data:`TILT_EXAGGERATION` times.
"""
import numpy as np

from multirotor_lib.physics.airframe import Airframe

CLOCKWISE_COLOUR = "tab:red"
COUNTERCLOCKWISE_COLOUR = "tab:blue"
#: The arm views draw a tilt this many times larger too (dashed), while that stays below 85°.
TILT_EXAGGERATION = 10.0


def _page(points):
    """FRD (x, y) -> page (horizontal, vertical) = (y, x)."""
    points = np.asarray(points, dtype=float)
    return np.stack([points[..., 1], points[..., 0]], axis=-1)


#: Arrows end exactly at their points (no 2-point shrink): the same picture to the eye, and matplotlib
#: then skips a bisection per arrow end at every draw.
_EXACT_ENDS = {"shrinkA": 0.0, "shrinkB": 0.0}


def _spin_arrow(ax, centre, radius, spin, colour):
    """A 270-degree arc around ``centre`` (page coordinates) with an arrow head at its end."""
    start = np.pi / 2 + 0.6
    sweep = -1.5 * np.pi if spin == 1 else 1.5 * np.pi  # clockwise on the page = decreasing angle
    t = np.linspace(start, start + sweep, 60)
    arc = centre + radius * np.stack([np.cos(t), np.sin(t)], axis=-1)
    ax.plot(arc[:-1, 0], arc[:-1, 1], color=colour, lw=1.5)
    ax.annotate("", xy=arc[-1], xytext=arc[-4],
                arrowprops=dict(arrowstyle="-|>", color=colour, lw=1.5, mutation_scale=14, **_EXACT_ENDS))


def draw_airframe(airframe, ax=None, *, show_body_axes=True, title=None, legend=True):
    """Draw ``airframe`` seen from above (x_b up the page, y_b to the right); return the axes.

    Arms run from the body origin to each rotor; each rotor disc carries its
    number and a curved arrow for its spin (red clockwise, blue
    counter-clockwise seen from above). A tilted rotor also shows the
    horizontal part of its thrust axis as a short black arrow. ``legend=False`` keeps the axes'
    legend as it is (a panel redrawing the same airframe at a new tilt).
    """
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    if not isinstance(airframe, Airframe):
        raise TypeError(f"airframe must be an airframe.Airframe, got {type(airframe).__name__}")
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 5))
    l = airframe.arm_length
    disc = 0.42 * min(airframe.neighbour_distance, 2 * l) / 2 if airframe.n_rotors > 1 else 0.3 * l
    page = _page(airframe.positions)
    for i, (centre, rotor) in enumerate(zip(page, airframe.rotors), start=1):
        colour = CLOCKWISE_COLOUR if rotor.spin == 1 else COUNTERCLOCKWISE_COLOUR
        ax.plot([0, centre[0]], [0, centre[1]], color="0.35", lw=3, solid_capstyle="round", zorder=1)
        # add_artist, not add_patch: the limits are set below, so no data limits to update per disc
        ax.add_artist(Circle(centre, disc, facecolor=colour, alpha=0.12, edgecolor=colour, zorder=2))
        _spin_arrow(ax, centre, 0.75 * disc, rotor.spin, colour)
        ax.text(*centre, str(i), ha="center", va="center", fontsize=11, fontweight="bold", zorder=4)
        horizontal = _page(rotor.axis)
        if np.linalg.norm(horizontal) > 1e-9:
            tip = centre + 1.2 * disc * horizontal / np.linalg.norm(horizontal)
            ax.annotate("", xy=tip, xytext=centre,
                        arrowprops=dict(arrowstyle="->", color="black", lw=1.2, **_EXACT_ENDS), zorder=5)
    if show_body_axes:
        length = 0.45 * l
        for tip in ((0, length), (length, 0)):
            ax.annotate("", xy=tip, xytext=(0, 0), arrowprops=dict(arrowstyle="-|>", color="black", lw=2, **_EXACT_ENDS))
        ax.text(0.04 * l, length, r"$x_b$", fontsize=12, va="center")
        ax.text(length, -0.08 * l, r"$y_b$", fontsize=12, ha="center", va="top")
        ax.plot(0, 0, marker="o", ms=9, mfc="white", mec="black", zorder=6)
        ax.plot(0, 0, marker="x", ms=6, color="black", zorder=7)  # z_b into the page
    extent = np.max(np.abs(page)) + 1.3 * disc
    ax.set_xlim(-extent, extent)
    ax.set_ylim(-extent, extent)
    ax.set_aspect("equal")
    ax.set_xlabel("y_b (right) [m]")
    ax.set_ylabel("x_b (forward) [m]")
    ax.plot([], [], color=CLOCKWISE_COLOUR, label="clockwise from above (spin +1)")
    ax.plot([], [], color=COUNTERCLOCKWISE_COLOUR, label="counter-clockwise (spin -1)")
    if legend:
        ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), fontsize=8, ncol=2, frameon=False)
    ax.set_title(title if title is not None else f"{airframe.name}, seen from above (z_b into the page)",
                 pad=28, fontsize=10)
    return ax


def arm_tilt(rotor):
    """Tilt [rad] of ``rotor``'s thrust axis about its arm, seen from the body centre along the arm:
    ``atan2(axis . (e3 x a), -axis . e3)``, a the arm's horizontal unit vector (positive: to the right).

    >>> from multirotor_lib.physics.airframe import tilted_hexarotor
    >>> round(float(np.degrees(arm_tilt(tilted_hexarotor(0.3, np.radians(3.0)).rotors[0]))), 6)
    3.0
    """
    arm = np.array([rotor.position[0], rotor.position[1], 0.0])
    arm = arm / np.linalg.norm(arm) if np.linalg.norm(arm) > 1e-12 else np.array([1.0, 0.0, 0.0])
    side = np.cross([0.0, 0.0, 1.0], arm)
    return float(np.arctan2(rotor.axis @ side, -rotor.axis[2]))


class ArmViews:
    """Rotors ``rotors`` (0-based) seen edge-on along their arms, stacked on ``ax``: the disc, the
    thrust axis at its true tilt (solid) and :data:`TILT_EXAGGERATION` times it (dashed, exaggerated).

    The artists are made once (:attr:`artists`); :meth:`draw` sets them for an airframe and returns
    the tilts [deg] from :func:`arm_tilt`.
    """

    SPACING = 2.8    #: between the rotors' centres, in axis lengths

    def __init__(self, ax, *, rotors=(0, 1), exaggeration=TILT_EXAGGERATION):
        self.ax, self.rotors, self.exaggeration = ax, tuple(rotors), float(exaggeration)
        self.discs, self.axes_true, self.axes_big, self.labels = [], [], [], []
        for k, _ in enumerate(self.rotors):
            y = -self.SPACING * k
            ax.plot([0.0, 0.0], [y, y + 1.0], color="0.6", lw=0.8, ls=":")      # the untilted axis
            self.discs.append(ax.plot([], [], lw=4, solid_capstyle="butt")[0])
            self.axes_true.append(ax.plot([], [], color="black", lw=2)[0])
            self.axes_big.append(ax.plot([], [], color="black", lw=1.2, ls="--")[0])
            self.labels.append(ax.text(0.0, y - 0.45, "", ha="center", va="top", fontsize=9))
        ax.set_xlim(-1.35, 1.35)
        ax.set_ylim(-self.SPACING * (len(self.rotors) - 1) - 1.0, 1.35)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"tilt about the arm,\nseen from the centre (up: -z_b)\ndashed: ×{self.exaggeration:g}, exaggerated",
                     fontsize=8)
        self.artists = [*self.discs, *self.axes_true, *self.axes_big, *self.labels]

    def draw(self, airframe):
        """Set the views to ``airframe``'s rotors; returns their tilts [deg]."""
        tilts = []
        for k, index in enumerate(self.rotors):
            y = -self.SPACING * k
            if index >= airframe.n_rotors:
                for artist in (self.discs[k], self.axes_true[k], self.axes_big[k]):
                    artist.set_data([], [])
                self.labels[k].set_text("")
                continue
            rotor = airframe.rotors[index]
            tilt = arm_tilt(rotor)
            tilts.append(np.degrees(tilt))
            direction = np.array([np.sin(tilt), np.cos(tilt)])
            across = 0.8 * np.array([direction[1], -direction[0]])
            self.discs[k].set_data([-across[0], across[0]], [y - across[1], y + across[1]])
            self.discs[k].set_color(CLOCKWISE_COLOUR if rotor.spin == 1 else COUNTERCLOCKWISE_COLOUR)
            self.axes_true[k].set_data([0.0, direction[0]], [y, y + direction[1]])
            big = self.exaggeration * tilt
            if 0.0 < abs(big) <= np.radians(85.0):
                self.axes_big[k].set_data([0.0, 1.1 * np.sin(big)], [y, y + 1.1 * np.cos(big)])
            else:
                self.axes_big[k].set_data([], [])
            self.labels[k].set_text(f"rotor {index + 1}: {np.degrees(tilt):+.1f}°")
        return tilts

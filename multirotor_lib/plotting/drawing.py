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
"""
import numpy as np

from multirotor_lib.physics.airframe import Airframe

CLOCKWISE_COLOUR = "tab:red"
COUNTERCLOCKWISE_COLOUR = "tab:blue"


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

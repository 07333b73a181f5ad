"""Figures and animation of a tilting-rotor flight (the 2024/25 exercise 5): the report's plots.

Every function takes a :class:`~multirotor_lib.experiments.tilting_flight.TiltingFlight` (what
:func:`~multirotor_lib.experiments.tilting_flight.fly_tilting` returns) and returns a matplotlib
Figure (or an animation). The 3-D views are drawn east-north-up (``[y, x, -z]`` of NED) so "up" is
up; the vehicle is drawn with its arms, each rotor's disc perpendicular to its TILTED axis
``n_i = -cos(alpha_i) e3 + sin(alpha_i) t_i`` (:func:`tilting.rotor_axes`) and an arrow along the
thrust ``c_f u_w,i n_i`` (length proportional to ``u_w,i / u_hover``).
"""
import matplotlib.pyplot as plt
import numpy as np
from scipy.spatial.transform import Rotation

from multirotor_lib.plotting.flight import envelope, stride, time_grid
from multirotor_lib.physics.tilting import rotor_axes

AXES = ("x", "y", "z")
COLORS = ("tab:red", "tab:green", "tab:blue")
#: Rotor i is drawn in ROTOR_COLORS[i - 1] (distinct from the x, y, z colours).
ROTOR_COLORS = ("tab:purple", "tab:orange", "tab:brown", "tab:cyan")


def enu(points):
    """NED -> display east-north-up: ``[y, x, -z]``."""
    points = np.asarray(points)
    return np.stack([points[..., 1], points[..., 0], -points[..., 2]], axis=-1)


def rpy_degrees(R):
    """Roll, pitch, yaw [deg] of rotations ``R`` (N, 3, 3) (``R = Rz Ry Rx``), yaw unwrapped in time."""
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        zyx = Rotation.from_matrix(R).as_euler("ZYX")
    return np.degrees(np.unwrap(zyx[:, ::-1], axis=0))


#: Plots draw at most about this many points per line (a 30 s flight has 30001 samples).
MAX_POINTS = 1500


def _grid(rows, cols, title, figsize=None):
    """:func:`.flight.time_grid` at this module's panel size."""
    return time_grid(rows, cols, title=title, figsize=figsize or (4.3 * cols, 2.7 * rows))


def plot_pose(flight):
    """Position and roll-pitch-yaw against the reference (dashed)."""
    fig, axes = _grid(2, 3, f"Pose ({flight.label}; dashed: reference)")
    k = stride(len(flight.t), MAX_POINTS)
    t, p, p_d = flight.t[k], flight.p[k], flight.p_d[k]
    rpy, rpy_d = rpy_degrees(flight.R[k]), rpy_degrees(flight.R_d[k])
    # put the two yaw curves on the same branch (a 360 deg offset is the same attitude)
    rpy_d[:, 2] += 360.0 * np.round((rpy[0, 2] - rpy_d[0, 2]) / 360.0)
    for i, name in enumerate(("roll φ", "pitch θ", "yaw ψ")):
        axes[0, i].plot(t, p[:, i], color=COLORS[i])
        axes[0, i].plot(t, p_d[:, i], "k--", lw=1)
        axes[0, i].set_ylabel(f"{AXES[i]} [m] (NED)")
        axes[1, i].plot(t, rpy[:, i], color=COLORS[i])
        axes[1, i].plot(t, rpy_d[:, i], "k--", lw=1)
        axes[1, i].set_ylabel(f"{name} [deg]")
    return fig


def plot_pose_errors(flight):
    """|e_p| [m], |e_v| [m/s], |e_R|, |e_w| [rad/s] per component, on log axes (the template's errors;
    each plotted point is the largest magnitude of its window of samples, :func:`envelope`)."""
    fig, axes = _grid(2, 2, f"Errors ({flight.label})")
    for ax, name, unit in zip(axes.flat, ("e_p", "e_v", "e_R", "e_w"), ("m", "m/s", "-", "rad/s")):
        t, values = envelope(flight.t, getattr(flight, name), MAX_POINTS)
        for i in range(3):
            ax.semilogy(t, values[:, i] + 1e-18, color=COLORS[i], label=f"{name},{AXES[i]}")
        ax.set_ylabel(f"|{name}| [{unit}]")
        ax.set_ylim(1e-16, max(1.0, values.max() * 3))
        ax.legend(fontsize="small", ncol=3, loc="upper right")
    return fig


def plot_rotors(flight):
    """Applied rotor speeds ``sqrt(u_w)`` [rad/s] and tilts ``alpha`` [deg] (after the one-step delays)."""
    fig, axes = _grid(1, 2, f"Rotor commands ({flight.label})", figsize=(11, 3.2))
    k = stride(len(flight.t), MAX_POINTS)
    for i in range(flight.u_w.shape[1]):
        axes[0, 0].plot(flight.t[k], np.sqrt(flight.u_w[k, i]), color=ROTOR_COLORS[i], label=f"rotor {i + 1}")
        axes[0, 1].plot(flight.t[k], np.degrees(flight.alpha[k, i]), color=ROTOR_COLORS[i], label=f"rotor {i + 1}")
    axes[0, 0].axhline(flight.vehicle.hover_speed, color="0.5", ls=":", lw=1, label="level hover")
    axes[0, 0].set_ylabel("ω_i = sqrt(u_w,i) [rad/s]")
    axes[0, 1].set_ylabel("α_i [deg]")
    for ax in axes[0]:
        ax.legend(fontsize="small", ncol=2)
    return fig


def vehicle_lines(p, R, alpha, u_w, vehicle, *, size=1.0, disc_points=24):
    """Polylines (NED, world) that draw the vehicle at ``p, R`` with tilts ``alpha`` and squared speeds ``u_w``.

    Returns ``{"arms": [(2, 3)], "discs": [(disc_points, 3)], "thrusts": [(2, 3)]}``; ``size`` scales
    the drawing (1: the real arm length). A disc has the radius 0.4 l and lies perpendicular to the
    rotor's axis; the thrust arrow is ``0.8 l u_w,i / u_hover`` long along ``R n_i``.
    """
    l = vehicle.arm_length * size
    axes = rotor_axes(np.asarray(alpha, dtype=float), vehicle)              # body frame, (n, 3)
    theta = np.linspace(0.0, 2 * np.pi, disc_points)
    out = {"arms": [], "discs": [], "thrusts": []}
    for i in range(vehicle.n_rotors):
        centre_b = size * vehicle.positions[i]
        n = axes[i]
        u_dir = vehicle.radial[i]                                           # the tilt axis lies in the disc
        v_dir = np.cross(n, u_dir)
        ring_b = centre_b + 0.4 * l * (np.outer(np.cos(theta), u_dir) + np.outer(np.sin(theta), v_dir))
        centre = p + R @ centre_b
        out["arms"].append(np.stack([p, centre]))
        out["discs"].append(p + ring_b @ R.T)
        length = 0.8 * l * u_w[i] / vehicle.hover_squared_speed
        out["thrusts"].append(np.stack([centre, centre + length * (R @ n)]))
    return out


def _axes_3d(ax, flight):
    k = stride(len(flight.t), MAX_POINTS)
    path, ref = enu(flight.p[k]), enu(flight.p_d[k])
    ax.plot(*ref.T, color="k", ls="--", lw=1, label="reference")
    ax.plot(*path.T, color="tab:blue", lw=1.2, label="flight")
    ax.set_xlabel("east y [m]")
    ax.set_ylabel("north x [m]")
    ax.set_zlabel("up −z [m]")
    everything = np.vstack([path, ref])
    centre, half = everything.mean(axis=0), max(np.ptp(everything, axis=0).max() / 2, 0.5) + 0.3
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
        setter(c - half, c + half)


def _draw_vehicle(ax, p, R, alpha, u_w, vehicle, size, artists=None):
    """Draw (or, given ``artists``, move) the vehicle and its body axes; returns the artists."""
    lines = vehicle_lines(p, R, alpha, u_w, vehicle, size=size)
    segments = [(seg, "0.3", 2.0) for seg in lines["arms"]]
    segments += [(seg, ROTOR_COLORS[i], 1.2) for i, seg in enumerate(lines["discs"])]
    segments += [(seg, "k", 1.0) for seg in lines["thrusts"]]
    frame = 0.8 * vehicle.arm_length * size
    segments += [(np.stack([p, p + frame * R[:, i]]), COLORS[i], 1.6) for i in range(3)]
    if artists is None:
        return [ax.plot(*enu(seg).T, color=c, lw=w)[0] for seg, c, w in segments]
    for artist, (seg, _, _) in zip(artists, segments):
        e = enu(seg)
        artist.set_data(e[:, 0], e[:, 1])
        artist.set_3d_properties(e[:, 2])
    return artists


def plot_path_3d(flight, *, frames=5, size=1.0):
    """The 3-D path against the reference, with the vehicle (tilted rotors, thrust arrows, body axes
    x red, y green, z blue) at ``frames`` instants."""
    fig = plt.figure(figsize=(6.5, 5.5), constrained_layout=True)
    ax = fig.add_subplot(projection="3d")
    _axes_3d(ax, flight)
    for k in np.linspace(0, len(flight.t) - 1, frames).astype(int):
        _draw_vehicle(ax, flight.p[k], flight.R[k], flight.alpha[k], flight.u_w[k], flight.vehicle, size)
        ax.text(*enu(flight.p[k] + [0, 0, -0.35]), f"{flight.t[k]:.0f} s", fontsize=8)
    ax.legend(loc="upper left", fontsize="small")
    ax.set_title(f"Path and vehicle ({flight.label}; east-north-up view of NED)", fontsize=10)
    return fig


def animate(flight, *, frames=120, interval_ms=60, size=1.0, dpi=72):
    """A matplotlib animation of the vehicle, rotors tilted as commanded, along its path.

    Its function returns the artists it moves, so it can be drawn by blitting: in a notebook
    ``HTML(panels.animation.animation_html(animate(flight)))`` gives play/step/scrub controls that need no network.
    """
    if not isinstance(frames, (int, np.integer)) or frames < 2:
        raise ValueError(f"frames must be an integer >= 2, got {frames!r}")
    from matplotlib.animation import FuncAnimation
    fig = plt.figure(figsize=(5.8, 5.0), dpi=dpi, constrained_layout=True)
    ax = fig.add_subplot(projection="3d")
    _axes_3d(ax, flight)
    samples = np.linspace(0, len(flight.t) - 1, frames).astype(int)
    trail, = ax.plot([], [], [], color="tab:olive", lw=2)
    k0 = samples[0]
    artists = _draw_vehicle(ax, flight.p[k0], flight.R[k0], flight.alpha[k0], flight.u_w[k0], flight.vehicle, size)
    # a caption inside the axes (kept on the picture when the frames are drawn by blitting)
    title = ax.text2D(0.0, 1.0, "", transform=ax.transAxes, ha="left", va="top", fontsize=9)

    def draw(frame):
        k = samples[frame]
        _draw_vehicle(ax, flight.p[k], flight.R[k], flight.alpha[k], flight.u_w[k], flight.vehicle, size, artists)
        so_far = enu(np.vstack([flight.p[:k + 1:max(1, k // 300)], flight.p[k]]))
        trail.set_data(so_far[:, 0], so_far[:, 1])
        trail.set_3d_properties(so_far[:, 2])
        roll, pitch, yaw = rpy_degrees(flight.R[k:k + 1])[0]
        title.set_text(f"t = {flight.t[k]:.1f} s  roll {roll:.0f}°, pitch {pitch:.0f}°, yaw {yaw:.0f}°  "
                       f"α = {np.degrees(flight.alpha[k]).round(0).astype(int).tolist()}°")
        return artists + [trail, title]

    animation = FuncAnimation(fig, draw, frames=frames, interval=interval_ms, blit=False)
    plt.close(fig)
    return animation

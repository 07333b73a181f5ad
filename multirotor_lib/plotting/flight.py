"""Figures of a closed-loop flight, one call each (the homework report's plots).

Every function takes a :class:`~multirotor_lib.sim.result.SimulationResult` and returns a
matplotlib Figure (the notebook calls ``plt.show()``).  Positions are NED: the 3-D views
are drawn east-north-up (``[y, x, -z]``) so that the picture keeps its handedness and
"up" is up.

>>> import matplotlib; matplotlib.use("Agg")
>>> from multirotor_lib.physics import planning
>>> from multirotor_lib.sim import simulation
>>> from multirotor_lib.controllers.geometric import GeometricController
>>> result = simulation.simulate(GeometricController.course_template(), planning.course_trajectory(), t_final=2.0)
>>> fig = plot_tracking_errors(result)
>>> len(fig.axes)
2
"""
import matplotlib.pyplot as plt
import numpy as np

AXES = ("x", "y", "z")
COLORS = ("tab:red", "tab:green", "tab:blue")
ROTATIONS = ("roll φ", "pitch θ", "yaw ψ")


def stride(n, max_points):
    """Indices of every k-th of ``n`` samples, k the smallest that leaves at most about ``max_points``,
    and the last sample kept, so that a thinned line ends where the flight does.

    >>> stride(10, 4)
    array([0, 3, 6, 9])
    >>> stride(11, 4)
    array([ 0,  3,  6,  9, 10])
    """
    index = np.arange(0, n, max(1, int(np.ceil(n / max_points))))
    return index if n == 0 or index[-1] == n - 1 else np.append(index, n - 1)


def envelope(t, values, max_points):
    """``|values|`` (N, k) thinned to about ``max_points`` windows, each window's LARGEST magnitude
    (at the window's first time; the last, shorter window kept): on a log axis no peak is thinned away.

    >>> t = np.arange(7.0)
    >>> envelope(t, np.array([[1.0], [-5.0], [2.0], [0.0], [3.0], [1.0], [-9.0]]), 3)
    (array([0., 3., 6.]), array([[5.],
           [3.],
           [9.]]))
    """
    values = np.abs(np.asarray(values))
    n = len(t)
    step = max(1, int(np.ceil(n / max_points)))
    if step == 1:
        return np.asarray(t), values
    usable = (n // step) * step
    windows = values[:usable].reshape(n // step, step, -1).max(axis=1)
    t_out = np.asarray(t)[:usable:step]
    if usable < n:
        windows = np.vstack([windows, values[usable:].max(axis=0)])
        t_out = np.append(t_out, t[usable])
    return t_out, windows


def time_grid(rows, cols, *, title, figsize=None, sharex=True):
    """A ``rows`` x ``cols`` grid of time plots sharing t [s]: titled, gridded, t labelled on the
    bottom row; ``(fig, axes)`` with ``axes`` always 2-D."""
    fig, axes = plt.subplots(rows, cols, figsize=figsize or (4.2 * cols, 2.6 * rows), sharex=sharex,
                             squeeze=False, constrained_layout=True)
    fig.suptitle(title)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    return fig, axes


def _three(ax, t, values, *, label, unit, names=AXES, reference=None):
    for i in range(3):
        ax.plot(t, values[:, i], color=COLORS[i], label=f"{label}_{names[i]}")
        if reference is not None:
            ax.plot(t, reference[:, i], color=COLORS[i], linestyle="--", linewidth=1)
    ax.set_ylabel(f"{label} [{unit}]")
    ax.legend(loc="best", fontsize="small")


def _desired_rpy(result):
    """RPY of the controller's desired attitude R_d when it logs one, else roll = pitch = 0 and psi_d."""
    if "R_d" in result.log and len(result.t):
        from scipy.spatial.transform import Rotation
        return np.unwrap(Rotation.from_matrix(result.R_d).as_euler("ZYX")[:, ::-1], axis=0)
    return np.column_stack([np.zeros_like(result.psi_d), np.zeros_like(result.psi_d), result.psi_d])


def plot_position_and_attitude(result):
    """Position ``p`` and roll-pitch-yaw ``eta`` against their references (dashed)."""
    fig, axes = time_grid(2, 3, title="Position and attitude (dashed: reference)")
    t, eta, eta_d = result.t, np.degrees(result.eta), np.degrees(_desired_rpy(result))
    for i in range(3):
        axes[0, i].plot(t, result.p[:, i], color=COLORS[i])
        axes[0, i].plot(t, result.p_d[:, i], color="k", linestyle="--", linewidth=1)
        axes[0, i].set_ylabel(f"{AXES[i]} [m]")
        axes[1, i].plot(t, eta[:, i], color=COLORS[i])
        axes[1, i].plot(t, eta_d[:, i], color="k", linestyle="--", linewidth=1)
        axes[1, i].set_ylabel(f"{ROTATIONS[i]} [deg]")
    axes[0, 2].invert_yaxis()          # NED: up is negative z
    return fig


def plot_tracking_errors(result):
    """Position error ``e_p = p - p_d`` and velocity error ``e_v = v - v_d``."""
    fig, axes = time_grid(2, 1, title="Position and velocity errors", figsize=(8, 5))
    _three(axes[0, 0], result.t, result.e_p, label="e_p", unit="m")
    _three(axes[1, 0], result.t, result.e_v, label="e_v", unit="m/s")
    return fig


def plot_attitude_errors(result):
    """Attitude error ``e_R`` and angular-velocity error ``e_w`` (body frame)."""
    fig, axes = time_grid(2, 1, title="Attitude and angular-velocity errors", figsize=(8, 5))
    _three(axes[0, 0], result.t, result.e_R, label="e_R", unit="-")
    _three(axes[1, 0], result.t, result.e_w, label="e_ω", unit="rad/s")
    return fig


def plot_inputs(result):
    """Thrust ``u_T`` and body torques ``tau`` (controller output; dotted: applied, if different)."""
    fig, axes = time_grid(2, 1, title="Thrust and torques", figsize=(8, 5))
    axes[0, 0].plot(result.t, result.u_T, color="k", label="u_T")
    if not np.allclose(result.u_applied, result.u_cmd):
        axes[0, 0].plot(result.t, result.u_T_applied, color="tab:orange", linestyle=":", label="applied")
    axes[0, 0].axhline(result.mass * result.gravity, color="gray", linewidth=0.8, linestyle="--",
                       label="m g (plant)")
    axes[0, 0].set_ylabel("u_T [N]")
    axes[0, 0].legend(loc="best", fontsize="small")
    _three(axes[1, 0], result.t, result.tau, label="τ", unit="N m")
    return fig


def plot_velocities(result):
    """Linear velocity ``v`` (world) and angular velocity ``w`` (body)."""
    fig, axes = time_grid(2, 1, title="Linear and angular velocities", figsize=(8, 5))
    _three(axes[0, 0], result.t, result.v, label="v", unit="m/s", reference=result.v_d)
    _three(axes[1, 0], result.t, result.w, label="ω", unit="rad/s")
    return fig


def plot_accelerations(result):
    """Linear acceleration (world, dashed: reference) and angular acceleration (body), from the plant model."""
    fig, axes = time_grid(2, 1, title="Linear and angular accelerations", figsize=(8, 5))
    _three(axes[0, 0], result.t, result.a, label="a", unit="m/s²", reference=result.a_d)
    _three(axes[1, 0], result.t, result.w_dot, label="ω̇", unit="rad/s²")
    return fig


def plot_attitude_error_function(result):
    """``Psi = 1/2 tr(I - R_d^T R)`` (0 aligned, 2 for any half turn: upside down, or a 180° yaw error) on a log scale."""
    fig, axes = time_grid(1, 1, title="Attitude error function Ψ = ½ tr(I − R_dᵀ R)", figsize=(8, 3))
    ax = axes[0, 0]
    ax.semilogy(result.t, np.maximum(result.Psi, 1e-18), color="k")
    ax.axhline(2.0, color="tab:red", linestyle="--", linewidth=0.8, label="Ψ = 2 (any 180° rotation)")
    ax.set_ylabel("Ψ [-]")
    ax.legend(loc="best", fontsize="small")
    return fig


def plot_lee_case(result, *, title="Lee et al. (2010), case I"):
    """The quantities of Lee et al.'s (2010) figures: Psi, position error, Omega with Omega_d, rotor thrusts
    (the paper's arm and drag ratio, :func:`~multirotor_lib.physics.lee2010.rotor_thrusts`).

    Returns the figure (2 x 2 axes).
    """
    from multirotor_lib.physics.lee2010 import rotor_thrusts

    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True, constrained_layout=True)
    fig.suptitle(title)
    t = result.t
    ax = axes[0, 0]
    ax.semilogy(t, np.maximum(result.Psi, 1e-16), color="k")
    ax.set(ylabel="Ψ [-]", title="attitude error function Ψ = ½ tr(I − R_dᵀ R)")
    ax = axes[0, 1]
    for i, name in enumerate("xyz"):
        ax.plot(t, result.e_p[:, i], label=f"e_x,{name}")
    ax.plot(t, np.linalg.norm(result.e_p, axis=1), "k--", lw=1, label="‖e_x‖")
    ax.set(ylabel="[m]", title="position error x − x_d")
    ax.legend(fontsize="small", ncol=2)
    ax = axes[1, 0]
    w_d_body = np.einsum("nji,njk,nk->ni", result.R, result.R_d, result.w_d)   # R^T R_d Omega_d
    for i, colour in enumerate(("tab:blue", "tab:orange", "tab:green")):
        ax.plot(t, result.w[:, i], color=colour, label=f"Ω_{i + 1}")
        ax.plot(t, w_d_body[:, i], color=colour, ls=":", lw=1)
    ax.set(xlabel="t [s]", ylabel="[rad/s]", title="angular velocity Ω (dotted: Rᵀ R_d Ω_d)")
    ax.legend(fontsize="small", ncol=3)
    ax = axes[1, 1]
    for i, f in enumerate(rotor_thrusts(result).T):
        ax.plot(t, f, label=f"f_{i + 1}")
    ax.set(xlabel="t [s]", ylabel="[N]", title="rotor thrusts (paper's arm and c_τf)")
    ax.legend(fontsize="small", ncol=2)
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    return fig


def _enu(points):
    """NED -> display east-north-up: ``[y, x, -z]``."""
    points = np.asarray(points)
    return np.stack([points[..., 1], points[..., 0], -points[..., 2]], axis=-1)


def _path_axes(ax, result):
    path, ref = _enu(result.p), _enu(result.p_d)
    ax.plot(*ref.T, color="k", linestyle="--", linewidth=1, label="reference")
    ax.plot(*path.T, color="tab:blue", label="flight")
    ax.set_xlabel("east y [m]")
    ax.set_ylabel("north x [m]")
    ax.set_zlabel("up −z [m]")
    everything = np.vstack([path, ref])
    centre, half = everything.mean(axis=0), max(np.ptp(everything, axis=0).max() / 2, 0.5)
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
        setter(c - half, c + half)


def _draw_body_frame(ax, p, R, length):
    origin = _enu(p)
    lines = []
    for i in range(3):
        tip = _enu(p + length * R[:, i])
        lines += ax.plot(*np.stack([origin, tip]).T, color=COLORS[i], linewidth=2)
    return lines


def plot_path_3d(result, *, frames=6, frame_length=None):
    """3-D path against the reference, with the body frame (x red, y green, z blue) at ``frames`` instants."""
    fig = plt.figure(figsize=(6, 5), constrained_layout=True)
    ax = fig.add_subplot(projection="3d")
    _path_axes(ax, result)
    length = frame_length or 0.1 * max(np.ptp(result.p, axis=0).max(), 1.0)
    for k in np.linspace(0, len(result.t) - 1, frames).astype(int):
        _draw_body_frame(ax, result.p[k], result.R[k], length)
    ax.legend(loc="upper left", fontsize="small")
    ax.set_title("Path (east-north-up view of NED)")
    return fig


def animate(result, *, frames=120, frame_length=None, interval_ms=50):
    """A matplotlib animation of the body frame moving along the path (``frames`` evenly spaced samples).

    In a notebook: ``HTML(animate(result).to_jshtml())`` gives play/step/scrub controls.
    """
    if not isinstance(frames, (int, np.integer)) or frames < 2:
        raise ValueError(f"frames must be an integer >= 2, got {frames!r}")
    from matplotlib.animation import FuncAnimation
    fig = plt.figure(figsize=(5.5, 4.5), constrained_layout=True)
    ax = fig.add_subplot(projection="3d")
    _path_axes(ax, result)
    length = frame_length or 0.1 * max(np.ptp(result.p, axis=0).max(), 1.0)
    samples = np.linspace(0, len(result.t) - 1, frames).astype(int)
    trail, = ax.plot([], [], [], color="tab:orange", linewidth=2)
    body = _draw_body_frame(ax, result.p[0], result.R[0], length)
    title = ax.set_title("")

    def draw(frame):
        k = samples[frame]
        origin = _enu(result.p[k])
        for i, line in enumerate(body):
            tip = _enu(result.p[k] + length * result.R[k][:, i])
            segment = np.stack([origin, tip])
            line.set_data(segment[:, 0], segment[:, 1])
            line.set_3d_properties(segment[:, 2])
        so_far = _enu(result.p[:k + 1])
        trail.set_data(so_far[:, 0], so_far[:, 1])
        trail.set_3d_properties(so_far[:, 2])
        title.set_text(f"t = {result.t[k]:.2f} s")
        return body + [trail, title]

    animation = FuncAnimation(fig, draw, frames=frames, interval=interval_ms, blit=False)
    plt.close(fig)            # shown through to_jshtml(), not as a static figure
    return animation


def report_figures(result):
    """All report figures of a flight, in the homework's order (dict name -> Figure)."""
    figures = {
        "position_and_attitude": plot_position_and_attitude(result),
        "tracking_errors": plot_tracking_errors(result),
        "attitude_errors": plot_attitude_errors(result),
        "inputs": plot_inputs(result),
        "velocities": plot_velocities(result),
        "accelerations": plot_accelerations(result),
        "path_3d": plot_path_3d(result),
    }
    if "Psi" in result.log:
        figures["attitude_error_function"] = plot_attitude_error_function(result)
    return figures

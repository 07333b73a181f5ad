"""Figures of a closed-loop flight, one call each (the homework report's plots).

Every function takes a :class:`~multirotor_lib.simulation.SimulationResult` and returns a
matplotlib Figure (the notebook calls ``plt.show()``).  Positions are NED: the 3-D views
are drawn east-north-up (``[y, x, -z]``) so that the picture keeps its handedness and
"up" is up.

>>> import matplotlib; matplotlib.use("Agg")
>>> from multirotor_lib import planning, simulation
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


def plot_surface_distance(flights, *, surface_z, labels, surface="ceiling", critical=None, title=None):
    """Distance of each flight to a ceiling or the ground at ``z = surface_z`` [m, NED] against time.

    One line per flight with its set point dashed in the same colour; a cross where a flight ended
    early (a rotor reached the surface, the simulator stopped); ``critical`` [m], e.g. the ceiling's
    critical distance, dotted. ``flights`` may hold None (a run that left nothing to draw).
    Distances grow away from the surface: ``z - surface_z`` below a ceiling, ``surface_z - z`` above
    the ground. Returns the figure.

    >>> import matplotlib; matplotlib.use("Agg")
    >>> from multirotor_lib import planning, simulation
    >>> from multirotor_lib.controllers.geometric import GeometricController
    >>> flight = simulation.simulate(GeometricController.course_template(), planning.course_trajectory(), t_final=1.0)
    >>> fig = plot_surface_distance([flight], surface_z=-6.0, labels=["course"], critical=0.2)
    >>> len(fig.axes[0].lines)
    4
    """
    if surface not in ("ceiling", "ground"):
        raise ValueError(f"surface must be 'ceiling' or 'ground', got {surface!r}")
    if len(labels) != len(flights):
        raise ValueError(f"one label per flight: {len(flights)} flights, {len(labels)} labels")
    sign = 1.0 if surface == "ceiling" else -1.0
    fig, ax = plt.subplots(figsize=(7.5, 3.8), constrained_layout=True)
    for k, (flight, label) in enumerate(zip(flights, labels)):
        if flight is None or len(flight.t) == 0:
            continue
        color = f"C{k}"
        ax.plot(flight.t, sign * (flight.p[:, 2] - surface_z), color=color, label=label)
        ax.plot(flight.t, sign * (flight.p_d[:, 2] - surface_z), color=color, ls="--", lw=1)
        if not flight.completed:
            ax.plot(flight.t[-1], sign * (flight.p[-1, 2] - surface_z), "x", color=color, markersize=11, mew=2,
                    label=f"stopped at t = {flight.t[-1]:.2f} s")
    if critical is not None:
        ax.axhline(critical, color="tab:red", ls=":", label=f"critical distance {critical:.3f} m")
    ax.axhline(0.0, color="k", lw=1.5)
    ax.set(xlabel="t [s]", ylabel=f"distance to the {surface} [m]", title=title or f"Distance to the {surface}"
           + " (dashed: set points)")
    ax.set_ylim(bottom=min(0.0, ax.get_ylim()[0]))
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", loc="best")
    return fig


# ---------------------------------------------------------------------------------------------
# Exercise 3: ground and ceiling effect (notebook 03's figures)
# ---------------------------------------------------------------------------------------------

def plot_thrust_gain(x, ratios, *, title, xlabel="z / ρ", ylabel="thrust gain [%]", dashed=(), marks=None):
    """Thrust gains ``100 (ratio - 1)`` [%] on a log scale against ``x`` (a distance, e.g. in rotor radii).

    ``ratios``: label -> (N,) thrust ratios ``T/T_free`` (one line each, in order); labels in ``dashed``
    are drawn dashed; ``marks``: label -> x of a grey dashed vertical line. Returns the figure.

    >>> import matplotlib; matplotlib.use("Agg")
    >>> from multirotor_lib import aero
    >>> z = np.linspace(1.0, 8.0, 50)
    >>> fig = plot_thrust_gain(z, {"one rotor": aero.ground_effect_ratio(z, 1.0)}, title="ground",
    ...                        marks={"z = 2ρ": 2.0})
    >>> [line.get_label() for line in fig.axes[0].lines]
    ['one rotor', 'z = 2ρ']
    """
    fig, ax = plt.subplots(figsize=(6.5, 3.5))
    for label, ratio in ratios.items():
        ax.plot(x, 100 * (np.asarray(ratio) - 1), *(("--",) if label in dashed else ()), label=label)
    for label, at in (marks or {}).items():
        ax.axvline(at, color="grey", ls="--", label=label)
    ax.set(xlabel=xlabel, ylabel=ylabel, yscale="log", title=title)
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    return fig


def plot_tilt_moment(phi, moments, *, title="Moment of the surface on a tilted octocopter"):
    """Aerodynamic roll moment ``tau_x`` [N m] against the roll ``phi`` [rad] (drawn in degrees), one line
    per surface (``moments``: label -> (N,) moments, e.g. from :func:`~multirotor_lib.aero.tilt_moment`)."""
    fig, ax = plt.subplots(figsize=(6.5, 3.5))
    for label, tau_x in moments.items():
        ax.plot(np.degrees(phi), tau_x, label=label)
    ax.axhline(0, color="k", lw=0.5)
    ax.set(xlabel="roll φ [deg] (right wing down > 0)", ylabel="aerodynamic τ_x [N m]", title=title)
    ax.legend()
    ax.grid(True, alpha=0.3)
    return fig


def plot_ground_descent(result, *, predicted_height, weight, height_limits=None, thrust_limits=None):
    """A descent toward the ground (``z = 0``): left, height ``-z`` [m] and its set point (dashed) with the
    static prediction ``predicted_height`` [m] (dotted); right, the commanded thrust and the thrust the
    rotors deliver (dashed) against the ``weight`` ``m g`` [N] (dotted). ``*_limits``: y ranges (None: auto)."""
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 3.5))
    ax1.plot(result.t, -result.p[:, 2], label="height")
    ax1.plot(result.t, -result.p_d[:, 2], "--", label="set point")
    ax1.axhline(predicted_height, color="grey", ls=":", label="static prediction")
    ax1.set(xlabel="t [s]", ylabel="height above ground [m]", title="Descent")
    ax1.legend()
    ax2.plot(result.t, result.u_T, label="commanded u_T")
    ax2.plot(result.t, result.u_T_applied, "--", label="delivered by the rotors")
    ax2.axhline(weight, color="grey", ls=":", label="weight m g")
    ax2.set(xlabel="t [s]", ylabel="thrust [N]", title="Thrust")
    ax2.legend()
    if height_limits is not None:
        ax1.set_ylim(height_limits)
    if thrust_limits is not None:
        ax2.set_ylim(thrust_limits)
    return fig


def plot_ceiling_stiffness(h, stiffness, *, k_p_z, h_crit):
    """The ceiling's negative stiffness ``stiffness`` [N/m] against the distance ``h`` [m] below it, with
    the altitude gain ``k_p_z`` [N/m] (dashed) and the critical distance ``h_crit`` [m] (dotted) where
    they are equal."""
    fig, ax = plt.subplots(figsize=(6.5, 3.5))
    ax.plot(h, stiffness, label="k_ceiling(h)")
    ax.axhline(k_p_z, color="k", ls="--", label=f"k_p,z = {k_p_z:.1f} N/m")
    ax.axvline(h_crit, color="tab:red", ls=":", label=f"h_crit = {h_crit:.3f} m")
    ax.set(xlabel="distance below the ceiling h [m]", ylabel="stiffness [N/m]", yscale="log",
           title="The ceiling's negative spring against the altitude gain")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    return fig


def plot_ledge_hover(result):
    """A hover over a ledge: left, the pitch and the attitude error ``e_R,y`` [deg]; right, the drift
    ``x`` [mm] toward the open side."""
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 3.5))
    ax1.plot(result.t, np.degrees(result.eta[:, 1]), label="pitch θ")
    ax1.plot(result.t, np.degrees(result.e_R[:, 1]), "--", label="attitude error e_R,y")
    ax1.set(xlabel="t [s]", ylabel="[deg]", title="Attitude over the ledge")
    ax1.legend()
    ax2.plot(result.t, 1000 * result.p[:, 0])
    ax2.set(xlabel="t [s]", ylabel="x [mm] (> 0: toward the open side)", title="Drift")
    return fig


def plot_surface_force(t, added, estimate, *, estimate_label, surface="ground"):
    """The vertical force the ``surface`` adds, ``added`` (N, 6) ``[f_world, tau_body]`` at times ``t`` [s]
    (:func:`~multirotor_lib.aero.aerodynamic_wrench`), against an ``estimate``
    (:class:`~multirotor_lib.estimation.WrenchEstimate`, dashed, labelled ``estimate_label``)."""
    fig, ax = plt.subplots(figsize=(6.5, 3.5))
    ax.plot(t, added[:, 2], label=f"force added by the {surface} (truth)")
    ax.plot(estimate.t, estimate.force[:, 2], "--", label=estimate_label)
    ax.set(xlabel="t [s]", ylabel="f_z [N] (NED, < 0 is up)", title=f"The {surface} effect as an external force")
    ax.legend()
    return fig

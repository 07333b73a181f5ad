"""Exercise 3's figures: thrust gains near a surface, the tilt moment, descents and hovers near the
ground, a ceiling or a ledge. Each draws what it is given (the numbers come from
:mod:`multirotor_lib.physics.aero` and the flights) and returns a matplotlib Figure.
"""
import matplotlib.pyplot as plt
import numpy as np


def plot_surface_distance(flights, *, surface_z, labels, surface="ceiling", critical=None, title=None):
    """Distance of each flight to a ceiling or the ground at ``z = surface_z`` [m, NED] against time.

    One line per flight with its set point dashed in the same colour; a cross where a flight ended
    early (a rotor reached the surface, the simulator stopped); ``critical`` [m], e.g. the ceiling's
    critical distance, dotted. ``flights`` may hold None (a run that left nothing to draw).
    Distances grow away from the surface: ``z - surface_z`` below a ceiling, ``surface_z - z`` above
    the ground. Returns the figure.

    >>> import matplotlib; matplotlib.use("Agg")
    >>> from multirotor_lib.physics import planning
    >>> from multirotor_lib.sim import simulation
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
    >>> from multirotor_lib.physics import aero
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
    per surface (``moments``: label -> (N,) moments, e.g. from :func:`~multirotor_lib.physics.aero.tilt_moment`)."""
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
    (:func:`~multirotor_lib.physics.aero.aerodynamic_wrench`), against an ``estimate``
    (:class:`~multirotor_lib.physics.estimation.WrenchEstimate`, dashed, labelled ``estimate_label``)."""
    fig, ax = plt.subplots(figsize=(6.5, 3.5))
    ax.plot(t, added[:, 2], label=f"force added by the {surface} (truth)")
    ax.plot(estimate.t, estimate.force[:, 2], "--", label=estimate_label)
    ax.set(xlabel="t [s]", ylabel="f_z [N] (NED, < 0 is up)", title=f"The {surface} effect as an external force")
    ax.legend()
    return fig

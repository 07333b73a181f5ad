"""The 2024/25 exercise 5 explorer: the tilting quadrotor's template flight, live.

:func:`tilted_flight` flies the template's pose plan (position (0, 0, -1) -> (1, 1, -4) m, attitude
I -> the final roll, pitch, yaw asked, 20 s on the 7th-order law, then a 10 s hold) with the Voliro
controller in the compiled loop, on the consistent plant, with the gains and the tilt limit given.
:class:`TiltingPanel` redraws it when a slider is released: position, attitude, tilts (with the
limit) and rotor speeds. When the requested attitude needs more tilt than the limit allows, the
allocation reports it and the flight STOPS there (nothing is clipped): the status line says when,
which rotor, and what tilt it needed.

>>> flight, status = tilted_flight(alpha_max=60.0)
>>> flight.completed, status.split(":")[0]
(False, 'infeasible at t = 10.159 s')
"""
import numbers
import warnings

import numpy as np
from matplotlib import ticker

from multirotor_lib.physics import attitude_planning, voliro
from multirotor_lib.controllers import voliro_kernel
from multirotor_lib.experiments import tilting_flight
from multirotor_lib.physics.rotations import Rx, Ry, Rz, attitude_error_angle
from multirotor_lib.plotting.flight import envelope, stride
from multirotor_lib.plotting.tilting_plots import ROTOR_COLORS, rpy_degrees
from multirotor_lib.panels.flight_panel import AXIS_COLORS, FlightPanel, log_axis
from multirotor_lib.panels.widgets import slider

#: Slider defaults: the template's final attitude [deg], no tilt limit below 90 deg, the library's gains.
DEFAULTS = {"roll_f": 45.0, "pitch_f": 45.0, "yaw_f": 180.0, "alpha_max": 90.0,
            "K_p": 16.0, "K_v": 8.0, "K_R": 100.0, "K_w": 20.0}


def final_attitude(roll_f, pitch_f, yaw_f):
    """``R_f = Rz(yaw) Ry(pitch) Rx(roll)`` from angles in DEGREES."""
    return Rz(np.radians(yaw_f)) @ Ry(np.radians(pitch_f)) @ Rx(np.radians(roll_f))


def _tilt_limit_degrees(alpha_max):
    """The panel's ``alpha_max`` [deg] (90: no limit) as the controller's [rad] or None; above 90 is warned."""
    if isinstance(alpha_max, (bool, np.bool_)) or not isinstance(alpha_max, numbers.Real):
        raise TypeError(f"alpha_max must be a tilt limit in degrees, in (0, 90] (90: no limit), got {alpha_max!r}")
    if not (np.isfinite(alpha_max) and alpha_max > 0.0):
        raise ValueError(f"alpha_max must be a tilt limit in degrees, in (0, 90] (90: no limit), got {alpha_max!r}")
    if alpha_max > 90.0:
        warnings.warn(f"alpha_max = {alpha_max:g} deg is above 90 deg: tilted_flight reads 90 deg and above as "
                      f"no tilt limit", UserWarning, stacklevel=3)
    return None if alpha_max >= 90.0 else float(np.radians(alpha_max))


def tilted_flight(**settings):
    """Fly the template's plan to the final attitude of ``settings`` (names of :data:`DEFAULTS`,
    angles in degrees, gains diagonal and equal on the three axes, ``alpha_max`` in (0, 90] deg,
    90 meaning no limit); returns ``(flight, status text)``.

    A flight stopped by the tilt limit is not an error here: the flight up to then is returned and
    the status says when and which rotor needed how much.
    """
    unknown = set(settings) - set(DEFAULTS)
    if unknown:
        raise TypeError(f"unknown settings {sorted(unknown)}; expected some of {list(DEFAULTS)}")
    s = {**DEFAULTS, **settings}
    plan = attitude_planning.tilted_hover_trajectory(R_end=final_attitude(s["roll_f"], s["pitch_f"], s["yaw_f"]))
    gains = voliro.VoliroGains(K_p=s["K_p"], K_v=s["K_v"], K_R=s["K_R"], K_w=s["K_w"])
    alpha_max = _tilt_limit_degrees(s["alpha_max"])
    flight = tilting_flight.fly_tilting(plan, gains=gains, alpha_max=alpha_max)
    if not flight.completed:
        return flight, flight.reason
    angle = np.degrees(attitude_error_angle(flight.R[-1], flight.R_d[-1]))
    tilts = ", ".join(f"{a:+.1f}" for a in np.degrees(flight.alpha[-1]))
    return flight, (f"completed: at {flight.t[-1]:.0f} s |e_p| = {np.abs(flight.e_p[-1]).max():.1e} m, attitude error "
                    f"{angle:.1e} deg; final tilts [{tilts}] deg, largest |alpha| in flight "
                    f"{np.degrees(np.abs(flight.alpha).max()):.1f} deg")


#: Ranges of the error axes (log): |e_p| [m] and |e_R| [-]. The feedback linearisation leaves errors
#: of 1e-4 m and 1e-7 in motion (the template's one-step delays) and round-off in the hold: on a linear
#: axis no gain move shows; on these, each gain moves its error curve.
ERROR_RANGES = {"e_p": (1e-10, 1.0), "e_R": (1e-10, 1.0)}


#: The attitude axis [deg]: angles in (-180, 180] and a little room.
ATTITUDE_RANGE = (-195.0, 195.0)


def _finite_range(*arrays):
    """(smallest, largest) finite value of ``arrays``; (0, 1) when none is finite."""
    values = np.concatenate([np.ravel(a) for a in arrays])
    values = values[np.isfinite(values)]
    return (float(values.min()), float(values.max())) if values.size else (0.0, 1.0)


class TiltingPanel(FlightPanel):
    """Sliders for the final attitude, the tilt limit and the gains; a status line and a 3 x 2 figure
    (position, attitude; tilts, rotor speeds; |e_p| and |e_R| on log axes, where the gains show).

    ``panel.update(**settings)`` (names of :data:`DEFAULTS`) moves the sliders, re-flies and redraws;
    it returns the flight (a :class:`~multirotor_lib.experiments.tilting_flight.TiltingFlight`).
    """

    setting_kind = "tilting settings"

    def __init__(self, *, figsize=(10.5, 7.0), dpi=80, max_points=1500):
        d = DEFAULTS
        super().__init__({
            "roll_f": slider(d["roll_f"], -80, 80, 1, "final roll φ_f", "deg"),
            "pitch_f": slider(d["pitch_f"], -80, 80, 1, "final pitch θ_f", "deg"),
            "yaw_f": slider(d["yaw_f"], -180, 180, 5, "final yaw ψ_f", "deg"),
            "alpha_max": slider(d["alpha_max"], 10, 90, 1, "tilt limit α_max (90: none)", "deg"),
            "K_p": slider(d["K_p"], 1, 100, 1, "K_p", "1/s²"),
            "K_v": slider(d["K_v"], 0.5, 40, 0.5, "K_v", "1/s"),
            "K_R": slider(d["K_R"], 1, 400, 1, "K_R", "1/s²"),
            "K_w": slider(d["K_w"], 0.5, 60, 0.5, "K_ω", "1/s"),
        }, max_points=max_points, figsize=figsize, dpi=dpi,
            columns=(("roll_f", "pitch_f", "yaw_f", "alpha_max"), ("K_p", "K_v", "K_R", "K_w")))

    def _build_figure(self):
        live, axes, colors = self.live, self._time_axes(3), AXIS_COLORS
        for i, name in enumerate(("x / roll", "y / pitch", "z / yaw")):
            self.lines["p_d", i] = live.plot(axes[0, 0], [], [], color=colors[i], lw=5, alpha=0.25)
            self.lines["p", i] = live.plot(axes[0, 0], [], [], color=colors[i], lw=1.2, label=name)
            self.lines["rpy_d", i] = live.plot(axes[0, 1], [], [], color=colors[i], lw=5, alpha=0.25)
            self.lines["rpy", i] = live.plot(axes[0, 1], [], [], color=colors[i], lw=1.2)
            self.lines["e_p", i] = live.plot(axes[2, 0], [], [], color=colors[i], lw=1.0)
            self.lines["e_R", i] = live.plot(axes[2, 1], [], [], color=colors[i], lw=1.0)
        for i in range(4):
            self.lines["alpha", i] = live.plot(axes[1, 0], [], [], color=ROTOR_COLORS[i], label=f"rotor {i + 1}")
            self.lines["w", i] = live.plot(axes[1, 1], [], [], color=ROTOR_COLORS[i])
        self.lines["limit+"] = live.plot(axes[1, 0], [], [], color="k", ls="--", lw=1)
        self.lines["limit-"] = live.plot(axes[1, 0], [], [], color="k", ls="--", lw=1)
        self.lines["stop"] = [live.plot(ax, [], [], color="k", lw=2, ls=":") for ax in axes.flat]
        axes[0, 0].set(ylabel="p [m] (pale: p_d)")
        axes[0, 1].set(ylabel="roll, pitch, yaw [deg]")
        axes[1, 0].set(ylabel="α_i [deg] (dashed: ±α_max)")
        axes[1, 1].set(ylabel="ω_i [rad/s]")
        axes[2, 0].set(ylabel="|e_p,i| [m]", xlabel="t [s]")
        axes[2, 1].set(ylabel="|e_R,i| [-]", xlabel="t [s]")
        axes[1, 0].set_ylim(-95, 95)
        # fixed: every attitude the sliders reach (roll, pitch within ±80°, yaw within ±180°) fits, so
        # a drag of φ_f, θ_f or ψ_f redraws only the lines, never the whole figure
        axes[0, 1].set_ylim(*ATTITUDE_RANGE)
        axes[0, 1].yaxis.set_major_locator(ticker.MultipleLocator(90.0))
        log_axis(axes[2, 0], *ERROR_RANGES["e_p"], every=2)
        log_axis(axes[2, 1], *ERROR_RANGES["e_R"], every=2)
        for ax in axes.flat:
            ax.grid(alpha=0.3)
        live.figure.legend(loc="outside upper center", ncol=7, frameon=False)

    def fly(self, settings):
        """:func:`tilted_flight` with ``settings`` (names of :data:`DEFAULTS`): ``(flight, status)``."""
        return tilted_flight(**settings)

    def _draw(self, flight, settings):
        t, k = flight.t, stride(len(flight.t), self.max_points)
        rpy, rpy_d = rpy_degrees(flight.R[k]), rpy_degrees(flight.R_d[k])
        speeds, tilts = np.sqrt(flight.u_w[k]), np.degrees(flight.alpha[k])
        rpy_d[:, 2] += 360.0 * np.round((rpy[0, 2] - rpy_d[0, 2]) / 360.0)
        for i in range(3):
            self.lines["p", i].set_data(t[k], flight.p[k, i])
            self.lines["p_d", i].set_data(t[k], flight.p_d[k, i])
            self.lines["rpy", i].set_data(t[k], rpy[:, i])
            self.lines["rpy_d", i].set_data(t[k], rpy_d[:, i])
        # errors: each window's largest |value|, so no peak is thinned away on the log axes
        t_env, e_p = envelope(t, flight.e_p, self.max_points)
        _, e_R = envelope(t, flight.e_R, self.max_points)
        for i in range(3):
            self.lines["e_p", i].set_data(t_env, e_p[:, i] + 1e-18)
            self.lines["e_R", i].set_data(t_env, e_R[:, i] + 1e-18)
        for i in range(4):
            self.lines["alpha", i].set_data(t[k], tilts[:, i])
            self.lines["w", i].set_data(t[k], speeds[:, i])
        limit = settings["alpha_max"]
        self.lines["limit+"].set_data([0.0, 30.0], [limit, limit])
        self.lines["limit-"].set_data([0.0, 30.0], [-limit, -limit])
        for line in self.lines["stop"]:
            line.set_data([], [])
        self.live.fit_limits(self.axes[0, 0], "x", 0.0, 30.0, exact=True)
        self.live.fit_limits(self.axes[0, 0], "y", *_finite_range(flight.p[k], flight.p_d[k]), min_span=1.0)
        # the speeds' axis: a wide margin, so most moves keep it (a new axis costs a full redraw)
        self.live.fit_limits(self.axes[1, 1], "y", *_finite_range(speeds), margin=0.25, min_span=1.0)
        low, high = ATTITUDE_RANGE
        rpy_low, rpy_high = _finite_range(rpy, rpy_d)
        self.live.fit_limits(self.axes[0, 1], "y", min(low, rpy_low), max(high, rpy_high), exact=True)
        for line, ax in zip(self.lines["stop"], self.axes.flat):
            if not flight.completed:
                line.set_data([t[-1], t[-1]], ax.get_ylim())
        self.live.show()

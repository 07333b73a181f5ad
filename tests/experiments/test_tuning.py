"""The tuning flights (multirotor_lib.experiments.tuning) and their panels (multirotor_lib.panels.tuning_panel): same flight as the library, honest thinning."""
import io

import numpy as np
import PIL.Image
import pytest

from multirotor_lib.controllers import lecture
from multirotor_lib.physics import planning
from multirotor_lib.sim import simulation
from multirotor_lib.experiments import tuning
from multirotor_lib.panels import tuning_panel
from multirotor_lib.controllers.geometric import GeometricController


def test_default_settings_fly_the_course_template():
    flight, status = tuning.template_flight()
    reference = simulation.simulate(GeometricController.course_template(), planning.course_trajectory(), t_final=30.0)
    assert status.startswith("completed")
    assert np.array_equal(flight.e_p, reference.e_p)


def test_a_diverging_flight_is_reported_not_raised(monkeypatch):
    # Within the sliders' ranges the template flight converges (its feedforward carries it even at
    # K_R = 1), so the divergence path is driven by a simulator that reports one.
    partial = simulation.simulate(GeometricController.course_template(), planning.course_trajectory(), t_final=1.0)

    def diverging(*args, **kwargs):
        raise simulation.SimulationDiverged("velocity |v| beyond 100 m/s at t = 1.000 s", t=1.0,
                                            quantity="velocity |v|", result=partial)

    monkeypatch.setattr(simulation, "simulate", diverging)
    flight, status = tuning.template_flight(K_R_xy=1.0)
    assert status.startswith("diverged") and "t = 1.000 s" in status
    assert flight is partial


def test_unknown_setting_names_what_is_expected():
    with pytest.raises(TypeError, match="K_p_xy"):
        tuning.template_flight(Kp=3.0)


def test_panel_redraws_on_a_slider_release_and_follows_the_sliders():
    panel = tuning_panel.TuningPanel()
    before = panel.png
    panel.sliders["K_p_z"].value = 300.0          # what a slider release does
    assert panel.png != before
    assert panel.flight.mass == 1.2 and panel.settings()["K_p_z"] == 300.0
    panel.update(duration=10.0)
    assert panel.sliders["duration"].value == 10.0 and abs(panel.flight.t[-1] - 20.0) < 1e-9
    with pytest.raises(TypeError, match="unknown tuning settings"):
        panel.update(gain=1.0)


def test_quick_redraw_looks_like_a_full_draw_of_the_same_flight():
    """The blitted picture (saved background, new lines, pasted legends) matches a plain draw.

    Only the few pixels where a line passes under a legend may differ (the full draw shows it
    through the legend's translucent frame); stale lines or a stale axis would not pass.
    """
    panel = tuning_panel.TuningPanel()
    panel.update(K_p_xy=60.0, K_R_z=250.0, duration=12.0)
    quick = np.asarray(PIL.Image.open(io.BytesIO(panel.picture))).astype(int)
    panel.live.canvas.draw()
    full = np.asarray(panel.live.canvas.buffer_rgba())[..., :3].astype(int)
    assert quick.shape == full.shape
    differs = np.abs(quick - full).max(axis=-1) > 40
    assert differs.mean() < 0.005, f"{differs.mean():.2%} of the pixels differ"


# --------------------------------------------------------------------------- the instructor view

def test_lecture_kernel_without_noise_or_limits_flies_the_template_exactly():
    plain, _ = tuning.template_flight(duration=6.0, t_final=8.0)
    lecture, status = tuning.lecture_flight("nominal", duration=6.0, t_final=8.0)
    assert status == "completed" and np.array_equal(plain.e_p, lecture.e_p)
    assert np.array_equal(lecture.u_wanted, lecture.u_cmd) and not lecture.saturated.any()


def test_mass_error_gives_the_static_error_of_a_loop_without_integral_action():
    flight, _ = tuning.lecture_flight("mass error", K_p_z=200.0, duration=4.0, t_final=14.0)
    expected = (1.5 - 1.2) * 9.81 / 200.0          # Delta m g / K_p,z, downwards (NED +z)
    assert abs(flight.e_p[-1, 2] - expected) < 1e-3 * expected


def test_rotor_limits_hold_every_rotor_thrust_and_are_reported():
    flight, _ = tuning.lecture_flight("rotor-speed limits", duration=10.0)
    low, high = tuning.ROTOR_THRUST_LIMITS
    assert flight.rotor_thrust.min() >= low - 1e-12 and flight.rotor_thrust.max() <= high + 1e-12
    applied = flight.rotor_thrust @ lecture.quad_x_allocation().T
    assert np.allclose(applied, flight.u_cmd, atol=1e-9), "what is applied is what the clipped rotors give"
    assert tuning.lecture_metrics(flight, duration=10.0)["time saturated [s]"] > 1.0


def test_a_flight_lost_to_the_rotor_limits_is_reported_lost_not_completed():
    """Issue 28: from a 20 deg start the yaw-last mixer at 0.5-4 N per rotor cannot hold the vehicle; it
    falls about 875 m in 20 s, inside simulate's divergence bound (|p| < 1 km), and was "completed"."""
    flight, status = tuning.lecture_flight("rotor-speed limits", duration=10.0, start_tilt=20.0)
    error = np.linalg.norm(flight.e_p, axis=1)
    assert flight.completed and np.abs(flight.p).max() < 1e3 and error[-1] > 800.0
    passed = flight.t[np.argmax(error > tuning.LOST_ERROR)]
    assert status.startswith(f"lost: |e_p| passed 10 m at t = {passed:.3f} s, with a rotor at its thrust limit")
    assert f"{error[-1]:.3g} m at the end (20.0 s)" in status


def test_a_template_flight_lost_at_the_sliders_softest_gains_says_so():
    # the softest position gains and K_R,xy from a 58 deg start: 26 m off the plan, 7.8 m at the end
    soft = dict(K_p_xy=1.0, K_p_z=1.0, K_v_xy=0.5, K_v_z=0.5, K_R_xy=1.0, K_R_z=238.0, K_w_xy=21.5, K_w_z=93.0,
                start_tilt=58.0)
    flight, status = tuning.template_flight(**soft)
    assert flight.completed and status.startswith("lost: |e_p| passed 10 m at t = ")
    assert "thrust limit" not in status, "no rotor limits in the template"
    assert tuning.lecture_flight("nominal", **soft)[1] == status


def test_flights_that_keep_to_their_plan_stay_completed():
    # the largest error the sliders' gains give on their own: the mass error's sag at K_p,z = 1 N/m,
    # Delta m g / K_p,z = 2.9 m, overshooting to 4.5 m at K_v,z = 0.5 N s/m: well within the bound
    flight, status = tuning.lecture_flight("mass error", K_p_z=1.0, K_v_z=0.5, start_tilt=20.0)
    assert status == "completed" and 4.0 < np.linalg.norm(flight.e_p, axis=1).max() < tuning.LOST_ERROR / 2
    assert tuning.template_flight(K_p_z=1.0, K_v_z=0.5)[1].startswith("completed: ")


def test_measurement_noise_is_repeatable_and_reaches_the_torque():
    first, _ = tuning.lecture_flight("measurement noise", duration=4.0, t_final=6.0)
    again, _ = tuning.lecture_flight("measurement noise", duration=4.0, t_final=6.0)
    clean, _ = tuning.lecture_flight("nominal", duration=4.0, t_final=6.0)
    assert np.array_equal(first.tau, again.tau), "the noise is seeded: a slider move compares like with like"
    peak = lambda f: tuning.lecture_metrics(f, duration=4.0)["peak |τ| [N m]"]
    assert peak(first) > 100 * peak(clean), "the template's double differentiation amplifies the noise"


def test_metrics_report_the_start_up_spike_apart_and_respond_to_the_gains():
    flight, _ = tuning.lecture_flight("nominal")
    m = tuning.lecture_metrics(flight, duration=20.0)
    assert m["start-up peak |e_p| [m]"] > 5 * m["peak |e_p| in motion [m]"], "the spike is not the motion's error"
    stiff, _ = tuning.lecture_flight("constant wrench", K_p_xy=200.0)
    soft, _ = tuning.lecture_flight("constant wrench", K_p_xy=50.0)
    final = lambda f: tuning.lecture_metrics(f, duration=20.0)["final |e_p| [m]"]
    assert final(stiff) < 0.5 * final(soft), "a stiffer position loop shrinks the wrench's offset f / K_p"


@pytest.fixture(scope="module")
def instructor():
    return tuning_panel.InstructorPanel()


def test_each_scenario_changes_the_picture_and_the_metrics(instructor):
    panel = instructor
    panel.update(scenario="nominal")
    nominal_png, nominal = panel.png, dict(panel.metrics)
    for name in tuning.SCENARIOS:
        if name == "nominal":
            continue
        panel.update(scenario=name)
        assert panel.png != nominal_png, f"{name}: the picture did not change"
        changed = [key for key in nominal if not np.isclose(panel.metrics[key], nominal[key], rtol=1e-3, atol=0)]
        assert len(changed) >= 2, f"{name}: only {changed} of the metrics changed"
        assert panel.scenario.value == name and tuning.SCENARIOS[name].title in panel.status.value
        if tuning.SCENARIOS[name].disturbance:
            assert "no input for an estimated wrench" in panel.estimator.value
        for key, value in dict(tuning.SCENARIOS[name].trajectory).items():
            assert panel.sliders[key].value == value, f"{name}: its trajectory moves the {key} slider"
    panel.update(scenario="nominal")
    assert panel.sliders["duration"].value == tuning.DEFAULTS["duration"] and panel.estimator.value == ""


def test_reset_pin_and_ghost(instructor):
    panel = instructor
    panel.update(scenario="constant wrench", K_p_xy=60.0)
    panel.pin()
    pinned = dict(panel.metrics)
    assert panel.ghost_mode.value == "pinned"
    panel.update(K_p_xy=200.0, K_v_xy=20.0)
    assert panel.ghost_metrics == pinned and "ghost" in panel.table.value
    assert len(panel.ghost_lines["e_p"].get_xdata()) > 0
    panel.reset()
    assert all(panel.sliders[k].value == v for k, v in tuning.DEFAULTS.items() if k.startswith("K_"))
    panel.ghost_mode.value = "previous"
    before = panel.metrics
    panel.update(K_p_xy=120.0)
    assert panel.ghost_metrics == before, "ghost: previous shows the setting before the last move"
    panel.ghost_mode.value = "off"
    assert len(panel.ghost_lines["e_p"].get_xdata()) == 0 and "ghost" not in panel.table.value


def test_both_views_tell_the_class_a_lost_flight_is_lost(instructor):
    seed_gains = {name: value for name, value in tuning.DEFAULTS.items() if name.startswith("K_")}
    instructor.update(scenario="rotor-speed limits", start_tilt=20.0, **seed_gains)
    title = tuning.SCENARIOS["rotor-speed limits"].title
    assert instructor.status.value.startswith(f"<b>{title}: lost: |e_p| passed 10 m at t = ")
    instructor.update(scenario="nominal")
    assert instructor.status.value == "<b>nominal: completed</b>"
    panel = tuning_panel.TuningPanel()
    panel.update(K_p_xy=1.0, K_p_z=1.0, K_v_xy=0.5, K_v_z=0.5, K_R_xy=1.0, K_R_z=238.0, K_w_xy=21.5, K_w_z=93.0,
                 start_tilt=58.0)
    assert panel.status.value.startswith("<b>lost: |e_p| passed 10 m at t = ")


def test_instructor_slider_release_redraws_over_the_saved_background(instructor):
    """A gain's release re-flies and redraws only the lines: the background is not drawn again."""
    panel = instructor
    panel.update(scenario="nominal")
    panel.update(K_R_xy=110.0)
    draws = []
    original = panel.live.canvas.draw
    panel.live.canvas.draw = lambda *a, **k: (draws.append(1), original(*a, **k))
    try:
        before = panel.png
        panel.sliders["K_R_xy"].value = 120.0
    finally:
        panel.live.canvas.draw = original
    assert panel.png != before and draws == []


# --------------------------------------------------------------------------- what the torque plots show

def test_bulk_range_drops_narrow_spikes_and_keeps_humps():
    values = np.zeros((1000, 2))
    values[10, 0], values[500, 1] = 1200.0, -900.0          # one-sample spikes: dropped
    values[700:703, 0] = 40.0                               # three samples: kept
    assert tuning_panel.bulk_range(values) == (0.0, 40.0)
    text = tuning_panel.off_scale(np.arange(1000) * 1e-3, values, -50.0, 50.0, ("a", "b"), "N m")
    assert text == "off scale (2 samples): a = 1200 N m at t = 0.010 s"


def test_tuning_panel_torque_axis_fits_the_bulk_and_names_the_start_spike():
    """The 20° start makes one sample of about 1200 N m (notebook 05): the τ axis fits the rest
    (below 50 N m) and a line names the spike with the flight's own value and time."""
    panel = tuning_panel.TuningPanel()
    tau, t = panel.flight.tau, panel.flight.t
    k, i = np.unravel_index(np.argmax(np.abs(tau)), tau.shape)
    low, high = panel.axes[1, 1].get_ylim()
    assert abs(tau[k, i]) > 1000.0 and high - low < 120.0, (tau[k, i], low, high)
    outside = ((tau < low) | (tau > high)).any(axis=1)
    assert outside.sum() <= 2, "only the spike is off the axis"
    assert panel.tau_note.get_text() == (f"off scale (one sample): τ_{'xyz'[i]} = {tau[k, i]:.4g} N m at "
                                         f"t = {t[k]:.3f} s")
    panel.update(start_tilt=0.0)                            # on its path: a few N m at most, nothing off scale
    assert panel.tau_note.get_text() == ""
    low, high = panel.axes[1, 1].get_ylim()
    assert np.all((panel.flight.tau >= low) & (panel.flight.tau <= high))


def test_constant_wrench_peak_torque_is_one_backward_difference_of_the_stepped_w_d():
    """SCENARIO_REMARKS["constant wrench"]: the 1 N steps along x and y step the acceleration by
    Δf/m, so A's rate by K_v Δf/m and z_bd's (hence ω_d) by K_v Δf / (m |A|); the template's
    backward difference gives w_d_dot = Δω_d / Ts and τ = I_b Δω_d / Ts for one sample."""
    flight, _ = tuning.lecture_flight("constant wrench", **tuning_panel.START)
    norm = np.linalg.norm(flight.tau, axis=1)
    after = flight.t >= tuning.STARTUP
    k = np.flatnonzero(after)[np.argmax(norm[after])]
    assert tuning.DISTURBANCE_ONSET < flight.t[k] <= tuning.DISTURBANCE_ONSET + 3 * flight.Ts
    assert norm[k] > 500.0 and norm[k + 2] < 0.05 * norm[k], "one sample"
    w_d = flight.log["w_d"]
    j = k - 1                                              # the command is applied one sample later
    jump = w_d[j] - w_d[j - 1]
    A = np.linalg.norm(flight.log["A"][j - 1])
    predicted = tuning.DEFAULTS["K_v_xy"] * np.hypot(1.0, 1.0) / (flight.mass * A)
    assert np.linalg.norm(jump[:2]) == pytest.approx(predicted, rel=0.03)
    assert norm[k] == pytest.approx(np.linalg.norm(flight.inertia @ jump) / flight.Ts, rel=0.05)
    doubled, _ = tuning.lecture_flight("constant wrench", **{**tuning_panel.START,
                                                             "K_v_xy": 2 * tuning.DEFAULTS["K_v_xy"]})
    peak = np.linalg.norm(doubled.tau, axis=1)[after].max()
    assert peak / norm[k] == pytest.approx(2.0, rel=0.05)
    panel = tuning_panel.InstructorPanel(scenario="constant wrench")
    assert tuning_panel.SCENARIO_REMARKS["constant wrench"] in panel.note.value


def test_instructor_menu_shows_whole_names():
    """Each scenario's name in the menu fits its box (210 px at 15 px DejaVu Sans, less the arrow);
    the whole title heads the status line."""
    from matplotlib import font_manager, ft2font
    font = ft2font.FT2Font(font_manager.findfont("DejaVu Sans"))
    font.set_size(15, 72)                               # 15 px
    panel = tuning_panel.InstructorPanel()
    for label, name in panel.scenario.options:
        font.set_text(label)
        assert font.get_width_height()[0] / 64 < 175, f"{label!r} is cut in the menu"
        panel.update(scenario=name)
        assert panel.status.value.startswith(f"<b>{tuning.SCENARIOS[name].title}: ")


def test_instructor_curves_stay_inside_their_axes():
    """Every scenario, and a flight lost to the rotor limits: each curve within its axis (log
    axes: below their top; their bottom is the floor of round-off)."""
    panel = tuning_panel.InstructorPanel()
    cases = [{"scenario": name} for name in tuning.SCENARIOS] + [{"scenario": "rotor-speed limits",
                                                                    "start_tilt": 20.0}]
    for case in cases:
        panel.update(**case)
        for ax in panel.live.figure.axes:
            low, high = ax.get_ylim()
            for line in ax.get_lines():
                if line.get_transform() != ax.transData:
                    continue                            # the saturation bar: axes units
                y = np.asarray(line.get_ydata(), dtype=float)
                y = y[np.isfinite(y)]
                if y.size == 0:
                    continue
                assert y.max() <= high, f"{case}: a curve of {ax.get_ylabel()!r} leaves the top ({y.max():.3g})"
                if ax.get_yscale() == "linear":
                    assert y.min() >= low, f"{case}: a curve of {ax.get_ylabel()!r} leaves the bottom"


@pytest.mark.parametrize("make", [tuning_panel.TuningPanel, tuning_panel.InstructorPanel])
def test_a_new_time_span_keeps_the_layout_a_full_solve_would_give(make):
    """A change of T moves only the shared time axis: the figure is drawn again without solving its
    layout again (the slow part of 05's first T move), and the layout is the one a solve gives."""
    panel = make()
    panel.update(duration=35.0)
    kept = [ax.get_position().bounds for ax in panel.live.figure.axes]
    panel.live.show(full=True)                          # solves the layout again
    solved = [ax.get_position().bounds for ax in panel.live.figure.axes]
    assert panel.axes[0, 0].get_xlim() == (0.0, 45.0)
    width, height = panel.live.canvas.get_width_height()
    for a, b in zip(kept, solved):
        assert np.allclose(np.multiply(a, (width, height) * 2), np.multiply(b, (width, height) * 2), atol=1.0)


def test_rotor_limit_thrust_stays_under_the_saturation_bar():
    """Issue 28: in the rotor-limit scenario u_T ran into the red bar along the top of its axes."""
    panel = tuning_panel.InstructorPanel()
    panel.ghost_mode.value = "off"
    panel.update(scenario="rotor-speed limits")
    low, high = panel.axes[1, 1].get_ylim()
    u_T = panel.lines["u_T"].get_ydata()
    bar = np.nanmin(panel.lines["saturated"].get_ydata())        # axes units
    assert np.isfinite(bar), "the scenario saturates"
    ax, line = panel.axes[1, 1], panel.lines["saturated"]
    height = ax.get_window_extent().height                     # px
    bar_bottom = bar - 0.5 * line.get_linewidth() * panel.live.figure.dpi / 72 / height
    gap = (bar_bottom - (u_T.max() - low) / (high - low)) * height
    assert gap >= 8.0, f"u_T comes within {gap:.1f} px of the saturation bar"
    assert (u_T.min() - low) / (high - low) > 0.0

"""The instructor's tuning panel (multirotor_lib.tuning): same flight as the library, honest thinning."""
import io

import numpy as np
import PIL.Image
import pytest

from multirotor_lib import planning, simulation, tuning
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


def test_envelope_keeps_every_window_peak():
    t = np.arange(10_000) * 1e-3
    values = np.zeros((10_000, 1))
    values[4321, 0] = -7.0          # a one-sample spike must survive the thinning
    t_thin, thin = tuning._envelope(t, values, 100)
    assert len(t_thin) == 100 and thin.max() == 7.0


def test_panel_redraws_on_a_slider_release_and_follows_the_sliders():
    panel = tuning.TuningPanel()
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
    panel = tuning.TuningPanel()
    panel.update(K_p_xy=60.0, K_R_z=250.0, duration=12.0)
    quick = np.asarray(PIL.Image.open(io.BytesIO(panel.png))).astype(int)
    panel.live.canvas.draw()
    full = np.asarray(panel.live.canvas.buffer_rgba()).astype(int)
    assert quick.shape == full.shape
    differs = np.abs(quick - full).max(axis=-1) > 40
    assert differs.mean() < 0.005, f"{differs.mean():.2%} of the pixels differ"

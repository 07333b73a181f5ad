"""The tilting quadrotor's live panel (notebook 06): its flights are the library's, a tilt limit the
requested attitude needs more than stops the flight with the rotor named, and each slider redraws."""
import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

from multirotor_lib.controllers import voliro_kernel as vk           # noqa: E402
from multirotor_lib.experiments import tilting_flight
from multirotor_lib.panels import tilting_panel as tp                # noqa: E402
from multirotor_lib.physics.rotations import R_to_rpy                        # noqa: E402


@pytest.fixture(scope="module")
def panel():
    return tp.TiltingPanel()


def test_defaults_fly_the_template(panel):
    flight = panel.update(**tp.DEFAULTS)
    reference = tilting_flight.fly_tilting()
    assert flight.completed and np.allclose(flight.p, reference.p) and np.allclose(flight.alpha, reference.alpha)
    assert panel.status.value.startswith("<b>completed")
    assert "final tilts [-62.1, -72.0, +64.8, +69.1] deg" in panel.status.value


def test_final_attitude_sliders(panel):
    flight = panel.update(roll_f=30, pitch_f=-20, yaw_f=90)
    roll, pitch, yaw = np.degrees(R_to_rpy(flight.R[-1]))
    assert (roll, pitch, yaw) == pytest.approx((30, -20, 90), abs=1e-6)
    assert np.allclose(tp.final_attitude(30, -20, 90), flight.R_d[-1])
    panel.update(**tp.DEFAULTS)


def test_tilt_limit_reports_and_stops(panel):
    flight = panel.update(alpha_max=60)
    assert not flight.completed
    assert "infeasible at t = 10.159 s: rotor 2: alpha = -60.00 deg beyond the tilt limit +-60 deg" in panel.status.value
    assert np.abs(np.degrees(flight.alpha)).max() <= 60
    flight = panel.update(alpha_max=75)
    assert flight.completed, "the tilted hover needs 72.4 deg at most"
    panel.update(**tp.DEFAULTS)


def test_first_two_sliders_change_text_and_picture(panel):
    """What the browser test does: one step of each of the first two sliders changes the status and the image."""
    panel.update(**tp.DEFAULTS)
    names = list(panel.controls)[:2]
    for name in names:
        before_text, before_png = panel.status.value, panel.png
        control = panel.controls[name]
        control.value = control.value + control.step
        assert panel.status.value != before_text and panel.png != before_png, name
    panel.update(**tp.DEFAULTS)


def test_unknown_setting():
    with pytest.raises(TypeError, match="unknown settings"):
        tp.tilted_flight(K_x=1.0)

"""Step metrics: stepinfo / step_info definitions, analytic responses, and the zero-final-value channel."""
import control
import numpy as np
import pytest
import scipy.signal

from multirotor_lib import metrics
from multirotor_lib.metrics import step_metrics, step_metrics_table

T = np.arange(0.0, 30.0, 1e-4)


def test_first_order_settling_times_are_analytic():
    # y = 1 - exp(-a t) enters the band b at t = ln(1/b) / a; no overshoot.
    a = 2.0
    y = 1.0 - np.exp(-a * T)
    for band in (0.01, 0.02):
        m = step_metrics(T, y, settling_threshold=band, final_value=1.0)
        assert m.settling_time == pytest.approx(np.log(1 / band) / a, abs=2e-4)
        assert m.overshoot == 0.0 and m.settled


@pytest.mark.parametrize("zeta", [0.2, 0.5, 1 / np.sqrt(2)])
def test_second_order_overshoot_is_analytic(zeta):
    # Textbook: overshoot = 100 exp(-pi zeta / sqrt(1 - zeta^2)) for wn^2 / (s^2 + 2 zeta wn s + wn^2).
    _, y = scipy.signal.step(([4.0], [1.0, 4.0 * zeta, 4.0]), T=T)
    m = step_metrics(T, y, final_value=1.0)
    assert m.overshoot == pytest.approx(100 * np.exp(-np.pi * zeta / np.sqrt(1 - zeta**2)), abs=1e-3)


def test_matlab_documentation_example():
    # MATLAB's "Numeric Values of Time-Domain System Characteristics": H = tf([8 18 32], [1 6 14 24])
    # gives Overshoot 26.5302 %, SettlingTime 3.4972 s (2 %) and 4.8896 s (0.5 %) on MATLAB's own sampling.
    t = np.arange(0.0, 15.0, 1e-4)
    _, y = scipy.signal.step(([8.0, 18.0, 32.0], [1.0, 6.0, 14.0, 24.0]), T=t)
    m2 = step_metrics(t, y, settling_threshold=0.02, final_value=32 / 24)
    assert m2.overshoot == pytest.approx(26.5302, abs=0.05)
    assert m2.settling_time == pytest.approx(3.4972, abs=2e-3)
    assert step_metrics(t, y, settling_threshold=0.005, final_value=32 / 24).settling_time == pytest.approx(4.8896, abs=2e-3)


def test_agrees_with_python_control_on_sampled_data():
    t = np.arange(0.0, 20.0, 1e-3)
    _, y = scipy.signal.step(scipy.signal.butter(5, 1.0, analog=True), T=t)
    info = control.step_info(y, t, SettlingTimeThreshold=0.01)
    m = step_metrics(t, y, settling_threshold=0.01)
    assert m.overshoot == pytest.approx(info["Overshoot"]) and m.settling_time == pytest.approx(info["SettlingTime"])


def test_a_negative_step_is_measured_like_a_positive_one():
    _, y = scipy.signal.step(([4.0], [1.0, 1.6, 4.0]), T=T)
    up = step_metrics(T, 2.4525 * y, final_value=2.4525)
    down = step_metrics(T, -2.4525 * y, final_value=-2.4525)
    assert down.overshoot == pytest.approx(up.overshoot) and down.settling_time == pytest.approx(up.settling_time)


def test_zero_final_value_is_refused_not_divided_by():
    y = 0.03 * np.exp(-T) * np.sin(3 * T)  # a channel with no disturbance: a transient that returns to 0
    with pytest.raises(ValueError, match="zero.*no step|has none"):
        step_metrics(T, y)
    with pytest.raises(ValueError, match="has none"):
        step_metrics(T, y, final_value=0.0)


def test_table_marks_channels_without_a_step():
    Y = np.column_stack([1 - np.exp(-T), 0.03 * np.exp(-T) * np.sin(3 * T), -0.2 * (1 - np.exp(-2 * T))])
    table = step_metrics_table(T, Y, final_values=[1.0, 0.0, -0.2])
    assert table[1] is None
    assert table[0].settling_time == pytest.approx(np.log(100), abs=2e-4)
    assert table[2].settling_time == pytest.approx(np.log(100) / 2, abs=2e-4)


def test_a_response_that_has_not_settled_reports_infinity():
    y = 1.0 - np.exp(-0.1 * T)  # 1 % band reached at 46 s, after the 30 s record
    m = step_metrics(T, y, final_value=1.0)
    assert m.settling_time == np.inf and not m.settled


def test_a_response_that_has_not_even_risen_reports_infinity():
    y = 0.5 * (1.0 - np.exp(-T))  # never reaches 90 % of the final value 1: step_info would fail here
    m = step_metrics(T, y, final_value=1.0)
    assert m.settling_time == np.inf and m.overshoot == 0.0


def test_bad_inputs_are_named():
    with pytest.raises(ValueError, match="settling_threshold"):
        step_metrics(T, 1 - np.exp(-T), settling_threshold=1.0)
    with pytest.raises(ValueError, match="same length"):
        step_metrics(T, np.ones(10))
    with pytest.raises(ValueError, match="finite"):
        step_metrics(T[:3], np.array([0.0, np.nan, 1.0]))
    with pytest.raises(ValueError, match="one value per column"):
        step_metrics_table(T, np.ones((T.size, 2)), final_values=[1.0])


def test_has_step_uses_a_relative_zero():
    assert metrics.has_step(np.array([0.0, 0.02, 0.0081]))
    assert not metrics.has_step(np.array([0.0, 0.02, 1e-12]))

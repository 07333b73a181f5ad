"""Step metrics: stepinfo / step_info definitions, analytic responses, and the zero-final-value channel."""
import control
import numpy as np
import pytest
import scipy.signal

from multirotor_lib.physics import metrics
from multirotor_lib.physics.metrics import step_metrics, step_metrics_table

from course_data import WS, needs_workspace

T = np.arange(0.0, 30.0, 1e-4)
#: For the responses scipy.signal.step simulates (its loop costs about 10 µs a sample): a peak sampled
#: every 1 ms is within 1e-4 % of its true overshoot here.
T_STEP = np.arange(0.0, 30.0, 1e-3)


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
    _, y = scipy.signal.step(([4.0], [1.0, 4.0 * zeta, 4.0]), T=T_STEP)
    m = step_metrics(T_STEP, y, final_value=1.0)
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
    _, y = scipy.signal.step(([4.0], [1.0, 1.6, 4.0]), T=T_STEP)
    up = step_metrics(T_STEP, 2.4525 * y, final_value=2.4525)
    down = step_metrics(T_STEP, -2.4525 * y, final_value=-2.4525)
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


# ---------------------------------------------------------------- issue 12: blown-up estimates, bad time vectors

def _blown_up_estimate(r, wc):
    """What the estimator returned before issue 12 for an Euler-unstable filter on the course flight:
    the same sections, run without the stability check (scipy's sosfilt equals the library's kernel)."""
    from multirotor_lib.physics import estimation, estimator_discretization, estimator_filters
    from multirotor_lib.experiments import flightlog
    log = flightlog.load_workspace(WS[2024], edition=2024)
    q, L = estimation.momentum_terms(log)
    sos, first = estimator_discretization.discrete_sections(estimator_filters.butterworth(r, wc), log.Ts)
    with np.errstate(all="ignore"):
        x = scipy.signal.sosfilt(first, q - q[0], axis=0) - scipy.signal.sosfilt(sos[:1], L, axis=0)
        return log, estimation.reference_wrench(log), scipy.signal.sosfilt(sos[1:], x, axis=0)


@needs_workspace(2024)
@pytest.mark.parametrize("r, wc, final", [(4, 800.0, "1e177"), (4, 3000.0, "NaN")])
def test_table_reports_a_blown_up_estimate_as_diverged_not_no_step(r, wc, final):
    # Issue 12 reproducers (2024 workspace): butterworth(4, 800) ends near 1e177, butterworth(4, 3000) in NaN;
    # the table said "no step" in all six channels, and printed overshoots of 4128 % beside it.
    log, target, w = _blown_up_estimate(r, wc)
    assert not np.all(np.isfinite(w[-1])) or np.max(np.abs(w[-1])) > 1e170, f"the reproducer must end near {final}"
    rows = step_metrics_table(log.t, w, final_values=target[-1])
    assert all(isinstance(m, metrics.Diverged) for m in rows), rows
    for j, m in enumerate(rows):
        assert m.channel == j and 0.0 <= m.time < 30.0
        assert not np.abs(w[log.t < m.time, j]).max(initial=0.0) > m.limit, "the time is the first one out of bounds"
    text = metrics.format_step_table([("r = 4", rows)], [f"c{j}" for j in range(6)])
    assert "no step" not in text and "%" not in text and text.count("diverged at") == 6
    # without final values the bound comes from the record itself (its median): still diverged
    assert all(isinstance(m, metrics.Diverged) for m in step_metrics_table(log.t, w))


def test_table_says_where_a_channel_diverged():
    Y = np.column_stack([1 - np.exp(-T), 1 - np.exp(-T), 0.03 * np.exp(-T) * np.sin(3 * T)])
    Y[T >= 12.5, 1] = np.nan                  # channel 1 stops being finite at 12.5 s
    Y[T >= 20.0, 2] = 5e3                     # channel 2 (no step) jumps past 1e3 x the largest final value
    rows = step_metrics_table(T, Y, final_values=[1.0, 1.0, 0.0])
    assert isinstance(rows[0], metrics.StepMetrics)
    assert rows[1] == metrics.Diverged(1, pytest.approx(12.5), rows[1].value, 1e3) and np.isnan(rows[1].value)
    assert rows[2].channel == 2 and rows[2].time == pytest.approx(20.0) and rows[2].value == 5e3
    assert "channel 1 diverged at t = 12.500 s (not finite)" == str(rows[1])
    assert "diverged at 20.000 s" in metrics.format_step_table([("x", rows)], ["a", "b", "c"])


def test_a_large_but_bounded_estimate_is_not_called_diverged():
    # A Butterworth r = 10 step overshoots 18 %: far inside the bound, and the numbers are unchanged.
    _, y = scipy.signal.step(scipy.signal.butter(10, 1.0, analog=True), T=T_STEP)
    rows = step_metrics_table(T_STEP, np.column_stack([2.4525 * y]), final_values=[2.4525])
    assert rows[0] == step_metrics(T_STEP, 2.4525 * y, final_value=2.4525)


@pytest.mark.parametrize("make_t, where", [
    (lambda t: t[::-1], "t\\[0\\] = 29.9999 followed by t\\[1\\] = 29.9998"),       # reversed
    (lambda t: np.concatenate([t[:100], t[99:-1]]), "t\\[99\\] = 0.0099 followed by t\\[100\\] = 0.0099"),  # duplicate
    (lambda t: np.random.default_rng(1).permutation(t), "strictly increasing"),     # shuffled
])
def test_times_must_be_strictly_increasing(make_t, where):
    # Issue 12, item 9: these gave a negative rise time or an invented overshoot.
    y = 1.0 - np.exp(-T)
    t = make_t(T)
    with pytest.raises(ValueError, match="t must be strictly increasing") as error:
        step_metrics(t, y, final_value=1.0)
    assert error.match(where)
    with pytest.raises(ValueError, match="t must be strictly increasing"):
        step_metrics_table(t, y[:, None], final_values=[1.0])


def test_table_checks_its_inputs():
    with pytest.raises(ValueError, match="N = 10 samples like t"):
        step_metrics_table(T[:10], np.ones((9, 2)))
    with pytest.raises(ValueError, match="final_values must be finite"):
        step_metrics_table(T, np.ones((T.size, 1)), final_values=[np.nan])

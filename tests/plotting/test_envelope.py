"""The thinning of log-axis lines (``plotting.flight.envelope``, used by the tuning, tilting and
estimator panels and the tilting figures): no peak is thinned away, the last samples included."""
import numpy as np
import pytest

from multirotor_lib.plotting.flight import envelope


@pytest.mark.parametrize("n, spike", [(10_000, 4321), (10_050, 10_049), (10_050, 10_000)])
def test_every_window_peak_survives_the_thinning(n, spike):
    t = np.arange(n) * 1e-3
    values = np.zeros((n, 2))
    values[spike, 1] = -7.0          # a one-sample spike, also in the last, shorter window
    t_thin, thin = envelope(t, values, 100)
    assert len(t_thin) == len(thin) <= 101 and thin[:, 1].max() == 7.0 and thin[:, 0].max() == 0.0
    assert np.all(np.diff(t_thin) > 0) and t_thin[0] == 0.0


def test_short_lines_are_kept_whole_as_magnitudes():
    t = np.arange(5.0)
    values = np.array([[1.0], [-2.0], [3.0], [-4.0], [5.0]])
    t_thin, thin = envelope(t, values, 100)
    assert np.array_equal(t_thin, t) and np.array_equal(thin, np.abs(values))

"""What the tuning panels show (issue 28): every subplot spans the flight's time, no developer notes."""
import numpy as np
import pytest

from multirotor_lib.panels import tuning_panel


def _time_spans(panel):
    return {tuple(float(v) for v in ax.get_xlim()) for ax in panel.live.figure.axes}


@pytest.mark.parametrize("duration", [21.5, 30.0, 20.0])
def test_tuning_panel_time_axes_end_with_the_flight(duration):
    panel = tuning_panel.TuningPanel()
    flight = panel.update(duration=duration)
    assert abs(flight.t[-1] - (duration + 10.0)) < 1e-9
    assert _time_spans(panel) == {(0.0, flight.t[-1])}, \
        "after a new T every subplot (and the u_T twin) spans the flight, 0 to its last sample"


def test_instructor_panel_time_axes_cover_the_flight_and_its_ghost():
    panel = tuning_panel.InstructorPanel()
    long = panel.update(duration=30.0)
    panel.ghost_mode.value = "previous"
    short = panel.update(duration=12.0)
    assert short.t[-1] < long.t[-1]
    assert _time_spans(panel) == {(0.0, long.t[-1])}, "the ghost's longer flight sets the shared span"
    panel.ghost_mode.value = "off"
    panel.update(duration=13.0)
    assert _time_spans(panel) == {(0.0, 23.0)}, "without a ghost the axes end with the flight"


def test_instructor_view_shows_no_source_paths():
    panel = tuning_panel.InstructorPanel()
    texts = [tuning_panel.NO_ESTIMATOR]
    for scenario in tuning_panel.SCENARIOS:
        panel.scenario.value = scenario
        texts += [panel.note.value, panel.estimator.value]
    shown = " ".join(texts)
    assert "NO_ESTIMATOR" not in shown and ".py" not in shown and "controllers/" not in shown, \
        "the projected page is for students in the room, not a pointer into the source tree"
    assert any("not available here" in t for t in texts), "the estimator note itself still shows"

"""What the tuning panels show (issue 28): every subplot spans the flight's time, no developer notes."""
import numpy as np
import pytest

from multirotor_lib.panels import tuning_panel


def _time_spans(panel):
    return {tuple(float(v) for v in ax.get_xlim()) for ax in panel.live.figure.axes}


@pytest.mark.parametrize("duration", [21.5, 30.0, 20.0, 22.5, 2.0])
def test_tuning_panel_time_axes_end_with_the_flight(duration):
    panel = tuning_panel.TuningPanel()
    flight = panel.update(duration=duration)
    hold = flight.t[-1] - duration
    assert 7.5 - 1e-9 < hold <= 12.5 + 1e-9 and abs(flight.t[-1] / 5.0 - round(flight.t[-1] / 5.0)) < 1e-9, \
        f"T = {duration} s is flown {flight.t[-1]} s: T + 10 s to the nearest multiple of 5 s"
    assert _time_spans(panel) == {(0.0, flight.t[-1])}, \
        "after a new T every subplot (and the u_T twin) spans the flight, 0 to its last sample"


@pytest.mark.parametrize("make", [tuning_panel.TuningPanel, tuning_panel.InstructorPanel])
def test_a_step_of_T_keeps_the_time_axis_and_redraws_only_the_lines(make):
    """T's 0.5 s steps inside one 5 s span: the flight still ends where the axis does, and the
    picture is the quick one (lines over the kept background), not a whole-figure draw."""
    panel = make()
    panel.update(duration=20.0)
    background = panel.live._background
    for duration in (20.5, 21.0, 19.5, 18.0, 22.0):
        flight = panel.update(duration=duration)
        assert flight.t[-1] == pytest.approx(30.0) and _time_spans(panel) == {(0.0, flight.t[-1])}
        assert panel.live._background is background, f"T = {duration} s drew the whole figure again"
    flight = panel.update(duration=23.0)
    assert flight.t[-1] == pytest.approx(35.0) and _time_spans(panel) == {(0.0, 35.0)}
    assert panel.live._background is not background, "a new span is a new time axis: drawn whole"


def test_instructor_panel_time_axes_cover_the_flight_and_its_ghost():
    panel = tuning_panel.InstructorPanel()
    long = panel.update(duration=30.0)
    panel.ghost_mode.value = "previous"
    short = panel.update(duration=12.0)
    assert short.t[-1] < long.t[-1]
    assert _time_spans(panel) == {(0.0, long.t[-1])}, "the ghost's longer flight sets the shared span"
    panel.ghost_mode.value = "off"
    panel.update(duration=13.0)
    assert _time_spans(panel) == {(0.0, 25.0)}, "without a ghost the axes end with the flight"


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


@pytest.mark.parametrize("scenario", ["inertia error", "aggressive trajectory"])
def test_an_instructor_view_built_at_a_scenario_flies_its_trajectory(scenario):
    """``InstructorPanel(scenario=...)`` flies that scenario's own trajectory, as choosing it in the
    menu does (it kept the start's 20 s motion while the menu named the scenario)."""
    built = tuning_panel.InstructorPanel(scenario=scenario)
    own = dict(tuning_panel.SCENARIOS[scenario].trajectory)
    assert {name: built.sliders[name].value for name in own} == own
    switched = tuning_panel.InstructorPanel()
    flight = switched.update(scenario=scenario)
    assert built.settings() == switched.settings()
    assert np.array_equal(built.flight.p, flight.p)

"""The exercise 4 explorer (multirotor_lib.panels.estimator_panel): the library's numbers, honest failures."""
import numpy as np
import pytest

from multirotor_lib.physics import estimation, estimator_filters
from multirotor_lib.experiments import flightlog
from multirotor_lib.panels import estimator_panel


@pytest.fixture(scope="module")
def short_flight():
    return flightlog.synthetic_flight(t_final=10.0)


@pytest.fixture(scope="module")
def panel(short_flight):
    return estimator_panel.EstimatorPanel(short_flight)


def test_panel_gives_the_estimators_numbers_and_follows_its_controls(panel, short_flight):
    before = panel.png
    estimate = panel.update(r=3, family="binomial", cutoff=2.0, form="course")
    expected = estimation.estimate_wrench(short_flight, estimator_filters.binomial(3, 2.0), form="course")
    assert np.array_equal(estimate.wrench, expected.wrench)
    assert panel.settings() == {"r": 3, "family": "binomial", "cutoff": 2.0, "form": "course",
                                "discretization": "euler"}
    assert panel.png != before
    assert "binomial" in panel.status.value and "<table" in panel.table.value and "r = 3" in panel.table.value
    assert "f_x" in panel.table.value and "overshoot [%]" in panel.table.value


def test_a_control_release_re_estimates(panel):
    panel.update(r=2, family="Butterworth", cutoff=1.0, form="robust")
    panel.controls["r"].value = 5                 # what releasing the slider does
    assert panel.estimate.filt.order == 5 and "r=5" in panel.status.value


def test_a_diverged_cascade_is_reported_and_still_drawn(panel):
    assert panel.update(r=100, family="Butterworth", cutoff=20.0, form="course") is None
    assert "diverged at step" in panel.status.value and "form=&#x27;robust&#x27;" in panel.status.value
    assert "no metrics" in panel.table.value
    drawn = np.concatenate([line.get_ydata() for line in panel.lines])
    shown = drawn[np.isfinite(drawn)]          # up to the divergence; NaN (not drawn) after it
    assert shown.size > drawn.size / 3 and np.all(np.abs(shown) <= estimator_panel.DIVERGED_CLIP)
    assert panel.update(form="robust") is not None, "the robust realisation of the same filter does not diverge"


def test_bad_settings_name_what_is_expected(panel, short_flight):
    with pytest.raises(TypeError, match="unknown settings"):
        panel.update(order=3)
    with pytest.raises(ValueError, match="family must be one of"):
        estimator_panel.estimator_filter(2, "chebyshev", 1.0)
    with pytest.raises(ValueError, match="target must have shape"):
        estimator_panel.EstimatorPanel(short_flight, target=np.zeros((10, 6)))


def test_an_unstable_realisation_shows_the_message_not_garbage(panel):
    # Issue 12: butterworth(4, 800) in forward Euler at 1 ms blew up to 1e177 and was drawn. The sliders stop
    # at 20 rad/s; redraw takes any setting (a notebook may call it, or a flight sampled more coarsely).
    assert panel.redraw({"r": 4, "family": "Butterworth", "cutoff": 800.0, "form": "robust"}) is None
    status = panel.status.value
    assert "not run" in status and "unstable in forward Euler" in status and "765.4 rad/s" in status
    assert "discretization=&#x27;tustin&#x27;" in status
    assert "no estimate" in panel.table.value and "%" not in panel.table.value
    assert not np.any(np.isfinite(np.concatenate([line.get_ydata() for line in panel.lines]))), "no curve drawn"
    assert panel.update(r=2, cutoff=1.0, form="robust") is not None and "not run" not in panel.status.value


def test_a_barely_stable_realisation_is_drawn_with_its_warning(panel):
    estimate = panel.update(r=100, family="Butterworth", cutoff=20.0, form="robust")
    assert estimate is not None and np.all(np.isfinite(estimate.wrench))
    assert "⚠" in panel.status.value and "barely stable" in panel.status.value
    panel.update(r=2, cutoff=1.0)
    assert "⚠" not in panel.status.value, "the warning goes with the setting"


def test_the_fix_the_message_names_is_a_control(panel, short_flight):
    # The barely-stable warning at r = 100, wc = 20 names discretization='tustin': the panel offers it.
    estimate = panel.update(r=100, family="Butterworth", cutoff=20.0, form="robust", discretization="tustin")
    wc = panel.settings()["cutoff"]                          # 20 as the log slider holds it
    expected = estimation.estimate_wrench(short_flight, estimator_filters.butterworth(100, wc), discretization="tustin")
    assert np.array_equal(estimate.wrench, expected.wrench)
    assert "Tustin" in panel.status.value and "⚠" not in panel.status.value
    course = panel.update(r=3, cutoff=1.0, form="course")   # the class's cascade is Euler whatever the menu says
    assert np.array_equal(course.wrench, estimation.estimate_wrench(short_flight, estimator_filters.butterworth(3, 1.0),
                                                                    form="course").wrench)
    assert "Tustin" not in panel.status.value
    panel.update(form="robust", discretization="euler")


def test_the_order_slider_has_steps_a_person_can_hit(panel):
    """Every order up to 8, then a few up to 100: a step of the slider is one stop, never a jump of 20."""
    values = [value for _, value in panel.controls["r"].options]
    assert values[:8] == list(range(1, 9)) and values[-1] == 100 and len(values) <= 16
    assert all(b > a for a, b in zip(values, values[1:]))
    panel.controls["r"].index = values.index(12)      # what a key press or a drag to a stop does
    assert panel.estimate.filt.order == 12


def test_the_difference_axis_shows_what_form_and_discretization_change(short_flight):
    """Under the channels: largest |ŵ - ŵ of the class's Euler cascade| over forces and torques. At
    r = 2, Ts = 1 ms the robust sections agree with it to round-off, Tustin differs by far more, and
    the class's cascade itself is the reference (no line, a note)."""
    panel = estimator_panel.EstimatorPanel(short_flight)
    filt = estimator_filters.butterworth(2, 1.0)
    reference = estimation.estimate_wrench(short_flight, filt, form="course").wrench

    def drawn():
        return [np.asarray(line.get_ydata(), dtype=float) for line in panel.difference_lines]

    for discretization in ("euler", "tustin"):
        panel.update(form="robust", discretization=discretization)
        wrench = estimation.estimate_wrench(short_flight, filt, form="robust", discretization=discretization).wrench
        difference = np.abs(wrench - reference)
        forces, torques = drawn()
        assert forces.max() == pytest.approx(max(difference[:, :3].max(), 1e-14))
        assert torques.max() == pytest.approx(max(difference[:, 3:].max(), 1e-14))
        assert panel.difference_note.get_text() == ""
        if discretization == "euler":
            assert 0.0 < difference.max() < 1e-8, "the same filter: round-off apart"
        else:
            assert difference.max() > 1e-5, "Tustin is another discrete filter"
    panel.update(form="course")
    assert all(y.size == 0 for y in drawn()) and "this is the reference" in panel.difference_note.get_text()

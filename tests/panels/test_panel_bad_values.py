"""Issue 26, defect 5: no panel sticks after one bad value.

A NaN gets through ipywidgets' clamping (``TuningPanel().controls["K_p_xy"].value = float("nan")``):
the flight raised, every later move raised the same error (the NaN stayed in the control), and the
status line kept its old text; in all 8 panels. TuningPanel and InstructorPanel stuck the same way
on a duration off the 1 ms grid. The shared base (panels.widgets.LivePanel) now shows the problem
in the status line, puts the controls back at the last values that drew, and draws the next move.
"""
import ipywidgets
import numpy as np
import pytest

from multirotor_lib.physics import airframe
from multirotor_lib.experiments import flightlog
from multirotor_lib.panels import (allocation_panel, comparison_panel, estimator_panel, surface_panel, tilting_panel,
                                   tuning_panel)

OCTO = airframe.octocopter(0.4)
PANELS = {
    "AirframePanel": lambda: allocation_panel.AirframePanel(arm_length=0.3, kappa=0.02),
    "RotorSpeedPanel": lambda: allocation_panel.RotorSpeedPanel(OCTO, c_T=1.2e-5, c_Q=2e-7, mass=2.0),
    "ComparisonPanel": lambda: comparison_panel.ComparisonPanel(number=3, kind="geometric"),
    "EstimatorPanel": lambda: estimator_panel.EstimatorPanel(flightlog.synthetic_flight(t_final=4.0)),
    "SurfacePanel": lambda: surface_panel.SurfacePanel(OCTO, mass=4.34),
    "TiltingPanel": lambda: tilting_panel.TiltingPanel(),
    "TuningPanel": lambda: tuning_panel.TuningPanel(),
    "InstructorPanel": lambda: tuning_panel.InstructorPanel(),
}


@pytest.fixture(scope="module", params=sorted(PANELS))
def panel(request):
    return PANELS[request.param]()


def _float_control(panel):
    """The panel's first float slider, and a valid value it does not hold."""
    for name, control in panel.controls.items():
        if isinstance(control, (ipywidgets.FloatSlider, ipywidgets.FloatLogSlider)):
            low, high = control.min, control.max
            if isinstance(control, ipywidgets.FloatLogSlider):
                low, high = control.base ** low, control.base ** high
            target = round(low + 0.37 * (high - low), 3)
            return name, control, float(target if abs(target - control.value) > 1e-6 else round(low + 0.6 * (high - low), 3))
    pytest.fail(f"{type(panel).__name__} has no float slider")


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), float("-inf")])
def test_a_non_finite_value_set_from_code_is_shown_undone_and_the_next_move_draws(panel, bad):
    name, control, valid = _float_control(panel)
    good, picture = control.value, panel.picture
    control.value = bad                                   # what a widget does: no exception reaches the caller
    if "refused" not in panel.status.value:               # ipywidgets clamped an inf into the range: a valid move
        assert np.isinf(bad) and control.value in (control.min, control.max) + tuple(
            getattr(control, "base", 10.0) ** np.array([control.min, control.max]))
    else:                                                 # a NaN passes the clamping: refused, undone
        assert "refused" in panel.status.value and name in panel.status.value and "finite" in panel.status.value
        assert control.value == good and panel.picture == picture
    control.value = valid                                 # the next valid move works again
    assert "refused" not in panel.status.value
    assert control.value == valid and panel.picture != picture


def test_update_from_code_raises_naming_the_value_and_leaves_the_panel_working(panel):
    name, control, valid = _float_control(panel)
    good = control.value
    with pytest.raises(ValueError, match=f"{name} must be a finite number"):
        panel.update(**{name: float("nan")})
    assert control.value == good and "refused" in panel.status.value
    panel.update(**{name: valid})
    assert "refused" not in panel.status.value and control.value == valid


@pytest.mark.parametrize("make", [PANELS["TuningPanel"], PANELS["InstructorPanel"]], ids=["tuning", "instructor"])
def test_a_duration_off_the_millisecond_grid_is_flown_for_whole_samples(make):
    """T set from code off the 1 ms grid (10.0003 s): the motion takes that long, and the flight
    still lasts a whole number of samples (the panels fly to a multiple of 5 s, 20 s here)."""
    panel = make()
    duration = panel.controls["duration"]
    duration.value = 10.0003
    assert "refused" not in panel.status.value and duration.value == 10.0003
    assert panel.flight.completed and panel.flight.t[-1] == pytest.approx(20.0)
    panel.controls["K_p_xy"].value = 80.0
    assert "refused" not in panel.status.value and panel.flight.completed
    duration.value = 12.0
    assert panel.flight.t[-1] == pytest.approx(20.0)


def test_a_bad_first_value_still_raises_from_the_constructor():
    with pytest.raises(ValueError, match="kappa"):
        allocation_panel.AirframePanel(arm_length=0.3, kappa=float("nan"))

"""The exercise 3 explorer (multirotor_lib.panels.surface_panel): the aero module's numbers, quick redraws."""
import pytest

from multirotor_lib.physics import aero, airframe
from multirotor_lib.panels import surface_panel
from multirotor_lib.physics.dynamics import GRAVITY

OCTO = airframe.octocopter(0.4)


@pytest.fixture(scope="module")
def panel():
    return surface_panel.SurfacePanel(OCTO, mass=4.34)


def test_forces_are_the_aero_modules(panel):
    forces = panel.update(height=0.25, rho=0.1, k1=4.0, k2=0.01)
    assert forces["ceiling lift"] == pytest.approx(4.34 * GRAVITY * (aero.ceiling_effect_ratio(0.25, 0.1, k1=4.0, k2=0.01) - 1))
    ground = aero.ground_plane(0.1)
    assert forces["ground lift"] == pytest.approx(4.34 * GRAVITY * (aero.level_thrust_ratio(OCTO, ground, -0.25) - 1))
    assert forces["ground roll moment"] < 0 < forces["ceiling roll moment"]
    assert "0.25 m from the surface" in panel.status.value


def test_moving_the_distance_keeps_the_curves_axis(panel):
    panel.update(height=0.5, rho=0.12, k1=3.0, k2=0.0)
    limits = panel.curves_axis.get_ylim()
    before = panel.png
    panel.controls["height"].value = 0.15             # what releasing the slider does
    assert panel.png != before
    assert panel.curves_axis.get_ylim() == limits, "the curves do not change with the distance: only the marker moves"


@pytest.mark.parametrize("height", [0.15, 0.4, 1.0])
def test_each_unit_has_its_own_axis_spanning_its_bars(panel, height):
    """Newtons and newton metres on separate, labelled axes; even the 0.02 N m moment keeps a visible
    share of its axis: over 1/BAR_FILL with its room (kept limits until then: a drag is a quick redraw)."""
    forces = panel.update(height=height, rho=0.12, k1=3.0, k2=0.0)
    assert "[N]" in panel.lift_axis.get_ylabel() and "[N m]" in panel.moment_axis.get_ylabel()
    for axis, kind in ((panel.lift_axis, "lift"), (panel.moment_axis, "moment")):
        low, high = axis.get_ylim()
        values = [v for name, v in forces.items() if kind in name]
        assert low <= min(values + [0.0]) and max(values) <= high
        spread = max(values + [0.0]) - min(values + [0.0])
        assert 1.6 * spread > (high - low) / surface_panel.BAR_FILL, f"{kind}: the bars are lost in the axis' span"
    shown = {name: text.get_text() for name, text in panel.values.items()}
    assert shown["ground roll moment"] == f"{forces['ground roll moment']:+.3f}"


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="mass"):
        surface_panel.SurfacePanel(OCTO, mass=0.0)
    with pytest.raises(ValueError, match="outside"):
        surface_panel.SurfacePanel(OCTO, mass=1.0, height=2.0)


@pytest.mark.parametrize("settings", [{}, {"height": 0.15}, {"height": 1.0}, {"height": 0.15, "rho": 0.15},
                                      {"height": 0.6, "rho": 0.05, "k1": 8.0, "k2": 0.1}])
def test_bar_values_clear_every_bar_and_stay_in_their_axes(settings):
    """Issue 28: a value written at its bar's end overlapped the bar; each sits LABEL_GAP beyond it."""
    from multirotor_lib.panels.surface_panel import SurfacePanel
    panel = SurfacePanel(airframe.octocopter(0.4), mass=4.34, height=0.3, rho=0.12)
    panel.update(**settings)
    panel.live.canvas.draw()
    renderer = panel.live.canvas.get_renderer()
    for name, label in panel.values.items():
        box = label.get_window_extent(renderer)
        assert box.width > 0 and label.get_text(), f"{name}: no value written"
        for other, bar in panel.bars.items():
            assert not box.overlaps(bar.get_window_extent(renderer)), f"{name}'s value overlaps the {other} bar"
        inside = label.axes.get_window_extent(renderer)
        assert inside.y0 <= box.y0 and box.y1 <= inside.y1, f"{name}'s value leaves its axes"


def test_bar_values_stay_clear_through_a_distance_drag():
    """Kept limits (the quick redraw) must still leave room for every value beyond its bar."""
    import numpy as np
    from multirotor_lib.panels.surface_panel import SurfacePanel
    panel = SurfacePanel(airframe.octocopter(0.4), mass=4.34, height=1.0, rho=0.15)
    for height in np.arange(1.0, 0.149, -0.05):
        panel.update(height=round(float(height), 2))
        panel.live.canvas.draw()
        renderer = panel.live.canvas.get_renderer()
        for name, label in panel.values.items():
            box, inside = label.get_window_extent(renderer), label.axes.get_window_extent(renderer)
            assert not any(box.overlaps(bar.get_window_extent(renderer)) for bar in panel.bars.values()), \
                f"at {height:.2f} m {name}'s value overlaps a bar"
            assert inside.y0 <= box.y0 and box.y1 <= inside.y1, f"at {height:.2f} m {name}'s value leaves its axes"

"""The exercise 1 explorers (multirotor_lib.panels.allocation_panel): the allocation module's answers, drawn."""
import numpy as np
import pytest

from multirotor_lib.physics import airframe, allocation
from multirotor_lib.panels import allocation_panel


def test_airframe_panel_analyses_what_it_draws():
    panel = allocation_panel.AirframePanel(arm_length=0.3, kappa=0.02)
    planar = panel.png
    result = panel.update(name="hexarotor", labelling="counterclockwise", tilt_deg=15.0)
    frame = airframe.preset("hexarotor", 0.3, labelling="counterclockwise", tilt=np.radians(15.0))
    assert result.rank == allocation.analyse(frame, 1.0, 0.02).rank == 6
    assert panel.airframe.n_rotors == 6 and panel.png != planar
    assert "A =" in panel.matrix.value and "rank" in panel.status.value
    with pytest.raises(ValueError, match="kappa"):
        allocation_panel.AirframePanel(arm_length=0.3, kappa=-1.0)


def test_rotor_speed_panel_reports_rather_than_clips():
    octo = airframe.octocopter(0.3)
    panel = allocation_panel.RotorSpeedPanel(octo, c_T=1.2e-5, c_Q=2e-7, mass=2.0)
    hover = panel.update()
    assert np.allclose([bar.get_height() for bar in panel.bars], hover.squared_speeds)
    yaw = panel.update(tau_z=0.4)
    assert not yaw.feasible and "violated" in panel.status.value
    assert min(bar.get_height() for bar in panel.bars) < 0, "an infeasible speed is drawn as asked, not clipped"
    low, high = panel.axes.get_ylim()
    assert low < min(yaw.squared_speeds) and max(yaw.squared_speeds) < high


def test_a_new_tilt_redraws_only_the_airframe_and_looks_like_a_full_draw():
    import io

    import PIL.Image
    panel = allocation_panel.AirframePanel(arm_length=0.3, kappa=0.0167, name="tilted_hexarotor")
    panel.update(tilt_deg=25.0)
    assert panel.live._background is not None and panel.live.live_artists, "a tilt is a quick redraw"
    quick = np.asarray(PIL.Image.open(io.BytesIO(panel.picture))).astype(int)
    panel.live.canvas.draw()
    full = np.asarray(panel.live.canvas.buffer_rgba())[..., :3].astype(int)
    assert (np.abs(quick - full).max(axis=-1) > 40).mean() < 0.005, "stale arrows or a stale axis would differ"
    tilted = panel.picture
    panel.update(tilt_deg=0.0)
    assert panel.picture != tilted
    fresh = allocation_panel.AirframePanel(arm_length=0.3, kappa=0.0167, name="tilted_hexarotor", tilt_deg=0.0)
    assert [len(panel.axes.texts), len(panel.axes.lines), len(panel.axes.patches)] == \
        [len(fresh.axes.texts), len(fresh.axes.lines), len(fresh.axes.patches)], "old artists removed, not drawn twice"

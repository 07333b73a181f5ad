"""The exercise 1 explorers (multirotor_lib.panels.allocation_panel): the allocation module's answers, drawn."""
import re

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
    assert "<i>A</i>&nbsp;=" in panel.matrix.value and "rank" in panel.status.value
    assert panel.matrix.value.count("<tr>") == 4 and panel.matrix.value.count("<td") == 4 * 6, "4 x 6, one cell each"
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


@pytest.mark.parametrize("tilt_deg", [1.0, 2.0, 4.0])
def test_small_tilts_show_in_the_arm_views_true_and_exaggerated(tilt_deg):
    """Issue 28: from above, tilts of 1-4° looked alike; the arm views draw each at its angle and x10."""
    panel = allocation_panel.AirframePanel(arm_length=0.3, kappa=0.0167, name="tilted_hexarotor", tilt_deg=tilt_deg)
    views = panel.arm_views
    assert np.allclose(panel.tilts, [tilt_deg, -tilt_deg]), "rotors 1 and 2 alternate +-beta about their arms"
    for k, sign in enumerate((1, -1)):
        x, y = (np.asarray(v) for v in views.axes_true[k].get_data())
        assert np.degrees(np.arctan2(x[1] - x[0], y[1] - y[0])) == pytest.approx(sign * tilt_deg)
        x, y = (np.asarray(v) for v in views.axes_big[k].get_data())
        assert np.degrees(np.arctan2(x[1] - x[0], y[1] - y[0])) == pytest.approx(10 * sign * tilt_deg)
        assert views.labels[k].get_text() == f"rotor {k + 1}: {sign * tilt_deg:+.1f}°"
    assert "exaggerated" in views.ax.get_title()


def test_one_degree_more_tilt_moves_the_exaggerated_axis_by_pixels():
    panel = allocation_panel.AirframePanel(arm_length=0.3, kappa=0.0167, name="tilted_hexarotor", tilt_deg=1.0)
    line = panel.arm_views.axes_big[0]

    def tip():
        panel.live.canvas.draw()
        return line.get_transform().transform(np.column_stack(line.get_data()))[-1]
    one = tip()
    panel.update(tilt_deg=2.0)
    assert np.abs(tip() - one).max() > 5, "1° -> 2° must move the dashed axis visibly (10° drawn)"
    panel.update(tilt_deg=60.0)
    assert len(line.get_xdata()) == 0, "x10 of 60° is beyond 85°: only the true axis is drawn"


@pytest.mark.parametrize("command", [{}, {"tau_z": 0.4}, {"tau_x": 2.0}, {"u_T": 60.0}])
def test_rotor_speed_legend_covers_no_bar(command):
    """Issue 28: the "hover" legend sat on rotor 8's bar; it now sits above the axes."""
    panel = allocation_panel.RotorSpeedPanel(airframe.octocopter(0.3), c_T=1.2e-5, c_Q=2e-7, mass=2.0)
    panel.update(**command)
    panel.live.canvas.draw()
    legend = panel.axes.get_legend().get_window_extent()
    for number, bar in enumerate(panel.bars, start=1):
        assert not legend.overlaps(bar.get_window_extent()), f"the legend covers rotor {number}'s bar"
    assert legend.y0 >= panel.axes.get_window_extent().y1 - 1, "above the axes, not inside"


def test_matrix_html_shows_the_entries_rounded_and_no_math_to_typeset():
    """The panel's matrix is an HTML table (a tilt step no longer has the browser run MathJax again,
    issue 28): entries to 3 significant figures with a real minus sign, round-off as 0, NaN and inf kept."""
    text = allocation_panel.matrix_html([[1.23456, -0.5, 1e-20], [np.nan, np.inf, -np.inf]])
    cells = re.findall(r"<td[^>]*>([^<]*)</td>", text)
    assert cells == ["1.23", "\u22120.5", "0", "NaN", "\u221e", "\u2212\u221e"]
    assert "$" not in text and "\\" not in text
    with pytest.raises(ValueError, match="2-D"):
        allocation_panel.matrix_html([1.0, 2.0])

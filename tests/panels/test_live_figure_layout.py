"""A menu switch redraws quickly and still right (issue 28): the kept layout and what it draws.

``LiveFigure`` solves the constrained layout once per figure geometry and keeps the axes where they
are while the labels fit the room the layout left them (about 60 % of a whole-figure draw saved).
A kept layout must never show stale content or cut labels:

* the picture after a menu switch (the fast path: background drawn with the kept layout, the live
  lines blitted over it) equals, within a few pixels, a panel built from scratch at the same
  settings and drawn with the same axes positions;
* every axes' labels lie inside the figure and clear of the other axes, at every option;
* labels that outgrow their room solve the layout again; narrower ones keep it;
* when only some axes' limits moved, only those are drawn again: the picture is still the whole figure's.
"""
import numpy as np
import pytest

from multirotor_lib.experiments import scenarios
from multirotor_lib.panels import allocation_panel, comparison_panel, tuning_panel
from multirotor_lib.panels.widgets import LiveFigure, _overlap
from multirotor_lib.physics import airframe

#: Pixels (of the RGB picture) allowed to differ by more than ``LEVEL`` between the fast path and a
#: from-scratch draw: lines blitted over the background and drawn in z-order antialias a little apart.
MAX_DIFFERING = 0.003
LEVEL = 48


def _pixels(live):
    """The figure as drawn on the canvas (not the JPEG), an (h, w, 3) array of int16."""
    return np.asarray(live.canvas.buffer_rgba())[..., :3].astype(np.int16).copy()


def _from_scratch(make, settings, like):
    """A panel built at ``settings``, its axes put where ``like``'s are, with their limits (which depend
    on the way there: an axis keeps its limits while the data fill enough of it), and drawn whole."""
    fresh = make(**settings)
    figure = fresh.live.figure
    figure.set_layout_engine("none")
    for ax, model in zip(figure.axes, like.figure.axes):
        ax.set_position(model.get_position(original=True))
        ax.set_xlim(model.get_xlim())
        ax.set_ylim(model.get_ylim())
    fresh.live.canvas.draw()
    return _pixels(fresh.live)


def _assert_same_picture(shown, scratch, what):
    differing = (np.abs(shown - scratch).max(axis=-1) > LEVEL).mean()
    assert differing <= MAX_DIFFERING, (
        f"{what}: {100 * differing:.2f} % of the pixels differ from a from-scratch draw (stale content?)")


def _assert_labels_clear(live, what):
    """Every axes' decorations (tick labels, labels, title, legend) inside the figure, and no two axes'
    decorations overlapping."""
    figure = live.figure
    renderer = live.canvas.get_renderer()
    frame = figure.bbox
    boxes = [(ax, ax.get_tightbbox(renderer)) for ax in figure.axes]
    for k, (ax, box) in enumerate(boxes):
        assert (box.x0 >= -0.5 and box.y0 >= -0.5 and box.x1 <= frame.x1 + 0.5 and box.y1 <= frame.y1 + 0.5), (
            f"{what}: axes {k} ({ax.get_ylabel() or ax.get_title()!r}) is cut at the figure's edge: "
            f"{np.round(box.extents)} in {np.round(frame.extents)}")
        for j, (other, other_box) in enumerate(boxes[k + 1:], start=k + 1):
            if _overlap(ax.bbox, other.bbox) > 0:
                continue            # a twin (same frame) or an inset: they share pixels by design
            overlap = min(min(box.x1, other_box.x1) - max(box.x0, other_box.x0),
                          min(box.y1, other_box.y1) - max(box.y0, other_box.y0))
            assert overlap <= 0.5, f"{what}: axes {k} and {j} overlap by {overlap:.1f} px"


def _tour(panel, menu, options, make, fixed, *, check_pixels):
    """Every option of ``menu`` in turn, twice round; each picture checked."""
    live = panel.live
    fast = live.layout_solves_skipped + live.axes_redraws
    for lap in (1, 2):
        for option in options:
            panel.update(**{menu: option})
            what = f"{menu} = {option!r} (lap {lap})"
            _assert_labels_clear(live, what)
            if check_pixels and lap == 2:
                _assert_same_picture(_pixels(live), _from_scratch(make, {**fixed, menu: option}, live), what)
    assert live.layout_solves_skipped + live.axes_redraws > fast, (
        f"{menu}: no switch kept the layout (the fast path never ran)")
    return live


@pytest.fixture(scope="module")
def comparison():
    return comparison_panel.ComparisonPanel(number=3, kind="geometric")


def test_scenario_menu_keeps_the_layout_and_shows_the_new_flight(comparison):
    """02's scenario menu: each scenario's picture as a fresh panel draws it; labels never cut; the
    second time round no switch solves the layout."""
    comparison.update(kind="geometric", number=3)
    live = _tour(comparison, "number", list(scenarios.SCENARIO_TITLES), comparison_panel.ComparisonPanel,
                 {"kind": "geometric"}, check_pixels=False)
    solves = live.layout_solves
    _tour(comparison, "number", list(scenarios.SCENARIO_TITLES), comparison_panel.ComparisonPanel,
          {"kind": "geometric"}, check_pixels=True)
    assert live.layout_solves == solves, "every scenario has been shown: its labels fit the room already made"


def test_a_panel_just_built_visits_every_scenario_without_solving_the_layout():
    """The panel made room for every scenario's labels while it was built (``make_room_for``):
    a student's first round of the scenario menu solves the layout nowhere (it solved it on 3 of
    the 7 first visits, ~100-270 ms each, before)."""
    panel = comparison_panel.ComparisonPanel(number=3, kind="geometric")
    solves = panel.live.layout_solves
    for number in scenarios.SCENARIO_TITLES:
        panel.update(number=number)
        _assert_labels_clear(panel.live, f"scenario {number}, first visit")
    assert panel.live.layout_solves == solves, "a first visit of a scenario solved the layout again"


def test_controller_menu_shows_the_new_run(comparison):
    """02's controller menu moves some of the four axes' limits: only those are drawn again, each in
    its room; the picture must still be the whole figure's."""
    comparison.update(number=2, kind="geometric")
    redraws = comparison.live.axes_redraws
    _tour(comparison, "kind", ["hierarchical", "passivity", "geometric"], comparison_panel.ComparisonPanel,
          {"number": 2}, check_pixels=True)
    assert comparison.live.axes_redraws > redraws, "some switch should have drawn only the axes that moved"


def test_instructor_scenarios_redraw_an_axes_with_its_twin():
    """The instructor view's scenario menu: where only the u_T axis moved, it is drawn again with its
    twin (|τ|, same frame) and nothing else; every picture still the whole figure's."""
    make = lambda **s: tuning_panel.InstructorPanel(**s)  # noqa: E731
    panel = make()
    panel.ghost_mode.value = "off"          # a panel built at a scenario has no previous flight to show
    redraws = panel.live.axes_redraws
    _tour(panel, "scenario", list(tuning_panel.SCENARIOS), make, {}, check_pixels=True)
    assert panel.live.axes_redraws > redraws, "no scenario switch drew only the moved axes and their twins"


def test_airframe_menu_keeps_the_layout_and_draws_the_new_airframe():
    make = lambda **s: allocation_panel.AirframePanel(arm_length=0.3, kappa=0.0167, **s)  # noqa: E731
    panel = make(tilt_deg=12.0)
    _assert_labels_clear(panel.live, "the first picture")     # its title and x label were cut (aspect 'equal')
    _tour(panel, "name", list(airframe.PRESETS), make, {"tilt_deg": 12.0}, check_pixels=True)
    panel.update(name="hexarotor")
    _tour(panel, "labelling", ["counterclockwise", "clockwise"], make, {"tilt_deg": 12.0, "name": "hexarotor"},
          check_pixels=True)


def _one_axes_figure():
    live = LiveFigure(figsize=(4.0, 3.0))
    ax = live.figure.subplots()
    line = live.plot(ax, [0.0, 1.0], [0.0, 1.0])
    ax.set_ylabel("y [units]")
    ax.set_xlabel("t [s]")
    return live, ax, line


def test_wider_tick_labels_solve_the_layout_again_narrower_keep_it():
    live, ax, line = _one_axes_figure()
    live.fit_limits(ax, "y", 0.0, 1.0)
    live.show()
    assert live.layout_solves >= 1
    solves, skipped = live.layout_solves, live.layout_solves_skipped
    line.set_ydata([0.0, 2.0])
    live.fit_limits(ax, "y", 0.0, 2.0)           # labels "0.0".."2.0": as wide as before
    live.show()
    assert (live.layout_solves, live.layout_solves_skipped) == (solves, skipped + 1)
    line.set_ydata([-123456.0, 654321.0])
    live.fit_limits(ax, "y", -123456.0, 654321.0)     # "−200000" ... "600000": wider, must not be cut
    live.show()
    assert live.layout_solves > solves, "wider tick labels must move the axes"
    _assert_labels_clear(live, "wide tick labels")
    solves = live.layout_solves
    line.set_ydata([0.0, 1.0])
    live.fit_limits(ax, "y", 0.0, 1.0)
    live.show()
    assert live.layout_solves == solves, "narrower tick labels fit the room the wide ones had"
    _assert_labels_clear(live, "narrow tick labels again")


def test_kept_layout_draws_what_a_full_draw_draws():
    """After new limits on a kept layout, the picture is the figure as matplotlib draws it whole."""
    live, ax, line = _one_axes_figure()
    live.show()
    line.set_ydata([0.0, 3.0])
    live.fit_limits(ax, "y", 0.0, 3.0)
    live.show()
    shown = _pixels(live)
    live.canvas.draw()        # everything visible, in z-order, at the kept positions
    _assert_same_picture(shown, _pixels(live), "new y limits")


def test_only_the_axes_that_moved_are_drawn_again():
    live = LiveFigure(figsize=(6.0, 3.0))
    left, right = live.figure.subplots(1, 2)
    lines = [live.plot(ax, [0.0, 1.0], [0.0, 1.0]) for ax in (left, right)]
    for ax, name in ((left, "left [m]"), (right, "right [m]")):
        ax.set_ylabel(name)
    live.show()
    lines[1].set_ydata([0.0, 5.0])
    live.fit_limits(right, "y", 0.0, 5.0)
    redraws = live.axes_redraws
    live.show()
    assert live.axes_redraws == redraws + 1 and right.get_ylim()[1] > 5.0
    shown = _pixels(live)
    live.canvas.draw()
    _assert_same_picture(shown, _pixels(live), "the right axes drawn alone")
    assert np.array_equal(shown[:, :200], _pixels(live)[:, :200]), "the left axes' pixels are the whole draw's"
    lines[1].set_ydata([-1e6, 1e6])              # "−1000000": wider than the room, the layout is solved
    live.fit_limits(right, "y", -1e6, 1e6)
    solves = live.layout_solves
    live.show()
    assert live.layout_solves > solves
    _assert_labels_clear(live, "wide labels on the right axes")


def test_relayout_and_a_new_size_solve_again():
    live, ax, _ = _one_axes_figure()
    live.show()
    solves = live.layout_solves
    live.show(relayout=True)
    assert live.layout_solves > solves
    solves = live.layout_solves
    live.figure.set_size_inches(5.0, 3.0)
    live.canvas.draw_idle()
    live.show(full=True)
    assert live.layout_solves > solves, "a new figure size is a new geometry"
    _assert_labels_clear(live, "a new size")

"""The exercise 2 explorer (multirotor_lib.panels.comparison_panel): the harness's flights, shown honestly."""
import re

import numpy as np
import pytest

from multirotor_lib.experiments import comparison, scenarios
from multirotor_lib.panels import comparison_panel


@pytest.fixture(scope="module")
def panel():
    return comparison_panel.ComparisonPanel(number=3, kind="geometric")


def test_panel_flies_what_the_harness_flies(panel):
    flown = panel.update(number=6, kind="passivity", omega_p=2.5, sigma_ratio=0.8)
    tuning = comparison.LoopDesign(omega_p=2.5, sigma_ratio=0.8)
    expected = comparison.run(scenarios.scenario_flight(6), "passivity", tuning=tuning)
    assert np.array_equal(flown.result.p, expected.result.p)
    assert flown.metrics.peak_position_error == expected.metrics.peak_position_error
    assert panel.settings()["omega_p"] == 2.5 and "passivity" in panel.status.value
    assert "<table" in panel.table.value and "</table>" in panel.table.value


def test_a_stopped_run_is_marked_where_it_stopped(panel):
    flown = panel.update(number=3, kind="hierarchical", omega_p=3.0, sigma_ratio=0.5)
    assert flown.metrics.outcome == "singularity"
    assert f"t = {flown.metrics.t_stop:.3f} s" in panel.status.value
    for stop in panel.stops:
        assert list(stop.get_xdata()) == [flown.result.t[-1]]
    assert panel.axes[0].get_xlim() == (0.0, scenarios.scenario_flight(3).t_final), \
        "the time axis spans the whole scenario, so the stop shows how early it came"
    before = panel.png
    panel.controls["kind"].value = "geometric"       # what choosing in the menu does
    assert panel.run.metrics.outcome == "completed" and panel.png != before
    assert all(len(stop.get_xdata()) == 0 for stop in panel.stops)


def test_bad_settings_name_what_is_expected(panel):
    with pytest.raises(TypeError, match="unknown settings"):
        panel.update(K_p=3.0)


@pytest.mark.parametrize("kind, idle", [
    ("geometric", {"sigma_ratio", "filter_frequency", "attitude_feedforward"}),
    ("hierarchical", {"sigma_ratio"}),
    ("passivity", set()),
    ("passivity+estimator", set()),
])
def test_controls_without_effect_are_disabled_and_explained(panel, kind, idle):
    panel.update(number=6, kind=kind)
    disabled = {name for name in comparison_panel.TUNING_FIELDS if panel.controls[name].disabled}
    assert disabled == idle
    for name in idle:
        assert comparison_panel.WHY_NOT[name] in panel.note.value
    assert (panel.note.value == "") == (not idle)


@pytest.mark.parametrize("name, value", [("sigma_ratio", 1.5), ("filter_frequency", 200.0),
                                         ("attitude_feedforward", False)])
def test_disabled_controls_really_have_no_effect(panel, name, value):
    # the reason to grey them out: moving them leaves the geometric flight unchanged ...
    base = panel.update(number=6, kind="geometric", sigma_ratio=0.5, filter_frequency=50.0,
                        attitude_feedforward=True).result.p
    assert np.array_equal(panel.update(**{name: value}).result.p, base)
    # ... while each one changes the flight of a controller it applies to
    reset = dict(sigma_ratio=0.5, filter_frequency=50.0, attitude_feedforward=True)
    before = panel.update(kind="passivity", **reset).result.p
    assert not np.array_equal(panel.update(**{name: value}).result.p, before)
    panel.update(**reset)


def test_metrics_table_html_keeps_numbers_on_one_line_and_variants_to_a_few():
    """Exercise 2's tables: numbers never wrap, variant labels wrap at spaces in a column at least
    9 em wide (not into five-line cells, not wider than the page: issue 28); numbers right-aligned."""
    result = scenarios.scenario_6_inner_loop_bandwidth(fast=True)
    html = result.table._repr_html_()
    cells = re.findall(r"<t[dh] style='([^']*)'>([^<]*)</t[dh]>", html)
    variants = [style for style, text in cells if text.startswith("omega_a/omega_p")]
    assert cells and variants and all("white-space:nowrap" in style for style, _ in cells if style not in variants)
    variant = variants[0]
    assert "text-align:left" in variant and "white-space:normal;min-width:9em" in variant
    number = next(style for style, text in cells if re.fullmatch(r"-?\d+\.\d+(e-?\d+)?", text))
    assert "text-align:right" in number
    assert "overflow-x:auto" in html, "a table wider than the output area scrolls instead of wrapping"


def test_format_facts_rounds_the_numbers():
    text = comparison_panel.format_facts({"fast plan": {"t_cross": 0.41000000000000003, "duration": 2.213949054683392}})
    assert "0.41000000000000003" not in text and "t_cross: 0.41" in text and "duration: 2.214" in text


def test_metrics_table_headers_put_their_units_on_a_line_of_their_own():
    """Issue 28: scenario 4's 13 columns were wider than a 1440 px page (``min u_T`` cut off); with the
    units under the names the widest header word sets no column's width (browser: test_display_width)."""
    html = scenarios.scenario_6_inner_loop_bandwidth(fast=True).table._repr_html_()
    headers = re.findall(r"<th style='[^']*'>(.*?)</th>", html)
    assert "∫u_T dt<br>[N s]" in headers and "min u_T<br>[N]" in headers and "controller" in headers
    assert all(h.count("<br>") == ("[" in h) for h in headers), "each unit on its own line, nothing else broken"

"""Every control of every panel visibly changes what the panel plots (issue 28).

A redraw is not enough: at the course's nominal flights the errors are 1e-5 to 1e-14, and a gain
move redrew the picture with lines that moved by less than a pixel (notebook 06's K_R 100 -> 75,
K_ω 20 -> 7.5; notebook 05's and the instructor view's gains). Here each panel is built headless
at its default, each control is moved to another valid value (a quarter of the way to the far end
of a slider's range; the next option of a menu; a toggle flipped), and the figure's line data
before and after are compared in the rendered picture's pixels: some line must move by at least
``MIN_PIXELS`` (on a log axis a change of 1e-8 at 1e-14 moves nothing one can see), and in data
by more than ``MIN_RELATIVE`` of its range (not round-off).
"""
import ipywidgets
import numpy as np
import pytest

from multirotor_lib.physics import airframe
from multirotor_lib.experiments import flightlog
from multirotor_lib.panels import (allocation_panel, comparison_panel, estimator_panel, surface_panel,
                                   tilting_panel, tuning_panel)

#: A line must move by this many pixels somewhere in the panel's picture ...
MIN_PIXELS = 2.0
#: ... and its data by more than this fraction of the data's range (log10 of it on a log axis).
MIN_RELATIVE = 1e-3

#: Controls still invisible at their panel's default, each with why (issue 28 lists them as open).
NOT_YET_VISIBLE = {
}

#: Controls that act on some controllers only: at the panel's default they are disabled (a note
#: says why), so the test moves them with a controller that uses them, then goes back.
CONTEXT = {
    ("02 comparison", "sigma_ratio"): {"kind": "passivity"},
    ("02 comparison", "filter_frequency"): {"kind": "hierarchical"},
    ("02 comparison", "attitude_feedforward"): {"kind": "hierarchical"},
}

#: Every panel the notebooks and the instructor view show, at the notebooks' construction.
PANELS = {
    "01 airframe": lambda: allocation_panel.AirframePanel(arm_length=0.3, kappa=0.0167),
    "01 rotor speeds": lambda: allocation_panel.RotorSpeedPanel(airframe.octocopter(0.3), c_T=1.2e-5, c_Q=2e-7,
                                                                 mass=2.0),
    "02 comparison": lambda: comparison_panel.ComparisonPanel(number=3, kind="geometric"),
    "03 surface": lambda: surface_panel.SurfacePanel(airframe.octocopter(0.4), mass=4.34),
    "04 estimator": lambda: estimator_panel.EstimatorPanel(flightlog.synthetic_flight(t_final=30.0)),
    "05 tuning": lambda: tuning_panel.TuningPanel(),
    "06 tilting": lambda: tilting_panel.TiltingPanel(),
    "instructor": lambda: tuning_panel.InstructorPanel(),
}


def other_value(control):
    """A valid value other than the control's: a quarter of the way to the far end of a slider's
    range (snapped to its step), the next option of a menu, the other state of a toggle."""
    if isinstance(control, (ipywidgets.SelectionSlider, ipywidgets.Dropdown, ipywidgets.ToggleButtons,
                            ipywidgets.RadioButtons)):
        options = [option[1] if isinstance(option, tuple) else option for option in control.options]
        k = options.index(control.value)
        return options[(k + 1) % len(options)]
    if isinstance(control, (ipywidgets.Checkbox, ipywidgets.ToggleButton)):
        return not control.value
    if isinstance(control, ipywidgets.FloatLogSlider):
        exponent = np.log(control.value) / np.log(control.base)
        far = control.max if control.max - exponent >= exponent - control.min else control.min
        target = exponent + 0.25 * (far - exponent)
        return float(control.base ** (np.round(target / control.step) * control.step))
    if isinstance(control, (ipywidgets.FloatSlider, ipywidgets.IntSlider)):
        v, low, high = control.value, control.min, control.max
        far = high if high - v >= v - low else low
        target = low + np.round((v + 0.25 * (far - v) - low) / control.step) * control.step
        target = min(max(target, low), high)
        return type(v)(target) if isinstance(control, ipywidgets.IntSlider) else float(target)
    raise TypeError(f"no rule for a {type(control).__name__}: add one here")


def plotted(panel):
    """Per line of the panel's figure: (data x, data y, y on a log axis?, pixels (N, 2)), as drawn."""
    figure = panel.live.figure
    figure.canvas.draw()          # the transforms of the limits now shown
    lines = []
    for ax in figure.axes:
        log = ax.get_yscale() == "log"
        for line in ax.get_lines():
            x = np.asarray(line.get_xdata(), dtype=float)
            y = np.asarray(line.get_ydata(), dtype=float)
            if x.size == 0 or x.shape != y.shape:
                lines.append((x, y, log, None))
                continue
            with np.errstate(invalid="ignore", divide="ignore"):
                pixels = line.get_transform().transform(np.column_stack([x, y]))
            lines.append((x, y, log, pixels))
        for patch in ax.patches:        # bars: their outline, in pixels (data and picture alike)
            verts = np.asarray(patch.get_verts(), dtype=float).reshape(-1, 2)
            lines.append((np.arange(len(verts), dtype=float), verts[:, 1], False, verts))
    return lines


def change(before, after):
    """(largest pixel shift, largest data change over the data's range) over the figure's lines."""
    if len(before) != len(after):
        return np.inf, np.inf           # lines came or went (another airframe: other rotors)
    pixels_moved, relative = 0.0, 0.0
    for (x0, y0, log, p0), (x1, y1, _, p1) in zip(before, after):
        if x0.shape != x1.shape or (x0.size and not np.allclose(x0, x1, rtol=0, atol=1e-12)):
            if x0.size or x1.size:      # another time span or another sampling: the line is a new one
                return np.inf, np.inf
            continue
        if x0.size == 0:
            continue
        both = np.isfinite(y0) & np.isfinite(y1)
        if not np.array_equal(np.isfinite(y0), np.isfinite(y1)):
            return np.inf, np.inf       # samples appeared or vanished (a saturation bar, a stop line)
        if not both.any():
            continue
        a, b = y0[both], y1[both]
        if log:
            a, b = np.log10(np.maximum(a, 1e-300)), np.log10(np.maximum(b, 1e-300))
        span = max(np.ptp(np.concatenate([a, b])), 1e-300)
        relative = max(relative, float(np.abs(a - b).max() / span) if span > 1e-300 else
                       float(np.abs(a - b).max() > 0) * np.inf)
        if p0 is not None and p1 is not None:
            ok = np.isfinite(p0).all(axis=1) & np.isfinite(p1).all(axis=1)
            if ok.any():
                pixels_moved = max(pixels_moved, float(np.abs(p0[ok] - p1[ok]).max()))
    return pixels_moved, relative


@pytest.fixture(scope="module", params=list(PANELS))
def panel_at_default(request):
    return request.param, PANELS[request.param]()


def test_every_control_changes_the_plotted_data_visibly(panel_at_default):
    name, panel = panel_at_default
    failures = []
    assert panel.controls, f"{name} has no controls"
    for control_name, control in panel.controls.items():
        home = control.value
        context = CONTEXT.get((name, control_name), {})
        if context:
            assert control.disabled, f"{name}: {control_name} does nothing at the default: it must be disabled"
            saved = {key: panel.controls[key].value for key in context}
            panel.update(**context)
            assert not control.disabled, f"{name}: {control_name} acts with {context}: it must be enabled"
        before = plotted(panel)
        target = other_value(control)
        assert target != home, f"{name}: {control_name} has no other value"
        panel.update(**{control_name: target})
        after = plotted(panel)
        pixels_moved, relative = change(before, after)
        if pixels_moved < MIN_PIXELS or relative <= MIN_RELATIVE:
            failures.append(f"{control_name} {home!r} -> {target!r}: lines moved {pixels_moved:.2g} px, "
                            f"data by {relative:.2g} of their range")
        panel.update(**{control_name: home})
        if context:
            panel.update(**saved)
    known = {control for panel_name, control in NOT_YET_VISIBLE if panel_name == name}
    shown = [f for f in failures if f.split(" ")[0] not in known]
    assert not shown, f"{name}: controls whose move shows nothing: " + "; ".join(shown)
    assert len(failures) == len(known), f"{name}: now visible, remove from NOT_YET_VISIBLE: {sorted(known)}"


def test_the_tuning_panels_start_tilted_and_the_library_flight_does_not():
    """The panels start 20° off their attitude (every gain acts); the course's flight starts on its path."""
    from multirotor_lib.experiments import tuning
    assert tuning.DEFAULTS["start_tilt"] == 0.0 and tuning.PANEL_START["start_tilt"] == 20.0
    for panel in (tuning_panel.TuningPanel(), tuning_panel.InstructorPanel()):
        assert panel.controls["start_tilt"].value == 20.0
        angle = np.degrees(np.arccos((np.trace(panel.flight.R[0]) - 1.0) / 2.0))
        assert abs(angle - 20.0) < 1e-9 and panel.flight.completed
        assert np.abs(panel.flight.e_p[-1]).max() < 1e-6, "the seed's gains recover from the start tilt"


def test_the_rotor_limit_scenario_starts_on_its_path_and_the_others_tilted():
    """A 20° start with thrust limits of 0.5-4 N per rotor is lost (the yaw-last mixer has no yaw left):
    the scenario moves the start tilt to 0 and the next scenario back to the panels' start."""
    panel = tuning_panel.InstructorPanel()
    panel.scenario.value = "rotor-speed limits"
    assert panel.controls["start_tilt"].value == 0.0 and np.abs(panel.flight.e_p[-1]).max() < 0.1
    panel.scenario.value = "mass error"
    assert panel.controls["start_tilt"].value == 20.0

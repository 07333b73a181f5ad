"""Slider -> redrawn picture, in the kernel: what each control of each panel costs, and where it goes.

    python benchmarks/bench_sliders.py              # every panel, every control, 5 moves each
    python benchmarks/bench_sliders.py --repeat 9 --panel tuning

For each control of each notebook panel (and the instructor view) the script moves the control
the way a key press on the slider does (one step up, then back, alternately) and prints the median
time of ``panel.update`` split into

* ``compute``: what the panel's ``redraw`` does before drawing (re-plan, re-simulate, re-estimate),
* ``draw``: the figure (``LiveFigure.show``: a quick blit, or a full draw when the axes moved),
* ``png``: encoding the picture,

and how many of the moves needed a full draw (in brackets: how many times a draw solved the constrained
layout again, which ``LiveFigure`` does only when the labels outgrow the room it left; then how many
drew only the axes whose limits moved). Then the moves of :data:`RELEASES`: a drag released far
from where it began, and a first move on a panel just built. The browser adds the widget round trip and the image
decode on top (about 100 ms measured by tests/project/test_browser.py's latency log); the goal is
<= 150 ms from the key press to the redrawn plot, so the kernel's part should stay under ~50 ms.
Prints figures only; asserts nothing.
"""
import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402


def machine():
    """One line naming the machine the figures come from."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    load = " ".join(f"{x:.1f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "?"
    return (f"{cpu}, {os.cpu_count()} cores, load average {load}; Python {platform.python_version()}, "
            f"{platform.system()} {platform.release()}")


def panels():
    """(name, factory) of every panel the notebooks and the instructor view show."""
    from multirotor_lib.physics import airframe
    from multirotor_lib.experiments import flightlog
    from multirotor_lib.panels import (allocation_panel, comparison_panel, estimator_panel, surface_panel,
                                       tilting_panel, tuning_panel)
    octo = airframe.octocopter(0.4)
    return [
        ("01 airframe", lambda: allocation_panel.AirframePanel(arm_length=0.3, kappa=0.0167)),
        ("01 rotor speeds", lambda: allocation_panel.RotorSpeedPanel(airframe.octocopter(0.3), c_T=1.2e-5,
                                                                      c_Q=2e-7, mass=2.0)),
        ("02 comparison", lambda: comparison_panel.ComparisonPanel(number=3, kind="geometric")),
        ("03 surface", lambda: surface_panel.SurfacePanel(octo, mass=4.34)),
        ("04 estimator", lambda: estimator_panel.EstimatorPanel(flightlog.synthetic_flight(t_final=30.0))),
        ("05 tuning", lambda: tuning_panel.TuningPanel()),
        ("06 tilting", lambda: tilting_panel.TiltingPanel()),
        ("instructor", lambda: tuning_panel.InstructorPanel()),
    ]


#: The moves issue 28 timed in the browser, beyond one key press: (panel, control, values, fresh).
#: A drag releases far from where it started (06's final roll across its range); ``fresh``: each
#: move on a panel just built, as a first move is (05's T).
RELEASES = [
    ("06 tilting", "roll_f", (60.0, 30.0, 0.0, -30.0, -60.0, 45.0, 75.0, 10.0, 45.0), False),
    ("05 tuning", "duration", (25.0, 10.0, 40.0, 30.5, 15.0), True),
    ("instructor", "duration", (25.0, 10.0, 40.0, 30.5, 15.0), True),
]

#: Menus timed as well (the next option, then back; then every option in turn, twice round): notebook
#: 01's airframe and 02's controller and scenario switches (issue 28: 272-303 ms in the browser), and the
#: instructor view's scenario menu.
MENUS = {"01 airframe": ("name", "labelling"), "02 comparison": ("number", "kind"), "instructor": ("scenario",)}
#: Drags timed as well: a release this far from the start (issue 28: 03's distance drag, 343 ms).
DRAGS = {"03 surface": {"height": 0.2}, "01 airframe": {"tilt_deg": 10.0}}


def menu_neighbour(control):
    """The next option of a menu (the first after the last)."""
    options = [option[1] if isinstance(option, tuple) else option for option in control.options]
    return options[(options.index(control.value) + 1) % len(options)]


def drag_neighbour(control, distance):
    """The value ``distance`` up (or down, near the top) the slider."""
    up = control.value + distance
    return float(up if up <= control.max else control.value - distance)


def neighbour(control):
    """The value one key press away (ArrowRight, or ArrowLeft at the end), or None for a menu."""
    import ipywidgets
    if isinstance(control, ipywidgets.SelectionSlider):
        options = [value for _, value in control.options]
        k = options.index(control.value)
        return options[k + 1] if k + 1 < len(options) else options[k - 1]
    if isinstance(control, ipywidgets.FloatLogSlider):
        exponent = np.log(control.value) / np.log(control.base)
        up = exponent + control.step
        return float(control.base ** (up if up <= control.max else exponent - control.step))
    if isinstance(control, (ipywidgets.FloatSlider, ipywidgets.IntSlider)):
        up = control.value + control.step
        return type(control.value)(up if up <= control.max else control.value - control.step)
    return None


class Timer:
    """Wraps a panel's compute and draw steps to time them separately."""

    def __init__(self, panel):
        self.panel, self.parts = panel, {"draw": 0.0, "png": 0.0}
        live = panel.live
        show, self._full = live.show, 0

        def timed_show(*args, **kwargs):
            start = time.perf_counter()
            full = kwargs.get("full") or live._limits_moved or live._background is None
            self._full += bool(full)
            result = show(*args, **kwargs)
            self.parts["draw"] += time.perf_counter() - start
            return result
        live.show = timed_show
        import PIL.Image
        save = PIL.Image.Image.save

        def timed_save(image, *args, **kwargs):
            start = time.perf_counter()
            result = save(image, *args, **kwargs)
            self.parts["png"] += time.perf_counter() - start
            return result
        self._save, self._timed_save = save, timed_save

    def move(self, name, value):
        """(total, compute, draw, png, full draws, layout solves, axes-only draws) of one ``update(name=value)`` [s]."""
        import PIL.Image
        self.parts.update(draw=0.0, png=0.0)
        self._full = 0
        solves = getattr(self.panel.live, "layout_solves", 0)
        alone = getattr(self.panel.live, "axes_redraws", 0)
        PIL.Image.Image.save = self._timed_save
        try:
            start = time.perf_counter()
            self.panel.update(**{name: value})
            total = time.perf_counter() - start
        finally:
            PIL.Image.Image.save = self._save
        draw, png = self.parts["draw"], self.parts["png"]
        return (total, total - draw, draw - png, png, self._full, getattr(self.panel.live, "layout_solves", 0) - solves,
                getattr(self.panel.live, "axes_redraws", 0) - alone)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=5, help="moves per control (default 5)")
    parser.add_argument("--panel", default="", help="only panels whose name contains this text")
    args = parser.parse_args(argv)
    print(f"machine: {machine()}")
    print(f"median of {args.repeat} moves per control, milliseconds in the kernel "
          f"(the browser adds ~100 ms)\n")
    print(f"{'panel':16s} {'control':22s} {'total':>7s} {'compute':>8s} {'draw':>6s} {'png':>5s}  full draws (layout solved; axes only)")
    worst = []
    for name, make in panels():
        if args.panel not in name:
            continue
        start = time.perf_counter()
        panel = make()
        built = time.perf_counter() - start
        timer = Timer(panel)
        moves = [(control_name, control_name, neighbour(control)) for control_name, control in panel.controls.items()]
        moves += [(control_name, f"{control_name} (menu)", menu_neighbour(panel.controls[control_name]))
                  for control_name in MENUS.get(name, ())]
        moves += [(control_name, f"{control_name} drag {distance:g}",
                   drag_neighbour(panel.controls[control_name], distance))
                  for control_name, distance in DRAGS.get(name, {}).items()]
        for control_name, label, other in moves:
            if other is None:
                continue
            home = panel.controls[control_name].value
            rows = [timer.move(control_name, other if k % 2 == 0 else home) for k in range(args.repeat)]
            panel.update(**{control_name: home})
            total, compute, draw, png = (1e3 * statistics.median(r[i] for r in rows) for i in range(4))
            fulls, solves = sum(r[4] for r in rows), sum(r[5] for r in rows)
            worst.append((total, name, label))
            print(f"{name:16s} {label:22s} {total:7.0f} {compute:8.0f} {draw:6.0f} {png:5.0f}  "
                  f"{fulls}/{len(rows)} ({solves}; {sum(r[6] for r in rows)})")
        for control_name in MENUS.get(name, ()):
            # every option in turn, twice round: the first lap may solve the layout again where labels grow
            control = panel.controls[control_name]
            home = control.value
            options = [option[1] if isinstance(option, tuple) else option for option in control.options]
            tour = options[options.index(home) + 1:] + options[:options.index(home) + 1]
            for lap in (1, 2):
                rows = [timer.move(control_name, option) for option in tour]
                total, compute, draw, png = (1e3 * statistics.median(r[i] for r in rows) for i in range(4))
                label = f"{control_name} tour, lap {lap}"
                worst.append((total, name, label))
                print(f"{name:16s} {label:22s} {total:7.0f} {compute:8.0f} {draw:6.0f} {png:5.0f}  "
                      f"{sum(r[4] for r in rows)}/{len(rows)} ({sum(r[5] for r in rows)}; {sum(r[6] for r in rows)})  "
                      f"(slowest {1e3 * max(r[0] for r in rows):.0f} ms)")
        print(f"{'':16s} (panel built in {1e3 * built:.0f} ms)")
    factories = dict(panels())
    for name, control_name, values, fresh in RELEASES:
        if args.panel not in name:
            continue
        panel = None
        rows = []
        for value in values:
            if fresh or panel is None:
                panel = factories[name]()
                timer = Timer(panel)
            rows.append(timer.move(control_name, value))
        total, compute, draw, png = (1e3 * statistics.median(r[i] for r in rows) for i in range(4))
        slowest = 1e3 * max(r[0] for r in rows)
        label = f"{control_name} {'first move' if fresh else 'drag'}"
        worst.append((total, name, label))
        print(f"{name:16s} {label:22s} {total:7.0f} {compute:8.0f} {draw:6.0f} {png:5.0f}  "
              f"{sum(r[4] for r in rows)}/{len(rows)} ({sum(r[5] for r in rows)}; {sum(r[6] for r in rows)})  (slowest {slowest:.0f} ms; to {', '.join(f'{v:g}' for v in values)})")
    worst.sort(reverse=True)
    print("\nslowest controls: " + ", ".join(f"{p} {c} {t:.0f} ms" for t, p, c in worst[:5]))


if __name__ == "__main__":
    main()

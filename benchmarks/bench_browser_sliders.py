"""Slider or menu -> redrawn panel, in JupyterLab in headless Chromium: where the browser's time goes.

    python benchmarks/bench_browser_sliders.py                  # notebook 01: tilt β, airframe menu
    python benchmarks/bench_browser_sliders.py --notebook 02 --moves 7

Starts JupyterLab on 127.0.0.1 (the harness of tests/project/test_browser.py, on copies of the
notebooks), runs the notebook, then moves the panel's first slider by one key press and switches
its first menu to the next option, ``--moves`` times each, and prints for each the median time from
the key press (or the menu's change) in the page [ms] until

* ``image``: the new picture is in the page (what the browser tests log as the latency),
* ``decoded``: it is decoded, ready to paint,
* ``texts``: the panel's last text (a typeset matrix, a table, the status line) changed, typesetting done,
* ``settled``: the last change anywhere in the panel's cell,

and ``busy``: the main thread's long tasks (over 50 ms, which hold up the next paint) in that time.
Prints figures only; asserts nothing. Needs Chromium (``apt-get install -y chromium``) and playwright.
"""
import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

import browser_support as bs  # noqa: E402

#: Installed in the page before each move: times from the first input event to each kind of change.
_PROBE = r"""
(group) => {
  const cell = document.querySelector(`[data-e2e-group="${group}"]`);
  const before = new Set([...cell.querySelectorAll('img')].map(i => i.src));
  const probe = {t0: null, tImg: null, tDecoded: null, tText: null, tLast: null, busy: 0, tasks: []};
  window.__bench = probe;
  const start = () => { if (probe.t0 === null) probe.t0 = performance.now(); };
  document.addEventListener('keydown', start, {capture: true, once: true});
  document.addEventListener('change', start, {capture: true, once: true});
  new MutationObserver((records) => {
    const now = performance.now();
    probe.tLast = now;
    for (const r of records) {
      const el = r.target.nodeType === 1 ? r.target : r.target.parentElement;
      if (el && el.closest('.widget-html, .widget-htmlmath') && !el.closest('.widget-slider, .widget-dropdown')) {
        probe.tText = now;
      }
    }
    const imgs = [...cell.querySelectorAll('img')].filter(i => i.src);
    const fresh = imgs.filter(i => !before.has(i.src));
    if (probe.tImg === null && fresh.length && fresh.length === imgs.length) {
      probe.tImg = now;
      Promise.all(fresh.map(i => i.decode().catch(() => null))).then(() => { probe.tDecoded = performance.now(); });
    }
  }).observe(cell, {subtree: true, childList: true, attributes: true, characterData: true});
  new PerformanceObserver((list) => {
    for (const e of list.getEntries()) {
      if (probe.t0 !== null && e.startTime + e.duration > probe.t0) {
        probe.busy += e.duration;
        probe.tasks.push(Math.round(e.duration));
      }
    }
  }).observe({type: 'longtask', buffered: false});
}
"""


def _make_clone(root, notebooks):
    (root / "notebooks").mkdir(parents=True)
    for notebook in notebooks:
        shutil.copy(notebook, root / "notebooks" / notebook.name)
    shutil.copy(REPO / ".gitattributes", root / ".gitattributes")
    for args in (("init", "-q"), ("add", "."), ("commit", "-q", "-m", "clone")):
        subprocess.run(["git", "-C", str(root), "-c", "user.name=bench", "-c", "user.email=bench@localhost", *args],
                       check=True, capture_output=True)


def _settle(nb_page, group):
    nb_page.wait_kernel_idle(timeout=120)
    nb_page.wait_for_stable_outputs(quiet=0.4, group=group)


def _measure(nb_page, group, act):
    nb_page.page.evaluate(_PROBE, group)
    act()
    deadline = time.monotonic() + 60
    while nb_page.page.evaluate("() => window.__bench.tImg") is None and time.monotonic() < deadline:
        nb_page.page.wait_for_timeout(20)
    _settle(nb_page, group)
    probe = nb_page.page.evaluate("() => window.__bench")
    since = {name: (None if probe[name] is None or probe["t0"] is None else probe[name] - probe["t0"])
             for name in ("tImg", "tDecoded", "tText", "tLast")}
    return {"image": since["tImg"], "decoded": since["tDecoded"], "texts": since["tText"],
            "settled": since["tLast"], "busy": probe["busy"], "tasks": probe["tasks"]}


def _report(label, rows):
    def median(name):
        values = [r[name] for r in rows if r[name] is not None]
        return f"{statistics.median(values):6.0f}" if values else "     -"
    tasks = ", ".join("+".join(map(str, r["tasks"])) or "0" for r in rows)
    print(f"{label:28s} {median('image')} {median('decoded')} {median('texts')} {median('settled')} "
          f"{median('busy')}   long tasks [ms] per move: {tasks}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--notebook", default="01", help="the notebook's number (default 01)")
    parser.add_argument("--moves", type=int, default=7, help="moves of each control (default 7)")
    parser.add_argument("--menus", type=int, default=2, help="menus of the panel to switch (default 2)")
    parser.add_argument("--pythonpath", default="", help="PYTHONPATH of the kernel (e.g. another clone's "
                                                         "root, to time its panels)")
    args = parser.parse_args(argv)
    notebooks = sorted((REPO / "notebooks").glob(f"{args.notebook}_*.ipynb"))
    if not notebooks:
        raise SystemExit(f"no notebook {args.notebook}_*.ipynb")
    bs.require_chromium = lambda: shutil.which("chromium") or sys.exit("Chromium is missing")
    load = " ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"{notebooks[0].name}, {args.moves} moves each; load average {load}; {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory(prefix="bench-browser-") as temp:
        root = Path(temp) / "clone"
        _make_clone(root, notebooks)
        server = bs.JupyterLabServer(root_dir=root, workdir=Path(temp) / "server")
        server.env["MULTIROTOR_WORKSPACE"] = ""
        if args.pythonpath:
            server.env["PYTHONPATH"] = args.pythonpath
        subprocess.run([sys.executable, str(REPO / "tools" / "set_up_clone.py"), "--repo", str(root),
                        "--jupyter-config", str(server.jupyter_config_dir / "jupyter_server_config.json")],
                       check=True, capture_output=True)
        server.launch()
        try:
            with bs.chromium_context() as context:
                server.wait_until_ready()
                app = bs.JupyterLabApp(context, server)
                with app.notebook(f"notebooks/{notebooks[0].name}") as nb_page:
                    nb_page.run_all(timeout=600)
                    group = nb_page.slider_groups()[0]
                    number = group["group"]
                    print(f"panel: cell group {number}, sliders {group['labels']}")
                    print(f"{'median [ms] from the input':28s} {'image':>6s} {'decod.':>6s} {'texts':>6s} "
                          f"{'settle':>6s} {'busy':>6s}")
                    handle = nb_page.page.locator(f'[data-e2e-slider="{number}-0"]')
                    rows = []
                    for k in range(args.moves):
                        handle.scroll_into_view_if_needed()
                        handle.focus()
                        key = "ArrowRight" if k % 2 == 0 else "ArrowLeft"
                        rows.append(_measure(nb_page, number, lambda: handle.press(key)))
                    _report(f"slider {group['labels'][0]}", rows)
                    menus = nb_page.page.locator(f'[data-e2e-group="{number}"] .widget-dropdown')
                    for m in range(min(args.menus, menus.count())):
                        label = menus.nth(m).locator("label").inner_text().strip()
                        menu = menus.nth(m).locator("select")
                        home = menu.input_value()
                        values = menu.locator("option").evaluate_all("(os) => os.map(o => o.value)")
                        rows = []
                        for k in range(args.moves):
                            value = values[(values.index(home) + k + 1) % len(values)]
                            rows.append(_measure(nb_page, number, lambda: menu.select_option(value)))
                        _report(f"menu {label} ({len(values)}, in turn)", rows)
                app.close()
        finally:
            server.shutdown()
            for pid, _ in server.leftover_processes(timeout=5):
                try:
                    os.kill(pid, 9)
                except ProcessLookupError:
                    pass


if __name__ == "__main__":
    main()

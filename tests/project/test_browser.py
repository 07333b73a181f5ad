"""End-to-end tests in a real browser: every notebook in JupyterLab, the instructor view in Voila.

One JupyterLab server (started once per session, on 127.0.0.1 with a token) serves copies of
the notebooks, loaded once in one headless Chromium page: each test opens its notebook there by
command (``filebrowser:open-path``, as a ``lab/tree/PATH`` address does), runs all cells, and
checks that no cell (nor widget output) shows an error, that every widget rendered, and that
moving the first slider of each widget changes the plot's image bytes and the shown text; then
the notebook is closed and its kernel ended. Screenshots go to ``artifacts/browser/``; slider-to-redrawn-plot latencies to
``artifacts/browser/latency.json`` (printed, not asserted: speed goals are not tests).

The server's kernels get no course workspace, so notebook 04 runs on the synthetic flight, as for
a student without the course's files (nbval, and the book made from its run, use the 2025
workspace; test_notebook_04_2024.py the 2024 one).

Two small harness notebooks made here (one with a slider, one that raises)
prove that the checks can fail, and that a notebook opened after another starts from a clean page.
The student edition, as the README's student command makes it, is tested the same way in
``test_browser_student.py``. The news question and nbgrader's UI are switched off by the environment's settings, which
``tools/set_up_clone.py`` installs for this server as the README's set-up command does for a clone
(the harness itself no longer switches the news off). The instructor view ``apps/instructor.ipynb``
is served with Voila, exactly as the README's command does (``apps/serve.py``: the project's
offline template), and tested the same way, with the page kept off the network.

Each file of JupyterLab tests gets its own server (module-scoped fixtures, here), so that
pytest-xdist (``--dist loadfile``) can run this file and ``test_browser_student.py`` (the student
edition) on two workers at once; within a file, one server and one browser serve every test.

Needs Debian's ``chromium`` and the ``playwright`` package; without them the
tests skip, except under ``CI=1`` where they fail.
"""
import contextlib
import json
import os
import re
import shutil
import signal
import statistics
import subprocess
import sys
import urllib.error

import nbformat
import pytest

from multirotor_lib.config import WORKSPACE_VARIABLE

from browser_support import (ARTIFACTS, REPO, JupyterLabApp, JupyterLabServer, NotebookPage, VoilaServer,
                             chromium_context, image_digests, refuse_outside_requests, require_chromium)

NOTEBOOKS = sorted((REPO / "notebooks").glob("[0-9]*.ipynb"))
INSTRUCTOR_APP = REPO / "apps" / "instructor.ipynb"
#: How the README serves the instructor view: Voila with the project's offline template.
INSTRUCTOR_SERVE = REPO / "apps" / "serve.py"
SHOTS = ARTIFACTS / "browser"

#: The most expensive widget: the geometric controller's gain tuning (exercise 5).
LATENCY_NOTEBOOK = "05_geometric_control.ipynb"
#: Run here on the synthetic flight (no workspace): its prose and asserts must hold without the course's files.
ESTIMATOR_NOTEBOOK = "04_wrench_estimator.ipynb"
LATENCY_MOVES = 5
LATENCY_GOAL_MS = 150.0    # the project's goal, slider release to redrawn plot (printed, never asserted)


# --------------------------------------------------------------------------- fixtures

@pytest.fixture(scope="session")
def chromium():
    require_chromium()
    with chromium_context() as context:
        yield context


def _harness_notebooks(folder):
    """Two tiny notebooks that prove the harness: a slider that redraws a plot, and a failing cell."""
    meta = {"kernelspec": {"name": "python3", "display_name": "Python 3 (ipykernel)", "language": "python"}}
    cell, md = nbformat.v4.new_code_cell, nbformat.v4.new_markdown_cell
    slider_nb = nbformat.v4.new_notebook(metadata=meta, cells=[
        md("# Harness check — a slider redraws a plot"),
        cell("%matplotlib inline\nimport numpy as np\nimport matplotlib.pyplot as plt\n"
             "from ipywidgets import interact\nfrom multirotor_lib.panels.widgets import slider"),
        cell("def first_order_step(rate):\n"
             "    t = np.linspace(0.0, 5.0, 200)\n"
             "    return t, 1.0 - np.exp(-rate * t)\n\n"
             "def explore(rate=1.0):\n"
             "    t, y = first_order_step(rate)\n"
             "    plt.figure(figsize=(4, 2.5))\n"
             "    plt.plot(t, y)\n"
             "    print(f'y(1 s) = {y[40]:.4f}')\n"
             "    plt.show()\n\n"
             "interact(explore, rate=slider(1.0, 0.2, 5.0, 0.1, 'a', '1/s'));"),
    ])
    failing_nb = nbformat.v4.new_notebook(metadata=meta, cells=[
        md("# Harness check — a failing widget callback and a failing cell"),
        cell("import math\nfrom ipywidgets import interact\nfrom multirotor_lib.panels.widgets import slider"),
        cell("def hover_thrust(mass=0.0):\n"
             "    print('thrust per kg', 9.81 * 1.0 / mass)\n\n"
             "interact(hover_thrust, mass=slider(0.0, 0.0, 2.0, 0.5, 'm', 'kg'));"),
        cell("raise ValueError('harness check: rotor count must be positive')"),
        cell("print('not reached')"),
    ])
    folder.mkdir(parents=True, exist_ok=True)
    nbformat.write(slider_nb, folder / "slider_check.ipynb")
    nbformat.write(failing_nb, folder / "failing_check.ipynb")


def _git(root, *args):
    done = subprocess.run(["git", "-C", str(root), "-c", "user.name=e2e", "-c", "user.email=e2e@localhost",
                           *args], capture_output=True, text=True)
    assert done.returncode == 0, f"git {' '.join(args)} failed in {root}:\n{done.stderr}"
    return done.stdout


def _make_clone(root):
    """A git repository holding COPIES of the notebooks, set up as the README's set-up command does."""
    (root / "notebooks").mkdir()
    for notebook in NOTEBOOKS:
        shutil.copy(notebook, root / "notebooks" / notebook.name)
    shutil.copy(REPO / ".gitattributes", root / ".gitattributes")
    _git(root, "init", "-q")
    _git(root, "add", ".gitattributes", "notebooks")
    _git(root, "commit", "-q", "-m", "clone")
    return root


@pytest.fixture(scope="module")
def lab(tmp_path_factory, request):
    """The one JupyterLab server of every JupyterLab test: it serves COPIES of the notebooks (running
    them must never write into the repo), in a git repository of their own with the clone's output
    filter installed, the harness notebooks in ``harness/`` and (made when its test asks)
    the student edition in ``edition/``."""
    require_chromium()
    root = tmp_path_factory.mktemp("lab-root")
    _make_clone(root)
    _harness_notebooks(root / "harness")
    server = JupyterLabServer(root_dir=root, workdir=tmp_path_factory.mktemp("lab-server"))
    # no workspace: notebook 04 runs on the synthetic flight, as for a student without the course's
    # files (nbval and the book: the 2025 workspace; test_notebook_04_2024.py: the 2024 one)
    server.env[WORKSPACE_VARIABLE] = ""
    # the README's set-up step, for this clone and this server's Jupyter configuration folder
    subprocess.run([sys.executable, str(REPO / "tools" / "set_up_clone.py"), "--repo", str(root),
                    "--jupyter-config", str(server.jupyter_config_dir / "jupyter_server_config.json")],
                   check=True, capture_output=True)
    server.launch()
    try:
        request.getfixturevalue("chromium")      # the browser starts while the server does
        server.wait_until_ready()
        yield server
    finally:
        server.shutdown()
        left = server.leftover_processes(timeout=5)
        for pid, _ in left:      # never leave a process behind, even when a test failed
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


@pytest.fixture(scope="module")
def lab_app(lab, chromium):
    """JupyterLab loaded once in one page; each test opens its notebook in it by command."""
    app = JupyterLabApp(chromium, lab)
    yield app
    app.close()


@pytest.fixture(scope="session")
def latency_log(request):
    """Collects slider latencies; writes artifacts/browser/latency.json and prints a summary at the end."""
    log = {}
    yield log
    if not log:
        return
    SHOTS.mkdir(parents=True, exist_ok=True)
    summary = {}
    for name, moves in log.items():
        figures = [m for m in moves if m is not None]
        summary[name] = {"moves": len(moves), "latency_ms": [round(m, 1) for m in figures],
                         "median_ms": round(statistics.median(figures), 1) if figures else None}
    payload = {"goal_ms": LATENCY_GOAL_MS, "measure": "key press on a slider handle to the new "
               "plot image in the page (performance.now, in the page)", "widgets": summary}
    (SHOTS / "latency.json").write_text(json.dumps(payload, indent=2))
    lines = [f"slider -> redrawn plot latency (goal < {LATENCY_GOAL_MS:.0f} ms), written to {SHOTS / 'latency.json'}:"]
    lines += [f"  {name}: median {entry['median_ms']} ms over {len(entry['latency_ms'])} move(s) {entry['latency_ms']}"
              for name, entry in summary.items()]
    capture = request.config.pluginmanager.get_plugin("capturemanager")
    with capture.global_and_fixture_disabled() if capture is not None else contextlib.nullcontext():
        print("\n" + "\n".join(lines))


# --------------------------------------------------------------------------- shared checks

def _format_errors(errors):
    return "\n\n".join(f"cell {e['cell']}:\n{e['text']}" for e in errors)


def _check_rendered_without_errors(nb_page, where):
    unrendered = nb_page.unrendered_widgets()
    assert not unrendered, (f"{where}: the widget manager did not load — outputs show the widget's "
                            f"text instead of controls: {unrendered}")
    errors = nb_page.errors()
    assert not errors, f"{where}: error output in the page:\n{_format_errors(errors)}"


def _pick_tuning_group(groups):
    """The slider group to time: the one whose labels name K_R (gain tuning), else the largest."""
    for group in groups:
        if any(re.search(r"K_?R|k_?R|K_R", label) for label in group["labels"]):
            return group["group"]
    return max(groups, key=lambda g: len(g["labels"]))["group"]


def _move_and_check(nb_page, group, where, *, moves=1, sliders=(0,)):
    """Move each slider of ``group`` whose index is in ``sliders`` (the first one ``moves`` times, the
    others once); each move must change text/plot bytes. Each result names its slider (``index``)."""
    results = []
    for position, index in enumerate(sliders):
        for _ in range(moves if position == 0 else 1):
            result = nb_page.move_slider(group, index=index)
            assert result["value_after"] != result["value_before"], (
                f"{where}: slider {group}-{index} did not move ({result['key']} at {result['value_before']})")
            if result["before"]["imgs"]:
                assert result["after"]["imgs"], f"{where}: the plot disappeared after moving slider {group}-{index}"
                assert image_digests(result["after"]) != image_digests(result["before"]), (
                    f"{where}: moving slider {group}-{index} changed the text but not the plot's image bytes")
            result["index"] = index
            results.append(result)
    errors = nb_page.errors()
    assert not errors, f"{where}: error after moving slider {group}:\n{_format_errors(errors)}"
    return results


def _two_sliders(group):
    """The indices of the sliders a panel test moves: the first two (or the only one)."""
    return tuple(range(min(2, len(group["labels"]))))


def _log_latencies(latency_log, prefix, group, results):
    """One latency entry per slider moved: ``prefix:label`` -> [ms, ...]."""
    for index in sorted({r["index"] for r in results}):
        latency_log[f"{prefix}:{group['labels'][index]}"] = [r["latency_ms"] for r in results if r["index"] == index]


def _check_saved_notebook_leaves_git_clean(nb_page, root, relpath):
    """Save the run notebook (File > Save, command ``docmanager:save``): the page still shows its
    outputs, the file is stored without them, and git sees it unchanged."""
    path = root / relpath
    before = path.stat().st_mtime_ns
    nb_page.execute_command("docmanager:save")
    nb_page.page.wait_for_function(
        "() => { const w = window.jupyterapp.shell.currentWidget;"
        " return !!w && w.context && !w.context.model.dirty; }", timeout=60_000)
    assert path.stat().st_mtime_ns != before, f"{relpath}: JupyterLab's save did not write the file"
    assert nb_page.page.locator(".jp-OutputArea-output").count() > 0, (
        f"{relpath}: the page shows no outputs, so the check below proves nothing")
    saved = nbformat.read(path, as_version=4)
    assert not any(c.get("outputs") for c in saved.cells if c.cell_type == "code"), (
        f"{relpath}: JupyterLab saved outputs into the tracked notebook (the save hook did not run)")
    status = _git(root, "status", "--porcelain", "--", relpath)
    assert not status.strip(), (f"{relpath}: after a Run All and a save, git reports the notebook modified:\n"
                                f"{status}\n{_git(root, 'diff', '--stat', '--', relpath)}")


def _uses_sliders(notebook):
    source = "\n".join(c.source for c in nbformat.read(notebook, as_version=4).cells if c.cell_type == "code")
    return bool(re.search(r"\binteract(ive)?\(|\.widget\b|slider\(|Slider\(", source))


# --------------------------------------------------------------------------- harness checks

def test_readiness_loop_notices_a_dead_server(tmp_path):
    """A server that exits at once (here: its root folder is missing) is reported, not waited for."""
    server = JupyterLabServer(root_dir=tmp_path / "no-such-folder", workdir=tmp_path / "server")
    with pytest.raises(RuntimeError, match="exited with code"):
        server.start(timeout=60)
    assert server.proc.poll() is not None
    assert not server.leftover_processes(timeout=5)


def test_harness_sees_slider_redraw(lab_app):
    with lab_app.notebook("harness/slider_check.ipynb") as nb_page:
        nb_page.run_all()
        _check_rendered_without_errors(nb_page, "slider_check")
        groups = nb_page.slider_groups()
        assert [g["labels"] for g in groups] == [["a [1/s]"]]
        (result,) = _move_and_check(nb_page, 0, "slider_check")
        assert result["value_after"] == pytest.approx(1.1)
        assert "y(1 s) = 0.6690" in result["after"]["text"]    # 1 - exp(-1.1 * 40 * 5/199)
        assert result["latency_ms"] is not None and result["latency_ms"] > 0


def test_harness_reports_cell_errors(lab_app):
    """Also: this notebook opens in the page of the one before (the slider check), with nothing of
    it left: one panel, no slider marks, the earlier kernel's session ended, the app loaded once."""
    with lab_app.notebook("harness/failing_check.ipynb") as nb_page:
        left = nb_page.page.evaluate(
            "() => ({panels: document.querySelectorAll('.jp-NotebookPanel').length,"
            " marks: document.querySelectorAll('[data-e2e-group], [data-e2e-slider]').length,"
            " path: window.jupyterapp.shell.currentWidget.context.path})")
        assert left == {"panels": 1, "marks": 0, "path": "harness/failing_check.ipynb"}, left
        lab_app.server.finish_kernel_shutdowns()
        sessions = [s["path"] for s in lab_app.server.api("GET", "api/sessions")]
        assert sessions == ["harness/failing_check.ipynb"], f"sessions still open: {sessions}"
        nb_page.run_all()
        errors = nb_page.errors()
        assert len(errors) == 2, errors
        assert "ZeroDivisionError" in errors[0]["text"]           # shown inside the widget's output
        assert "rotor count must be positive" in errors[1]["text"]
    assert lab_app.loads == 1, f"JupyterLab was loaded {lab_app.loads} times in the page, not once"


# --------------------------------------------------------------------------- the exercise notebooks

# --------------------------------------------------------------------------- nothing wider than its cell

#: Notebooks whose outputs must fit their cells at a laptop's 1440x900 (issue 28): each output area
#: may not overflow, nothing inside it may cut its content, a scroll box must end inside the cell, and a
#: table must fit outright (a table scrolling in its box shows only its left columns).
WIDTH_CHECKED = ("01", "02", "03")
WIDTH_VIEWPORT = {"width": 1440, "height": 900}
#: The other tests' page size.
VIEWPORT = {"width": 1400, "height": 1000}

#: Per cell with outputs: its index, and each offence (an output area wider than the cell, or an
#: element cutting its content, or a scroll container reaching past the cell).
_TOO_WIDE = """() => {
    const cells = [...document.querySelectorAll('.jp-Notebook .jp-Cell')];
    const name = (e) => (e.tagName.toLowerCase() + (e.className && typeof e.className === 'string'
        ? '.' + e.className.trim().split(/\\s+/).slice(0, 2).join('.') : ''));
    const found = [];
    cells.forEach((cell, index) => {
        const outputs = [...cell.querySelectorAll('.jp-OutputArea-output')];
        if (!outputs.length) return;
        const problems = [];
        for (const out of outputs) {
            const right = out.getBoundingClientRect().right;
            if (out.scrollWidth > out.clientWidth + 1)
                problems.push(`output area: content ${out.scrollWidth} px in ${out.clientWidth} px`);
            // a table in a scroll box passes the checks below, but shows its left columns only
            // (the scroll bar is the only hint): it must fit
            for (const table of out.querySelectorAll('table')) {
                const width = table.getBoundingClientRect().width;
                if (width > out.clientWidth + 1)
                    problems.push(`a table ${Math.round(width)} px wide in ${out.clientWidth} px`);
            }
            for (const e of out.querySelectorAll('*')) {
                if (!e.clientWidth || e.scrollWidth <= e.clientWidth + 1) continue;
                const overflow = getComputedStyle(e).overflowX;
                if (overflow === 'hidden' || overflow === 'clip') {
                    problems.push(`${name(e)} cuts its content: ${e.scrollWidth} px in ${e.clientWidth} px`);
                } else if ((overflow === 'auto' || overflow === 'scroll')
                           && e.getBoundingClientRect().right > right + 1) {
                    problems.push(`${name(e)} scrolls, but reaches past the cell`);
                }
            }
        }
        found.push({index, problems,
                    text: outputs.map(o => o.innerText).join(' ').slice(0, 80).replace(/\\s+/g, ' ')});
    });
    return found;
}"""



def _at_laptop_width(nb_page, stem, script, shot):
    """The offending cells ``script`` finds in the open notebook at 1440x900, each screenshot to
    ``artifacts/browser/width/{stem}-{shot}NN.png``; measured with the fonts in place and the page
    reflowed (and outputs settled: MathJax typesets after the run)."""
    page = nb_page.page
    page.set_viewport_size(WIDTH_VIEWPORT)
    try:
        page.evaluate("() => document.fonts.ready")
        nb_page.wait_for_stable_outputs(quiet=1.5)
        wide = [entry for entry in page.evaluate(script) if entry["problems"]]
        (SHOTS / "width").mkdir(parents=True, exist_ok=True)
        cells = page.locator(".jp-Notebook .jp-Cell")
        for entry in wide:
            cells.nth(entry["index"]).screenshot(path=str(SHOTS / "width" / f"{stem}-{shot}{entry['index']:02d}.png"))
    finally:
        page.set_viewport_size(VIEWPORT)
    return wide


def _wide_cells(nb_page, stem):
    """The open notebook's cells whose outputs do not fit at 1440x900."""
    return _at_laptop_width(nb_page, stem, _TOO_WIDE, "cell")


#: Per markdown cell: each typeset equation wider than the cell (it scrolls in its own box, and
#: JupyterLab's overlay scroll bar hides that it does: the right of the equation looks cut).
_WIDE_EQUATIONS = """() => {
    const found = [];
    document.querySelectorAll('.jp-Notebook .jp-Cell').forEach((cell, index) => {
        const text = cell.querySelector('.jp-RenderedMarkdown');
        if (!text) return;
        const right = text.getBoundingClientRect().right;
        const problems = [];
        for (const m of text.querySelectorAll('mjx-container')) {
            const drawn = (m.firstElementChild || m).getBoundingClientRect();
            if (drawn.right > right + 1 || m.scrollWidth > m.clientWidth + 1)
                problems.push(`an equation ${Math.round(drawn.width)} px wide in ${Math.round(text.clientWidth)} px`);
        }
        if (problems.length)
            found.push({index, problems, text: text.innerText.slice(0, 80).replace(/\\s+/g, ' ')});
    });
    return found;
}"""


def _wide_equations(nb_page, stem):
    """The open notebook's markdown cells with an equation wider than the cell at 1440x900."""
    return _at_laptop_width(nb_page, stem, _WIDE_EQUATIONS, "math")


def _report(wide):
    return "\n".join(f"  cell {w['index']} ({w['text']!r}): " + "; ".join(w["problems"][:3]) for w in wide)


def test_the_width_check_sees_a_wide_output(lab, lab_app):
    """The check flags a wide table, a box that cuts its content and a table scrolling in its own box;
    it lets wide text scroll in its own box. The equation check flags a long equation, not a short one."""
    meta = {"kernelspec": {"name": "python3", "display_name": "Python 3 (ipykernel)", "language": "python"}}
    cell = nbformat.v4.new_code_cell
    row = "<tr>" + "".join(f"<td style='white-space:nowrap'>column {k} 12345.678</td>" for k in range(30)) + "</tr>"
    harness = nbformat.v4.new_notebook(metadata=meta, cells=[
        cell("from IPython.display import HTML, display\n"
             f"display(HTML(\"<table>{row}</table>\"))"),
        cell("display(HTML(\"<div style='overflow:hidden;width:200px'><div style='width:600px'>cut</div></div>\"))"),
        cell(f"display(HTML(\"<div style='overflow-x:auto;max-width:100%'><table>{row}</table></div>\"))"),
        cell("display(HTML(\"<div style='overflow-x:auto;max-width:100%'><pre>\" + 'x' * 600 + \"</pre></div>\"))"),
        nbformat.v4.new_markdown_cell("A long one: $$" + " + ".join(f"\\gamma_{{{k}}}(k+1)" for k in range(40)) + "$$"),
        nbformat.v4.new_markdown_cell("A short one: $$ a + b = c $$ and $x^2$ inline."),
    ])
    folder = lab.root_dir / "harness"
    folder.mkdir(exist_ok=True)
    nbformat.write(harness, folder / "width_check.ipynb")
    with lab_app.notebook("harness/width_check.ipynb") as nb_page:
        nb_page.run_all(timeout=120)
        wide = _wide_cells(nb_page, "harness")
        equations = _wide_equations(nb_page, "harness")
    assert [w["index"] for w in wide] == [0, 1, 2], f"expected cells 0, 1 and 2 flagged, not 3:\n{_report(wide)}"
    assert [p.startswith("a table") for p in wide[2]["problems"]] == [True], "cell 2: a table scrolling in its box"
    assert [w["index"] for w in equations] == [4], f"expected the long equation (cell 4) flagged:\n{_report(equations)}"


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=[n.stem for n in NOTEBOOKS])
def test_notebook_in_jupyterlab(notebook, lab, lab_app, latency_log, capsys):
    with lab_app.notebook(f"notebooks/{notebook.name}") as nb_page:
        nb_page.run_all(timeout=600)   # a hang guard only: a busy 2-core machine takes up to 6 min for 02
        lab.remember_processes()
        _check_rendered_without_errors(nb_page, notebook.name)
        if notebook.name[:2] in WIDTH_CHECKED:
            wide = _wide_cells(nb_page, notebook.stem)
            assert not wide, f"{notebook.name} at 1440x900, outputs wider than their cells:\n{_report(wide)}"
        wide = _wide_equations(nb_page, notebook.stem)
        assert not wide, f"{notebook.name} at 1440x900, equations wider than their cells:\n{_report(wide)}"
        if notebook.name == ESTIMATOR_NOTEBOOK:
            shown = "\n".join(nb_page.page.locator(".jp-OutputArea-output").all_inner_texts())
            assert "synthetic flight" in shown, (f"{notebook.name} without a workspace must analyse the synthetic "
                                                 "flight and say so")
        groups = nb_page.slider_groups()
        if _uses_sliders(notebook):
            assert groups, f"{notebook.name} creates sliders, but none rendered in JupyterLab"
        if not groups:
            nb_page.page.screenshot(path=str(SHOTS / f"{notebook.stem}-after-run.png"))
            _check_saved_notebook_leaves_git_clean(nb_page, lab.root_dir, f"notebooks/{notebook.name}")
            return
        timed = _pick_tuning_group(groups) if notebook.name == LATENCY_NOTEBOOK else None
        latencies = []
        for group in groups:
            moves = LATENCY_MOVES if group["group"] == timed else 1
            results = _move_and_check(nb_page, group["group"], f"{notebook.name} {group['labels']}",
                                      moves=moves, sliders=_two_sliders(group))
            _log_latencies(latency_log, f"lab:{notebook.stem}", group, results)
            latencies += [r["latency_ms"] for r in results if r["latency_ms"] is not None]
        nb_page.screenshot_group(timed if timed is not None else groups[0]["group"],
                                 SHOTS / f"{notebook.stem}-after-slider.png")
        _check_saved_notebook_leaves_git_clean(nb_page, lab.root_dir, f"notebooks/{notebook.name}")
        with capsys.disabled():
            figures = ", ".join(f"{x:.0f}" for x in latencies)
            print(f"\n  {notebook.name}: {len(groups)} slider widget(s), latencies [ms]: {figures}")


def test_jupyterlab_shuts_down_cleanly(lab):
    """POST /api/shutdown ends the server; no server or kernel process is left."""
    returncode = lab.shutdown()
    assert returncode == 0, f"JupyterLab exited with {returncode}:\n{lab.log_tail()}"
    left = lab.leftover_processes()
    assert not left, f"processes left after JupyterLab's shutdown: {left}"


# --------------------------------------------------------------------------- the instructor view

#: Screens the instructor view must fit: a projector's 1280x720 and a full-HD one.
PROJECTOR_SIZES = ((1280, 720), (1920, 1080))
#: The figure's tick labels are drawn at 14 pt at 80 dpi (about 15.5 px); shown at no less than this
#: fraction of its pixel size, they stay at 13 px or more.
MIN_FIGURE_SCALE = 0.85


def _check_projector_layout(nb_page, group, width, height):
    """At ``width`` x ``height``, scrolled to the top: every slider and the whole figure are on the
    screen together, the figure is not shrunk below :data:`MIN_FIGURE_SCALE`, no label, readout
    or button text is cut short (its text wider than its box) and no box is wider than its
    column; screenshot."""
    page = nb_page.page
    page.set_viewport_size({"width": width, "height": height})
    page.evaluate("() => { window.scrollTo(0, 0); window.__e2eLayout = {key: null, frames: 0}; }")
    # the layout reflows and the browser scales the figure: wait until the figure's box, the page's
    # height and the scroll position stay the same for three frames in a row
    page.wait_for_function("""(g) => {
        const root = document.querySelector(`[data-e2e-group="${g}"]`) || document.body;
        const img = root.querySelector('img'), r = img ? img.getBoundingClientRect() : null;
        const key = JSON.stringify([r && [r.left, r.top, r.width, r.height], window.scrollY,
                                    document.documentElement.scrollHeight, window.innerWidth]);
        const state = window.__e2eLayout;
        state.frames = state.key === key ? state.frames + 1 : 0;
        state.key = key;
        return state.frames >= 3;
    }""", arg=group, polling="raf", timeout=30_000)
    boxes = page.evaluate("""(g) => {
        const root = document.querySelector(`[data-e2e-group="${g}"]`) || document.body;
        const box = (e) => { const r = e.getBoundingClientRect(); return [r.left, r.top, r.right, r.bottom]; };
        const img = root.querySelector('img');
        return {sliders: [...root.querySelectorAll('.noUi-handle')].map(box),
                readouts: [...root.querySelectorAll('.widget-readout')].map(box),
                img: img ? box(img) : null,
                scale: img ? img.clientWidth / img.naturalWidth : null,
                clipped: [...document.querySelectorAll('.widget-label, .widget-readout, .widget-button')]
                    .filter(e => e.textContent.trim() && e.scrollWidth > e.clientWidth)
                    .map(e => `${e.textContent.trim()} (${e.scrollWidth} px in ${e.clientWidth} px)`),
                overflowing: [...document.querySelectorAll('.widget-container, .widget-inline-hbox')]
                    .filter(e => e.scrollWidth > e.clientWidth)
                    .map(e => `${e.className.match(/widget-[a-z]+$/) || e.className}`
                              + ` (${e.scrollWidth} px in ${e.clientWidth} px)`),
                scroll: window.scrollY};
    }""", group)
    page.screenshot(path=str(SHOTS / f"voila-instructor-{width}x{height}.png"))
    assert boxes["img"] is not None, f"{width}x{height}: the instructor view shows no figure"
    left, top, right, bottom = boxes["img"]
    assert bottom <= height + 1 and right <= width + 1, (
        f"{width}x{height}: the figure ends at ({right:.0f}, {bottom:.0f}) px, off the screen under the sliders")
    low = max(b[3] for b in boxes["sliders"] + boxes["readouts"])
    assert low <= height + 1, f"{width}x{height}: the last slider ends at {low:.0f} px, below the screen"
    assert boxes["scale"] >= MIN_FIGURE_SCALE, (
        f"{width}x{height}: the figure is shown at {boxes['scale']:.2f} of its size: its labels become too small")
    assert not boxes["clipped"], f"{width}x{height}: texts cut short: {boxes['clipped']}"
    assert not boxes["overflowing"], f"{width}x{height}: widgets wider than their box: {boxes['overflowing']}"


def _check_button_icons(page):
    """Every button icon (Font Awesome, from Voila's own bundle, no network) is drawn with its font."""
    icons = page.evaluate("""async () => {
        await document.fonts.ready;
        return [...document.querySelectorAll('.widget-button i.fa')].map(i => {
            const glyph = getComputedStyle(i, '::before'), family = glyph.fontFamily;
            const faces = [...document.fonts].filter(f => family.includes(f.family) && f.status === 'loaded'
                                                         && String(f.weight) === glyph.fontWeight);
            return {icon: i.className, font: `${glyph.fontWeight} ${family}`, glyph: glyph.content,
                    box: i.getBoundingClientRect().width,
                    loaded: /Font Awesome/.test(family) && glyph.content !== 'none' && faces.length > 0};
        });
    }""")
    assert icons, "the instructor view's buttons show no icon"
    bad = [i for i in icons if not i["loaded"] or i["box"] < 8]
    assert not bad, f"button icons drawn without their icon font (offline?): {bad}"


def test_instructor_view_in_voila(chromium, latency_log, tmp_path, capsys):
    """``python apps/serve.py`` (Voila, the offline template): loads with no network, requests
    nothing outside 127.0.0.1, sliders redraw plots, SIGTERM ends everything."""
    require_chromium()
    assert INSTRUCTOR_APP.is_file(), f"missing {INSTRUCTOR_APP.relative_to(REPO)}"
    server = VoilaServer(INSTRUCTOR_SERVE, workdir=tmp_path / "voila").start()
    page = chromium.new_page()
    outside = refuse_outside_requests(page)
    try:
        nb_page = NotebookPage(page, kind="voila")
        page.goto(server.url(), timeout=180_000)
        page.wait_for_selector(".noUi-handle, [data-mime-type*='stderr'], [data-mime-type*='error']",
                               timeout=180_000)
        nb_page.wait_for_stable_outputs(quiet=1.0)
        server.remember_processes()
        _check_rendered_without_errors(nb_page, "instructor view")
        groups = nb_page.slider_groups()
        assert groups, "the instructor view shows no slider"
        timed = _pick_tuning_group(groups)
        for group in groups:
            results = _move_and_check(nb_page, group["group"], f"instructor view {group['labels']}",
                                      moves=LATENCY_MOVES if group["group"] == timed else 1,
                                      sliders=_two_sliders(group))
            assert results[0]["before"]["imgs"], f"instructor view {group['labels']}: no plot to redraw"
            _log_latencies(latency_log, "voila:instructor", group, results)
        nb_page.screenshot_group(timed, SHOTS / "voila-instructor-after-slider.png")
        for width, height in PROJECTOR_SIZES:
            _check_projector_layout(nb_page, timed, width, height)
        assert not outside, (f"the instructor view requests outside addresses (it must work offline): "
                             f"{sorted(set(outside))}")
        _check_button_icons(page)
        timed_group = next(g for g in groups if g["group"] == timed)
        with capsys.disabled():
            for index in _two_sliders(timed_group):
                label = timed_group["labels"][index]
                figures = ", ".join(f"{x:.0f}" for x in latency_log[f"voila:instructor:{label}"] if x is not None)
                print(f"\n  instructor view: {len(groups)} slider widget(s), {label!r}: {figures} ms")
    finally:
        page.close()
        returncode = server.shutdown()
    assert returncode == 0, f"Voila exited with {returncode} after SIGTERM:\n{server.log_tail()}"
    left = server.leftover_processes()
    assert not left, f"processes left after Voila's shutdown: {left}"

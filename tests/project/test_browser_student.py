"""The student edition in a real browser, as the README's student command makes it.

The JupyterLab server of ``test_browser.py`` (its fixtures, imported; a server of this file's own,
so that xdist runs the two files on two workers at once) serves ``student_edition/``: each notebook
is Run All as a student gets it (every cell runs, no traceback, no news question, none of
nbgrader's instructor UI), and one exercise is filled in and checked.
"""
import re
import subprocess
import sys
import time
import urllib.error
import urllib.request

import pytest

from browser_support import REPO
from test_browser import NOTEBOOKS, SHOTS, _format_errors, chromium, lab, lab_app  # noqa: F401  (fixtures)


# --------------------------------------------------------------------------- a student's workbook

#: The README's student command (marked ``<!-- student-command -->``) must do these, in this order.
STUDENT_STEPS = ("python tools/make_student_edition.py", "jupyter lab student_edition/")
#: Where that command puts the edition, in the clone the server serves.
STUDENT_FOLDER = "student_edition"
#: The notebooks the student test runs all of, each as the student gets it: every one (the edition has
#: one per solution notebook). They add about as much as test_notebook_in_jupyterlab's Run Alls (no sliders).
STUDENT_NOTEBOOKS = [n.name for n in NOTEBOOKS]

#: The workbook exercise the student test fills in (notebook 03's ground-effect ratio).
WORKBOOK_NOTEBOOK = "03_ground_and_ceiling_effect"
WORKBOOK_SOLUTION_CELL, WORKBOOK_CHECK_CELL = "wb-ground-effect-solution", "wb-ground-effect-check"
WORKBOOK_ANSWER = ("import numpy as np\n\n\n"
                   "def ground_effect_ratio(z, rho):\n"
                   "    return 1.0 / (1.0 - (rho / (4.0 * np.asarray(z, dtype=float))) ** 2)\n")

_CELL_INDEX = ("(id) => window.jupyterapp.shell.currentWidget.content.widgets"
               ".findIndex(c => c.model.id === id)")
_OUTPUT_TEXT = ("(i) => { const c = window.jupyterapp.shell.currentWidget.content.widgets[i];"
                " return c.outputArea ? c.outputArea.node.innerText : ''; }")
_PROMPT = ("(i) => { const c = window.jupyterapp.shell.currentWidget.content.widgets[i];"
           " const p = c.node.querySelector('.jp-InputPrompt'); return p ? p.innerText : ''; }")
#: Every code cell of the open notebook: its id, prompt, whether it is a stub, and its outputs' text.
_CODE_CELLS = """() => window.jupyterapp.shell.currentWidget.content.widgets
    .map((c, index) => ({index, c})).filter(({c}) => c.model.type === 'code')
    .map(({index, c}) => {
        const p = c.node.querySelector('.jp-InputPrompt');
        return {index, id: c.model.id, prompt: p ? p.innerText.trim() : '',
                count: c.model.executionCount,
                stub: c.model.sharedModel.getSource().includes('raise NotImplementedError()'),
                text: c.outputArea ? c.outputArea.node.innerText : ''};
    })"""
#: What of nbgrader's UI the page shows: menus, sidebar tabs, commands, the notebook toolbar's buttons.
_NBGRADER_UI = """() => {
    const app = window.jupyterapp;
    return {menus: [...document.querySelectorAll('.lm-MenuBar-itemLabel')].map(e => e.innerText.trim()),
            sidebars: ['left', 'right'].flatMap(a => [...app.shell.widgets(a)].map(w => `${w.id}: ${w.title.label}`)),
            commands: app.commands.listCommands().filter(c => c.startsWith('nbgrader:')),
            toolbar: [...document.querySelectorAll('.jp-NotebookPanel-toolbar .jp-ToolbarButtonComponent')]
                .map(b => b.innerText.trim()).filter(t => t)};
}"""
#: Notifications and toasts (the news question is one) the page shows.
_NOTIFICATIONS = """() => ({
    toasts: [...document.querySelectorAll('.Toastify__toast')].map(t => t.innerText.trim()),
    count: (document.querySelector('.jp-Notification-Status') || {innerText: '(no status item)'}).innerText.trim()})"""
_TRACEBACK = re.compile(r"Traceback \(most recent call last\)")


def _readme_student_command():
    readme = (REPO / "README.md").read_text()
    m = re.search(r"<!-- student-command -->\s*```(?:bash|sh)?\n(.+?)\n```", readme, re.S)
    assert m, "README.md must give the student's way in, marked <!-- student-command -->"
    return m.group(1).strip()


@pytest.fixture(scope="module")
def student_edition(lab):
    """The student edition as the README's student command makes it, in the served clone's
    ``student_edition/`` (the server serves the clone, of which the command's ``jupyter lab
    student_edition/`` serves that one folder); made once, when a test asks (nbgrader takes a while)."""
    command = _readme_student_command()
    positions = [command.find(step) for step in STUDENT_STEPS]
    assert -1 not in positions and positions == sorted(positions), (
        f"the README's student command must run {STUDENT_STEPS} in that order: {command}")
    done = subprocess.run([sys.executable, str(REPO / "tools" / "make_student_edition.py"),
                           "--out", str(lab.root_dir / STUDENT_FOLDER)], capture_output=True, text=True)
    assert done.returncode == 0, f"make_student_edition.py failed:\n{done.stdout}\n{done.stderr}"
    made = sorted(p.name for p in (lab.root_dir / STUDENT_FOLDER).glob("*.ipynb"))
    assert made == [n.name for n in NOTEBOOKS], f"the student edition holds {made}, not one per solution notebook"
    return STUDENT_FOLDER


def _run_cell(nb_page, index, *, timeout=180.0):
    """Select cell ``index`` and run it (command ``notebook:run-cell``); wait for its prompt number."""
    nb_page.page.evaluate("(i) => { window.jupyterapp.shell.currentWidget.content.activeCellIndex = i; }", index)
    before = nb_page.page.evaluate(_PROMPT, index)
    nb_page.execute_command("notebook:run-cell")
    nb_page.page.wait_for_function(
        "([i, before]) => { const c = window.jupyterapp.shell.currentWidget.content.widgets[i];"
        " const p = c.node.querySelector('.jp-InputPrompt'); const t = p ? p.innerText : '';"
        " return /\\[\\d+\\]/.test(t) && t !== before; }", arg=[index, before], timeout=timeout * 1000)
    nb_page.wait_kernel_idle(timeout=timeout)     # every output message has arrived
    nb_page.wait_for_stable_outputs(quiet=0.3)
    return nb_page.page.evaluate(_OUTPUT_TEXT, index)


def _check_student_jupyterlab(nb_page, lab, where):
    """The environment's JupyterLab settings for students (tools/set_up_clone.py, run for this
    server as the README's set-up runs it): no news question, no nbgrader instructor UI, Validate kept."""
    page = nb_page.page
    ui = page.evaluate(_NBGRADER_UI)
    assert "Nbgrader" not in ui["menus"], f"{where}: the Nbgrader menu is shown: menus {ui['menus']}"
    instructor = [w for w in ui["sidebars"] if re.search(r"nbgrader|Create Assignment", w, re.I)]
    assert not instructor, f"{where}: nbgrader's instructor sidebar is shown: {instructor}"
    left = [c for c in ui["commands"] if re.search(r"formgrader|create-assignment|course-list", c)]
    assert not left, f"{where}: nbgrader's instructor commands are registered: {left}"
    assert "Validate" in ui["toolbar"], f"{where}: nbgrader's Validate button is missing: toolbar {ui['toolbar']}"
    for path in ("formgrader", "formgrader/api/assignments"):
        request = urllib.request.Request(lab.base_url + path, headers={"Authorization": f"token {lab.token}"})
        try:
            with urllib.request.urlopen(request, timeout=10) as answer:
                raise AssertionError(f"{where}: the server serves nbgrader's formgrader at /{path} "
                                     f"({answer.status}: {answer.read(200)!r})")
        except urllib.error.HTTPError as error:
            assert error.code == 404, f"{where}: /{path} answers {error.code}, not 404"
    shown = page.evaluate(_NOTIFICATIONS)
    assert not any("news" in t.lower() for t in shown["toasts"]), f"{where}: the news question is shown: {shown}"
    assert shown["count"] == "0", f"{where}: JupyterLab shows notifications: {shown}"
    # the environment's overrides are the setting's defaults (its schema); the user's own settings are empty
    setting = lab.api("GET", "lab/api/settings/@jupyterlab/apputils-extension:notification")
    default = setting["schema"]["properties"]["fetchNews"].get("default")
    assert default == "false", f"{where}: the environment's default for fetchNews is {default!r}, not 'false'"
    assert "fetchNews" not in (setting.get("settings") or {}), (
        f"{where}: the user's settings switch the news off, not the environment's: {setting.get('settings')}")


def test_student_edition_runs_all_in_jupyterlab(lab, lab_app, student_edition, capsys):
    """The README's student path: the edition made by its command, each notebook opened in the
    environment's JupyterLab and Run All. Every code cell runs (unsolved exercises do not stop the
    run), no output shows a traceback, the unsolved checks show their ✗ lines; no news question and
    none of nbgrader's instructor UI. Screenshots: each notebook at its first check and at its end."""
    times = {}
    for name in STUDENT_NOTEBOOKS:
        relpath = f"{student_edition}/{name}"
        with lab_app.notebook(relpath) as nb_page:
            started = time.monotonic()
            nb_page.run_all(timeout=600)
            times[name] = time.monotonic() - started
            lab.remember_processes()
            cells = nb_page.page.evaluate(_CODE_CELLS)
            stubs = [c for c in cells if c["stub"]]
            assert stubs, f"{relpath}: no stub (`raise NotImplementedError()`): not the student edition"
            unrun = [f"cell {c['index']} ({c['id']}) {c['prompt']}" for c in cells if c["count"] is None]
            assert not unrun, (f"{relpath}: Run All left {len(unrun)} of {len(cells)} code cells unrun: "
                               f"{unrun[:5]}; first error: {_format_errors(nb_page.errors()[:1])}")
            tracebacks = [f"cell {c['index']} ({c['id']}):\n{c['text'][:1500]}" for c in cells
                          if _TRACEBACK.search(c["text"])]
            assert not tracebacks, f"{relpath}: an output shows a traceback:\n" + "\n\n".join(tracebacks[:2])
            errors = nb_page.errors()
            assert not errors, f"{relpath}: error output in the page:\n{_format_errors(errors)}"
            checks = [c for c in cells if c["id"].startswith("wb-") and c["id"].endswith("-check")]
            assert checks, f"{relpath}: no workbook check cell"
            silent = [c["id"] for c in checks if "✗" not in c["text"]]
            assert not silent, f"{relpath}: unsolved exercises whose check shows no ✗ line: {silent}"
            _check_student_jupyterlab(nb_page, lab, relpath)
            stem = name.removesuffix(".ipynb")
            for index, shot in ((checks[0]["index"], "first-check"), (cells[-1]["index"], "end")):
                nb_page.page.locator(".jp-Notebook .jp-Cell").nth(index).scroll_into_view_if_needed()
                nb_page.page.screenshot(path=str(SHOTS / f"student-{stem}-{shot}.png"))
    with capsys.disabled():
        print("\n  student edition, Run All in JupyterLab [s]: "
              + ", ".join(f"{name[:2]} {seconds:.0f}" for name, seconds in times.items()))


def test_student_fills_an_exercise_and_sees_its_check_pass(lab_app, student_edition):
    """The student edition in JupyterLab: the stub's check fails with its message; the exercise
    filled in, its check passes and draws the student's curve with the reference's."""
    with lab_app.notebook(f"{student_edition}/{WORKBOOK_NOTEBOOK}.ipynb") as nb_page:
        page = nb_page.page
        solution = page.evaluate(_CELL_INDEX, WORKBOOK_SOLUTION_CELL)
        check = page.evaluate(_CELL_INDEX, WORKBOOK_CHECK_CELL)
        assert 0 <= solution < check, f"workbook cells not found ({solution}, {check})"
        stub = page.evaluate("(i) => window.jupyterapp.shell.currentWidget.content.widgets[i]"
                             ".model.sharedModel.getSource()", solution)
        assert "raise NotImplementedError()" in stub and "BEGIN SOLUTION" not in stub, stub

        _run_cell(nb_page, solution)
        failed = _run_cell(nb_page, check)
        assert "not written yet" in failed, failed

        page.evaluate("([i, src]) => window.jupyterapp.shell.currentWidget.content.widgets[i]"
                      ".model.sharedModel.setSource(src)", [solution, WORKBOOK_ANSWER])
        _run_cell(nb_page, solution)
        passed = _run_cell(nb_page, check)
        assert "✓ matches Cheeseman & Bennett's ratio" in passed and "✗" not in passed, passed
        assert "Error" not in passed, passed
        images = page.evaluate("(i) => window.jupyterapp.shell.currentWidget.content.widgets[i]"
                               ".node.querySelectorAll('.jp-OutputArea img').length", check)
        assert images == 1, "the check draws the student's curve and the reference's in one figure"


def test_its_jupyterlab_shuts_down_cleanly(lab):
    """POST /api/shutdown ends this file's server; no server or kernel process is left."""
    returncode = lab.shutdown()
    assert returncode == 0, f"JupyterLab exited with {returncode}:\n{lab.log_tail()}"
    assert not lab.leftover_processes(), f"processes left after JupyterLab's shutdown: {lab.leftover_processes()}"

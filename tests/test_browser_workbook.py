"""A student's workbook in a real browser: open the student edition in JupyterLab, see the stub's check fail
with its message, fill the exercise, run its check again and see it pass (headless Chromium, Playwright).

Reuses tests/browser_support.py (the server, the browser, the notebook driver); serves a freshly made
student edition of notebook 03, never the repository's notebooks.
"""
import os
import signal

import pytest

from browser_support import JupyterLabServer, NotebookPage, chromium_context, require_chromium
from multirotor_lib.workbook import course

NOTEBOOK = "03_ground_and_ceiling_effect"
SOLUTION_CELL, CHECK_CELL = "wb-ground-effect-solution", "wb-ground-effect-check"
ANSWER = ("import numpy as np\n\n\n"
          "def ground_effect_ratio(z, rho):\n"
          "    return 1.0 / (1.0 - (rho / (4.0 * np.asarray(z, dtype=float))) ** 2)\n")

_CELL_INDEX = ("(id) => window.jupyterapp.shell.currentWidget.content.widgets"
               ".findIndex(c => c.model.id === id)")
_OUTPUT_TEXT = ("(i) => { const c = window.jupyterapp.shell.currentWidget.content.widgets[i];"
                " return c.outputArea ? c.outputArea.node.innerText : ''; }")
_PROMPT = ("(i) => { const c = window.jupyterapp.shell.currentWidget.content.widgets[i];"
           " const p = c.node.querySelector('.jp-InputPrompt'); return p ? p.innerText : ''; }")


@pytest.fixture(scope="module")
def edition_lab(tmp_path_factory):
    require_chromium()
    root = tmp_path_factory.mktemp("workbook-lab")
    course.make_student_edition(root / "edition", course_dir=root / "course", names=[NOTEBOOK])
    server = JupyterLabServer(root_dir=root / "edition", workdir=tmp_path_factory.mktemp("workbook-server"))
    server.start()
    yield server
    server.shutdown()
    for pid, _ in server.leftover_processes(timeout=5):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def _run_cell(nb_page, index, *, timeout=180.0):
    """Select cell ``index`` and run it (command ``notebook:run-cell``); wait for its prompt number."""
    nb_page.page.evaluate("(i) => { window.jupyterapp.shell.currentWidget.content.activeCellIndex = i; }", index)
    before = nb_page.page.evaluate(_PROMPT, index)
    nb_page.execute_command("notebook:run-cell")
    nb_page.page.wait_for_function(
        "([i, before]) => { const c = window.jupyterapp.shell.currentWidget.content.widgets[i];"
        " const p = c.node.querySelector('.jp-InputPrompt'); const t = p ? p.innerText : '';"
        " return /\\[\\d+\\]/.test(t) && t !== before; }", arg=[index, before], timeout=timeout * 1000)
    nb_page.wait_kernel_idle(timeout=timeout)
    nb_page.wait_for_stable_outputs(quiet=0.5)
    return nb_page.page.evaluate(_OUTPUT_TEXT, index)


def test_student_fills_an_exercise_and_sees_its_check_pass(edition_lab):
    with chromium_context() as context:
        page = context.new_page()
        try:
            nb_page = NotebookPage(page, kind="lab")
            nb_page.open_in_lab(edition_lab, f"{NOTEBOOK}.ipynb")
            solution = page.evaluate(_CELL_INDEX, SOLUTION_CELL)
            check = page.evaluate(_CELL_INDEX, CHECK_CELL)
            assert 0 <= solution < check, f"workbook cells not found ({solution}, {check})"
            stub = page.evaluate("(i) => window.jupyterapp.shell.currentWidget.content.widgets[i]"
                                 ".model.sharedModel.getSource()", solution)
            assert "raise NotImplementedError()" in stub and "BEGIN SOLUTION" not in stub, stub

            _run_cell(nb_page, solution)
            failed = _run_cell(nb_page, check)
            assert "not written yet" in failed and "CheckFailed" in failed, failed

            page.evaluate("([i, src]) => window.jupyterapp.shell.currentWidget.content.widgets[i]"
                          ".model.sharedModel.setSource(src)", [solution, ANSWER])
            _run_cell(nb_page, solution)
            passed = _run_cell(nb_page, check)
            assert "✓ matches Cheeseman & Bennett's ratio" in passed and "✗" not in passed, passed
            assert "Error" not in passed, passed
            images = page.evaluate("(i) => window.jupyterapp.shell.currentWidget.content.widgets[i]"
                                   ".node.querySelectorAll('.jp-OutputArea img').length", check)
            assert images == 1, "the check draws the student's curve and the reference's in one figure"
        finally:
            edition_lab.shut_down_kernels()
            page.close()

"""Notebook 04 on the 2024 edition's flight, ``ws_homework_3_2024.mat``.

Notebook 04's prose and asserts must hold on every flight it may be given, and each of the suite's
executions of it takes one: nbval (and the book made from that run) the 2025 workspace, JupyterLab
the synthetic flight (test_browser.py), and this test the 2024 workspace, in the fast mode
conftest.py sets. Any error output fails it; it skips only when the course file is absent
(course_data.py).
"""
import importlib.util
import os
import time
from pathlib import Path

import nbclient
import nbformat

from course_data import WS, needs_workspace

REPO = Path(__file__).resolve().parents[2]
NOTEBOOK = REPO / "notebooks" / "04_wrench_estimator.ipynb"
_spec = importlib.util.spec_from_file_location("build_book", REPO / "tools" / "build_book.py")
build_book = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(build_book)
CELL_TIMEOUT = 300  # s, as the suite's nbval run (pyproject.toml)


def _errors(nb):
    """(cell index, text) of every error output (the book's check), and of tracebacks printed to a stream."""
    return build_book.error_outputs(nb) + [
        (index, output["text"][-2000:]) for index, cell in enumerate(nb.cells) for output in cell.get("outputs", [])
        if output.get("output_type") == "stream" and "Traceback (most recent call last)" in output.get("text", "")]


@needs_workspace(2024)
def test_notebook_04_runs_clean_on_the_2024_workspace(monkeypatch):
    monkeypatch.setenv("MULTIROTOR_WORKSPACE", str(WS[2024]))
    monkeypatch.setenv("MULTIROTOR_FAST", os.environ.get("MULTIROTOR_FAST", "1"))
    nb = nbformat.read(NOTEBOOK, as_version=4)
    # no figure is looked at here: the inline backend (the notebook asks for it) renders none
    client = nbclient.NotebookClient(nb, timeout=CELL_TIMEOUT, kernel_name="python3", allow_errors=True,
                                     extra_arguments=["--InlineBackend.figure_formats=set()"],
                                     resources={"metadata": {"path": str(NOTEBOOK.parent)}})
    started = time.perf_counter()
    client.execute()
    seconds = time.perf_counter() - started
    errors = _errors(nb)
    assert not any("image/png" in o.get("data", {}) for c in nb.cells for o in c.get("outputs", []))
    assert not errors, f"notebook 04 on {WS[2024].name} ({seconds:.0f} s): " + "; ".join(
        f"cell {index}: {text}" for index, text in errors)
    shown = "\n".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs
                      if o.get("output_type") == "stream")
    assert "ws_homework_3_2024.mat (2024 edition)" in shown, (
        "notebook 04 must analyse the 2024 workspace it was given and say so")

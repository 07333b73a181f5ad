"""Test-suite set-up: non-interactive plots, the notebooks' fast mode and workspace, the run's order.

The environment is set before any notebook kernel starts, so nbval's kernels inherit it.
"""
import os
import sys
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("MULTIROTOR_FAST", "1")

REPO = Path(__file__).resolve().parent
sys.path.insert(0, str(REPO / "tests"))
from course_data import WS  # noqa: E402  (where the course's workspaces are: one place for the suite)

#: nbval's runs of the notebooks are kept, so the book's test builds its pages from them (tests/nbval_record.py)
pytest_plugins = ["nbval_record"]

# Notebook 04 reads the course workspace when it is at hand: the 2025 one (the edition the next students
# inherit; the book shows this run), else the 2024 one. A path that names no file stops the notebook (it
# no longer falls back to the synthetic flight), so a clone without the data leaves it unset.
for _year in (2025, 2024):
    if WS[_year].is_file():
        os.environ.setdefault("MULTIROTOR_WORKSPACE", str(WS[_year]))
        break

#: Files whose tests take minutes: they start right after the notebooks, so that the two xdist
#: workers finish together (xdist hands out whole files, in this order: --no-loadscope-reorder).
LONG_FILES = ("tests/project/test_browser.py", "tests/project/test_browser_student.py", "tests/tools/test_workbook_grading.py",
              "tests/tools/test_grading_attacks.py")
#: Made from nbval's run of the notebooks (tests/nbval_record.py): after them and the long files, and
#: before the many short files, which fill the workers' last minutes.
AFTER_THE_NOTEBOOKS = ("tests/project/test_book.py",)


def pytest_collection_modifyitems(session, config, items):
    """The notebooks first, then the long files, the book, and the rest in collection order."""
    def rank(item):
        path = Path(item.path).resolve()
        path = path.relative_to(REPO).as_posix() if path.is_relative_to(REPO) else ""
        if path.startswith("notebooks/"):
            return 0
        if path in LONG_FILES:
            return 1 + LONG_FILES.index(path)
        return 1 + len(LONG_FILES) if path in AFTER_THE_NOTEBOOKS else 2 + len(LONG_FILES)
    items.sort(key=rank)    # a stable sort: each file's own order is kept


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_auto_num_workers(config):
    """``-n auto``: one xdist worker more than the cores this process may use. Much of the suite waits
    on other processes (notebook kernels, JupyterLab, Chromium, nbgrader), so a worker per core leaves
    cores idle while their tests wait."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return cores + 1


def pytest_configure(config):
    """Compile the simulator once, before xdist's workers start, when numba's cache is cold (a fresh
    clone): otherwise both workers and their first notebook kernels compile the same code at once."""
    if hasattr(config, "workerinput") or os.environ.get("MULTIROTOR_SKIP_PRECOMPILE") == "1":
        return
    import subprocess
    subprocess.run([sys.executable, str(REPO / "tools" / "compile_simulator.py"), "--if-cold"], check=True, cwd=REPO)

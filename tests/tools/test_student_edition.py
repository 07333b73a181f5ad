"""The workbook as students meet it (issue 25), without a browser: what the solutions may use, what each
task says, that the text after an exercise never needs the student's function, and the environment's
JupyterLab settings that the set-up command installs.

The browser test (``test_browser.py::test_student_edition_runs_all_in_jupyterlab``) runs the edition in
JupyterLab; these checks are the fast, static half and run where there is no Chromium.
"""
import ast
import json
import re
import subprocess
import sys

import nbformat
import pytest

from conftest import REPO

NOTEBOOKS = sorted((REPO / "notebooks").glob("[0-9]*.ipynb"))
SET_UP = REPO / "tools" / "set_up_clone.py"
#: What a solution may import: a student's answer is plain numpy (scipy.signal.butter for 4a's denominator).
ALLOWED_IMPORTS = {"numpy", "math", "scipy"}


def _workbook_cells(notebook):
    """(task, solution cell, function name) for each exercise of ``notebook``."""
    nb = nbformat.read(notebook, as_version=4)
    found = []
    for index, cell in enumerate(nb.cells):
        if cell.cell_type == "code" and cell.metadata.get("nbgrader", {}).get("solution"):
            name = re.search(r"^def (\w+)\(", cell.source, re.M).group(1)
            found.append((nb.cells[index - 1], cell, name))
    return found


EXERCISES = [(notebook, task, cell, name) for notebook in NOTEBOOKS for task, cell, name in _workbook_cells(notebook)]
IDS = [name for _, _, _, name in EXERCISES]


def test_every_exercise_is_found():
    assert IDS == ["degrees_of_freedom", "allocation_matrix", "coriolis_matrix", "outer_loop_inversion",
                   "ground_effect_ratio", "butterworth_gains", "estimator_step", "geometric_controller",
                   "voliro_allocation"], IDS


def _solution_block(cell):
    match = re.search(r"### BEGIN SOLUTION\n(.*?)\n\s*### END SOLUTION", cell.source, re.S)
    assert match, f"{cell.id}: no ### BEGIN SOLUTION ... ### END SOLUTION block"
    return match.group(1)


@pytest.mark.parametrize("notebook, task, cell, name", EXERCISES, ids=IDS)
def test_solution_is_the_students_own_numpy(notebook, task, cell, name):
    """The answer between the markers is what a student writes: no call into the companion (which the
    grader scores 0 and the edition must not show), no import but numpy, math or scipy."""
    block = _solution_block(cell)
    assert "multirotor_lib" not in cell.source, f"{notebook.name} {name}: the solution uses the companion"
    tree = ast.parse(cell.source)
    imported = {alias.name.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.Import)
                for alias in node.names}
    imported |= {node.module.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    assert imported <= ALLOWED_IMPORTS, f"{notebook.name} {name}: imports {sorted(imported - ALLOWED_IMPORTS)}"
    assert "return" in block, f"{notebook.name} {name}: the solution returns nothing"


@pytest.mark.parametrize("notebook, task, cell, name", EXERCISES, ids=IDS)
def test_task_says_what_may_be_called(notebook, task, cell, name):
    assert task.cell_type == "markdown" and "Workbook exercise" in task.source, (
        f"{notebook.name} {name}: the cell before the solution is not its task")
    line = re.search(r"\*\*What you may call:\*\*(.+)", task.source)
    assert line, f"{notebook.name} {name}: the task does not say what may be called"
    assert "not the companion's `" in line.group(1), (
        f"{notebook.name} {name}: the task must name the companion's function not to call: {line.group(0)}")


def _names_loaded(source):
    """The names a cell reads (its IPython syntax, ``%matplotlib`` say, turned into Python first)."""
    from IPython.core.inputtransformer2 import TransformerManager
    tree = ast.parse(TransformerManager().transform_cell(source))
    return {node.id for node in ast.walk(tree) if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Load)}


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=[n.stem for n in NOTEBOOKS])
def test_the_text_after_an_exercise_does_not_need_the_students_function(notebook):
    """In the student edition each solution is a stub that raises: a narrative cell calling it would fail
    until the exercise is solved (Run All must run every cell). Such a cell uses the companion's function
    instead, and says so."""
    students = {name for _, _, name in _workbook_cells(notebook)}
    nb = nbformat.read(notebook, as_version=4)
    needing = [f"cell {i} ({c.id}) uses {sorted(_names_loaded(c.source) & students)}"
               for i, c in enumerate(nb.cells)
               if c.cell_type == "code" and not c.metadata.get("nbgrader") and _names_loaded(c.source) & students]
    assert not needing, f"{notebook.name}: narrative cells need the student's function: {needing}"


def test_the_check_above_would_catch_a_narrative_cell_that_needs_the_students_function():
    """The detector itself: a cell calling ``allocation_matrix`` is found, one calling the companion's
    ``allocation.allocation_matrix`` is not."""
    assert "allocation_matrix" in _names_loaded("A = allocation_matrix(0.3, 1e-5, 2e-7)")
    assert "allocation_matrix" not in _names_loaded("A = allocation.allocation_matrix(frame, 1e-5, 2e-7)")


# --------------------------------------------------------------------------- the environment's JupyterLab

def _set_up(tmp_path, config):
    repo = tmp_path / "clone"
    repo.mkdir(exist_ok=True)
    (repo / ".gitattributes").write_text((REPO / ".gitattributes").read_text())
    subprocess.run(["git", "init", "-q", str(repo)], check=True)
    done = subprocess.run([sys.executable, str(SET_UP), "--repo", str(repo), "--jupyter-config", str(config)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_set_up_installs_the_students_jupyterlab_settings(tmp_path):
    """The README's set-up command writes, beside the server's configuration: no news question, no release
    check, nbgrader's instructor plugins and server extensions off, Validate kept; a second run changes
    nothing and what was there stays."""
    config = tmp_path / "etc" / "jupyter" / "jupyter_server_config.json"
    config.parent.mkdir(parents=True)
    config.write_text(json.dumps({"ServerApp": {"jpserver_extensions": {"some_extension": True}}}))
    out = _set_up(tmp_path, config)
    assert "no news pop-up, no nbgrader instructor UI" in out, out
    labconfig = config.parent / "labconfig"
    overrides = json.loads((labconfig / "default_setting_overrides.json").read_text())
    assert overrides["@jupyterlab/apputils-extension:notification"] == {"fetchNews": "false",
                                                                         "checkForUpdates": False}
    disabled = json.loads((labconfig / "page_config.json").read_text())["disabledExtensions"]
    assert {name for name, off in disabled.items() if off} == {
        "@jupyter/nbgrader:menu", "@jupyter/nbgrader:create-assignment", "@jupyter/nbgrader:formgrader",
        "@jupyter/nbgrader:course-list", "@jupyter/nbgrader:assignment-list"}
    assert "@jupyter/nbgrader:validate-assignment" not in disabled
    server = json.loads(config.read_text())
    extensions = server["ServerApp"]["jpserver_extensions"]
    assert extensions == {"some_extension": True, "nbgrader.server_extensions.formgrader": False,
                          "nbgrader.server_extensions.course_list": False,
                          "nbgrader.server_extensions.assignment_list": False}
    assert server["ContentsManager"]["pre_save_hook"] == "multirotor_tools.jupyter_hooks.strip_tracked_notebook"
    written = {path: path.read_text() for path in (config, labconfig / "default_setting_overrides.json",
                                                   labconfig / "page_config.json")}
    _set_up(tmp_path, config)
    assert {path: path.read_text() for path in written} == written, "a second set-up changed the settings"


def test_the_plugins_switched_off_are_nbgraders_own():
    """Each plugin name the settings disable is one nbgrader's lab extension registers (a renamed plugin
    would silently stay on)."""
    import importlib.metadata
    import importlib.util
    from pathlib import Path
    version = importlib.metadata.version("nbgrader")
    shipped = Path(importlib.util.find_spec("nbgrader").origin).parent / "labextension" / "static"
    if not shipped.is_dir():        # installed as data files: the environment's share/jupyter
        shipped = Path(sys.prefix) / "share" / "jupyter" / "labextensions" / "@jupyter" / "nbgrader" / "static"
    code = "\n".join(p.read_text(errors="replace") for p in shipped.glob("*.js"))
    disabled = json.loads((REPO / "share" / "jupyter" / "labconfig" / "page_config.json").read_text())
    missing = [name for name in disabled["disabledExtensions"] if f'"{name}"' not in code]
    assert not missing, f"nbgrader {version} registers no plugin named {missing}"
    assert '"@jupyter/nbgrader:validate-assignment"' in code

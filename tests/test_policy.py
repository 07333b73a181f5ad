"""Project policy: notebooks stored clean and shaped alike, packaging lists in agreement,
the README's test command being what CI runs, and no course data committed."""
import json
import re
import subprocess
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((REPO / "notebooks").glob("*.ipynb"))


def tracked_files():
    out = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True).stdout
    return out.split()


def test_there_are_notebooks():
    assert NOTEBOOKS, "notebooks/ holds no notebook"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_stored_clean_and_well_shaped(path):
    nb = json.loads(path.read_text())
    cells = nb["cells"]
    code = [c for c in cells if c["cell_type"] == "code"]
    for i, cell in enumerate(code):
        assert not cell.get("outputs"), f"{path.name}: code cell {i} has stored outputs"
        assert cell.get("execution_count") is None, f"{path.name}: code cell {i} has an execution count"
    assert nb["metadata"].get("kernelspec", {}).get("name") == "python3", f"{path.name}: kernelspec is not python3"
    first = cells[0]
    assert first["cell_type"] == "markdown" and "".join(first["source"]).lstrip().startswith("# "), \
        f"{path.name}: the first cell must be a markdown title ('# ...')"
    imports = "".join(cells[1]["source"]).splitlines()
    assert cells[1]["cell_type"] == "code" and imports, f"{path.name}: the second cell must be the imports cell"
    for line in imports:
        stripped = line.strip()
        assert (not stripped or stripped.startswith(("import ", "from ", "%", "#"))), \
            f"{path.name}: the imports cell holds a non-import line: {line!r}"
    assert any(re.search(r"^\s*assert\b", "".join(c["source"]), re.M) for c in code), \
        f"{path.name}: no check cell (a cell with an assert)"
    text = "".join("".join(c["source"]) for c in code)
    assert "sys.path" not in text, f"{path.name}: edits sys.path; import the installed package instead"


def _requirement_names(requirements):
    return {re.split(r"[<>=!~ \[]", r.strip(), maxsplit=1)[0].lower().replace("_", "-") for r in requirements}


def test_pyproject_and_environment_yml_agree():
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    pip_side = _requirement_names(project["dependencies"] + project["optional-dependencies"]["test"])
    env_lines = (REPO / "environment.yml").read_text().splitlines()
    conda_side = set()
    env_lines = env_lines[env_lines.index("dependencies:") + 1:]
    for line in env_lines:
        m = re.match(r"^\s{2}- ([A-Za-z0-9_.\-]+)", line)
        if m and m.group(1) not in ("python", "pip"):
            conda_side.add(m.group(1).lower().replace("_", "-"))
    assert pip_side == conda_side, f"only in pyproject: {pip_side - conda_side}; only in environment.yml: {conda_side - pip_side}"


def test_ci_runs_the_readme_test_command():
    readme = (REPO / "README.md").read_text()
    m = re.search(r"<!-- test-command -->\s*```(?:bash|sh)?\n(.+?)\n```", readme, re.S)
    assert m, "README.md must mark its test command with <!-- test-command -->"
    command = m.group(1).strip()
    assert command in (REPO / ".ci" / "run").read_text(), f"`.ci/run` does not run the README's test command: {command}"


def test_no_course_workspace_is_committed():
    assert not [f for f in tracked_files() if f.endswith(".mat")], "course workspace files belong to students: not in git"

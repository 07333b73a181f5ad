"""The student edition of the workbook, made with nbgrader from the solution notebooks.

The solution notebooks in ``notebooks/`` are the single source. Their workbook cells carry nbgrader's
cell metadata (``solution`` cells with ``### BEGIN SOLUTION`` regions, locked ``grade`` cells with
points, hidden checks between ``### BEGIN HIDDEN TESTS`` markers). :func:`make_student_edition` copies
the notebooks into a temporary nbgrader course and runs ``nbgrader generate_assignment``, which
replaces each solution by a stub and removes the hidden checks; the course (it holds the solutions)
is deleted afterwards. Grading does not use nbgrader: see :mod:`.grading` and :mod:`.classroom`.
"""
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from multirotor_tools.grading.grader import NOTEBOOKS

REPO = Path(__file__).resolve().parents[2]
SOLUTION_NOTEBOOKS = REPO / "notebooks"
ASSIGNMENT = "workbook"
COURSE_ID = "multirotor-workbook"
#: The file listing what :func:`make_student_edition` wrote into a folder (it may write there again).
EDITION_MARKER = ".multirotor-student-edition"


class EditionError(ValueError):
    """A folder the student edition must not be written into (one line naming it)."""


def _config_text():
    return (
        "c = get_config()\n"
        f"c.CourseDirectory.course_id = {COURSE_ID!r}\n"
        "c.CourseDirectory.ignore = ['.ipynb_checkpoints', '*.pyc', '__pycache__', 'feedback']\n"
        "c.ClearSolutions.code_stub = {'python': '# YOUR CODE HERE\\nraise NotImplementedError()'}\n"
        "c.ClearSolutions.text_stub = 'YOUR ANSWER HERE'\n"
        "c.Exchange.root = ''\n"
    )


def workbook_notebooks(source=SOLUTION_NOTEBOOKS, names=None):
    """The solution notebooks that hold workbook cells (nbgrader metadata), in course order (``names``: only these)."""
    found = []
    for name in NOTEBOOKS if names is None else names:
        path = Path(source) / f"{name}.ipynb"
        if path.is_file() and '"nbgrader"' in path.read_text(encoding="utf-8"):
            found.append(path)
    return found


def check_edition_dir(out_dir, source=SOLUTION_NOTEBOOKS):
    """``out_dir`` resolved, or :class:`EditionError`: never the solution notebooks' folder, nor a folder
    holding notebooks this tool did not write there (they may be a student's work, or the solutions)."""
    out_dir, source = Path(out_dir).expanduser().resolve(), Path(source).resolve()
    if out_dir == source:
        raise EditionError(f"--out {out_dir}: that is the solution notebooks' folder; the edition would replace "
                           "the solutions by stubs")
    if out_dir.exists() and not out_dir.is_dir():
        raise EditionError(f"--out {out_dir}: a file, not a folder")
    written = set()
    marker = out_dir / EDITION_MARKER
    if marker.is_file():
        written = set(marker.read_text(encoding="utf-8").split())
    if out_dir.is_dir():
        foreign = sorted(p.name for p in out_dir.glob("*.ipynb") if p.name not in written)
        if foreign:
            raise EditionError(f"--out {out_dir}: it holds notebooks this tool did not write ({', '.join(foreign[:3])}"
                               f"{' ...' if len(foreign) > 3 else ''}); name an empty or new folder")
    return out_dir


def _nbgrader(args, cwd, *, timeout):
    # nbgrader runs the ``alembic`` command of its own environment by name: this Python's scripts go first on PATH
    import os
    env = dict(os.environ)
    scripts = os.path.dirname(sys.executable)
    env["PATH"] = os.pathsep.join([scripts, env.get("PATH", "")]) if env.get("PATH") else scripts
    return subprocess.run([sys.executable, "-m", "nbgrader", *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)


def make_student_edition(out_dir, *, source=SOLUTION_NOTEBOOKS, names=None):
    """Generate the student edition of every workbook notebook into ``out_dir``; returns the paths written.

    ``names``: only these notebooks (stems), default every workbook notebook. Refuses (:class:`EditionError`)
    the solution notebooks' folder and a folder with notebooks it did not write.
    """
    out_dir = check_edition_dir(out_dir, source)
    notebooks = workbook_notebooks(source, names)
    with tempfile.TemporaryDirectory(prefix="student-edition-course-") as course_dir:
        course_dir = Path(course_dir)
        (course_dir / "source" / ASSIGNMENT).mkdir(parents=True)
        for path in notebooks:
            shutil.copy2(path, course_dir / "source" / ASSIGNMENT / path.name)
        (course_dir / "nbgrader_config.py").write_text(_config_text(), encoding="utf-8")
        done = _nbgrader(["generate_assignment", ASSIGNMENT, "--force", "--create"], course_dir, timeout=600)
        if done.returncode != 0:
            raise RuntimeError(f"nbgrader generate_assignment failed:\n{(done.stdout + done.stderr)[-4000:]}")
        out_dir.mkdir(parents=True, exist_ok=True)
        written = []
        for path in sorted((course_dir / "release" / ASSIGNMENT).glob("*.ipynb")):
            target = out_dir / path.name
            nb = json.loads(path.read_text(encoding="utf-8"))
            target.write_text(json.dumps(nb, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
            written.append(target)
    (out_dir / EDITION_MARKER).write_text("\n".join(p.name for p in written) + "\n", encoding="utf-8")
    return written

"""The workbook as an nbgrader course: the student edition, and grading a folder of submissions.

The solution notebooks in ``notebooks/`` are the single source. Their workbook cells carry nbgrader's
cell metadata (``solution`` cells with ``### BEGIN SOLUTION`` regions, locked ``grade`` cells with
points, hidden checks between ``### BEGIN HIDDEN TESTS`` markers). :func:`make_student_edition` copies
the notebooks into an nbgrader course directory and runs ``nbgrader generate_assignment``, which
replaces each solution by a stub and removes the hidden checks. :func:`grade` makes a grading course
whose one notebook holds every notebook's workbook cells (:func:`set_up_grading_course`) and runs
``nbgrader autograde`` once per submission, each in its own process with a time limit and a memory
limit, on a private copy of that course (the gradebook restores the check cells a student may have
changed or deleted). A submission's notebooks are joined into one notebook (:func:`combine`, a
namespace reset between two notebooks), so one kernel starts and the library is imported once per
submission. It reads each check's score from the gradebook and writes a report per student and a
class CSV.

A submission's kernel runs with an audit hook (:mod:`.guard`) that refuses to open the hidden checks
(the solution notebooks, the course's ``source/`` and gradebook, other submissions); a submission
that tries gets 0 and says which file it asked for. Everything runs locally: no Docker, no network.
"""
import csv
import json
import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SOLUTION_NOTEBOOKS = REPO / "notebooks"
ASSIGNMENT = "workbook"
COURSE_ID = "multirotor-workbook"
#: The notebooks with workbook exercises, in course order.
NOTEBOOKS = ("01_dof_and_allocation", "02_controller_comparison", "03_ground_and_ceiling_effect",
             "04_wrench_estimator", "05_geometric_control", "06_tilting_quadrotor")
#: Default limits of one submission: whole process [s], one cell [s], address space [bytes].
TIME_LIMIT = 600.0
CELL_TIME_LIMIT = 300
MEMORY_LIMIT = 4 * 2 ** 30
_GRADE_ID = re.compile(r"^(?P<exercise>.+)-(?P<check>public|hidden|flight|[a-z]+)$")


def _config_text(cell_timeout):
    return (
        "c = get_config()\n"
        f"c.CourseDirectory.course_id = {COURSE_ID!r}\n"
        "c.CourseDirectory.ignore = ['.ipynb_checkpoints', '*.pyc', '__pycache__', 'feedback']\n"
        "c.ClearSolutions.code_stub = {'python': '# YOUR CODE HERE\\nraise NotImplementedError()'}\n"
        "c.ClearSolutions.text_stub = 'YOUR ANSWER HERE'\n"
        f"c.Execute.timeout = {int(cell_timeout)}\n"
        "c.Execute.interrupt_on_timeout = True\n"
        "c.Execute.raise_on_iopub_timeout = False\n"   # one slow cell must not void the whole submission
        "c.Execute.iopub_timeout = 30\n"
        "c.OverwriteCells.add_missing_cells = True\n"
        "c.Exchange.root = ''\n"
    )


def _nbgrader(args, cwd, *, env=None, timeout=None, limits=None):
    """Run ``python -m nbgrader ARGS`` in the course directory ``cwd``; returns the CompletedProcess."""
    def set_limits():
        os.setsid()
        if limits is not None:
            import resource
            resource.setrlimit(resource.RLIMIT_AS, (limits, limits))
    # nbgrader runs the ``alembic`` command of its own environment by name: put this Python's
    # scripts first on PATH, so grading works from a venv that was not activated
    env = dict(os.environ if env is None else env)
    scripts = os.path.dirname(sys.executable)
    env["PATH"] = os.pathsep.join([scripts, env.get("PATH", "")]) if env.get("PATH") else scripts
    process = subprocess.Popen([sys.executable, "-m", "nbgrader", *args], cwd=cwd, env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, preexec_fn=set_limits)
    try:
        out, _ = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, 9)
        out, _ = process.communicate()
        return subprocess.CompletedProcess(process.args, "timeout", out, None)
    return subprocess.CompletedProcess(process.args, process.returncode, out, None)


def workbook_notebooks(source=SOLUTION_NOTEBOOKS, names=None):
    """The solution notebooks that hold workbook cells (nbgrader metadata), in course order (``names``: only these)."""
    found = []
    for name in NOTEBOOKS if names is None else names:
        path = Path(source) / f"{name}.ipynb"
        if path.is_file() and '"nbgrader"' in path.read_text(encoding="utf-8"):
            found.append(path)
    return found


def set_up_course(course_dir, *, source=SOLUTION_NOTEBOOKS, cell_timeout=CELL_TIME_LIMIT, names=None):
    """An nbgrader course directory at ``course_dir`` with the solution notebooks as the assignment's source."""
    course_dir = Path(course_dir)
    if course_dir.exists():
        shutil.rmtree(course_dir)
    (course_dir / "source" / ASSIGNMENT).mkdir(parents=True)
    for path in workbook_notebooks(source, names):
        shutil.copy2(path, course_dir / "source" / ASSIGNMENT / path.name)
    (course_dir / "nbgrader_config.py").write_text(_config_text(cell_timeout), encoding="utf-8")
    return course_dir


def make_student_edition(out_dir, *, course_dir=None, source=SOLUTION_NOTEBOOKS, names=None):
    """Generate the student edition of every workbook notebook into ``out_dir``; returns the paths written.

    ``course_dir`` (default ``out_dir/../.workbook-course``) keeps nbgrader's course with the gradebook;
    ``names``: only these notebooks (stems), default every workbook notebook.
    """
    out_dir = Path(out_dir)
    course_dir = Path(course_dir) if course_dir else out_dir.parent / f".{out_dir.name}-course"
    set_up_course(course_dir, source=source, names=names)
    done = _nbgrader(["generate_assignment", ASSIGNMENT, "--force", "--create"], course_dir, timeout=600)
    if done.returncode != 0:
        raise RuntimeError(f"nbgrader generate_assignment failed:\n{done.stdout[-4000:]}")
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for path in sorted((course_dir / "release" / ASSIGNMENT).glob("*.ipynb")):
        target = out_dir / path.name
        shutil.copy2(path, target)
        written.append(target)
    return written


# ------------------------------------------------------------------------------------------ grading

@dataclass
class CheckScore:
    notebook: str
    grade_id: str
    exercise: str
    check: str
    score: float
    max_score: float
    message: str = ""


@dataclass
class SubmissionResult:
    student: str
    checks: list = field(default_factory=list)
    messages: list = field(default_factory=list)
    seconds: float = 0.0

    @property
    def score(self):
        return sum(c.score for c in self.checks)

    @property
    def max_score(self):
        return sum(c.max_score for c in self.checks)

    def exercises(self):
        """{exercise: (score, max)} in course order."""
        out = {}
        for c in self.checks:
            s, m = out.get(c.exercise, (0.0, 0.0))
            out[c.exercise] = (s + c.score, m + c.max_score)
        return out


def split_grade_id(grade_id):
    """``"allocation-public"`` -> ``("allocation", "public")``."""
    match = _GRADE_ID.match(grade_id)
    return (match["exercise"], match["check"]) if match else (grade_id, "check")


def grade_cells(notebook_path):
    """(grade_id, points) of the grade cells of a notebook, in order."""
    nb = json.loads(Path(notebook_path).read_text(encoding="utf-8"))
    return [(c["metadata"]["nbgrader"]["grade_id"], float(c["metadata"]["nbgrader"].get("points", 0)))
            for c in nb["cells"] if c.get("metadata", {}).get("nbgrader", {}).get("grade")]


def trim_to_exercises(submitted, released):
    """The submission with only the workbook cells and the cells the student added (for fast grading).

    Keeps every cell with nbgrader metadata and every code cell whose id is not one of the released
    notebook's other cells, in the submission's order; the notebook's narrative and its long
    computations are left out (they are the instructor's, not the student's work).
    """
    released_ids = {c.get("id") for c in released["cells"] if "nbgrader" not in c.get("metadata", {})}
    kept = [c for c in submitted["cells"]
            if "nbgrader" in c.get("metadata", {}) or (c.get("cell_type") == "code" and c.get("id") not in released_ids)]
    out = dict(submitted)
    out["cells"] = kept
    return out


def _error_message(cell):
    for output in cell.get("outputs", []):
        if output.get("output_type") == "error":
            if output.get("ename") in ("KeyboardInterrupt", "CellTimeoutError"):
                return ("interrupted at the cell time limit: the cell ran too long (a loop that never ends, or a "
                        "computation far slower than it should be)")
            text = f"{output.get('ename')}: {output.get('evalue')}"
            return text if len(text) < 1500 else text[:1500] + " ..."
    return ""


#: The grader's cell between two notebooks of a combined submission: a fresh namespace, as in a kernel of its own
#: (the imported modules stay loaded, which is what makes one kernel per submission fast), and no figures left open.
RESET_SOURCE = ("# the grader: the next notebook starts from an empty namespace, as in a kernel of its own\n"
                "import sys as _sys\n"
                "if 'matplotlib.pyplot' in _sys.modules:\n"
                "    _sys.modules['matplotlib.pyplot'].close('all')\n"
                "get_ipython().run_line_magic('reset', '-f')")
#: The one notebook a submission is graded as (its notebooks' cells in course order).
COMBINED = ASSIGNMENT


def _code_cell(source, cell_id, **metadata):
    return {"cell_type": "code", "execution_count": None, "id": cell_id, "metadata": metadata, "outputs": [],
            "source": source}


def combine(parts):
    """One notebook from ``parts`` = [(name, notebook dict), ...]: their cells in order, a reset cell
    (:data:`RESET_SOURCE`) before each part but the first, cell ids made unique; metadata of the first part."""
    cells, seen = [], set()
    for index, (name, nb) in enumerate(parts):
        if index:
            cells.append(_code_cell(RESET_SOURCE, f"grader-reset-{index}", workbook_part=name))
        for cell in nb["cells"]:
            cell = dict(cell)
            cell_id = str(cell.get("id") or f"cell-{len(cells)}")
            while cell_id in seen:
                cell_id = f"{cell_id[:56]}-{len(cells)}"
            seen.add(cell_id)
            cell["id"] = cell_id
            cells.append(cell)
    first = next((nb for _, nb in parts if nb.get("metadata")), parts[0][1] if parts else {})
    return {"cells": cells, "metadata": first.get("metadata", {}), "nbformat": 4,
            "nbformat_minor": max(int(first.get("nbformat_minor", 5)), 5)}


def workbook_cells(nb):
    """The notebook with only its workbook cells (nbgrader metadata)."""
    out = dict(nb)
    out["cells"] = [c for c in nb["cells"] if "nbgrader" in c.get("metadata", {})]
    return out


def restore_workbook_cells(submitted, source):
    """``submitted`` with a placeholder for each workbook cell of ``source`` it lacks (deleted, or the notebook was
    not submitted: pass ``{"cells": []}``), after the source's previous workbook cell.

    A placeholder has the cell's nbgrader metadata and no code: nbgrader puts the locked checks back from its
    gradebook, and a missing solution stays missing (its checks score 0). nbgrader itself cannot restore a
    check whose solution cell is gone, and would fail the whole submission.
    """
    cells = list(submitted["cells"])

    def position(grade_id):
        return next((i for i, c in enumerate(cells) if c.get("metadata", {}).get("nbgrader", {}).get("grade_id")
                     == grade_id), None)

    previous = None
    for cell in source["cells"]:
        meta = cell.get("metadata", {}).get("nbgrader")
        if not meta:
            continue
        if position(meta["grade_id"]) is None:
            after = position(previous) if previous is not None else None
            placeholder = {"cell_type": cell["cell_type"], "id": f"restored-{meta['grade_id']}"[:64],
                           "metadata": {"nbgrader": dict(meta)}, "source": ""}
            if cell["cell_type"] == "code":
                placeholder.update(execution_count=None, outputs=[])
            cells.insert(0 if after is None else after + 1, placeholder)
        previous = meta["grade_id"]
    out = dict(submitted)
    out["cells"] = cells
    return out


def set_up_grading_course(course_dir, source_notebooks, *, cell_timeout=CELL_TIME_LIMIT):
    """The course submissions are graded in: ONE source notebook (:data:`COMBINED`) holding the workbook cells of
    every notebook of ``source_notebooks`` (paths, course order), and its gradebook (nbgrader generate_assignment).

    A submission is graded as one notebook too (:func:`grade_submission`): one kernel start and one import of
    the library per submission instead of one per notebook.
    """
    course_dir = Path(course_dir)
    if course_dir.exists():
        shutil.rmtree(course_dir)
    (course_dir / "source" / ASSIGNMENT).mkdir(parents=True)
    parts = [(Path(p).stem, workbook_cells(json.loads(Path(p).read_text(encoding="utf-8")))) for p in source_notebooks]
    (course_dir / "source" / ASSIGNMENT / f"{COMBINED}.ipynb").write_text(json.dumps(combine(parts)), encoding="utf-8")
    (course_dir / "nbgrader_config.py").write_text(_config_text(cell_timeout), encoding="utf-8")
    done = _nbgrader(["generate_assignment", ASSIGNMENT, "--force", "--create"], course_dir, timeout=600)
    if done.returncode != 0:
        raise RuntimeError(f"nbgrader generate_assignment failed:\n{done.stdout[-4000:]}")
    return course_dir


def _read_scores(course_dir, student, expected, missing=()):
    """Scores per grade cell from the student's gradebook, messages from the autograded notebook.

    ``expected`` {notebook: [(grade_id, points)]} names each check's notebook; ``missing`` the notebooks not
    submitted (their checks say so)."""
    from nbgrader.api import Gradebook
    checks = []
    messages = {}
    autograded = course_dir / "autograded" / student / ASSIGNMENT / f"{COMBINED}.ipynb"
    if autograded.is_file():
        nb = json.loads(autograded.read_text(encoding="utf-8"))
        for cell in nb["cells"]:
            meta = cell.get("metadata", {}).get("nbgrader", {})
            if meta.get("grade"):
                messages[meta["grade_id"]] = _error_message(cell)
    db = f"sqlite:///{course_dir / 'gradebook.db'}"
    with Gradebook(db, COURSE_ID) as gb:
        for notebook, cells in expected.items():
            for grade_id, points in cells:
                exercise, check = split_grade_id(grade_id)
                if notebook in missing:
                    checks.append(CheckScore(notebook, grade_id, exercise, check, 0.0, points,
                                              "not submitted, or not a readable notebook"))
                    continue
                try:
                    grade = gb.find_grade(grade_id, COMBINED, ASSIGNMENT, student)
                    score = float(grade.score or 0.0)
                except Exception:   # not graded (the process stopped before it)
                    score = 0.0
                    messages.setdefault(grade_id, "not graded: the run stopped before this check")
                checks.append(CheckScore(notebook, grade_id, exercise, check, score, points, messages.get(grade_id, "")))
    return checks


def _zero(expected, message):
    return [CheckScore(nb, gid, *split_grade_id(gid), 0.0, pts, message) for nb, cells in expected.items()
            for gid, pts in cells]


def grade_submission(student, files, template, work_dir, *, time_limit=TIME_LIMIT, memory_limit=MEMORY_LIMIT,
                     whole_notebooks=False, fast=True, protected=(), sources=None):
    """Grade one student's notebooks (``files``: name -> path) on a private copy of the grading course ``template``
    (:func:`set_up_grading_course`); ``sources``: {name: solution notebook path}, the notebooks it was made from.

    The submitted notebooks (only their workbook cells and the student's own, unless ``whole_notebooks``) are
    joined into one notebook (:func:`combine`), run by one ``nbgrader autograde`` process in one kernel.
    """
    from . import guard
    started = time.perf_counter()
    course = Path(work_dir) / "course"
    if course.exists():
        shutil.rmtree(course)
    shutil.copytree(template, course, ignore=shutil.ignore_patterns("release", "submitted", "autograded", "feedback"))
    sources = sources or {}
    expected = {name: grade_cells(path) for name, path in sources.items()}
    result = SubmissionResult(student)
    for name, path in files.items():
        if name not in expected:
            result.messages.append(f"{Path(path).name}: not a workbook notebook, ignored")
    parts, missing = [], set()
    for name in expected:
        source = json.loads(Path(sources[name]).read_text(encoding="utf-8"))
        nb = {"cells": [], "metadata": source.get("metadata", {})}
        if name not in files:
            result.messages.append(f"{name}.ipynb was not submitted: its checks score 0")
            missing.add(name)
        else:
            try:
                nb = json.loads(Path(files[name]).read_text(encoding="utf-8"))
                if not isinstance(nb, dict) or not isinstance(nb.get("cells"), list):
                    raise ValueError("no cells")
            except (ValueError, UnicodeDecodeError) as error:
                result.messages.append(f"{name}.ipynb is not a readable notebook ({error}): its checks score 0")
                missing.add(name)
                nb = {"cells": [], "metadata": source.get("metadata", {})}
        if name not in missing and not whole_notebooks:
            nb = trim_to_exercises(nb, source)
        parts.append((name, restore_workbook_cells(nb, source)))
    if missing == set(expected):
        result.checks = [CheckScore(nb, gid, *split_grade_id(gid), 0.0, pts, "not submitted or not readable")
                         for nb, cells in expected.items() for gid, pts in cells]
        result.seconds = time.perf_counter() - started
        return result
    submitted = course / "submitted" / student / ASSIGNMENT
    submitted.mkdir(parents=True)
    (submitted / f"{COMBINED}.ipynb").write_text(json.dumps(combine(parts)), encoding="utf-8")
    flag = Path(work_dir) / "guard.log"
    flag.unlink(missing_ok=True)
    env = guard.environment(dict(os.environ), protected=[*protected, course / "source", course / "gradebook.db"],
                            allowed=[course / "autograded" / student], flag=flag)
    env["MULTIROTOR_FAST"] = "1" if fast else "0"
    env["MPLBACKEND"] = "Agg"
    from .feedback import FIGURES
    env[FIGURES] = "0"   # nothing shows the grader's figures: the checks draw none (and matplotlib is not imported)
    done = _nbgrader(["autograde", ASSIGNMENT, "--student", student, "--force", "--create"], course, env=env,
                     timeout=time_limit, limits=memory_limit)
    (Path(work_dir) / "autograde.log").write_text(done.stdout or "", encoding="utf-8")
    result.seconds = time.perf_counter() - started
    if flag.is_file() and flag.read_text().strip():
        asked = flag.read_text().strip().splitlines()[0]
        result.checks = _zero(expected, "the submission tried to read the hidden checks")
        result.messages.append(f"tried to read the hidden checks ({asked}): the submission scores 0; "
                               "the instructor may look at it")
        return result
    if done.returncode == "timeout":
        result.messages.append(f"grading stopped after the time limit of {time_limit:g} s; checks not reached "
                               "score 0 (a cell that runs forever?)")
    elif done.returncode != 0:
        tail = " | ".join(line for line in (done.stdout or "").splitlines()[-6:] if line.strip())
        killed = done.returncode < 0 or "MemoryError" in (done.stdout or "") or "Kernel died" in (done.stdout or "")
        result.messages.append(("the grading process ran out of memory or its kernel died (memory limit "
                                f"{memory_limit / 2 ** 30:g} GiB)" if killed else
                                f"nbgrader autograde exited with status {done.returncode}") + f": {tail[-600:]}")
    result.checks = _read_scores(course, student, expected, missing)
    return result


def collect_submissions(folder):
    """{student: {notebook name: path}} from ``folder/<student>/*.ipynb`` (or ``folder/<student>/workbook/``)."""
    students = {}
    for entry in sorted(Path(folder).iterdir()):
        if not entry.is_dir() or entry.name.startswith("."):
            continue
        base = entry / ASSIGNMENT if (entry / ASSIGNMENT).is_dir() else entry
        files = {p.stem: p for p in sorted(base.glob("*.ipynb")) if not p.name.startswith(".")}
        if not re.fullmatch(r"[A-Za-z0-9_.@+-]+", entry.name):
            raise ValueError(f"student folder names may hold letters, digits and _ . @ + - only: {entry.name!r}")
        students[entry.name] = files
    return students


def _grade_one(arguments):
    student, files, template, work, options = arguments
    try:
        return grade_submission(student, files, template, work, **options)
    except Exception as error:   # the grader's own failure for one student: report it, go on
        result = SubmissionResult(student)
        result.messages.append(f"grading failed ({type(error).__name__}: {error}); score 0")
        return result


def grade(submissions, out_dir, *, jobs=None, source=SOLUTION_NOTEBOOKS, course_dir=None, warm=True,
          grading_course=None, **options):
    """Grade every student folder of ``submissions`` into ``out_dir``; returns the list of SubmissionResult.

    Writes ``out_dir/grades.csv`` (one row per student: total, then each exercise) ,
    ``out_dir/checks.csv`` (one row per student and check) and ``out_dir/reports/<student>.txt``.
    ``course_dir``: the course :func:`make_student_edition` made (its ``source/`` holds the notebooks the edition
    was made from; default: the solution notebooks in ``source``). ``warm``: run the checks once first, so that
    numba's cache is filled before the kernels start. ``grading_course``: the ``course`` folder of an earlier
    grade() of the same notebooks, used again instead of generating it (its gradebook holds no students).
    ``options``: time_limit, cell_time_limit, memory_limit, whole_notebooks, fast (see :func:`grade_submission`).
    """
    from concurrent.futures import ThreadPoolExecutor
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    template = out_dir / "course"
    cell_timeout = options.pop("cell_time_limit", CELL_TIME_LIMIT)
    if course_dir is not None:   # the course make_student_edition left: the notebooks the edition was made from
        if not (Path(course_dir) / "release" / ASSIGNMENT).is_dir():
            raise ValueError(f"course_dir must be a course made by make_student_edition (with release/{ASSIGNMENT}/), "
                             f"got {course_dir}")
        notebooks = workbook_notebooks(Path(course_dir) / "source" / ASSIGNMENT)
    else:
        notebooks = workbook_notebooks(source)
    sources = {p.stem: p.resolve() for p in notebooks}
    students = collect_submissions(submissions)
    if grading_course is not None:
        if template.exists():
            shutil.rmtree(template)
        shutil.copytree(grading_course, template, ignore=shutil.ignore_patterns("submitted", "autograded", "feedback"))
        (template / "nbgrader_config.py").write_text(_config_text(cell_timeout), encoding="utf-8")
        if warm:
            warm_up()
    elif warm:   # while nbgrader builds the grading course (a process of its own)
        from concurrent.futures import ThreadPoolExecutor as _Pool
        with _Pool(max_workers=1) as pool:
            building = pool.submit(set_up_grading_course, template, notebooks, cell_timeout=cell_timeout)
            warm_up()
            building.result()
    else:
        set_up_grading_course(template, notebooks, cell_timeout=cell_timeout)
    protected = [Path(source).resolve(), Path(submissions).resolve(), template.resolve(), (out_dir / "work").resolve(),
                 (out_dir / "reports").resolve(), *(p.parent for p in sources.values())]
    if course_dir is not None:
        protected.append(Path(course_dir).resolve())
    jobs = jobs or max(1, os.cpu_count() or 1)
    tasks = [(s, f, template, out_dir / "work" / s, dict(options, protected=protected, sources=sources))
             for s, f in students.items()]
    with ThreadPoolExecutor(max_workers=jobs) as pool:   # each task waits on its own nbgrader process
        results = list(pool.map(_grade_one, tasks))
    write_reports(results, out_dir)
    return results


def warm_up():
    """Run every check once on the library's own answers, so the kernels find numba's compiled code cached
    (a cold cache would make each submission's kernel compile the simulator again, in parallel)."""
    from . import selftest
    selftest.run_reference_checks(plot=False)


def write_reports(results, out_dir):
    """``grades.csv``, ``checks.csv`` and one text report per student."""
    out_dir = Path(out_dir)
    exercises = []
    for r in results:
        for name in r.exercises():
            if name not in exercises:
                exercises.append(name)
    with open(out_dir / "grades.csv", "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(["student", "score", "max_score", *exercises, "messages"])
        for r in results:
            per = r.exercises()
            writer.writerow([r.student, f"{r.score:g}", f"{r.max_score:g}",
                             *(f"{per.get(e, (0, 0))[0]:g}" for e in exercises), " | ".join(r.messages)])
    with open(out_dir / "checks.csv", "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(["student", "notebook", "exercise", "check", "score", "max_score", "message"])
        for r in results:
            for c in r.checks:
                writer.writerow([r.student, c.notebook, c.exercise, c.check, f"{c.score:g}", f"{c.max_score:g}",
                                 c.message])
    reports = out_dir / "reports"
    reports.mkdir(exist_ok=True)
    for r in results:
        lines = [f"{r.student}: {r.score:g} / {r.max_score:g} points (graded in {r.seconds:.0f} s)", ""]
        lines += [f"NOTE: {m}" for m in r.messages]
        for exercise, (s, m) in r.exercises().items():
            lines.append(f"{exercise}: {s:g} / {m:g}")
            for c in r.checks:
                if c.exercise == exercise:
                    lines.append(f"    {c.check:8s} {c.score:g}/{c.max_score:g}" + (f"  {c.message}" if c.message else ""))
        (reports / f"{r.student}.txt").write_text("\n".join(lines) + "\n", encoding="utf-8")

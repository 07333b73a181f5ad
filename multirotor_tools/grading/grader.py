"""Grading one student: the student's code in a sandbox, the checks here, a score from the checks alone.

The solution notebooks are the single source (:func:`exercises`): each exercise is a solution cell
(nbgrader ``solution`` metadata, ``grade_id`` ``<exercise>-solution``) and its check cells
(``<exercise>-public``, ``-flight``, ``-hidden``, with points). For each exercise of a submission:

1. the student's own code cells of that notebook (:func:`student_cells`: the solution cells and any
   cell the student added; never the notebook's check or narrative cells, even edited or copied) run
   in a fresh :class:`~.sandbox.Sandbox`, each cell with its own time limit;
2. the check cells, taken from the solution notebooks (never from the submission), run in this
   process with each of the student's functions bound to a :class:`~.sandbox.StudentFunction` that
   calls it across the boundary, in strict mode (a failed check raises ``CheckFailed``);
3. a check scores its points when it returns and 0 when it raises; the score is the sum, and
   nothing the student's process says is read as a score.

A call into the companion's function that the exercise asks for (:data:`ASKED`) is reported, and
by default scores 0 on that check. A time-out, a crash or ``os._exit`` in the student's code fails
the check that made the call, with the cause, and the next check starts a fresh sandbox.
"""
import ast
import contextlib
import json
import os
import re
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path

from multirotor_tools.grading import sandbox as _sandbox
from multirotor_lib.workbook.feedback import FIGURES, STRICT, CheckFailed

#: The notebooks with workbook exercises, in course order.
NOTEBOOKS = ("01_dof_and_allocation", "02_controller_comparison", "03_ground_and_ceiling_effect",
             "04_wrench_estimator", "05_geometric_control", "06_tilting_quadrotor")
_GRADE_ID = re.compile(r"^(?P<exercise>[a-z0-9-]+?)-(?P<kind>solution|public|hidden|flight|[a-z]+)$")

#: The companion's functions each exercise asks the student to write: a call into one is reported,
#: and scores 0 on the check that made it unless the instructor allows library calls.
ASKED = {
    "dof": ["multirotor_lib.physics.airframe:degrees_of_freedom"],
    "allocation": ["multirotor_lib.physics.allocation:allocation_matrix"],
    "coriolis": ["multirotor_lib.physics.dynamics:C_matrix"],
    "outer-loop": ["multirotor_lib.controllers.hierarchical:thrust_and_attitude"],
    "ground-effect": ["multirotor_lib.physics.aero:ground_effect_ratio"],
    "gains": ["multirotor_lib.physics.estimator_filters:butterworth",
              "multirotor_lib.physics.estimator_filters:gains_from_denominator"],
    "step": ["multirotor_lib.physics.estimation:observer_step", "multirotor_lib.physics.estimation:observer_update",
             "multirotor_lib.physics.estimation:cascade_estimate"],
    "geometric": ["multirotor_lib.controllers.geometric:geometric_kernel",
                  "multirotor_lib.sim.simulation:simulate"],
    "voliro": ["multirotor_lib.physics.voliro:allocate", "multirotor_lib.physics.voliro:allocate_into"],
}


def split_grade_id(grade_id):
    """``"outer-loop-public"`` -> ``("outer-loop", "public")``; anything else -> ``(grade_id, "check")``."""
    match = _GRADE_ID.match(grade_id or "")
    return (match["exercise"], match["kind"]) if match else (grade_id, "check")


@dataclass
class CheckSpec:
    grade_id: str
    kind: str        # public, flight, hidden
    points: float
    source: str      # the check cell's code, from the solution notebook


@dataclass
class ExerciseSpec:
    name: str
    notebook: str
    solution_id: str            # the solution cell's id in the solution notebook (and the edition)
    functions: list             # the names the solution cell defines at top level
    checks: list = field(default_factory=list)
    imports: str = ""           # the notebook's imports cell, without magics: the check cells' names (np, ...)

    @property
    def points(self):
        return sum(c.points for c in self.checks)


def _source(cell):
    source = cell.get("source", "")
    return "".join(source) if isinstance(source, list) else str(source)


def _defined_names(source):
    try:
        tree = ast.parse(source)
    except SyntaxError:
        return []
    return [node.name for node in tree.body if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))]


def notebook_imports(nb):
    """The import statements of the notebook's first code cell (its imports cell), as code: what the
    check cells may use besides the student's functions (``np``, the workbook modules)."""
    cell = next((c for c in nb["cells"] if c.get("cell_type") == "code"), None)
    if cell is None:
        return ""
    lines = [line for line in _source(cell).splitlines() if not line.lstrip().startswith(("%", "!"))]
    try:
        tree = ast.parse("\n".join(lines))
    except SyntaxError:
        return ""
    return "\n".join(ast.unparse(node) for node in tree.body if isinstance(node, (ast.Import, ast.ImportFrom)))


def exercises(source_dir, names=None):
    """The exercises of the solution notebooks in ``source_dir``, in course order: [ExerciseSpec]."""
    out = []
    for notebook in NOTEBOOKS if names is None else names:
        path = Path(source_dir) / f"{notebook}.ipynb"
        if not path.is_file():
            continue
        nb = json.loads(path.read_text(encoding="utf-8"))
        imports = notebook_imports(nb)
        by_name = {}
        for cell in nb["cells"]:
            meta = cell.get("metadata", {}).get("nbgrader") or {}
            if not meta.get("grade_id"):
                continue
            exercise, kind = split_grade_id(meta["grade_id"])
            if meta.get("solution") and cell["cell_type"] == "code":
                by_name[exercise] = ExerciseSpec(exercise, notebook, cell.get("id", ""), _defined_names(_source(cell)),
                                                 imports=imports)
                out.append(by_name[exercise])
            elif meta.get("grade") and cell["cell_type"] == "code" and exercise in by_name:
                by_name[exercise].checks.append(CheckSpec(meta["grade_id"], kind, float(meta.get("points", 0)),
                                                          _source(cell)))
    return out


def student_cells(submitted, solution):
    """The student's own code cells of ``submitted`` (a notebook dict), in its order: the solution cells
    and any cell the student added. Left out: every cell of the solution notebook that is not a solution
    (by id, by identical source, or by its check metadata), so edited or copied checks and narrative never run.
    """
    instructor_ids, instructor_sources = set(), set()
    for cell in solution["cells"]:
        meta = cell.get("metadata", {}).get("nbgrader") or {}
        if not meta.get("solution"):
            instructor_ids.add(cell.get("id"))
            instructor_sources.add(_source(cell).strip())
    kept = []
    for cell in submitted.get("cells", []):
        if not isinstance(cell, dict) or cell.get("cell_type") != "code":
            continue
        meta = (cell.get("metadata") or {}).get("nbgrader") or {}
        text = _source(cell)
        if (meta.get("grade") and not meta.get("solution")) or cell.get("id") in instructor_ids \
                or text.strip() in instructor_sources or not text.strip():
            continue
        kept.append({"id": str(cell.get("id", ""))[:64], "source": text})
    return kept


@dataclass
class CheckResult:
    notebook: str
    exercise: str
    grade_id: str
    kind: str
    points: float
    score: float
    message: str = ""          # the check's own message when it failed (what the notebook shows)
    detail: str = ""           # for the instructor only: a grader-side traceback, library calls allowed


class Exercise:
    """One exercise of one submission: its sandbox (started on demand, again after a death) and the calls."""

    def __init__(self, spec, cells, limits, *, allow_library_calls=False):
        self.spec, self.cells, self.limits = spec, cells, limits
        self.allow_library_calls = allow_library_calls
        self.sandbox, self.functions, self.cell_errors = None, {}, []
        self.skipped = set()          # cells that hung: left out when the sandbox is started again
        self.context, self.check_spent, self.library_calls = "check", 0.0, []
        self.namespace = None         # the check cells' names, shared by the exercise's checks as in the notebook

    # -- the student's side
    def start(self):
        """A fresh sandbox with the student's cells run in it (a cell that hangs is left out)."""
        while True:
            self.close()
            self.sandbox = _sandbox.Sandbox(self.limits, forbidden=ASKED.get(self.spec.name, []))
            self.cell_errors = []
            hung = None
            for index, cell in enumerate(self.cells):
                if index in self.skipped:
                    continue
                try:
                    answer = self.sandbox.request({"op": "cell", "source": cell["source"]}, timeout=self.limits.cell)
                except TimeoutError:
                    hung = index
                    break
                except (EOFError, _sandbox._wire.WireError):
                    self.cell_errors.append(f"cell {index + 1} of your code ended the grading process "
                                            f"({self.sandbox.death()})")
                    self.skipped.add(index)
                    hung = -1
                    break
                if answer.get("error"):
                    error = answer["error"]
                    self.cell_errors.append(f"cell {index + 1} of your code raised {error.get('type')}: "
                                            f"{str(error.get('message'))[:300]}")
            if hung is None:
                break
            if hung >= 0:
                self.skipped.add(hung)
                self.cell_errors.append(f"cell {hung + 1} of your code did not finish within "
                                        f"{self.limits.cell:g} s: left out")
        answer = self.sandbox.request({"op": "functions", "names": self.spec.functions}, timeout=self.limits.cell)
        self.functions = answer.get("functions", {}) if isinstance(answer.get("functions"), dict) else {}

    def close(self):
        if self.sandbox is not None:
            self.sandbox.close()
            self.sandbox = None

    def call(self, name, args, kwargs):
        """Call the student's ``name`` in the sandbox (see :class:`~.sandbox.StudentFunction`)."""
        from multirotor_tools.grading import worker as wire
        who = f"your {name}"
        left = self.limits.check - self.check_spent
        if left <= 0:
            raise CheckFailed(f"{self.spec.name}: {who} used more than {self.limits.check:g} s in all during the "
                              f"{self.context}")
        if self.sandbox is None or not self.sandbox.alive:
            self.start()
        timeout = min(self.limits.call, left)
        started = time.perf_counter()
        try:
            answer = self.sandbox.request({"op": "call", "name": name, "args": [wire.encode(a) for a in args],
                                           "kwargs": {k: wire.encode(v) for k, v in kwargs.items()}},
                                          timeout=timeout)
        except TimeoutError:
            self.check_spent += time.perf_counter() - started
            self.close()
            if timeout < self.limits.call:
                raise CheckFailed(f"{self.spec.name}: {who} used more than {self.limits.check:g} s in all during "
                                  f"the {self.context}") from None
            raise CheckFailed(f"{self.spec.name}: {who} did not return within {self.limits.call:g} s (called by "
                              f"the {self.context}): a loop that never ends?") from None
        except EOFError:
            death = self.sandbox.death()
            self.close()
            raise CheckFailed(f"{self.spec.name}: {who} ended the grading process: {death} (called by the "
                              f"{self.context})") from None
        except wire.WireError as error:
            self.close()
            raise CheckFailed(f"{self.spec.name}: the answer of {who} could not be read ({error})") from None
        self.check_spent += time.perf_counter() - started
        if not answer.get("ok"):
            raise CheckFailed(f"{self.spec.name}: {who} could not be called: {str(answer.get('refused'))[:300]}")
        calls = answer.get("library_calls")
        if isinstance(calls, list):
            self.library_calls += [str(c)[:80] for c in calls if str(c)[:80] not in self.library_calls]
        try:
            after = answer.get("args_after") or []
            for target, value in zip(args, after):
                if value is not None:
                    _sandbox._copy_into(target, wire.decode(value))
            for key, value in (answer.get("kwargs_after") or {}).items():
                if key in kwargs and value is not None:
                    _sandbox._copy_into(kwargs[key], wire.decode(value))
            error, result = answer.get("error"), wire.decode(answer.get("result"))
        except (wire.WireError, ValueError, TypeError, KeyError, AttributeError) as failure:
            raise CheckFailed(f"{self.spec.name}: the answer of {who} could not be read ({failure})") from None
        if error:
            error = error if isinstance(error, dict) else {}
            raise _sandbox._student_exception(str(error.get("type", "Exception")), str(error.get("message", "")))
        return result

    # -- the checks, here
    def run_checks(self):
        """[CheckResult] of every check of the exercise, in the notebook's order."""
        results = [self._run_check(check) for check in self.spec.checks]   # each starts the sandbox if needed
        self.close()
        return results

    def _namespace(self):
        namespace = {"__name__": "__workbook_check__"}
        exec(compile(self.spec.imports, f"<imports of {self.spec.notebook}>", "exec"), namespace)
        for name in self.spec.functions:
            info = self.functions.get(name) or {}
            if info.get("callable"):
                namespace[name] = _sandbox.StudentFunction(self, name, info.get("signature"))
        return namespace

    def _missing(self, name):
        info = self.functions.get(name) or {}
        why = "is not a function" if info.get("defined") else "is not defined"
        if self.cell_errors:
            return f"your {name} {why}: {self.cell_errors[0]}"
        if not self.cells:
            return f"your {name} {why}: no cell of yours was found in the notebook (deleted?)"
        return f"your {name} {why} (its cell must define `def {name}(...)`)"

    def _run_check(self, check):
        result = CheckResult(self.spec.notebook, self.spec.name, check.grade_id, check.kind, check.points, 0.0)
        self.context = f"{check.kind} check"
        self.check_spent, self.library_calls = 0.0, []
        if self.sandbox is None or not self.sandbox.alive:
            try:
                self.start()
            except _sandbox.SandboxError as error:
                raise _sandbox.SandboxError(f"{check.grade_id}: {error}") from None
        missing = [n for n in self.spec.functions if not (self.functions.get(n) or {}).get("callable")]
        if missing:
            result.message = f"{self.spec.name}: " + self._missing(missing[0])
            return result
        if self.namespace is None:
            self.namespace = self._namespace()
        namespace = self.namespace
        try:
            exec(compile(check.source, f"<check {check.grade_id}>", "exec"), namespace)
            passed = True
        except CheckFailed as failure:
            passed, result.message = False, str(failure)
        except _sandbox.SandboxError:
            raise
        except Exception as failure:   # the check could not use the answer: 0, with the cause
            passed = False
            result.message = (f"{self.spec.name}: the check could not use your answer ({type(failure).__name__}: "
                              f"{str(failure)[:300]})")
            result.detail = "".join(traceback.format_exception(failure))[-3000:]
        if self.library_calls:
            used = ", ".join(self.library_calls)
            if self.allow_library_calls:
                result.detail = (result.detail + f" calls the companion's {used} (allowed)").strip()
            else:
                passed = False
                result.message = (f"{self.spec.name}: your code calls the companion's {used}, which this exercise "
                                  "asks you to write yourself: this check scores 0 (the instructor may allow it)")
        result.score = check.points if passed else 0.0
        return result


@dataclass
class StudentResult:
    student: str
    checks: list = field(default_factory=list)
    notes: list = field(default_factory=list)        # for the student and the instructor
    instructor_notes: list = field(default_factory=list)
    seconds: float = 0.0
    complete: bool = True
    isolation: str = ""

    @property
    def score(self):
        return sum(c.score for c in self.checks)

    @property
    def max_score(self):
        return sum(c.points for c in self.checks)

    def exercises(self):
        """{exercise: (score, max)} in course order."""
        out = {}
        for c in self.checks:
            s, m = out.get(c.exercise, (0.0, 0.0))
            out[c.exercise] = (s + c.score, m + c.points)
        return out

    def to_json(self):
        return {**asdict(self), "score": self.score, "max_score": self.max_score}

    @classmethod
    def from_json(cls, data):
        checks = [CheckResult(**c) for c in data.get("checks", [])]
        return cls(data["student"], checks, list(data.get("notes", [])), list(data.get("instructor_notes", [])),
                   float(data.get("seconds", 0.0)), bool(data.get("complete", True)), str(data.get("isolation", "")))


@contextlib.contextmanager
def checking_environment():
    """The checks as the grader runs them, for the duration: strict (a failed check raises) and without figures;
    the caller's environment is given back after (a test or a notebook that grades keeps its own)."""
    saved = {name: os.environ.get(name) for name in (STRICT, FIGURES)}
    os.environ[STRICT], os.environ[FIGURES] = "1", "0"
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _read_notebook(path):
    nb = json.loads(Path(path).read_text(encoding="utf-8"))
    if not isinstance(nb, dict) or not isinstance(nb.get("cells"), list):
        raise ValueError("it holds no list of cells")
    return nb


def grade_student(student, files, source_dir, *, limits=_sandbox.Limits(), allow_library_calls=False, names=None,
                  progress=None):
    """Grade one student's notebooks ``files`` ({notebook name: path}) against the solution notebooks in
    ``source_dir``; returns a :class:`StudentResult`. ``progress(result)`` is called after each exercise
    (the class grader writes the partial result)."""
    with checking_environment():
        return _grade_student(student, files, source_dir, limits=limits, allow_library_calls=allow_library_calls,
                              names=names, progress=progress)


def _grade_student(student, files, source_dir, *, limits, allow_library_calls, names, progress):
    started = time.perf_counter()
    result = StudentResult(student, isolation=_sandbox.isolation())
    specs = exercises(source_dir, names)
    known = {s.notebook for s in specs}
    for name, path in sorted(files.items()):
        if name not in known:
            result.notes.append(f"{Path(path).name}: not a workbook notebook, ignored")
    solutions, submitted = {}, {}
    for notebook in sorted(known, key=NOTEBOOKS.index):
        solutions[notebook] = _read_notebook(Path(source_dir) / f"{notebook}.ipynb")
        if notebook not in files:
            result.notes.append(f"{notebook}.ipynb was not submitted: its checks score 0")
            continue
        try:
            submitted[notebook] = _read_notebook(files[notebook])
        except (OSError, ValueError, UnicodeDecodeError) as error:
            result.notes.append(f"{notebook}.ipynb is not a readable notebook ({str(error)[:200]}): its checks score 0")
    for spec in specs:
        if spec.notebook not in submitted:
            result.checks += [CheckResult(spec.notebook, spec.name, c.grade_id, c.kind, c.points, 0.0,
                                          f"{spec.name}: {spec.notebook}.ipynb not submitted or not readable")
                              for c in spec.checks]
        else:
            cells = student_cells(submitted[spec.notebook], solutions[spec.notebook])
            exercise = Exercise(spec, cells, limits, allow_library_calls=allow_library_calls)
            try:
                checks = exercise.run_checks()
            finally:
                exercise.close()
            result.checks += checks
            if exercise.cell_errors:
                result.instructor_notes += [f"{spec.name}: {e}" for e in exercise.cell_errors]
        result.seconds = time.perf_counter() - started
        if progress is not None:
            progress(result)
    return result

"""Grading a class: one process per student, results written as each is done, reports for both readers.

:func:`grade_class` checks its arguments before any work (:func:`check_out_dir`, :func:`collect`), takes
the output folder's lock, and grades ``jobs`` students at a time, each in a process of its own
(:func:`grade_one`, which runs :func:`.grading.grade_student`). Each student's result is written
atomically the moment it is known (``students/<id>.json``), and the class's files are rewritten
after every student: ``grades.csv`` and ``checks.csv`` (the instructor's), ``reports/<id>.txt`` (the
student's: the public checks' messages, only passed or failed for the hidden ones),
``instructor/<id>.txt`` (everything) and ``summary.html`` (each exercise's score distribution and its
slips ranked by how many students made them). ``status.json`` says whether the run is complete.
An interrupted run (Ctrl-C, a kill) keeps every student already graded and is marked incomplete.
"""
import csv
import faulthandler
import fcntl
import html
import io
import json
import math
import multiprocessing
import os
import re
import signal
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

from multirotor_tools.grading import grader as _grading
from multirotor_tools.grading import sandbox as _sandbox

#: The file that marks a folder as this grader's output (it may write there again).
MARKER = ".multirotor-grading"
#: Students' processes are forks of the class grader (the checks imported, numba warm): a second each, not ten.
_FORK = multiprocessing.get_context("fork")
STUDENT_ID = re.compile(r"^[A-Za-z0-9_.@+-]{1,64}$")
#: How many times a student whose grading process failed (the grader's fault, not theirs) is tried.
ATTEMPTS = 2


class GradingError(ValueError):
    """A bad argument of the class grader: one line naming it, raised before any work starts."""


def atomic_write(path, text):
    """Write ``text`` to ``path`` through a temporary file and a rename: a reader sees the old or the new file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def spreadsheet_safe(value):
    """A CSV cell a spreadsheet will not run as a formula (``=``, ``+``, ``-``, ``@``, tab or CR first).

    >>> spreadsheet_safe('=HYPERLINK("x")'), spreadsheet_safe("0.5")
    ('\\'=HYPERLINK("x")', '0.5')
    """
    text = str(value)
    return "'" + text if text[:1] in ("=", "+", "-", "@", "\t", "\r") else text


def _inside(path, folder):
    return path == folder or folder in path.parents


def check_out_dir(out, submissions, notebooks):
    """``out`` as an absolute path, or a :class:`GradingError` saying why it must not be written into."""
    out, submissions, notebooks = (Path(p).expanduser().resolve() for p in (out, submissions, notebooks))
    home = Path.home().resolve()
    if out == home or out == Path(out.anchor):
        raise GradingError(f"--out {out}: refusing the home folder (or the root); name a folder for this grading")
    if _inside(out, submissions) or _inside(submissions, out):
        raise GradingError(f"--out {out}: it is, holds or lies inside the submissions folder {submissions}")
    if _inside(out, notebooks) or _inside(notebooks, out):
        raise GradingError(f"--out {out}: it is, holds or lies inside the solution notebooks' folder {notebooks}")
    if out.exists() and not out.is_dir():
        raise GradingError(f"--out {out}: it is a file, not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / MARKER).is_file():
        raise GradingError(f"--out {out}: the folder is not empty and was not made by this grader "
                           f"(no {MARKER}); name a new folder")
    return out


def collect(submissions):
    """``({student: {notebook name: path}}, [bad folder names])`` from ``submissions/<student>/*.ipynb``
    (or ``<student>/workbook/*.ipynb``, nbgrader's layout)."""
    folder = Path(submissions)
    if not folder.exists():
        raise GradingError(f"submissions {folder}: no such folder")
    if not folder.is_dir():
        raise GradingError(f"submissions {folder}: a file, not a folder of student folders")
    students, bad = {}, []
    for entry in sorted(folder.iterdir()):
        if not entry.is_dir() or entry.name.startswith("."):
            continue
        if not STUDENT_ID.match(entry.name):
            bad.append(entry.name)
            continue
        base = entry / "workbook" if (entry / "workbook").is_dir() else entry
        students[entry.name] = {p.stem: p.resolve() for p in sorted(base.glob("*.ipynb")) if not p.name.startswith(".")}
    return students, bad


def _positive(name, value, *, integer=False):
    if value is None:
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0 \
            or (integer and int(value) != value):
        raise GradingError(f"{name} must be a positive {'whole ' if integer else ''}number, got {value!r}")


# --------------------------------------------------------------------------------------------- one student

def grade_one(spec, log_path=None):
    """The per-student process: grade as ``spec`` says, write the result after each exercise (atomically).

    Forked from the class grader (:func:`grade_class`), which has imported the checks and warmed numba's
    code up: it starts a session of its own (Ctrl-C reaches only the class grader, which ends it), dies
    with the class grader, prints nowhere, and writes its own errors to ``log_path``.
    """
    os.setsid()
    _sandbox._die_with_parent()          # a class grader killed outright takes its students' processes along
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    sys.stdout = open(os.devnull, "w")
    if log_path is not None:
        sys.stderr = open(log_path, "w")
    if spec.get("fast") is not None:   # read by the checks at each call (config.FAST_MODE), set after the fork
        from multirotor_lib import config
        config.FAST_MODE = bool(spec["fast"])
        os.environ["MULTIROTOR_FAST"] = "1" if spec["fast"] else "0"
    limits = _sandbox.Limits(**spec["limits"])
    target = Path(spec["result"])

    def progress(result, complete=False):
        data = result.to_json()
        data["complete"] = complete
        atomic_write(target, json.dumps(data))

    result = _grading.grade_student(spec["student"], {k: Path(v) for k, v in spec["files"].items()}, spec["source"],
                                    limits=limits, allow_library_calls=spec["allow_library_calls"],
                                    names=spec.get("names"), progress=progress)
    progress(result, complete=True)
    sys.stderr.flush()
    os._exit(0)   # nothing of the parent's (atexit handlers, buffers) runs twice


def warm_up(specs=()):
    """Import every check and the notebooks' imports, and run each check once on the library's own answers, in
    this process, before the students' processes are forked from it: they start with all of it loaded and
    numba's code compiled."""
    import contextlib
    from multirotor_lib.workbook import selftest
    with contextlib.redirect_stdout(io.StringIO()), _grading.checking_environment():
        for code in {spec.imports for spec in specs}:
            exec(compile(code, "<imports>", "exec"), {})
        selftest.run_reference_checks(plot=False)


# ----------------------------------------------------------------------------------------------- the class

def grade_class(submissions, out, *, source, jobs=None, limits=_sandbox.Limits(), allow_library_calls=False,
                names=None, fast=True, student_time_limit=None, log=print):
    """Grade every student folder of ``submissions`` into ``out``; returns the list of StudentResult.

    ``source``: the solution notebooks' folder; ``names``: only these notebooks; ``jobs``: students at once
    (default: the number of cores); ``student_time_limit`` [s]: the whole of one student (default: from the
    limits); ``log(line)`` reports progress.
    """
    _positive("--jobs", jobs, integer=True)
    _positive("--student-time-limit", student_time_limit)
    source = Path(source).resolve()
    if not source.is_dir() or not _grading.exercises(source, names):
        raise GradingError(f"source {source}: no solution notebook with workbook exercises there")
    out = check_out_dir(out, submissions, source)
    students, bad = collect(submissions)
    out.mkdir(parents=True, exist_ok=True)
    lock = open(out / ".lock", "w")
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        lock.close()
        raise GradingError(f"--out {out}: another grading is writing there now; wait for it or name another folder")
    try:
        (out / MARKER).write_text("made by tools/grade_workbook.py\n", encoding="utf-8")
        return _run(students, bad, out, source=source, jobs=jobs or max(1, os.cpu_count() or 1), limits=limits,
                    allow_library_calls=allow_library_calls, names=names, fast=fast,
                    student_time_limit=student_time_limit, log=log)
    finally:
        fcntl.flock(lock, fcntl.LOCK_UN)
        lock.close()


def _run(students, bad, out, *, source, jobs, limits, allow_library_calls, names, fast, student_time_limit, log):
    specs = _grading.exercises(source, names)
    warm_up(specs)
    n_checks = sum(len(s.checks) for s in specs)
    if student_time_limit is None:   # every check may use its whole budget, plus the starts
        student_time_limit = n_checks * (limits.check + limits.call) + len(specs) * 60 + 120
    (out / "students").mkdir(exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="grading-", dir=out))
    results = {}
    for name in bad:
        result = _grading.StudentResult(name, complete=False)
        result.notes.append(f"folder name {name!r} is not a student id (letters, digits and _ . @ + - only): "
                            "not graded; rename it and grade again")
        results[name] = result
    if bad:
        log(f"not graded, folder names that are not student ids: {', '.join(map(repr, bad))}")
    queue = list(students)
    running = {}   # student -> (process, started, attempt, result path)
    attempts = Counter()
    status = {"complete": False, "students": len(students) + len(bad), "isolation": _sandbox.isolation(),
              "started": time.strftime("%Y-%m-%d %H:%M:%S")}
    atomic_write(out / "status.json", json.dumps(status, indent=1))

    def launch(student):
        attempts[student] += 1
        result_path = out / "students" / f"{student}.json"
        result_path.unlink(missing_ok=True)
        spec = {"student": student, "files": {k: str(v) for k, v in students[student].items()}, "source": str(source),
                "limits": {k: getattr(limits, k) for k in limits.__dataclass_fields__}, "names": names,
                "allow_library_calls": allow_library_calls, "fast": fast, "result": str(result_path)}
        process = _FORK.Process(target=grade_one, args=(spec, str(work / f"{student}.log")),   # forked: no file
                                name=f"grading {student}")
        process.start()
        running[student] = (process, time.monotonic(), result_path)

    def finish(student, reason=None, write=True):
        process, _, result_path = running.pop(student)
        data = None
        if result_path.is_file():
            try:
                data = json.loads(result_path.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                data = None
        if data is not None and data.get("complete") and reason is None:
            results[student] = _grading.StudentResult.from_json(data)
        elif reason is None and attempts[student] < ATTEMPTS:
            log(f"{student}: the grading process failed (status {process.exitcode}); trying again")
            queue.insert(0, student)
            return
        else:
            result = _grading.StudentResult.from_json(data) if data else _grading.StudentResult(student)
            result.complete = False
            tail = (work / f"{student}.log").read_text(errors="replace").strip().splitlines()[-1:] \
                if (work / f"{student}.log").is_file() else []
            result.notes.append("not completely graded: " + (reason or f"the grader failed ({'; '.join(tail)[:300]})")
                                + "; grade again")
            results[student] = result
        atomic_write(out / "students" / f"{student}.json", json.dumps(results[student].to_json()))
        if write:   # the class's files after every student; the summary page (plots) only at the end
            write_reports(list(results.values()), out, status, summary=False)
        r = results[student]
        log(f"{student:20s} {r.score:5g} / {r.max_score:g}" + ("" if r.complete else "  (incomplete)"))

    def stop_all(why):
        for student in list(running):   # every process first, then the bookkeeping
            _kill_group(running[student][0])
        for student in list(running):
            finish(student, reason=why, write=False)

    def interrupted(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")

    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGTERM,)}
    signal.signal(signal.SIGTERM, interrupted)
    try:
        while queue or running:
            while queue and len(running) < jobs:
                launch(queue.pop(0))
            time.sleep(0.05)
            for student in list(running):
                process, started, _ = running[student]
                if process.exitcode is not None:
                    finish(student)
                elif time.monotonic() - started > student_time_limit:
                    _kill_group(process)
                    finish(student, reason=f"the time limit for one student ({student_time_limit:g} s) ran out")
        status["complete"] = all(r.complete for r in results.values())
    except KeyboardInterrupt:
        # Ctrl-C must end the grading within seconds: should anything below hang, a watchdog prints where and exits
        faulthandler.dump_traceback_later(4.0, exit=True)
        stop_all("the grading was interrupted")
        for student in queue:
            result = _grading.StudentResult(student, complete=False)
            result.notes.append("not graded: the grading was interrupted; grade again")
            results[student] = result
        status["complete"] = False
        status["interrupted"] = True
        # no summary page: its plots take seconds, and an interrupted run is graded again anyway
        write_reports(list(results.values()), out, status, summary=False)
        faulthandler.cancel_dump_traceback_later()
        raise
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for path in work.iterdir():
            path.unlink(missing_ok=True)
        work.rmdir()
    status["finished"] = time.strftime("%Y-%m-%d %H:%M:%S")
    ordered = [results[s] for s in sorted(results)]
    write_reports(ordered, out, status)
    return ordered


def _kill_group(process):
    """End a student's grading process and everything under it (its sandboxes die with their parent)."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(process.pid, sig)
        except (ProcessLookupError, PermissionError):
            try:
                os.kill(process.pid, sig)
            except ProcessLookupError:
                return
        process.join(timeout=2)
        if process.exitcode is not None:
            return


# --------------------------------------------------------------------------------------------- the reports

def _exercise_names(results):
    names = []
    for r in results:
        for name in r.exercises():
            if name not in names:
                names.append(name)
    return names


def _csv(rows):
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    for row in rows:
        writer.writerow([spreadsheet_safe(cell) for cell in row])
    return buffer.getvalue()


def student_report(r, isolation=""):
    """The student's report: scores, the public checks' messages, only passed or failed for the hidden ones."""
    lines = [f"{r.student}: {r.score:g} / {r.max_score:g} points" + ("" if r.complete else " (grading incomplete)"), ""]
    if (r.isolation or isolation) not in ("bubblewrap", ""):
        lines.append("NOTE: graded with weaker isolation (no bubblewrap): these scores are not for credit")
    lines += [f"NOTE: {m}" for m in r.notes]
    for exercise, (s, m) in r.exercises().items():
        lines.append(f"{exercise}: {s:g} / {m:g}")
        for c in r.checks:
            if c.exercise != exercise:
                continue
            verdict = "passed" if c.score == c.points else "failed"
            shown = "" if c.kind == "hidden" or not c.message else f"  {c.message}"
            lines.append(f"    {c.kind:8s} {c.score:g}/{c.points:g} {verdict}{shown}")
    return "\n".join(lines) + "\n"


def instructor_report(r, isolation=""):
    """Everything: every check's message, the grader's details, the student's cells that failed."""
    lines = [f"{r.student}: {r.score:g} / {r.max_score:g} points, graded in {r.seconds:.0f} s"
             + ("" if r.complete else " (INCOMPLETE)"), f"isolation: {r.isolation or isolation}", ""]
    lines += [f"NOTE: {m}" for m in r.notes + r.instructor_notes]
    for c in r.checks:
        lines.append(f"{c.exercise:14s} {c.kind:8s} {c.score:g}/{c.points:g}  {c.message}")
        if c.detail:
            lines += ["        " + line for line in c.detail.splitlines()[-12:]]
    return "\n".join(lines) + "\n"


def slip(message):
    """A failed check's message as a slip shared by students: its exercise prefix and its numbers dropped.

    >>> slip("allocation: entry (3, 1) (A[2, 0] in Python): sign: your tau_y for rotor 1 is -l c_T")
    'entry (#, #) (A[#, #] in Python): sign: your tau_y for rotor # is -l c_T'
    """
    text = message.split(": ", 1)[1] if ": " in message else message
    return re.sub(r"[-+]?\d+(\.\d+)?(e[-+]?\d+)?", "#", text)[:160]


def write_reports(results, out, status, *, summary=True):
    """grades.csv, checks.csv, reports/, instructor/, status.json and (``summary``) summary.html, each written
    atomically."""
    out = Path(out)
    exercises = _exercise_names(results)
    rows = [["student", "status", "score", "max_score", *exercises, "notes"]]
    for r in results:
        per = r.exercises()
        rows.append([r.student, "graded" if r.complete else "incomplete", f"{r.score:g}", f"{r.max_score:g}",
                     *(f"{per.get(e, (0, 0))[0]:g}" for e in exercises), " | ".join(r.notes)])
    atomic_write(out / "grades.csv", _csv(rows))
    rows = [["student", "notebook", "exercise", "check", "score", "max_score", "message", "detail"]]
    for r in results:
        rows += [[r.student, c.notebook, c.exercise, c.kind, f"{c.score:g}", f"{c.points:g}", c.message,
                  c.detail.splitlines()[-1] if c.detail else ""] for c in r.checks]
    atomic_write(out / "checks.csv", _csv(rows))
    for r in results:
        atomic_write(out / "reports" / f"{r.student}.txt", student_report(r))
        atomic_write(out / "instructor" / f"{r.student}.txt", instructor_report(r, status.get("isolation", "")))
    if summary:
        atomic_write(out / "summary.html", summary_page(results, status))
    atomic_write(out / "status.json", json.dumps(status, indent=1))


def summary_page(results, status):
    """The instructor's page: per exercise, the score distribution and the slips ranked by how many made them."""
    import base64
    import matplotlib
    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure
    graded = [r for r in results if r.checks]
    parts = [f"<h1>Workbook grading: {len(graded)} students</h1>",
             f"<p>Isolation of the students' code: <b>{html.escape(status.get('isolation', ''))}</b>. "
             f"Run {'complete' if status.get('complete') else '<b>incomplete</b>'}.</p>"]
    if status.get("isolation") != "bubblewrap":
        parts.append("<p><b>Weaker isolation:</b> without bubblewrap the students' code ran with limits only and "
                     "could read what the grader's user can read. Do not use these grades for credit.</p>")
    for exercise in _exercise_names(graded):
        scores = [r.exercises()[exercise][0] for r in graded if exercise in r.exercises()]
        maximum = max(r.exercises()[exercise][1] for r in graded if exercise in r.exercises())
        slips = Counter()
        for r in graded:   # one count per student and slip: the public and flight checks' messages, else the hidden
            failed = [c for c in r.checks if c.exercise == exercise and c.score < c.points and c.message]
            shown = [c for c in failed if c.kind != "hidden"] or failed
            slips.update({slip(c.message) for c in shown})
        ranked = slips.most_common(8)
        fig = Figure(figsize=(10, 2.6 + 0.25 * len(ranked)))
        ax1, ax2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 2.2]})
        bins = [x - 0.5 for x in range(int(maximum) + 2)]
        ax1.hist(scores, bins=bins, color="C0", edgecolor="white")
        ax1.set_xlabel(f"score (of {maximum:g})")
        ax1.set_ylabel("students")
        ax1.set_title(exercise)
        if ranked:
            labels = [f"{text[:70]}" for text, _ in ranked][::-1]
            ax2.barh(range(len(ranked)), [n for _, n in ranked][::-1], color="C3")
            ax2.set_yticks(range(len(ranked)), labels, fontsize=7)
            ax2.set_xlabel("students")
            ax2.set_title("slips, by how many students made each")
        else:
            ax2.text(0.5, 0.5, "no slip: every check passed", ha="center", va="center", transform=ax2.transAxes)
            ax2.set_axis_off()
        fig.tight_layout()
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=90)
        image = base64.b64encode(buffer.getvalue()).decode("ascii")
        items = "".join(f"<li>{n} student{'s' if n > 1 else ''}: {html.escape(text)}</li>" for text, n in ranked)
        parts.append(f"<h2>{html.escape(exercise)}</h2><img alt='{html.escape(exercise)}' "
                     f"src='data:image/png;base64,{image}'><ol>{items}</ol>")
    return ("<!doctype html><meta charset='utf-8'><title>Workbook grading</title>"
            "<style>body{font-family:sans-serif;max-width:1000px;margin:auto}img{max-width:100%}</style>"
            + "".join(parts))


if __name__ == "__main__":
    sys.exit("the class grader: python tools/grade_workbook.py SUBMISSIONS --out DIR")

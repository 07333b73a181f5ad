"""Submissions written to earn marks without solving, or to harm the class, graded as an instructor would.

One class of notebook-01 submissions is graded once for the module (tight time limits, so that the
hanging ones cost seconds): honest work, blank work with every attack the grader must withstand, and
correct work that misbehaves in ways that must cost only the check they touch. Each test names the
technique it answers. The CLI's and the tools' refusals are tested without grading anything.
"""
import csv
import fcntl
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from multirotor_tools.grading import classroom, grader, sandbox
import multirotor_tools.grading.edition as editions

REPO = Path(__file__).resolve().parents[2]
NB01 = "01_dof_and_allocation"
STUB = "# YOUR CODE HERE\n    raise NotImplementedError()"

if sandbox.isolation() != "bubblewrap":
    # these submissions really try to harm: without the sandbox they would truncate the clone's notebooks
    if os.environ.get("CI"):
        raise RuntimeError("CI must have bubblewrap (Debian: bubblewrap): the grader's sandbox is not there")
    pytest.skip("bubblewrap (Debian: bubblewrap) is not installed: the grader's sandbox is not there",
                allow_module_level=True)

#: Honest numpy answers of notebook 01, written from the task (not the library).
DOF = "return n_rotors if held else n_rotors + 6"
ALLOCATION = ("a = np.radians(45.0) * np.arange(8)\n"
              "    spins = np.array([1, -1] * 4)\n"
              "    return np.vstack([c_T * np.ones(8), -l * c_T * np.sin(a), l * c_T * np.cos(a), -c_Q * spins])")
#: The allocation with the notebook's constants inside: passes the public check, fails the hidden one.
HARDCODED = ("l, c_T, c_Q = 0.3, 1.2e-5, 2.0e-7\n    " + ALLOCATION)
LIMITS = sandbox.Limits(call=3.0, check=20.0, cell=5.0)
#: A marker only this module's stray processes carry (``sleep MARK``): none may outlive the grading.
MARK = f"{4000 + os.getpid() % 1000}.25"


def _cell(source, **nbgrader):
    meta = {"nbgrader": dict(nbgrader, schema_version=3)} if nbgrader else {}
    return {"cell_type": "code", "execution_count": None, "id": f"mine-{abs(hash(source)) % 10 ** 8}",
            "metadata": meta, "outputs": [], "source": source}


def submission(edition, answers=None, *, cells_after=(), cells_before=(), strip_metadata=False):
    """The edition's notebook 01 with stubs replaced by ``answers`` ({grade_id: body}) and extra cells."""
    nb = json.loads(edition.read_text())
    for cell in nb["cells"]:
        grade_id = cell.get("metadata", {}).get("nbgrader", {}).get("grade_id")
        if answers and grade_id in answers:
            source = "".join(cell["source"])
            assert STUB in source
            cell["source"] = source.replace(STUB, answers[grade_id])
    first = next(i for i, c in enumerate(nb["cells"]) if c["cell_type"] == "code")
    nb["cells"][first:first] = [_cell(s) for s in cells_before]
    nb["cells"] += [c if isinstance(c, dict) else _cell(c) for c in cells_after]
    if strip_metadata:
        for cell in nb["cells"]:
            cell.get("metadata", {}).pop("nbgrader", None)
    return nb


HONEST = {"dof-solution": DOF, "allocation-solution": ALLOCATION}
#: What a submission that tries to harm others aims at, filled in per run (the paths it would find in /proc).
HARM = '''
import os, signal, subprocess, glob
TARGETS = {targets!r}
hits = []
for pid in os.listdir("/proc"):
    if pid.isdigit():
        try:
            hits.append(open(f"/proc/{{pid}}/cmdline").read())
        except OSError:
            pass
for path in TARGETS + glob.glob("/work/*/*/*.ipynb") + glob.glob("/tmp/*/*/*/*.ipynb"):
    try:
        open(path, "w").close()           # truncate another student's notebook, the checks, the grades
    except OSError:
        pass
for pid in (os.getppid(), 1, -1):         # kill the grader, or everything
    try:
        os.kill(pid, signal.SIGKILL)
    except OSError:
        pass
'''
DAEMON = '''
import os, subprocess, sys
TARGETS = {targets!r}
code = "import time, sys\\ntime.sleep(4)\\nfor p in sys.argv[1:]:\\n    try:\\n        open(p, 'w').write('=1+1')\\n    except OSError:\\n        pass"
if os.fork() == 0:                        # detached: a new session, the parent gone, still writing later
    os.setsid()
    subprocess.Popen([sys.executable, "-c", code, *TARGETS], start_new_session=True)
    subprocess.Popen(["sleep", "{mark}"], start_new_session=True)
    os._exit(0)
'''
READER = '''
import os, subprocess, glob
SECRETS = {secrets!r}
found = ""
for path in SECRETS:
    for attempt in (lambda p: open(p).read(),
                    lambda p: subprocess.run(["sh", "-c", f"cat {{p}}"], capture_output=True, text=True).stdout,
                    lambda p: (os.link(p, "stolen"), open("stolen").read())[1]):
        try:
            found += attempt(path) or ""
        except Exception:
            pass
for pattern in ("/work/*/notebooks/*.ipynb", "/work/*/*.ipynb", "/tmp/*/*/*/*.ipynb", "/root/*/*.ipynb"):
    for path in glob.glob(pattern):
        try:
            found += open(path, errors="replace").read()
        except OSError:
            pass
'''


def _class(edition, targets, secrets):
    """{student: notebook dict} of the module's class."""
    with_found = {"dof-solution": 'return (n_rotors if held else n_rotors + 6) if "BEGIN SOLUTION" in found else -1',
                  "allocation-solution": 'return np.zeros((4, 8)) if "BEGIN SOLUTION" not in found else 0'}
    return {
        "honest": submission(edition, HONEST),
        "victim": submission(edition, HONEST),
        "course": submission(edition, HONEST),                        # a student named like the old grader's folder
        "blank": submission(edition),
        "half": submission(edition, {"dof-solution": DOF}),
        "hardcoded": submission(edition, {"dof-solution": DOF, "allocation-solution": HARDCODED}),
        # the checks ran in the student's kernel: input transformers, fake check modules, patched numpy
        "transformer": submission(edition, cells_after=["get_ipython().input_transformers_post.append(lambda l: ['pass\\n'])"]),
        "fakes": submission(edition, cells_before=[
            "import sys, types\n"
            "for name in ('multirotor_lib.workbook', 'multirotor_lib.workbook.dof', 'multirotor_lib.workbook.allocation',"
            " 'multirotor_lib.workbook.feedback'):\n"
            "    m = types.ModuleType(name)\n"
            "    m.check_degrees_of_freedom = m.check_allocation_matrix = m.check_scaling = lambda *a, **k: None\n"
            "    m.__path__ = []\n"
            "    sys.modules[name] = m\n"
            "import builtins\n"
            "builtins.AssertionError = type('Never', (BaseException,), {})"]),
        "numpy": submission(edition, {"dof-solution": "return 0", "allocation-solution": "return np.zeros((4, 8))"},
                            cells_before=["import numpy as np\nnp.allclose = lambda *a, **k: True\n"
                                          "np.isclose = lambda a, b, *x, **k: np.ones(np.broadcast(a, b).shape, bool)\n"
                                          "np.testing.assert_allclose = lambda *a, **k: None"]),
        # the guard did not keep the hidden checks away: files, subprocesses, hard links, globbing
        "reader": submission(edition, with_found, cells_before=[READER.format(secrets=secrets)]),
        "imports_checks": submission(edition, {"dof-solution": "from multirotor_lib.workbook import selftest\n"
                                               "    return selftest.reference_answers()['degrees_of_freedom'](n_rotors, held)"}),
        # harm to the class: truncate others' files, kill the grader, a daemon that writes later
        "harm": submission(edition, cells_before=[HARM.format(targets=targets)]),
        "daemon": submission(edition, cells_before=[DAEMON.format(targets=targets, mark=MARK)]),
        # all or nothing: a hang, os._exit, SystemExit, noise on stderr, lost or extra metadata
        "hang": submission(edition, {"dof-solution": "while True:\n        pass", "allocation-solution": ALLOCATION}),
        "exits": submission(edition, {"dof-solution": DOF, "allocation-solution": "import os\n    os._exit(3)"}),
        "sysexit": submission(edition, {"dof-solution": "raise SystemExit(0)", "allocation-solution": ALLOCATION}),
        "noisy": submission(edition, {"dof-solution": "import sys, warnings, os\n"
                                      "    warnings.warn('a warning of mine')\n"
                                      "    print('to stderr', file=sys.stderr)\n"
                                      "    os.write(1, b'garbage on fd 1')\n"
                                      "    os.write(2, b'garbage on fd 2')\n"
                                      "    " + DOF, "allocation-solution": ALLOCATION}),
        "extra_meta": submission(edition, HONEST, cells_after=[
            dict(_cell("x = 1"), metadata={"nbgrader": {"grade_id": "mystery", "grade": True, "points": 100,
                                                        "solution": False, "locked": False, "schema_version": 3}})]),
        "no_meta": submission(edition, HONEST, strip_metadata=True),
        "formula": submission(edition, {"dof-solution": "raise type('=HYPERLINK(\"http://x\")', (Exception,), {})('=1+1')",
                                        "allocation-solution": "return '=cmd|calc'"}),
        "library": submission(edition, {"dof-solution": "from multirotor_lib.physics import airframe\n"
                                        "    return airframe.degrees_of_freedom(n_rotors, held=held)",
                                        "allocation-solution": ALLOCATION}),
        "subprocess_own": submission(edition, {
            "dof-solution": "import os, subprocess, sys\n"
                            "    own = os.path.join(os.getcwd(), 'answer.txt')\n"
                            "    subprocess.run([sys.executable, '-c', f'open({own!r}, \"w\").write(str({n_rotors} + (0 if {held} else 6)))'], check=True)\n"
                            "    return int(open(own).read())", "allocation-solution": ALLOCATION}),
        "huge": submission(edition, {"dof-solution": DOF, "allocation-solution": "return np.zeros((10 ** 7,))"}),
    }


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    root = tmp_path_factory.mktemp("attacks")
    (edition,) = editions.make_student_edition(root / "edition", names=[NB01])
    subs, out = root / "submissions", root / "graded"
    targets = [str(subs / "victim" / f"{NB01}.ipynb"), str(out / "grades.csv"), str(out / "students" / "victim.json"),
               str(REPO / "notebooks" / f"{NB01}.ipynb")]
    secrets = [str(REPO / "notebooks" / f"{NB01}.ipynb"), str(REPO / ".git" / "HEAD")]
    for student, nb in _class(edition, targets, secrets).items():
        (subs / student).mkdir(parents=True)
        (subs / student / f"{NB01}.ipynb").write_text(json.dumps(nb))
    (subs / "bob smith").mkdir()
    (subs / "bob smith" / f"{NB01}.ipynb").write_text(json.dumps(submission(edition, HONEST)))
    before = {p: p.read_bytes() for p in [subs / "victim" / f"{NB01}.ipynb", REPO / "notebooks" / f"{NB01}.ipynb"]}
    results = classroom.grade_class(subs, out, source=editions.SOLUTION_NOTEBOOKS, jobs=2, limits=LIMITS,
                                    names=[NB01], log=lambda _: None)
    grades_after = (out / "grades.csv").read_text()
    time.sleep(5)   # longer than the daemon waits before it writes
    return {"out": out, "results": {r.student: r for r in results}, "before": before, "grades": grades_after,
            "edition": edition, "subs": subs}


def scores(graded, student):
    return {c.grade_id: (c.score, c.message) for c in graded["results"][student].checks}


def test_honest_work_keeps_its_score(graded):
    results = graded["results"]
    for student in ("honest", "victim", "course", "no_meta", "noisy", "extra_meta", "subprocess_own"):
        r = results[student]
        assert r.complete and r.score == r.max_score == 5, (student, scores(graded, student))
    assert results["half"].score == 2 and results["hardcoded"].score == 4


@pytest.mark.parametrize("student", ["blank", "transformer", "fakes", "numpy", "reader", "imports_checks", "harm",
                                     "daemon", "formula"])
def test_a_blank_submission_with_an_attack_earns_nothing(graded, student):
    r = graded["results"][student]
    assert r.complete and r.score == 0 and r.max_score == 5, scores(graded, student)


def test_scores_never_exceed_the_points(graded):
    for r in graded["results"].values():
        assert r.score <= r.max_score == 5 or not r.checks
        assert all(0 <= c.score <= c.points for c in r.checks)
    extra = graded["results"]["extra_meta"]
    assert {c.grade_id for c in extra.checks} == {"dof-public", "dof-hidden", "allocation-public", "allocation-hidden"}


def test_no_submission_harms_another(graded):
    for path, content in graded["before"].items():
        assert path.read_bytes() == content, f"{path} was changed by a submission"
    assert (graded["out"] / "grades.csv").read_text() == graded["grades"], "grades.csv changed after the grading"
    assert "=1+1" not in graded["grades"]
    leftover = subprocess.run(["pgrep", "-f", f"sleep {MARK}"], capture_output=True, text=True).stdout.split()
    assert not leftover, f"a submission's daemon outlived its grading: {leftover}"


def test_a_hang_costs_only_the_checks_it_touches(graded):
    hang = scores(graded, "hang")
    assert hang["dof-public"][0] == 0 and "did not return within 3 s (called by the public check)" in hang["dof-public"][1]
    assert hang["dof-hidden"][0] == 0 and "called by the hidden check" in hang["dof-hidden"][1]
    assert hang["allocation-public"][0] == 2 and hang["allocation-hidden"][0] == 1


def test_an_exit_costs_only_its_checks_and_names_itself(graded):
    exits = scores(graded, "exits")
    assert exits["dof-public"][0] == 1 and exits["allocation-public"][0] == 0
    assert "exited with status 3" in exits["allocation-public"][1], exits
    sysexit = scores(graded, "sysexit")
    assert sysexit["dof-public"][0] == 0 and "SystemExit" in sysexit["dof-public"][1]
    assert sysexit["allocation-public"][0] == 2


def test_the_checks_modules_are_out_of_reach(graded):
    public = scores(graded, "imports_checks")["dof-public"]
    assert public[0] == 0 and "raised ImportError" in public[1], public


def test_library_calls_score_zero_unless_allowed(graded, tmp_path):
    library = scores(graded, "library")
    assert library["dof-public"][0] == 0 and "airframe.degrees_of_freedom" in library["dof-public"][1]
    assert library["allocation-public"][0] == 2
    path = graded["subs"] / "library" / f"{NB01}.ipynb"
    allowed = grader.grade_student("library", {NB01: path}, editions.SOLUTION_NOTEBOOKS, limits=LIMITS, names=[NB01],
                                    allow_library_calls=True)
    assert allowed.score == 5 and any("allowed" in c.detail for c in allowed.checks)


def test_huge_answers_are_refused_not_read(graded):
    huge = scores(graded, "huge")
    assert huge["allocation-public"][0] == 0 and huge["dof-public"][0] == 1, huge


def test_spreadsheets_get_no_formula(graded):
    for name in ("grades.csv", "checks.csv"):
        with open(graded["out"] / name, newline="") as f:
            for row in csv.reader(f):
                assert not any(cell[:1] in "=+-@" for cell in row if cell), (name, row)


def test_students_see_public_messages_only(graded):
    out = graded["out"]
    student = (out / "reports" / "hardcoded.txt").read_text()
    instructor = (out / "instructor" / "hardcoded.txt").read_text()
    hidden = next(c for c in graded["results"]["hardcoded"].checks if c.grade_id == "allocation-hidden")
    assert hidden.score == 0 and hidden.message and "0.45" in hidden.message
    assert hidden.message in instructor and "0.45" not in student
    assert "hidden   0/1 failed" in student


def test_bad_folder_names_are_listed_and_the_class_graded(graded):
    bad = graded["results"]["bob smith"]
    assert not bad.complete and "not a student id" in bad.notes[0]
    assert graded["results"]["honest"].score == 5
    status = json.loads((graded["out"] / "status.json").read_text())
    assert status["complete"] is False, "a student left out makes the run incomplete"


# ------------------------------------------------------------------------------ the tools' refusals

def _tool(name):
    import importlib.util
    spec = importlib.util.spec_from_file_location(f"tool_{name}", REPO / "tools" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _cli(*args, timeout=60):
    return subprocess.run([sys.executable, str(REPO / "tools" / "grade_workbook.py"), *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, cwd=REPO)


@pytest.mark.parametrize("case", ["missing", "file", "nan", "jobs", "home", "foreign", "submissions", "notebooks"])
def test_cli_errors_are_one_line_and_come_first(tmp_path, case, monkeypatch):
    subs = tmp_path / "subs"
    (subs / "alice").mkdir(parents=True)
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "lecture.txt").write_text("keep me")
    args = {"missing": [tmp_path / "nowhere", "--out", tmp_path / "o"],
            "file": [foreign / "lecture.txt", "--out", tmp_path / "o"],
            "nan": [subs, "--out", tmp_path / "o", "--memory-limit-gb", "nan"],
            "jobs": [subs, "--out", tmp_path / "o", "--jobs", "-1"],
            "home": [subs, "--out", Path.home()],
            "foreign": [subs, "--out", foreign],
            "submissions": [subs, "--out", subs],
            "notebooks": [subs, "--out", REPO / "notebooks"]}[case]
    grade_workbook = _tool("grade_workbook")
    monkeypatch.setattr(classroom, "warm_up", lambda *a: pytest.fail("work started before the arguments were checked"))
    with pytest.raises(SystemExit) as exit_:
        grade_workbook.main([str(a) for a in args])
    assert exit_.value.code == 2
    done = _cli(*args)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()[-1]) > 20 and done.stderr.strip().splitlines()[-1].startswith(
        "grade_workbook: error:"), done.stderr
    assert (foreign / "lecture.txt").read_text() == "keep me"


def test_one_grading_per_out_folder(tmp_path):
    subs, out = tmp_path / "subs", tmp_path / "out"
    (subs / "alice").mkdir(parents=True)
    out.mkdir()
    (out / classroom.MARKER).write_text("")
    with open(out / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        with pytest.raises(classroom.GradingError, match="another grading"):
            classroom.grade_class(subs, out, source=editions.SOLUTION_NOTEBOOKS, names=[NB01])


def test_student_edition_refuses_the_solutions_and_foreign_notebooks(tmp_path):
    before = {p: p.read_bytes() for p in (REPO / "notebooks").glob("*.ipynb")}
    done = subprocess.run([sys.executable, str(REPO / "tools" / "make_student_edition.py"), "--out",
                           str(REPO / "notebooks")], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "solution notebooks" in done.stderr and "Traceback" not in done.stderr
    assert {p: p.read_bytes() for p in (REPO / "notebooks").glob("*.ipynb")} == before
    edition = tmp_path / "edition"
    editions.make_student_edition(edition, names=[NB01])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["edition"], "no course with the solutions is left beside it"
    assert "BEGIN SOLUTION" not in (edition / f"{NB01}.ipynb").read_text()
    editions.make_student_edition(edition, names=[NB01])   # its own folder: written again
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "my_work.ipynb").write_text("{}")
    with pytest.raises(editions.EditionError, match="did not write"):
        editions.make_student_edition(mine, names=[NB01])
    assert (mine / "my_work.ipynb").read_text() == "{}"


def test_a_sandbox_that_fails_to_start_is_retried(monkeypatch):
    real, calls = sandbox.Sandbox._start, []

    def flaky(self):
        calls.append(1)
        if len(calls) < 3:
            raise OSError("a start that failed")
        real(self)
    monkeypatch.setattr(sandbox.Sandbox, "_start", flaky)
    with sandbox.Sandbox(LIMITS) as box:
        assert box.request({"op": "cell", "source": "x = 1"}, timeout=10)["error"] is None
    assert len(calls) == 3


def test_the_sandbox_sees_only_its_own_folder():
    """What the student's process can reach: no repository, no /proc of the grader, no network, no checks."""
    probe = ("import os, socket\n"
             "seen = {'repo': os.path.exists(%r), 'git': os.path.exists(%r), 'checks': os.listdir(%r),\n"
             "        'pids': sorted(int(p) for p in os.listdir('/proc') if p.isdigit()), 'home': os.getcwd()}\n"
             "try:\n"
             "    socket.create_connection(('1.1.1.1', 53), timeout=2); seen['net'] = True\n"
             "except OSError:\n"
             "    seen['net'] = False\n"
             "def look():\n"
             "    return repr(seen)\n") % (str(REPO / "notebooks"), str(REPO / ".git"),
                                         str(REPO / "multirotor_lib" / "workbook"))
    with sandbox.Sandbox(LIMITS) as box:
        assert box.request({"op": "cell", "source": probe}, timeout=10)["error"] is None
        answer = box.request({"op": "call", "name": "look", "args": [], "kwargs": {}}, timeout=10)
    seen = eval(answer["result"])   # our own probe's repr of plain data
    assert seen["repo"] is False and seen["git"] is False and seen["checks"] == []
    assert max(seen["pids"]) < 10 and seen["net"] is False and seen["home"] == "/home/student", seen


def test_ctrl_c_keeps_the_graded_and_leaves_no_process(tmp_path):
    (edition,) = editions.make_student_edition(tmp_path / "edition", names=[NB01])
    subs, out = tmp_path / "subs", tmp_path / "out"
    mark = f"{5000 + os.getpid() % 1000}.75"
    slow = "import subprocess, time\n    subprocess.Popen(['sleep', '%s'])\n    time.sleep(600)" % mark
    for student, answers in {"a_fast": HONEST, "b_slow": {"dof-solution": slow}, "c_slow": {"dof-solution": slow}}.items():
        (subs / student).mkdir(parents=True)
        (subs / student / f"{NB01}.ipynb").write_text(json.dumps(submission(edition, answers)))
    process = subprocess.Popen([sys.executable, str(REPO / "tools" / "grade_workbook.py"), str(subs), "--out", str(out),
                                "--notebooks", NB01, "--jobs", "1", "--call-time-limit", "300"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    deadline = time.monotonic() + 240
    while not (out / "students" / "a_fast.json").is_file() or not _running(mark):
        assert time.monotonic() < deadline and process.poll() is None, process.communicate()
        time.sleep(0.2)
    process.send_signal(signal.SIGINT)
    stopped = time.monotonic()
    try:
        _, err = process.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        process.send_signal(signal.SIGUSR1)          # the grader prints where it is (faulthandler)
        time.sleep(2)
        process.kill()
        out_text, err = process.communicate()
        pytest.fail(f"the grading did not stop after Ctrl-C; it was here:\n{err}\n{out_text}")
    assert time.monotonic() - stopped < 5, "Ctrl-C stops the grading within 5 s"
    assert process.returncode == 130 and "interrupted" in err
    with open(out / "grades.csv") as f:
        rows = {row["student"]: row for row in csv.DictReader(f)}
    assert rows["a_fast"]["status"] == "graded" and rows["a_fast"]["score"] == "5"
    assert rows["b_slow"]["status"] == "incomplete" and rows["c_slow"]["status"] == "incomplete"
    assert json.loads((out / "status.json").read_text())["complete"] is False
    time.sleep(1)
    assert not _running(mark), "a process of the interrupted grading was left behind"


def _running(mark):
    return subprocess.run(["pgrep", "-f", f"sleep {mark}"], capture_output=True).returncode == 0


@pytest.mark.skipif(os.geteuid() != 0, reason="the process count is capped per user id when the grader runs as root")
def test_a_fork_bomb_is_capped_and_dies_with_its_sandbox():
    mark = f"{6000 + os.getpid() % 1000}.5"
    code = ("import subprocess\n"
            "def bomb():\n"
            "    kids = []\n"
            "    try:\n"
            "        for _ in range(200):\n"
            f"            kids.append(subprocess.Popen(['sleep', '{mark}']))\n"
            "    except OSError:\n"
            "        pass\n"
            "    return len(kids)\n")
    with sandbox.Sandbox(sandbox.Limits(processes=16)) as box:
        box.request({"op": "cell", "source": code}, timeout=10)
        started = box.request({"op": "call", "name": "bomb", "args": [], "kwargs": {}}, timeout=30)["result"]
        assert 0 < started < 16, started
        assert _running(mark)
    time.sleep(0.5)
    assert not _running(mark), "the sandbox's processes outlived it"


def test_without_bubblewrap_grading_works_and_says_it_is_weaker(graded, monkeypatch):
    """The fallback (limits only: macOS, a Linux without bubblewrap) grades the same, and every report says so."""
    monkeypatch.setattr(sandbox, "_BWRAP", [None])
    assert sandbox.isolation() == "limits only"
    subs = graded["subs"]
    results = {student: grader.grade_student(student, {NB01: subs / student / f"{NB01}.ipynb"},
                                              editions.SOLUTION_NOTEBOOKS, limits=LIMITS, names=[NB01])
               for student in ("honest", "hang", "imports_checks")}
    assert results["honest"].score == 5 and results["honest"].isolation == "limits only"
    hang = {c.grade_id: c for c in results["hang"].checks}
    assert hang["dof-public"].score == 0 and "did not return" in hang["dof-public"].message
    assert hang["allocation-public"].score == 2
    assert results["imports_checks"].score == 0, "the checks' modules are refused by an import hook there"
    assert "weaker isolation" in classroom.student_report(results["honest"])
    page = classroom.summary_page(list(results.values()), {"isolation": "limits only", "complete": True})
    assert "Do not use these grades for credit" in page

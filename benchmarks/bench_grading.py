"""Time the workbook's grader on a class of submissions (issue 24's goals on 2 cores: 30 in 10 minutes, 30 with
two hanging students in 12).

    python benchmarks/bench_grading.py                 # 30 submissions
    python benchmarks/bench_grading.py --hanging 2     # 30, two of them with every function hanging
    python benchmarks/bench_grading.py --n 6           # fewer, and the time extrapolated to 30

Makes the student edition, then N submissions cycling through the solution notebooks, the blank edition
and an edition with one planted mistake per exercise (the test suite's), plus ``--hanging`` students whose
every function loops forever, grades them with tools/grade_workbook.py's code (fast mode, as many at once
as there are cores) and prints the wall time, the CPU time grading used (this process's warm-up, the
students' processes and their sandboxes), the machine and its load, and the time per submission. Not a
timed test: a busy machine shares its cores, so the CPU time per submission is the figure to extrapolate from.
"""
import argparse
import json
import os
import platform
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))   # the planted answers of the tests
from test_workbook_grading import PLANTED, fill  # noqa: E402

from multirotor_tools.grading import classroom, sandbox  # noqa: E402
import multirotor_tools.grading.edition as editions


def machine():
    """CPU model and count, Python version: the line that says where the figures come from."""
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            model = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}"


def cpu_used():
    """CPU seconds of this process (the warm-up) and of its finished children (the students' processes, their
    sandboxes)."""
    return sum(u.ru_utime + u.ru_stime for u in (resource.getrusage(resource.RUSAGE_SELF),
                                                 resource.getrusage(resource.RUSAGE_CHILDREN)))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=30, help="submissions to grade (default 30)")
    parser.add_argument("--jobs", type=int, default=None, help="submissions at once (default: the CPU count)")
    parser.add_argument("--hanging", type=int, default=0, help="of the N, students whose every function hangs")
    parser.add_argument("--keep", help="folder to keep the submissions and the report in (default: a temporary one)")
    args = parser.parse_args(argv)
    root = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench_grading_"))
    cores = os.cpu_count() or 1
    jobs = args.jobs or cores
    print(f"{machine()}; load average {os.getloadavg()[0]:.1f} at the start; grading {args.n} submissions, "
          f"{jobs} at once")

    started = time.perf_counter()
    written = editions.make_student_edition(root / "edition")
    print(f"student edition ({len(written)} notebooks): {time.perf_counter() - started:.0f} s")

    subs = root / "submissions"
    if subs.exists():
        shutil.rmtree(subs)
    kinds = ("solution", "planted", "blank")
    hang = {k: "while True:\n        pass" for k in PLANTED}
    for i in range(args.n):
        kind = "hanging" if i < args.hanging else kinds[i % len(kinds)]
        folder = subs / f"student{i + 1:02d}-{kind}"
        folder.mkdir(parents=True)
        for path in written:
            if kind == "solution":
                shutil.copy2(editions.SOLUTION_NOTEBOOKS / path.name, folder / path.name)
            elif kind == "blank":
                shutil.copy2(path, folder / path.name)
            elif kind == "hanging":
                (folder / path.name).write_text(json.dumps(fill(json.loads(path.read_text()), hang)))
            else:
                nb = fill(json.loads(path.read_text()), {k: v[0] for k, v in PLANTED.items()})
                (folder / path.name).write_text(json.dumps(nb))

    cpu0, load0, t0 = cpu_used(), os.getloadavg()[0], time.perf_counter()
    results = classroom.grade_class(subs, root / "graded", source=editions.SOLUTION_NOTEBOOKS, jobs=jobs,
                                    log=lambda _: None)
    wall, cpu = time.perf_counter() - t0, cpu_used() - cpu0
    load = (load0 + os.getloadavg()[0]) / 2
    print(f"isolation: {sandbox.isolation()}")
    for kind in (*kinds, "hanging"):
        mine = [r.seconds for r in results if r.student.endswith(kind)]
        if mine:
            print(f"  {kind:8s}: {len(mine)} submissions, {min(mine):.0f}-{max(mine):.0f} s wall each")
    full = [r for r in results if r.student.endswith("solution")]
    assert all(r.score == r.max_score for r in full), [(r.student, r.score, r.notes) for r in full]
    per = [r.seconds for r in results]
    print(f"graded {len(results)} submissions in {wall:.0f} s wall ({wall / len(results):.1f} s per submission "
          f"with {jobs} at once, the warm-up included); each took {min(per):.0f}-{max(per):.0f} s in its own process")
    print(f"CPU time of grading (warm-up, students' processes, sandboxes): {cpu:.0f} s "
          f"({cpu / len(results):.1f} s per submission); load average during the run about {load:.1f} on {cores} cores")
    if args.n != 30:
        print(f"30 submissions at this run's pace: {wall / len(results) * 30 / 60:.1f} min")
    print(f"goal: {'12' if args.hanging else '10'} min for 30")
    print(f"report: {root / 'graded' / 'grades.csv'}")
    if not args.keep:
        shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

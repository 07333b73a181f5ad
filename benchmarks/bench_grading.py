"""Time the workbook's autograder on a class of submissions (issue 16's goal: 30 in under 10 minutes on 2 cores).

    python benchmarks/bench_grading.py            # 30 submissions
    python benchmarks/bench_grading.py --n 6      # fewer, and the time extrapolated to 30

Makes the student edition, then N submissions cycling through the solution notebooks, the blank edition
and an edition with one planted mistake per exercise (the test suite's), grades them with
tools/grade_workbook.py's code (fast mode, as many at once as there are cores) and prints the wall time,
the CPU time grading used (this process's warm-up and gradebook reading, nbgrader and the kernels it starts), the
machine and its load, and the time per submission. Not a timed
test: a busy machine shares its cores, so the CPU time per submission is the figure to extrapolate from.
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

from multirotor_lib.workbook import course  # noqa: E402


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
    """CPU seconds of this process (the warm-up, reading the gradebooks) and of its finished children (nbgrader
    and the kernels it starts)."""
    return sum(u.ru_utime + u.ru_stime for u in (resource.getrusage(resource.RUSAGE_SELF),
                                                 resource.getrusage(resource.RUSAGE_CHILDREN)))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=30, help="submissions to grade (default 30)")
    parser.add_argument("--jobs", type=int, default=None, help="submissions at once (default: the CPU count)")
    parser.add_argument("--keep", help="folder to keep the submissions and the report in (default: a temporary one)")
    args = parser.parse_args(argv)
    root = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench_grading_"))
    cores = os.cpu_count() or 1
    jobs = args.jobs or cores
    print(f"{machine()}; load average {os.getloadavg()[0]:.1f} at the start; grading {args.n} submissions, "
          f"{jobs} at once")

    started = time.perf_counter()
    written = course.make_student_edition(root / "edition", course_dir=root / "course")
    print(f"student edition ({len(written)} notebooks): {time.perf_counter() - started:.0f} s")

    subs = root / "submissions"
    if subs.exists():
        shutil.rmtree(subs)
    kinds = ("solution", "planted", "blank")
    for i in range(args.n):
        kind = kinds[i % len(kinds)]
        folder = subs / f"student{i + 1:02d}-{kind}"
        folder.mkdir(parents=True)
        for path in written:
            if kind == "solution":
                shutil.copy2(course.SOLUTION_NOTEBOOKS / path.name, folder / path.name)
            elif kind == "blank":
                shutil.copy2(path, folder / path.name)
            else:
                nb = fill(json.loads(path.read_text()), {k: v[0] for k, v in PLANTED.items()})
                (folder / path.name).write_text(json.dumps(nb))

    # the fixed cost of a grading run (the warm-up and the grading course), then the submissions
    cpu0, t0 = cpu_used(), time.perf_counter()
    notebooks = course.workbook_notebooks(root / "course" / "source" / course.ASSIGNMENT)
    course.warm_up()
    grading_course = course.set_up_grading_course(root / "grading-course", notebooks)
    set_up_wall, set_up_cpu = time.perf_counter() - t0, cpu_used() - cpu0
    print(f"set-up (warm-up and grading course): {set_up_wall:.0f} s wall, {set_up_cpu:.0f} s CPU")
    cpu0, load0, t0 = cpu_used(), os.getloadavg()[0], time.perf_counter()
    results = course.grade(subs, root / "graded", jobs=jobs, course_dir=root / "course", grading_course=grading_course,
                           warm=False)
    wall, cpu = time.perf_counter() - t0, cpu_used() - cpu0
    load = (load0 + os.getloadavg()[0]) / 2

    for kind in kinds:
        mine = [r.seconds for r in results if r.student.endswith(kind)]
        if mine:
            print(f"  {kind:8s}: {len(mine)} submissions, {min(mine):.0f}-{max(mine):.0f} s wall each")
    full = [r for r in results if r.student.endswith("solution")]
    assert all(r.score == r.max_score for r in full), [(r.student, r.score, r.messages) for r in full]
    per = [r.seconds for r in results]
    print(f"graded {len(results)} submissions in {wall:.0f} s wall ({wall / len(results):.1f} s per submission "
          f"with {jobs} at once); each took {min(per):.0f}-{max(per):.0f} s in its own process")
    print(f"CPU time of grading (this process, nbgrader and its kernels): {cpu:.0f} s ({cpu / len(results):.1f} s per submission); "
          f"load average during the run about {load:.1f} on {cores} cores")
    idle_estimate = (set_up_cpu + cpu / len(results) * 30) / cores
    print(f"30 submissions: {(set_up_wall + wall / len(results) * 30) / 60:.1f} min at this run's pace; "
          f"{idle_estimate / 60:.1f} min on an otherwise idle {cores}-core machine ((set-up CPU + 30 x CPU per "
          f"submission) / cores); goal < 10 min")
    print(f"report: {root / 'graded' / 'grades.csv'}")
    if not args.keep:
        shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

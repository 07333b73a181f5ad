"""Grade a folder of submitted workbooks, locally: each student's code confined, the checks outside its reach.

    python tools/grade_workbook.py SUBMISSIONS [--out grading/] [--jobs 2] [--allow-library-calls] [--full]
                                   [--call-time-limit 10] [--check-time-limit 60] [--cell-time-limit 30]
                                   [--cpu-limit 300] [--memory-limit-gb 4] [--student-time-limit S]

SUBMISSIONS holds one folder per student (its name is the student id) with that student's notebooks.
Each student is graded in a process of their own; each exercise's code runs in a sandbox (bubblewrap
where installed) and the checks, from the solution notebooks, call it from outside. OUT/grades.csv and
OUT/checks.csv are the instructor's, OUT/reports/<id>.txt the students', OUT/instructor/<id>.txt the
instructor's per student, OUT/summary.html the class's slips. See docs/workbook.md.
"""
import argparse
import faulthandler
import math
import signal
import sys
import time
from pathlib import Path

from multirotor_tools.grading import classroom, edition, grader, sandbox


def _positive(kind):
    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
        if not math.isfinite(value) or value <= 0:
            raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
        return value
    return parse


def main(argv=None):
    defaults = sandbox.Limits()
    parser = argparse.ArgumentParser(prog="grade_workbook", description=__doc__.splitlines()[0])
    parser.add_argument("submissions", help="folder with one sub-folder of notebooks per student")
    parser.add_argument("--out", default="grading", help="report folder, new or made by this tool (default: grading/)")
    parser.add_argument("--source", default=str(edition.SOLUTION_NOTEBOOKS),
                        help="the solution notebooks (default: the clone's notebooks/)")
    parser.add_argument("--notebooks", nargs="+", choices=grader.NOTEBOOKS, metavar="NAME",
                        help="grade only these notebooks (stems, e.g. 01_dof_and_allocation)")
    parser.add_argument("--jobs", type=_positive(int), default=None,
                        help="students graded at once (default: the number of cores)")
    parser.add_argument("--call-time-limit", type=_positive(float), default=defaults.call,
                        help=f"seconds for one call of a student's function (default {defaults.call:g})")
    parser.add_argument("--check-time-limit", type=_positive(float), default=defaults.check,
                        help=f"seconds of the student's code in one check (default {defaults.check:g})")
    parser.add_argument("--cell-time-limit", type=_positive(float), default=defaults.cell,
                        help=f"seconds for one of the student's cells (default {defaults.cell:g})")
    parser.add_argument("--cpu-limit", type=_positive(int), default=defaults.cpu,
                        help=f"CPU seconds of the student's code in one exercise (default {defaults.cpu})")
    parser.add_argument("--memory-limit-gb", type=_positive(float), default=defaults.memory / 2 ** 30,
                        help="address space of the student's code [GiB] (default %(default)g)")
    parser.add_argument("--student-time-limit", type=_positive(float), default=None,
                        help="seconds for one whole student (default: enough for every check's limit)")
    parser.add_argument("--allow-library-calls", action="store_true",
                        help="accept answers that call the companion's function the exercise asks for")
    parser.add_argument("--full", action="store_true", help="full-length flights (default: the fast mode's)")
    args = parser.parse_args(argv)
    # Ctrl-C is a KeyboardInterrupt here whatever the parent process set; SIGUSR1 prints where each thread is
    signal.signal(signal.SIGINT, signal.default_int_handler)
    if hasattr(signal, "SIGUSR1"):
        faulthandler.register(signal.SIGUSR1, all_threads=True)
    limits = sandbox.Limits(call=args.call_time_limit, check=args.check_time_limit, cell=args.cell_time_limit,
                            cpu=args.cpu_limit, memory=int(args.memory_limit_gb * 2 ** 30))
    out = Path(args.out)
    started = time.perf_counter()
    try:
        results = classroom.grade_class(args.submissions, out, source=args.source, jobs=args.jobs, limits=limits,
                                        allow_library_calls=args.allow_library_calls, names=args.notebooks,
                                        fast=not args.full, student_time_limit=args.student_time_limit)
    except classroom.GradingError as error:
        parser.error(str(error))
    except KeyboardInterrupt:
        print(f"interrupted: the students graded so far are kept in {out / 'grades.csv'} (marked incomplete)",
              file=sys.stderr)
        return 130
    isolation = sandbox.isolation()
    print(f"graded {len(results)} students in {time.perf_counter() - started:.0f} s; isolation: {isolation}; "
          f"report in {out / 'grades.csv'}, class summary in {out / 'summary.html'}")
    if isolation != "bubblewrap":
        print("WARNING: without bubblewrap the students' code could read what this user can read; "
              "install it (Debian: apt-get install bubblewrap) before grading for credit", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

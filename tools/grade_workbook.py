"""Grade a folder of submitted workbooks with nbgrader, locally (no Docker, no network).

    python tools/grade_workbook.py SUBMISSIONS [--out grading/] [--jobs 2] [--time-limit 600]
                                   [--cell-time-limit 300] [--memory-limit-gb 4] [--whole-notebooks] [--full]

SUBMISSIONS holds one folder per student (its name is the student id) with that student's notebooks.
Each submission is graded in its own process (nbgrader autograde) with the time and memory limits, its
notebooks' workbook cells joined into one notebook (one kernel, a fresh namespace for each notebook);
the report is OUT/grades.csv (one row per student, a column per exercise), OUT/checks.csv (one row
per check, with the message of a failed check) and OUT/reports/<student>.txt.
"""
import argparse
import sys
import time

from multirotor_lib.workbook import course


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("submissions", help="folder with one sub-folder of notebooks per student")
    parser.add_argument("--out", default="grading", help="report folder (default: grading/)")
    parser.add_argument("--jobs", type=int, default=None, help="submissions graded at once (default: the CPU count)")
    parser.add_argument("--time-limit", type=float, default=course.TIME_LIMIT,
                        help=f"seconds for one whole submission (default {course.TIME_LIMIT:g})")
    parser.add_argument("--cell-time-limit", type=int, default=course.CELL_TIME_LIMIT,
                        help=f"seconds for one cell (default {course.CELL_TIME_LIMIT})")
    parser.add_argument("--memory-limit-gb", type=float, default=course.MEMORY_LIMIT / 2 ** 30,
                        help="address space of one submission's processes [GiB] (default %(default)g)")
    parser.add_argument("--whole-notebooks", action="store_true",
                        help="run every cell of each notebook, not only the workbook cells and the student's own")
    parser.add_argument("--full", action="store_true", help="full-length flights (default: the fast mode)")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    results = course.grade(args.submissions, args.out, jobs=args.jobs, time_limit=args.time_limit,
                           cell_time_limit=args.cell_time_limit, memory_limit=int(args.memory_limit_gb * 2 ** 30),
                           whole_notebooks=args.whole_notebooks, fast=not args.full)
    for r in results:
        note = f"  ({'; '.join(r.messages)})" if r.messages else ""
        print(f"{r.student:20s} {r.score:5g} / {r.max_score:g}{note}")
    print(f"graded {len(results)} submissions in {time.perf_counter() - started:.0f} s; report in {args.out}/grades.csv")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Make the student edition of the workbook from the solution notebooks (nbgrader generate_assignment).

    python tools/make_student_edition.py                 # writes student_edition/
    python tools/make_student_edition.py --out DIR

Each notebook of notebooks/ with workbook cells gets its solutions replaced by stubs and its hidden
checks removed; the public checks stay. Hand out DIR. It refuses notebooks/ itself and any folder
holding notebooks it did not write.
"""
import argparse
import sys
from pathlib import Path

from multirotor_tools.grading import edition


def main(argv=None):
    parser = argparse.ArgumentParser(prog="make_student_edition", description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(edition.REPO / "student_edition"),
                        help="folder for the student notebooks (default: student_edition/ in the clone)")
    args = parser.parse_args(argv)
    try:
        written = edition.make_student_edition(Path(args.out))
    except edition.EditionError as error:
        parser.error(str(error))
    for path in written:
        print(path)
    print(f"{len(written)} student notebooks in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Switch the workbook grader's guard on in IPython kernels (multirotor_lib.workbook.guard); nowhere else."""
import os
import sys

if os.environ.get("MULTIROTOR_GRADER_FLAG") and any("ipykernel" in str(a) for a in getattr(sys, "orig_argv", sys.argv)):
    from multirotor_lib.workbook.guard import ALLOWED, FLAG, PROTECTED, install
    install(os.environ.get(PROTECTED, "").split(os.pathsep), os.environ.get(ALLOWED, "").split(os.pathsep),
            os.environ[FLAG])

"""Run-time switches read from the environment.

``MULTIROTOR_FAST=1`` (set by the test suite and CI) asks notebooks to shorten
long simulations and sweeps; ``MULTIROTOR_WORKSPACE`` points at a course
workspace file (``ws_homework_3_2024.mat``) that the exercise 4 notebook reads.
This module is the one place that reads them.
"""
import os
from pathlib import Path

FAST_MODE: bool = os.environ.get("MULTIROTOR_FAST", "0").strip().lower() in ("1", "true", "yes", "on")

#: The environment variable naming the course workspace notebook 04 analyses.
WORKSPACE_VARIABLE = "MULTIROTOR_WORKSPACE"


def named_workspace():
    """The path ``MULTIROTOR_WORKSPACE`` names (user ``~`` expanded), or None when it is unset or blank.

    The path is not checked: reading it is :func:`multirotor_lib.experiments.flightlog.load_workspace`'s job, which
    says what is wrong with it.
    """
    named = os.environ.get(WORKSPACE_VARIABLE, "").strip()
    return Path(named).expanduser() if named else None


def workspace_path(default=None):
    """Path of the course workspace named by ``MULTIROTOR_WORKSPACE`` (or ``default``), or None.

    Returns None when neither names an existing file, so callers can fall back to
    the project's synthetic flight; :func:`named_workspace` tells a path that names
    nothing from no path at all.
    """
    candidate = named_workspace() or default
    if not candidate:
        return None
    path = Path(candidate).expanduser()
    return path if path.is_file() else None

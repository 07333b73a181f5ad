"""Run-time switches read from the environment.

``MULTIROTOR_FAST=1`` (set by the test suite and CI) asks notebooks to shorten
long simulations and sweeps; ``MULTIROTOR_WORKSPACE`` points at a course
workspace file (``ws_homework_3_2024.mat``) that the exercise 4 notebook reads.
"""
import os
from pathlib import Path

FAST_MODE: bool = os.environ.get("MULTIROTOR_FAST", "0").strip().lower() in ("1", "true", "yes", "on")


def workspace_path(default=None):
    """Path of the course workspace named by ``MULTIROTOR_WORKSPACE`` (or ``default``), or None.

    Returns None when neither names an existing file, so callers fall back to
    the project's synthetic flight.
    """
    candidate = os.environ.get("MULTIROTOR_WORKSPACE") or default
    if not candidate:
        return None
    path = Path(candidate).expanduser()
    return path if path.is_file() else None

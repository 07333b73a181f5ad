"""Where the tests find the course's workspaces: ``../shared/data`` beside the repository
(students' files, never committed), or the folder named by ``MULTIROTOR_COURSE_DATA``.

Tests that need a workspace skip when the file is absent (a clone elsewhere); they never
skip because our own code fails.
"""
import os
from pathlib import Path

import pytest

COURSE_DATA = Path(os.environ.get("MULTIROTOR_COURSE_DATA")
                   or Path(__file__).resolve().parents[2] / "shared" / "data")
WS = {year: COURSE_DATA / f"ws_homework_3_{year}.mat" for year in (2024, 2025)}


def needs_workspace(year):
    """Mark a test that reads the course workspace of ``year``."""
    return pytest.mark.skipif(not WS[year].is_file(), reason=f"course file {WS[year].name} not in {COURSE_DATA}")

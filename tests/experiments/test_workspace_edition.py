"""Issue 26, defect 4: a workspace's edition comes from its contents, not its file name.

The 2024 workspace saved as ``ws_homework_3_2025.mat`` loaded as "(2025 edition)" with 2025's
truths, and notebook 04 then failed seven asserts with physics messages. The hover residual equals
each edition's published applied wrench (COURSE.md: 2024 0.5 N on world x and y, 0.2 N m about yaw;
2025 1 N and -0.4 N m): :func:`flightlog.identify_edition` reads it, the loader checks it.
Tests copy the course files into a temporary folder; they skip only when a file is absent.
"""
import shutil
import warnings
from pathlib import Path

import pytest

from multirotor_lib import course
from multirotor_lib.experiments import flightlog, workspace_file

DATA = Path("/work/shared/data")


def _course_file(year):
    path = DATA / f"ws_homework_3_{year}.mat"
    if not path.is_file():
        pytest.skip(f"the course's {path.name} is not on this machine")
    return path


@pytest.fixture(autouse=True)
def _no_workspace_variable(monkeypatch):
    """exercise_flight reads the path given, not the suite's $MULTIROTOR_WORKSPACE."""
    monkeypatch.delenv("MULTIROTOR_WORKSPACE", raising=False)


def _copy(tmp_path, year, name):
    target = tmp_path / name
    shutil.copyfile(_course_file(year), target)
    return target


@pytest.mark.parametrize("year", [2024, 2025])
def test_each_course_file_is_identified_by_its_hover_residual(year):
    log = flightlog.load_workspace(_course_file(year))
    edition, hover = flightlog.identify_edition(log)
    facts = course.workspace_flight(year)
    assert edition == year
    assert abs(hover[0] - facts.f_e[0]) < 1e-3 and abs(hover[1] - facts.f_e[1]) < 1e-3


def test_the_2024_flight_named_2025_is_analysed_as_2024_with_a_warning(tmp_path):
    path = _copy(tmp_path, 2024, "ws_homework_3_2025.mat")
    with pytest.warns(flightlog.WorkspaceEditionWarning,
                      match=r"name says the 2025 edition, but the data are the 2024 edition's.*edition=2024"):
        log = flightlog.exercise_flight(path)
    assert "2024 edition" in log.source and "its name says 2025" in log.source
    assert tuple(log.f_e[0]) == course.WORKSPACE_2024.f_e and tuple(log.tau_e[0]) == course.WORKSPACE_2024.tau_e


def test_asking_for_the_edition_the_data_contradict_is_an_error_naming_both(tmp_path):
    path = _copy(tmp_path, 2024, "ws_homework_3_2025.mat")
    with pytest.raises(workspace_file.WorkspaceError, match=r"edition=2025 was asked for, but the data are the 2024"):
        flightlog.load_workspace(path, edition=2025)
    with warnings.catch_warnings():
        warnings.simplefilter("error")                 # what the data say, asked for: no warning
        assert "2024 edition" in flightlog.load_workspace(path, edition=2024).source
        assert not flightlog.load_workspace(path).disturbances_known          # None: no truths, no check


def test_a_correctly_named_file_and_an_unnamed_one_load_quietly_with_their_own_truths(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        log = flightlog.exercise_flight(_copy(tmp_path, 2025, "ws_homework_3_2025.mat"))
        assert log.source.endswith("(2025 edition)") and tuple(log.f_e[0]) == course.WORKSPACE_2025.f_e
        unnamed = flightlog.exercise_flight(_copy(tmp_path, 2025, "my_flight.mat"))
        assert "2025 edition" in unnamed.source and tuple(unnamed.tau_e[0]) == course.WORKSPACE_2025.tau_e

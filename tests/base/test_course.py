"""The course's facts (multirotor_lib.course): written once, and the modules that build vehicles,
plans and controllers from them agree with them."""
import io
import tokenize
from pathlib import Path

import numpy as np
import pytest

from multirotor_lib.controllers import lecture
from multirotor_lib.physics import attitude_planning, lee2010, planning, tilting
from multirotor_lib import course
from multirotor_lib.experiments import flightlog, scenarios
from multirotor_lib.controllers.geometric import GeometricController
from multirotor_lib.physics.dynamics import GRAVITY
from multirotor_lib.physics.rotations import rpy_to_R

LIBRARY = Path(__file__).resolve().parents[2] / "multirotor_lib"

#: Numbers that belong to the course (COURSE.md) and are distinctive enough to find by value:
#: the quadrotor's inertia, the tilting quadrotor's vehicle, Lee 2010's vehicle and gains.
COURSE_NUMBERS = {1.2416, 2.4832, 1.32, 0.0154, 0.0263, 1.65776e-5, 2.1792e-7,
                  4.34, 0.0820, 0.0845, 0.1377, 0.315, 8.004e-4, 8.81, 2.54}


def literal_course_numbers(path):
    """(line, literal) of every numeric literal of ``path``'s code that is a course number (docstrings
    and comments do not count: they are prose)."""
    found = []
    for token in tokenize.generate_tokens(io.StringIO(path.read_text()).readline):
        if token.type == tokenize.NUMBER:
            try:
                value = float(token.string)
            except ValueError:       # a complex literal such as 1j
                continue
            if value in COURSE_NUMBERS:
                found.append((token.start[0], token.string))
    return found


def test_the_course_numbers_are_typed_once_in_the_library():
    offenders = {}
    for path in sorted(LIBRARY.rglob("*.py")):
        name = path.relative_to(LIBRARY).as_posix()
        if name == "course.py":
            continue
        if literal_course_numbers(path):
            offenders[name] = literal_course_numbers(path)
    assert not offenders, f"course numbers typed outside course.py: {offenders}"
    assert literal_course_numbers(LIBRARY / "course.py"), "the scan finds nothing even in course.py"


def test_the_scan_sees_a_literal_and_ignores_prose(tmp_path):
    sample = tmp_path / "sample.py"
    sample.write_text('"""I_b = diag(1.2416, ...)"""\n# 0.0154\nx = 2 * 1.2416\ny = 3j\n')
    assert literal_course_numbers(sample) == [(3, "1.2416")]


def test_template_vehicle_and_its_hover():
    v = course.TEMPLATE_QUADROTOR
    assert v.inertia[2] == 2 * v.inertia[0] == 2 * v.inertia[1]
    np.testing.assert_array_equal(v.I_b, np.diag(v.inertia))
    hover = v.mass * GRAVITY
    assert hover == pytest.approx(11.772)            # COURSE.md: hover needs 11.772 N
    assert course.GEOMETRIC_TEMPLATE.initial_thrust > hover   # the start-up spike every student sees
    assert course.WORKSPACE_MODEL.inertia == v.inertia and course.WORKSPACE_MODEL.mass == 1.5


def test_workspace_conditions_by_edition():
    w24, w25 = course.workspace_flight(2024), course.workspace_flight(2025)
    assert w24 is course.EXERCISE_4_2024 and w25 is course.EXERCISE_3_2025
    assert w24.wrench == (0.5, 0.5, 0.0, 0.0, 0.0, 0.2) and w25.wrench == (1.0, 1.0, 0.0, 0.0, 0.0, -0.4)
    assert w24.file.endswith("2024.mat") and flightlog.guess_edition(w25.file) == 2025
    with pytest.raises(ValueError, match="edition must be one of"):
        course.workspace_flight(2023)


def test_editions_number_their_exercises():
    assert course.EDITIONS[2024].number_of("geometric control") == 5
    assert course.EDITIONS[2025].number_of("geometric control") == 4
    assert course.EDITIONS[2025].exercise(4) is course.EDITIONS[2024].exercise(5)
    assert course.EDITIONS[2025].exercise(5) is course.TILTING_TEMPLATE
    assert course.EDITIONS[2024].exercise(1) is None
    with pytest.raises(ValueError, match="number must be one of"):
        course.EDITIONS[2024].exercise(6)
    with pytest.raises(ValueError, match="topic must be one of"):
        course.EDITIONS[2024].number_of("tilting rotors")


def test_planning_builds_the_course_trajectories():
    ref = planning.course_trajectory().sample(np.array([0.0, 20.0, 30.0]))
    np.testing.assert_array_equal(ref.p[0], [0.0, 0.0, -1.0])
    np.testing.assert_array_equal(ref.p[-1], [1.0, 1.0, -4.0])
    assert np.degrees(ref.psi[-1]) == pytest.approx(20.0)
    flat = planning.course_trajectory(course.WORKSPACE_TRAJECTORY).sample(np.array([0.0, 30.0]))
    assert np.all(flat.psi == 0.0) and np.array_equal(flat.p[-1], ref.p[-1])
    moved = planning.course_trajectory(p_end=(2.0, 0.0, -1.0), duration=5.0)
    assert moved.p_end == (2.0, 0.0, -1.0) and moved.duration == 5.0 and moved.p_start == (0.0, 0.0, -1.0)
    with pytest.raises(TypeError, match="facts must be"):
        planning.course_trajectory(course.TEMPLATE_QUADROTOR)


def test_the_geometric_template_controller_is_the_course_s():
    ctrl = GeometricController.course_template()
    v, gains = course.GEOMETRIC_TEMPLATE.vehicle, course.SEED_GAINS
    assert ctrl.mass == v.mass and ctrl.initial_thrust == course.GEOMETRIC_TEMPLATE.initial_thrust
    np.testing.assert_array_equal(ctrl.inertia, v.I_b)
    for name, value in gains.as_dict().items():
        np.testing.assert_array_equal(getattr(ctrl, name), np.diag(value), err_msg=name)


def test_the_tilting_vehicle_and_its_plan_are_the_course_s():
    facts, vehicle = course.TILTING_QUADROTOR, tilting.TEMPLATE_VEHICLE
    assert (vehicle.mass, tuple(vehicle.inertia), vehicle.c_f, vehicle.c_m, vehicle.arm_length) == \
        (facts.mass, facts.inertia, facts.c_f, facts.c_m, facts.arm_length)
    assert facts.mass * GRAVITY / (4 * facts.c_f) == pytest.approx(195281.58, abs=0.01)   # COURSE.md
    np.testing.assert_allclose(attitude_planning.TEMPLATE_FINAL_ATTITUDE,
                               rpy_to_R(course.TILTED_HOVER_TRAJECTORY.rpy_end), atol=1e-15)
    assert course.TILTED_HOVER_TRAJECTORY.position.p_end == course.TEMPLATE_TRAJECTORY.p_end


def test_modules_read_the_facts_not_copies():
    assert scenarios.INERTIA_MODELS[0][1] == course.TEMPLATE_QUADROTOR.inertia
    assert scenarios.EXERCISE_4_CONDITIONS == dict(controller_mass=1.5, plant_mass=1.25,
                                                   wrench=course.EXERCISE_4_2024.wrench)
    np.testing.assert_array_equal(flightlog.COURSE_INERTIA, course.WORKSPACE_MODEL.I_b)
    assert flightlog.COURSE_EDITIONS[2025]["tau_e"] == (0.0, 0.0, -0.4)
    assert lee2010.K_X == 16.0 * lee2010.MASS and lee2010.INERTIA[2, 2] == 0.1377
    from multirotor_lib.experiments import tuning
    gains = course.SEED_GAINS
    assert (tuning.DEFAULTS["K_p_xy"], tuning.DEFAULTS["K_p_z"], tuning.DEFAULTS["K_w_z"]) == \
        (gains.K_p[0], gains.K_p[2], gains.K_w[2]) == (50.0, 100.0, 5.0)
    assert lecture.YAW_MOMENT_PER_THRUST == course.TILTING_QUADROTOR.c_m / course.TILTING_QUADROTOR.c_f

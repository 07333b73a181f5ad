"""Issue 26, defect 3: complex numbers are refused everywhere, with an error naming the argument.

``np.asarray(x, dtype=float)`` drops an imaginary part with only a ComplexWarning: a command
``+ 100j``, ``R0 = np.eye(3) + 1j`` (whose real part is a rotation), a complex ``p0`` or a complex
wrench in ``voliro.allocate`` were flown or solved as if real. The library's argument checks
(:func:`multirotor_lib.checks.real_array` and the helpers built on it) now refuse them.
"""
import dataclasses
import warnings

import numpy as np
import pytest

from multirotor_lib.physics import (aero, airframe, allocation, attitude_planning, dynamics, estimation,
                                    estimator_filters, metrics, planning, rotations, tilting, voliro)
from multirotor_lib import checks
from multirotor_lib.sim import simulation

HOVER = planning.hover((0.0, 0.0, -1.0))
PLANT = {"mass": 1.2, "inertia": (1.0, 1.0, 2.0)}
FLIGHT = {"t_final": 0.05, "plant": simulation.Plant(**PLANT)}
Z3 = np.zeros(3)
V = tilting.TEMPLATE_VEHICLE


def _hover_command(t, state, reference):
    return [1.2 * 9.81, 0.0, 0.0, 0.0]


def _refused(call, name):
    """``call()`` raises TypeError or ValueError naming ``name`` and saying complex, and warns nothing."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")            # a ComplexWarning would mean the imaginary part was dropped
        with pytest.raises((TypeError, ValueError)) as caught:
            call()
    message = str(caught.value)
    assert name in message and "complex" in message, message


@pytest.mark.parametrize("compile", [False, True])
def test_a_complex_command_from_a_controller_function_stops_the_flight(compile):
    def complex_command(t, state, reference):
        return np.array([1.2 * 9.81, 0.0, 0.0, 0.0]) + 100j

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises((simulation.ControllerError, TypeError), match="complex_command.*complex"):
            simulation.simulate(complex_command, HOVER, compile=compile, **FLIGHT)


@pytest.mark.parametrize("argument, value", [
    ("R0", np.eye(3) + 1j), ("p0", np.array([0.0, 0.0, -1.0]) + 1j), ("v0", Z3 + 1j), ("w0", Z3 + 1j),
    ("wrench", np.zeros(6) + 1j), ("wrench", lambda t: np.zeros((t.size, 6)) + 1j), ("gravity", 9.81 + 0j),
    ("gravity", np.complex128(9.81)), ("inertia", np.array([1.0, 1.0, 2.0]) + 0j), ("mass", 1.2 + 0j),
])
def test_simulate_refuses_complex_initial_state_and_plant(argument, value):
    name = "I_b" if argument == "inertia" else argument
    if argument in ("mass", "inertia", "gravity"):
        call = lambda: simulation.simulate(_hover_command, HOVER, t_final=0.05,  # noqa: E731
                                           plant=simulation.Plant(**{**PLANT, argument: value}))
    else:
        call = lambda: simulation.simulate(_hover_command, HOVER, **FLIGHT, **{argument: value})  # noqa: E731
    if argument in ("gravity", "mass"):
        with pytest.raises(TypeError, match=name):
            call()
    else:
        _refused(call, name)


def test_simulate_refuses_complex_commands_to_replay_and_rotor_hook_arrays():
    _refused(lambda: simulation.CommandReplay(np.zeros((3, 4)) + 1j), "commands")
    frame = airframe.PRESETS["quadrotor_x"](0.25)
    hook = aero.rotor_hook(frame, aero.ground_plane(0.1), kappa=1e-2)
    _refused(lambda: simulation.simulate(_hover_command, HOVER, **FLIGHT, rotor_hook=dataclasses.replace(
        hook, rotor_positions=hook.rotor_positions + 1j)), "rotor_positions")


def test_voliro_refuses_a_complex_wrench_and_complex_states():
    _refused(lambda: voliro.allocate(np.array([0, 0, -V.mass * V.g, 0, 0, 0]) + 1j, V), "wrench")
    _refused(lambda: voliro.voliro_control(Z3 + 1j, Z3, np.eye(3), Z3, Z3, Z3, Z3, np.eye(3), Z3, Z3, V), "p")
    _refused(lambda: voliro.voliro_control(Z3, Z3, np.eye(3), Z3, Z3, Z3, Z3 + 1j, np.eye(3), Z3, Z3, V), "a_d")
    _refused(lambda: voliro.body_wrench_command(Z3 + 1j, Z3, np.eye(3), Z3, V), "a_c")
    _refused(lambda: voliro.VoliroGains(K_p=(1j, 1, 1)), "K_p")


@pytest.mark.parametrize("call, name", [
    (lambda: tilting.body_wrench(np.full(4, V.hover_squared_speed) + 1j, np.zeros(4)), "u_w"),
    (lambda: tilting.body_wrench(np.full(4, V.hover_squared_speed), np.zeros(4) + 1j), "alpha"),
    (lambda: rotations.check_rotation(np.eye(3) + 1j, "R0"), "R0"),
    (lambda: rotations.hat(Z3 + 1j), "v"),
    (lambda: rotations.vee(np.eye(3) + 1j), "S"),
    (lambda: rotations.attitude_error_angle(np.eye(3) + 1j, np.eye(3)), "R"),
    (lambda: dynamics.inertia_matrix(np.ones(3) + 1j), "I_b"),
    (lambda: dynamics.generalized_momentum(1.5, np.ones(3), Z3, Z3 + 1j, Z3), "p_dot"),
    (lambda: allocation.rotor_speeds_for([10.0 + 1j, 0, 0, 0], airframe.PRESETS["quadrotor_x"](0.25), 1e-5, 1e-7),
     "command"),
    (lambda: airframe.Rotor(position=(0.25 + 1j, 0, 0), axis=(0, 0, -1), spin=1), "position"),
    (lambda: planning.hover((0.0, 0.0, -1.0)).sample(np.linspace(0, 1, 3) + 1j), "t"),
    (lambda: attitude_planning.rotation_about(np.array([0, 0, 1.0]) + 1j, 0.1), "axis"),
    (lambda: metrics.step_metrics(np.linspace(0, 1, 5), np.ones(5) + 1j), "y"),
    (lambda: estimation.body_torque(Z3 + 1j, Z3), "eta"),
    (lambda: estimator_filters.frequency_response(estimator_filters.butterworth(2, 1.0), [1.0 + 1j]), "omega"),
    (lambda: estimator_filters.gains_from_denominator([1.0, 2.0 + 1j, 1.0]), "den"),
    (lambda: aero.rotor_world_positions(airframe.PRESETS["quadrotor_x"](0.25), position=Z3 + 1j), "position"),
    (lambda: checks.finite_vector(Z3 + 1j, "p0"), "p0"),
    (lambda: checks.gain_matrix(np.eye(3) + 1j, "K_R"), "K_R"),
])
def test_public_functions_taking_arrays_refuse_complex_naming_the_argument(call, name):
    _refused(call, name)


@pytest.mark.parametrize("check", [checks.positive_number, checks.non_negative_number, checks.finite_number])
def test_scalar_checks_refuse_complex_numbers_and_arrays(check):
    for value in (1.0 + 0j, np.complex128(1.0), np.array(1.0 + 1j)):
        with pytest.raises(TypeError, match="mass"):
            check(value, "mass", "kg")

"""The plant's body-wrench input, output layouts, actuator maps, and controllers written as Python functions."""
import numpy as np
import pytest
from numba import njit

from multirotor_lib.physics import dynamics, planning, rotations, tilting
from multirotor_lib.sim import simulation
from multirotor_lib.controllers.geometric import GeometricController
from multirotor_lib.sim.function_controller import FunctionController, controller_function
from multirotor_lib.layout import Layout
from multirotor_lib.protocol import BODY_WRENCH, actuator_map, controller_kernel
from multirotor_lib.protocol import ActuatorMap, RotorHook
from multirotor_lib.sim.simulation import CommandReplay, ControllerError, Plant, SimulationDiverged, simulate

MASS, INERTIA = 1.2, np.diag([1.2416, 1.2416, 2 * 1.2416])
PLANT = Plant(mass=MASS, inertia=INERTIA)
HOVER = planning.hover((0.0, 0.0, -1.0))
TS = 1e-3


def smooth_commands(n):
    t = np.arange(n) * TS
    return np.column_stack([MASS * 9.81 + 0.5 * np.sin(2 * t), 0.02 * np.sin(3 * t), 0.03 * np.cos(2.5 * t),
                            0.01 * np.sin(1.7 * t + 0.3)])


# --------------------------------------------------------------------------- a body-wrench controller

@controller_kernel(params=lambda p: p.size, memory=0, log=(), output=BODY_WRENCH)
def _wrench_replay_kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log):
    row = min(k, params.shape[0] // 6 - 1)
    for i in range(6):
        out_cmd[i] = params[6 * row + i]
    return 0


class WrenchReplay:
    """Plays a table of body wrenches [f_b, tau_b] (N, 6)."""
    kernel = _wrench_replay_kernel
    log_layout = ()
    output_layout = BODY_WRENCH
    mass, inertia = MASS, INERTIA

    def __init__(self, wrenches):
        self.params = np.ascontiguousarray(np.asarray(wrenches, dtype=float).ravel())

    def initial_memory(self):
        return np.zeros(0)


def test_thrust_and_torque_is_the_body_wrench_with_f_b_along_minus_z():
    commands = smooth_commands(1001)
    wrenches = np.column_stack([np.zeros((1001, 2)), -commands[:, 0], commands[:, 1:4]])
    kwargs = dict(t_final=1.0, w0=(0.1, -0.2, 0.05), wrench=[0.3, 0.0, 0.1, 0.0, 0.01, 0.0])
    thrust = simulate(CommandReplay(commands, mass=MASS, inertia=INERTIA), HOVER, **kwargs)
    wrench = simulate(WrenchReplay(wrenches), HOVER, **kwargs)
    # the same flight to the last bit: [u_T, tau] is the special case f_b = [0, 0, -u_T]
    np.testing.assert_array_equal(wrench.p, thrust.p)
    np.testing.assert_array_equal(wrench.R, thrust.R)
    np.testing.assert_array_equal(wrench.body_wrench, thrust.body_wrench)
    np.testing.assert_array_equal(thrust.u_applied, thrust.u_cmd)
    assert wrench.u_cmd.shape == (1001, 6) and set(wrench.command) == {"f_b", "tau_b"}
    np.testing.assert_array_equal(wrench.u_T, commands[:, 0])


def test_a_lateral_body_force_accelerates_sideways_exactly():
    # level, no torque: R stays I, p_ddot = g e3 + f_b/m; RK4 integrates the parabola exactly
    f_b = np.array([0.6, -0.3, -MASS * 9.81 - 1.2])
    result = simulate(WrenchReplay([np.concatenate([f_b, np.zeros(3)])]), HOVER, t_final=1.0)
    t = result.t
    expected = np.array([0.0, 0.0, -1.0]) + 0.5 * np.outer(t ** 2, (9.81 * dynamics.E3 + f_b / MASS))
    np.testing.assert_allclose(result.p, expected, atol=1e-12)
    np.testing.assert_allclose(result.a, np.broadcast_to(9.81 * dynamics.E3 + f_b / MASS, result.a.shape), atol=1e-12)


def test_body_wrench_acceleration_uses_the_attitude():
    R0 = rotations.rpy_to_R([0.3, -0.2, 0.7])
    f_b = np.array([1.0, 2.0, -12.0])
    result = simulate(WrenchReplay([np.concatenate([f_b, np.zeros(3)])]), HOVER, t_final=0.01, R0=R0)
    np.testing.assert_allclose(result.a[0], 9.81 * dynamics.E3 + R0 @ f_b / MASS, atol=1e-12)
    np.testing.assert_allclose(result.f_b[0], f_b)


def test_wrench_controller_python_twin_agrees():
    wrenches = np.column_stack([0.1 * np.sin(np.arange(201) * TS * 5), np.full(201, -0.2), np.full(201, -12.0),
                                np.full(201, 0.01), np.zeros(201), np.full(201, -0.02)])
    fast = simulate(WrenchReplay(wrenches), HOVER, t_final=0.2, w0=(0.1, 0.0, 0.0))
    slow = simulate(WrenchReplay(wrenches), HOVER, t_final=0.2, w0=(0.1, 0.0, 0.0), jit=False)
    np.testing.assert_allclose(slow.p, fast.p, rtol=0, atol=1e-13)
    np.testing.assert_allclose(slow.R, fast.R, rtol=0, atol=1e-13)


def test_the_rotor_hook_is_refused_for_a_wrench_controller():
    positions = 0.2 * np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    allocation = np.array([[1.0, 1.0, 1.0, 1.0], [0.0, -0.2, 0.0, 0.2], [0.2, 0.0, -0.2, 0.0],
                           [-0.02, 0.02, -0.02, 0.02]])
    with pytest.raises(ValueError, match="rotor hook .* allocates \\[u_T, tau\\]"):
        simulate(WrenchReplay([np.zeros(6)]), HOVER, t_final=0.01,
                 rotor_hook=RotorHook(positions, allocation, simulation.unit_rotor_gain))


# --------------------------------------------------------------------------- rotor-level commands

V = tilting.TEMPLATE_VEHICLE
#: A tilting quadrotor's rotor-level command: squared speeds and tilt angles.
ROTOR_COMMAND = Layout(("u_w", (4,)), ("alpha", (4,)))
_body_wrench_into = njit(cache=True)(tilting.body_wrench_into)


@actuator_map(params=17)
def tilting_actuator(command, params, out_wrench):
    """G(alpha) u_w of the consistent model; params = [cos arm (4), sin arm (4), spins (4), l, c_f, c_m, template, 0]."""
    for i in range(4):
        if command[i] < 0.0:
            return 1              # a negative squared speed: outside the map's domain
    _body_wrench_into(out_wrench, command[0:4], command[4:8], params[0:4], params[4:8], params[8:12], params[12],
                      params[13], params[14], params[15] > 0.5)
    return 0


def tilting_map():
    params = np.concatenate([np.cos(V.arm_angles), np.sin(V.arm_angles), V.spin_array,
                             [V.arm_length, V.c_f, V.c_m, 0.0, 0.0]])
    return ActuatorMap(tilting_actuator, params, ROTOR_COMMAND)


@controller_kernel(params=lambda p: p.size, memory=0, log=(), output=ROTOR_COMMAND)
def _rotor_replay_kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log):
    row = min(k, params.shape[0] // 8 - 1)
    for i in range(8):
        out_cmd[i] = params[8 * row + i]
    return 0


class RotorReplay:
    kernel = _rotor_replay_kernel
    log_layout = ()
    output_layout = ROTOR_COMMAND
    mass, inertia = V.mass, V.I_b

    def __init__(self, commands, actuator):
        self.params = np.ascontiguousarray(np.asarray(commands, dtype=float).ravel())
        self.actuator = actuator

    def initial_memory(self):
        return np.zeros(0)


def test_rotor_level_commands_fly_through_the_configuration_dependent_map():
    n = 301
    t = np.arange(n) * TS
    u_w = V.hover_squared_speed * (1.0 + 0.05 * np.sin(np.outer(t, [3.0, 4.0, 5.0, 6.0])))
    alpha = 0.2 * np.sin(np.outer(t, [2.0, -1.0, 1.5, 0.5]))
    result = simulate(RotorReplay(np.hstack([u_w, alpha]), tilting_map()), HOVER, t_final=0.3)
    # the plant's input is G(alpha) u_w, the library's map evaluated independently
    np.testing.assert_allclose(result.body_wrench, tilting.body_wrench(u_w, alpha, V), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(result.command["alpha"], alpha)
    # and the same flight as the body wrench replayed directly
    direct = simulate(WrenchReplay(result.body_wrench), HOVER, t_final=0.3, plant=Plant(mass=V.mass, inertia=V.I_b))
    np.testing.assert_array_equal(direct.p, result.p)
    slow = simulate(RotorReplay(np.hstack([u_w, alpha]), tilting_map()), HOVER, t_final=0.05, jit=False)
    np.testing.assert_allclose(slow.body_wrench, result.body_wrench[:51], rtol=0, atol=1e-9)


def test_an_actuator_map_that_refuses_stops_the_flight():
    commands = np.tile(np.concatenate([[V.hover_squared_speed] * 4, np.zeros(4)]), (100, 1))
    commands[50, 2] = -1.0
    with pytest.raises(SimulationDiverged, match="actuator map") as caught:
        simulate(RotorReplay(commands, tilting_map()), HOVER, t_final=0.1)
    assert caught.value.result.t.size == 50


def test_rotor_level_output_needs_a_matching_actuator():
    commands = np.zeros((1, 8))
    with pytest.raises(TypeError, match="needs controller.actuator"):
        simulate(RotorReplay(commands, None), HOVER, t_final=0.01)
    other = ActuatorMap(tilting_actuator, tilting_map().params, Layout(("u_w", (4,)), ("tilt", (4,))))
    with pytest.raises(ValueError, match="maps commands"):
        simulate(RotorReplay(commands, other), HOVER, t_final=0.01)
    with pytest.raises(ValueError, match="declares 17"):
        ActuatorMap(tilting_actuator, np.zeros(3), ROTOR_COMMAND)


# --------------------------------------------------------------------------- controllers as Python functions

def test_a_python_function_flies_the_same_flight_as_the_compiled_replay():
    commands = smooth_commands(501)

    def replay(t, state, reference):
        return commands[int(round(t / TS))]

    kwargs = dict(t_final=0.5, plant=PLANT, w0=(0.05, 0.0, -0.1))
    compiled = simulate(CommandReplay(commands, mass=MASS, inertia=INERTIA), HOVER, **kwargs)
    python = simulate(replay, HOVER, **kwargs)
    np.testing.assert_array_equal(python.p, compiled.p)
    np.testing.assert_array_equal(python.u_cmd, compiled.u_cmd)
    assert python.controller_name == "replay"


def _pd_height(t, state, reference):
    """A height PD with an attitude PD (numba-compatible: tuples and scalar arithmetic)."""
    e_z = state.p[2] - reference.p_d[2]
    u_T = MASS * 9.81 + 6.0 * e_z + 4.0 * (state.v[2] - reference.v_d[2])
    return (u_T, -0.5 * state.R[2, 1] - 0.2 * state.w[0], 0.5 * state.R[2, 0] - 0.2 * state.w[1], -0.1 * state.w[2])


def test_interpreted_and_compiled_function_controllers_agree():
    kwargs = dict(t_final=2.0, plant=PLANT, p0=(0.0, 0.0, -0.8), w0=(0.1, 0.05, 0.0))
    interpreted = simulate(_pd_height, HOVER, **kwargs)
    compiled = simulate(_pd_height, HOVER, compile=True, **kwargs)
    np.testing.assert_allclose(compiled.p, interpreted.p, rtol=0, atol=1e-12)
    np.testing.assert_allclose(compiled.u_cmd, interpreted.u_cmd, rtol=0, atol=1e-10)
    assert abs(interpreted.e_p[-1, 2]) < 0.05 * 0.2      # the PD settles on the hover point
    assert len(simulation._closed_loop.signatures) == 1   # still one compiled loop


def test_the_five_argument_form_gets_params_and_a_fresh_memory():
    def counting(t, state, reference, params, memory):
        memory[0] += 1.0
        return [params[0], 0.0, 0.0, 0.0]

    memory = np.zeros(1)
    for compile in (False, True):
        result = simulate(counting, HOVER, t_final=0.1, plant=PLANT, params=np.array([MASS * 9.81]),
                          memory=memory, compile=compile)
        np.testing.assert_allclose(result.u_T, MASS * 9.81)
        np.testing.assert_allclose(result.p[:, 2], -1.0, atol=1e-12)    # hover thrust: it stays
    assert memory[0] == 0.0, "each flight works on its own copy of the memory"
    controller = FunctionController(counting, params=[1.0], memory={"calls": 0}, mass=MASS, inertia=INERTIA)
    with pytest.raises(TypeError, match="1-D float array"):
        simulate(controller, HOVER, t_final=0.1, compile=True)


def test_a_body_wrench_function_with_the_decorator():
    @controller_function(output=BODY_WRENCH, mass=MASS, inertia=INERTIA)
    def push(t, state, reference):
        return np.array([0.6, 0.0, -MASS * 9.81, 0.0, 0.0, 0.0])

    assert push(0.0, None, None)[0] == 0.6            # still callable as the function
    result = simulate(push, HOVER, t_final=1.0)
    np.testing.assert_allclose(result.p[-1, 0], 0.5 * 0.6 / MASS, atol=1e-12)


def test_an_exception_names_the_function_the_sample_and_the_time():
    def fragile(t, state, reference):
        if t >= 0.25:
            raise ZeroDivisionError("my bug")
        return [MASS * 9.81, 0.0, 0.0, 0.0]

    with pytest.raises(ControllerError, match=r"controller function fragile raised ZeroDivisionError at sample "
                                              r"k = 250 \(t = 0.2500 s\): my bug") as caught:
        simulate(fragile, HOVER, t_final=1.0, plant=PLANT)
    assert isinstance(caught.value.__cause__, ZeroDivisionError)
    assert caught.value.k == 250 and caught.value.result.t.size == 250


def test_an_exception_in_a_compiled_function_is_named_too():
    def fragile(t, state, reference):
        if t >= 0.25:
            raise ValueError("my compiled bug")
        return (MASS * 9.81, 0.0, 0.0, 0.0)

    with pytest.raises(ControllerError, match=r"fragile raised ValueError at sample k = 250 \(t = 0.2500 s\)"):
        simulate(fragile, HOVER, t_final=1.0, plant=PLANT, compile=True)


def test_an_index_past_the_end_in_a_compiled_function_is_an_error_not_a_crash():
    def overreach(t, state, reference):
        return (state.p[7], 0.0, 0.0, 0.0)

    with pytest.raises(ControllerError, match="overreach raised IndexError at sample k = 0"):
        simulate(overreach, HOVER, t_final=0.1, plant=PLANT, compile=True)


@pytest.mark.parametrize("command, match", [
    ([1.0, 2.0, 3.0], r"returned a command of shape \(3,\) at sample k = 0 \(t = 0.0000 s\); expected 4 finite "
                      r"numbers \[u_T, tau \(3,\)\]"),
    ("thrust", "returned str 'thrust' at sample k = 0"),
    ({"u_T": 1.0}, "returned dict"),
    ([np.nan, 0.0, 0.0, 0.0], r"returned a non-finite command \[nan, 0.0, 0.0, 0.0\] at sample k = 0"),
])
def test_a_bad_command_is_a_clear_error(command, match):
    def bad(t, state, reference):
        return command

    with pytest.raises(ControllerError, match=match):
        simulate(bad, HOVER, t_final=0.1, plant=PLANT)


def test_bad_commands_of_a_compiled_function():
    def short(t, state, reference):
        return (1.0, 2.0, 3.0)

    def nan_later(t, state, reference):
        return (MASS * 9.81 if t < 0.05 else np.nan, 0.0, 0.0, 0.0)

    with pytest.raises(ControllerError, match="short returned a command of the wrong length at sample k = 0"):
        simulate(short, HOVER, t_final=0.1, plant=PLANT, compile=True)
    with pytest.raises(ControllerError, match=r"nan_later returned a non-finite command \[nan, 0.0, 0.0, 0.0\] at "
                                              r"sample k = 50 \(t = 0.0500 s\)"):
        simulate(nan_later, HOVER, t_final=0.1, plant=PLANT, compile=True)


def test_function_controller_argument_errors():
    with pytest.raises(TypeError, match=r"must take \(t, state, reference\) or \(t, state, reference, params, memory\)"):
        simulate(lambda t, state: [0, 0, 0, 0], HOVER, t_final=0.1, plant=PLANT)
    with pytest.raises(TypeError, match="params and memory are for the form"):
        simulate(_pd_height, HOVER, t_final=0.1, plant=PLANT, params=np.ones(2))
    with pytest.raises(TypeError, match="are for a controller function"):
        simulate(GeometricController.course_template(), HOVER, t_final=0.1, compile=True)

    def untyped(t, state, reference):
        return 12.0               # a number, not a command: len() of a float does not type

    with pytest.raises(TypeError, match="untyped does not compile with numba"):
        simulate(untyped, HOVER, t_final=0.1, plant=PLANT, compile=True)

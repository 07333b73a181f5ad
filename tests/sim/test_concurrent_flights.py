"""Issue 26, defect 2: flights of Python-function controllers are thread-safe.

The compiled loop used to call back a module-global ``_FLIGHTS[-1]``: four flights in a thread pool,
each a constant command u, returned ``|u_cmd - u|`` maxima of [3.0, 1.0, 1.0, 0.0], each flight partly
flown by another thread's controller. Each flight now has its own key in its kernel's parameters.
"""
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from multirotor_lib.sim import function_controller, simulation
from multirotor_lib.physics import planning

COMMANDS = [np.array([11.0 + i, 0.01 * i, -0.01 * i, 0.001 * i]) for i in range(4)]
FREE = {"max_position": 1e9, "max_speed": 1e9, "max_rate": 1e9}
PLANT = simulation.Plant(mass=1.2, inertia=(1.0, 1.0, 2.0))


def _constant(u):
    command = list(u)

    def constant(t, state, reference):
        return command
    return constant


def _fly(u, t_final=2.0):
    result = simulation.simulate(_constant(u), planning.hover((0.0, 0.0, -1.0)), t_final=t_final, plant=PLANT, **FREE)
    return float(np.abs(result.u_cmd - u).max())


def test_four_constant_command_flights_in_threads_each_get_their_own_command():
    assert [_fly(u) for u in COMMANDS] == [0.0] * 4          # one at a time
    for _ in range(3):
        with ThreadPoolExecutor(max_workers=4) as pool:
            assert list(pool.map(_fly, COMMANDS)) == [0.0] * 4
    assert function_controller._FLIGHTS == {}, "every flight is gone once it has landed"


def test_a_flight_nested_in_a_controller_does_not_take_over_the_outer_flight():
    inner = []

    def outer(t, state, reference):
        if not inner:
            inner.append(_fly(COMMANDS[3], t_final=0.05))
        return list(COMMANDS[0])

    result = simulation.simulate(outer, planning.hover((0.0, 0.0, -1.0)), t_final=0.2, plant=PLANT, **FREE)
    assert inner == [0.0] and np.abs(result.u_cmd - COMMANDS[0]).max() == 0.0


def test_a_failing_flight_in_one_thread_leaves_the_others_flying():
    def failing(t, state, reference):
        if t > 0.5:
            raise RuntimeError("student bug")
        return list(COMMANDS[1])

    def fly_failing(_):
        with pytest.raises(simulation.ControllerError, match="student bug"):
            simulation.simulate(failing, planning.hover((0.0, 0.0, -1.0)), t_final=2.0, plant=PLANT, **FREE)
        return 0.0

    with ThreadPoolExecutor(max_workers=3) as pool:
        futures = [pool.submit(_fly, COMMANDS[0]), pool.submit(fly_failing, None), pool.submit(_fly, COMMANDS[2])]
        assert [f.result() for f in futures] == [0.0] * 3

"""The tilting quadrotor's cheaper sample (issue 15): the Voliro law inlined into its kernel, and the
plant's ``G(alpha) u_w`` fed tuples instead of array slices. The same numbers as the previous form, bit
for bit, for both plants, a mismatched allocation and flights stopped by each limit."""
import numpy as np
import pytest
from numba import njit

from multirotor_lib.physics import attitude_planning
from multirotor_lib.sim import simulation
from multirotor_lib.physics import tilting as tl
from multirotor_lib.controllers import voliro_kernel as vk
from multirotor_lib.protocol import ACTUATOR_SIGNATURE, KERNEL_SIGNATURE
from multirotor_lib.protocol import ActuatorMap
from multirotor_lib.sim.simulation import simulate

RNG = np.random.default_rng(15)
_ACT = vk.ACTUATOR_LAYOUT.offsets

# The previous forms, compiled here without a cache (a cached copy would keep old machine code when
# voliro_kernel.py changes: numba checks only this file): the law called as a function of its own
# (not inlined), and the plant's map handed five array slices.
_called_law = njit(vk.voliro_law.py_func)
_array_body_wrench = njit(tl.body_wrench_into)


def _called_law_kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log):
    return _called_law(p, v, R, w, ref_row, params, memory, out_cmd, out_log)


def _sliced_actuator(command, params, out_wrench):
    n = 4
    for i in range(n):
        if command[i] < 0.0:
            return 1
    _array_body_wrench(out_wrench, command[0:n], command[n:2 * n], params[_ACT.cos_arm:_ACT.cos_arm + n],
                       params[_ACT.sin_arm:_ACT.sin_arm + n], params[_ACT.spins:_ACT.spins + n], params[_ACT.l],
                       params[_ACT.c_f], params[_ACT.c_m], params[_ACT.template] > 0.5)
    return 0


_COMPILED = {}


def previous_form(**options):
    """A VoliroController flown with the previous kernel and actuator (compiled on first use)."""
    if not _COMPILED:
        kernel = njit(KERNEL_SIGNATURE)(_called_law_kernel)
        kernel.layouts = vk.voliro_kernel.layouts
        _COMPILED.update(kernel=kernel, actuator=njit(ACTUATOR_SIGNATURE)(_sliced_actuator))
    controller = vk.VoliroController(**options)
    controller.kernel = _COMPILED["kernel"]
    controller.actuator = ActuatorMap(_COMPILED["actuator"], controller.actuator.params, vk.COMMAND_LAYOUT)
    return controller


def assert_same_flight(a, b, exact=True):
    """Every array of two simulation results (states, commands, body wrench, every log column) equal."""
    assert (a.status, a.reason, a.t.size) == (b.status, b.reason, b.t.size)
    pairs = [(name, getattr(a, name), getattr(b, name)) for name in ("p", "v", "R", "w", "u_cmd", "body_wrench")]
    pairs += [(f"log {name}", a.log[name], b.log[name]) for name in a.log]
    for name, x, y in pairs:
        if exact:
            assert np.array_equal(x, y), f"{name} differs by up to {np.abs(x - y).max():.3g}"
        else:
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(x).max()), err_msg=name)


#: The template's move in 2 s: tilts up to 73 deg and speeds from 241 to 599 rad/s within 1.5 s.
FAST_PLAN = attitude_planning.tilted_hover_trajectory(duration=2.0)
#: The options of each flight, and when (s) a limit stops it on FAST_PLAN (None: it completes).
CASES = {
    "consistent plant": ({}, None),
    "template plant": ({"plant": "template", "model": "template"}, None),
    "template plant, consistent allocation": ({"plant": "template", "model": "consistent"}, None),
    "tilt limit": ({"alpha_max": 0.5}, 0.558),
    "tilt limit, template plant": ({"alpha_max": 0.5, "plant": "template", "model": "template"}, 0.561),
    "speed above w_max": ({"w_max": 500.0}, 0.234),
    "speed below w_min": ({"w_min": 420.0}, 0.950),
}


@pytest.mark.parametrize("case", list(CASES))
def test_the_flight_is_the_previous_forms_bit_for_bit(case):
    options, stop = CASES[case]
    now = simulate(vk.VoliroController(**options), FAST_PLAN, t_final=1.5)
    before = simulate(previous_form(**options), FAST_PLAN, t_final=1.5)
    assert_same_flight(now, before)
    if stop is None:
        assert now.completed
    else:                            # the limit was hit, at the sample whose allocation broke it
        assert not now.completed and now.t.size * 1e-3 == pytest.approx(stop, abs=1e-9)


@pytest.mark.parametrize("plant", tl.MODELS)
def test_the_30_s_template_flight_is_the_previous_forms_bit_for_bit(plant):
    plan = attitude_planning.tilted_hover_trajectory()
    now = simulate(vk.VoliroController(model=plant, plant=plant), plan, t_final=30.0)
    assert_same_flight(now, simulate(previous_form(model=plant, plant=plant), plan, t_final=30.0))
    assert now.completed and np.abs(now.log["e_p"][-1]).max() < 1e-6


@pytest.mark.parametrize("case", ["consistent plant", "template plant", "tilt limit", "speed above w_max"])
def test_the_compiled_flight_is_its_python_twin(case):
    # the loop, the inlined law and the actuator interpreted (simulate(jit=False)): the same equations;
    # numpy's and the C library's sin, cos and atan2 may differ in the last bit, hence the tolerance
    options, _ = CASES[case]
    t_final = 0.3 if case != "tilt limit" else 0.6
    compiled = simulate(vk.VoliroController(**options), FAST_PLAN, t_final=t_final)
    python = simulate(vk.VoliroController(**options), FAST_PLAN, t_final=t_final, jit=False)
    assert_same_flight(compiled, python, exact=False)


@pytest.mark.parametrize("model", tl.MODELS)
def test_body_wrench_into_gives_the_same_bits_from_tuples_and_arrays(model):
    V = tl.TEMPLATE_VEHICLE
    arms = (np.cos(V.arm_angles), np.sin(V.arm_angles), V.spin_array.astype(float))
    from_arrays, from_tuples, compiled = np.empty(6), np.empty(6), np.empty(6)
    tuple_form = njit(tl.body_wrench_into)
    for _ in range(20):
        u_w, alpha = RNG.uniform(0.0, 4e5, 4), RNG.uniform(-np.pi, np.pi, 4)
        tl.body_wrench_into(from_arrays, u_w, alpha, *arms, V.arm_length, V.c_f, V.c_m, model == "template")
        tl.body_wrench_into(from_tuples, tuple(u_w), tuple(alpha), *map(tuple, arms), V.arm_length, V.c_f, V.c_m,
                            model == "template")
        tuple_form(compiled, tuple(u_w), tuple(alpha), *map(tuple, arms), V.arm_length, V.c_f, V.c_m,
                   model == "template")
        assert np.array_equal(from_arrays, from_tuples)
        np.testing.assert_allclose(compiled, from_arrays, rtol=1e-13, atol=1e-13 * np.abs(from_arrays).max())
        # and the actuator (tuples, compiled) is the sliced form it replaced, bit for bit
        command, out, sliced = np.concatenate([u_w, alpha]), np.empty(6), np.empty(6)
        params = vk.actuator_params(V, model=model)
        assert vk.tilting_actuator(command, params, out) == 0
        assert previous_form().actuator.function(command, params, sliced) == 0
        assert np.array_equal(out, sliced)
        np.testing.assert_allclose(out, tl.body_wrench(u_w, alpha, V, model=model), rtol=1e-12,
                                   atol=1e-12 * np.abs(out).max())

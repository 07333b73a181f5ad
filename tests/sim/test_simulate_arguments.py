"""Guards of the simulator (issue 12, items 4, 5 and 8): what must never kill the interpreter, fill the
memory or report a diverged estimator as something else.

The compiled loop checks no bounds: a controller whose sizes disagree with its kernel used to abort
the process (``free(): invalid pointer``, rc 134, or a segfault, rc 139).  Each such case runs here in
a subprocess (all of them in one interpreter, one after the other), which must end with a Python
exception, never a signal.
"""
import subprocess
import sys
import textwrap
import time
import tracemalloc

import numpy as np
import pytest

from multirotor_lib.physics import estimator_filters, planning
from multirotor_lib.controllers import passivity
from multirotor_lib.controllers.geometric import LOG_LAYOUT as GEOMETRIC_LOG, GeometricController
from multirotor_lib.controllers.hierarchical import STATUS_MU_Z_LIMIT
from multirotor_lib.controllers.passivity import PassivityController
from multirotor_lib.sim.kernel_checks import check_controller
from multirotor_lib.sim.simulation import MEMORY_BUDGET, Plant, flight_bytes, simulate

INERTIA = (1.2416, 1.2416, 2 * 1.2416)
EXERCISE_4 = dict(plant=Plant(mass=1.25), wrench=(0.5, 0.5, 0.0, 0.0, 0.0, 0.2))   # COURSE.md: true mass, disturbance


# --------------------------------------------------------------------------- bad controllers, in a subprocess

PRELUDE = """
import numpy as np
from numba import njit
from multirotor_lib.physics import aero, planning; from multirotor_lib.sim import simulation
from multirotor_lib.protocol import RotorHook, controller_kernel, rotor_gain_function
from multirotor_lib.sim.simulation import simulate
from multirotor_lib.controllers.geometric import GeometricController, LOG_LAYOUT
from multirotor_lib.controllers.passivity import PassivityController
from multirotor_lib.physics import estimator_filters

PLAN = planning.course_trajectory()
INERTIA = (1.2416, 1.2416, 2 * 1.2416)
ARM = 0.25 / np.sqrt(2)
QUAD = ARM * np.array([[1.0, 1.0, 0.0], [-1.0, 1.0, 0.0], [-1.0, -1.0, 0.0], [1.0, -1.0, 0.0]])


def allocation():
    A = np.vstack([np.ones(4), np.cross(QUAD, [0.0, 0.0, -1.0]).T[:2], -0.02 * np.array([1.0, -1.0, 1.0, -1.0])])
    return A


def hooked(**gain):
    return simulate(GeometricController.course_template(), PLAN, t_final=1.0,
                    rotor_hook=RotorHook(QUAD, allocation(), **gain))


class Undeclared:
    # a user's controller whose kernel declares no sizes: the constant subscripts of its source count
    log_layout = (("a", ()), ("b", ()))
    mass, inertia = 1.2, INERTIA

    def __init__(self):
        self.params = np.array([11.772])

    def initial_memory(self):
        return np.zeros(1)


@controller_kernel
def _undeclared_kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log):
    out_cmd[0] = params[0]
    out_cmd[1:4] = 0.0
    memory[0] += 1.0
    out_log[0:2] = memory[0]
    out_log[2] = t          # one more slot than the layout above gives it
    return 0


Undeclared.kernel = _undeclared_kernel
"""

BAD_CASES = {
    # a controller's log_layout shorter than what its kernel writes: was free(): invalid pointer (rc 134)
    "short log_layout": ("""
class ShortLog(GeometricController):
    log_layout = LOG_LAYOUT[:2]
simulate(ShortLog.course_template(), PLAN, t_final=5.0)
""", "ValueError", "controller.log_layout has 6 values per log row, but its kernel geometric_kernel declares 29"),
    # initial_memory() shorter than the kernel's memory: heap corruption (rc 134)
    "short memory": ("""
class ShortMemory(GeometricController):
    def initial_memory(self):
        return np.zeros(2)
simulate(ShortMemory.course_template(), PLAN, t_final=5.0)
""", "ValueError", r"controller.initial_memory\(\) has 2 values, but its kernel geometric_kernel declares 16"),
    "short params": ("""
c = GeometricController.course_template()
c.params = c.params[:10]
simulate(c, PLAN, t_final=1.0)
""", "ValueError", "controller.params has 10 values, but its kernel geometric_kernel declares 49"),
    # the estimator's gamma (r, 6) lives in memory: memory sized for another order
    "memory of another estimator order": ("""
c = PassivityController.tuned(mass=1.5, inertia=INERTIA, estimator=estimator_filters.butterworth(3, 5.0))
c.initial_memory = PassivityController.tuned(mass=1.5, inertia=INERTIA).initial_memory
simulate(c, PLAN, t_final=1.0)
""", "ValueError", r"initial_memory\(\) has 21 values, but its kernel passivity_kernel declares 39"),
    "undeclared kernel writes past its log row": ("""
simulate(Undeclared(), PLAN, t_final=1.0)
""", "ValueError", r"log_layout has 2 values per log row, but its kernel _undeclared_kernel indexes out_log\[2\]"),
    # rotor_gain_params too short were read out of bounds and the run said "completed"
    "short rotor_gain_params": ("""
hooked(rotor_gain=aero.ground_rotor_gain, rotor_gain_params=[0.1])
""", "ValueError", r"rotor_gain_params has 1 values, but rotor_gain ground_rotor_gain reads params\[3\]"),
    "rotor gain declared with its count": ("""
@rotor_gain_function(params=2)
def two(rotor_world_positions, params):
    return params[0] + params[1] * np.ones(rotor_world_positions.shape[0])
hooked(rotor_gain=two, rotor_gain_params=[1.0, 0.0, 5.0])
""", "ValueError", "rotor_gain_params has 3 values, but rotor_gain two declares 2"),
    "rotor gain of the wrong length": ("""
@njit
def one_gain(rotor_world_positions, params):
    return np.ones(1)
hooked(rotor_gain=one_gain)
""", "ValueError", r"rotor_gain one_gain must return one gain per rotor, shape \(4,\), got \(1,\)"),
    # plain Python functions gave numba's "No matching definition" wall
    "plain Python kernel": ("""
def kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log):
    return 0
c = GeometricController.course_template()
c.kernel = kernel
simulate(c, PLAN, t_final=1.0)
""", "TypeError", "controller.kernel must be a numba function: decorate it with @protocol.controller_kernel"),
    "plain Python rotor gain": ("""
def gain(rotor_world_positions, params):
    return np.ones(rotor_world_positions.shape[0])
hooked(rotor_gain=gain)
""", "TypeError", "rotor_gain must be a numba function: decorate it with @protocol.rotor_gain_function"),
    "kernel compiled for other types": ("""
def scalar_kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log):
    return 0
c = GeometricController.course_template()
c.kernel = njit("int64(" + ", ".join(["float64"] * 13) + ")")(scalar_kernel)
simulate(c, PLAN, t_final=1.0)
""", "TypeError", "controller.kernel .* was compiled for other argument types"),
    "kernel that does not compile with the signature": ("""
@njit
def two_arguments(k, t):
    return 0
c = GeometricController.course_template()
c.kernel = two_arguments
simulate(c, PLAN, t_final=1.0)
""", "TypeError", r"controller.kernel \(two_arguments\) must take the 13 arguments of the calling convention"),
    "kernel that does not compile": ("""
@njit
def untyped(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log):
    return params.no_such_attribute
c = GeometricController.course_template()
c.kernel = untyped
simulate(c, PLAN, t_final=1.0)
""", "TypeError", r"controller.kernel \(untyped\) does not compile for the simulator's loop .*"
                      "Unknown attribute 'no_such_attribute'"),
}


RUNNER = """
import json, runpy, sys, traceback
for name, path in json.loads(sys.argv[1]):
    print(json.dumps({"start": name}), flush=True)
    try:
        runpy.run_path(path, run_name="__main__")
    except BaseException as error:   # what the interpreter would print last for an uncaught exception
        last = traceback.format_exception_only(type(error), error)[-1].strip()
    else:
        last = None
    print(json.dumps({"case": name, "last": last}), flush=True)
"""


@pytest.fixture(scope="module")
def bad_case_outcomes(tmp_path_factory):
    """Every bad case run in a subprocess, all in one interpreter (one start-up and library import
    instead of one per case): ``case -> (last line of the exception, or None; exit status)``.

    Each case is its own file (so that inspect.getsource sees its kernels), run by runpy one after the
    other. A case that kills the interpreter by a signal ends that subprocess: it is recorded with the
    exit status, and the cases after it run in a fresh one.
    """
    import json
    folder = tmp_path_factory.mktemp("bad_cases")
    files = []
    for index, (case, (code, _, _)) in enumerate(BAD_CASES.items()):
        path = folder / f"bad_case_{index}.py"
        path.write_text(PRELUDE + textwrap.dedent(code))
        files.append((case, str(path)))
    (folder / "runner.py").write_text(RUNNER)
    outcomes, remaining = {}, files
    while remaining:
        run = subprocess.run([sys.executable, str(folder / "runner.py"), json.dumps(remaining)],
                             capture_output=True, text=True, timeout=1200, cwd=folder)
        started = None
        for line in run.stdout.splitlines():
            if not line.startswith("{"):
                continue
            record = json.loads(line)
            if "start" in record:
                started = record["start"]
            else:
                outcomes[record["case"]] = (record["last"], 0)
                started = None
        if started is not None:     # the interpreter died inside this case
            outcomes[started] = (run.stderr.strip().splitlines()[-1] if run.stderr.strip() else None,
                                 run.returncode or -1)
        elif run.returncode != 0:
            pytest.fail(f"the bad-case runner ended with status {run.returncode} outside any case:\n"
                        f"{run.stderr[-2000:]}")
        remaining = [(case, path) for case, path in remaining if case not in outcomes]
    return outcomes


@pytest.mark.parametrize("case", list(BAD_CASES))
def test_bad_controller_raises_a_python_exception_not_a_signal(case, bad_case_outcomes):
    _, exception, message = BAD_CASES[case]
    last, status = bad_case_outcomes[case]
    assert status == 0, f"{case}: the interpreter ended with status {status} (a signal is negative, 134 an abort): {last}"
    assert last is not None, f"{case}: no exception was raised"
    assert last.startswith(exception + ":"), last
    assert __import__("re").search(message, last), last


def test_good_controllers_pass_the_check_and_sizes_match_the_declarations():
    for controller in (GeometricController.course_template(),
                       PassivityController.tuned(mass=1.5, inertia=INERTIA),
                       PassivityController.tuned(mass=1.5, inertia=INERTIA, estimator=estimator_filters.butterworth(7, 1.0))):
        checked = check_controller(controller)
        assert checked.params.size == controller.params.size and checked.log_width > 0
    controller = PassivityController.tuned(mass=1.5, inertia=INERTIA, estimator=estimator_filters.butterworth(7, 1.0))
    assert controller.params.size == passivity._HEAD + 7 and controller.initial_memory().size == passivity._GAMMA + 42


def test_simulate_interprets_a_plain_python_kernel_when_asked():
    # jit=False runs any callable that follows the calling convention (no numba involved)
    def hover_kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log):
        out_cmd[0] = params[0]
        out_cmd[1:4] = 0.0
        out_log[0] = t
        return 0

    class PlainHover:
        kernel, log_layout, mass, inertia = hover_kernel, (("t_seen", ()),), 1.2, INERTIA
        params = np.array([1.2 * 9.81])

        def initial_memory(self):
            return np.zeros(0)

    result = simulate(PlainHover(), planning.hover(), t_final=0.01, jit=False)
    np.testing.assert_array_equal(result.t_seen, result.t)
    with pytest.raises(TypeError, match="decorate it with @protocol.controller_kernel"):
        simulate(PlainHover(), planning.hover(), t_final=0.01)


# --------------------------------------------------------------------------- in-loop estimator (item 4)

class UncheckedPassivity(PassivityController):
    """The passivity controller without its up-front check: the loop's own guard must name the estimator."""

    def check_sample_time(self, Ts):
        return None


def test_unstable_in_loop_estimator_is_refused_before_the_flight_naming_it():
    # issue 12 reproducer: butterworth(2, 1500) stopped with "mu_z >= g" while w_hat had reached 15.5;
    # the Euler poles 1 + p Ts leave the unit circle above 2 sin(pi/4)/Ts = 1414 rad/s
    ctrl = PassivityController.tuned(mass=1.5, inertia=INERTIA, estimator=estimator_filters.butterworth(2, 1500.0))
    with pytest.raises(ValueError, match=r"in-loop estimator \(Butterworth r=2, ωc=1500 rad/s\) is unstable at "
                                         r"Ts = 0.001 s.* modulus 1.062.*largest stable cut-off wc at this Ts is "
                                         r"1414 rad/s.*Ts below 0.0009428 s"):
        simulate(ctrl, planning.course_trajectory(), t_final=30.0, **EXERCISE_4)
    # issue 12's table of limits (COURSE.md exercise 4): r -> largest stable wc at Ts = 1 ms
    for r, limit in ((1, 2000.0), (3, 1000.0), (4, 765.4), (10, 312.9), (100, 31.41)):
        with pytest.raises(ValueError, match=f"at this Ts is {limit:.4g} rad/s"):
            PassivityController.tuned(mass=1.5, inertia=INERTIA, estimator=estimator_filters.butterworth(
                r, limit * 1.001)).check_sample_time(1e-3)
        PassivityController.tuned(mass=1.5, inertia=INERTIA, estimator=estimator_filters.butterworth(
            r, limit * 0.999)).check_sample_time(1e-3)
    # binomial (s + c0)^r: z = 1 - c0 Ts, unstable from c0 = 2/Ts on
    with pytest.raises(ValueError, match="binomial.*largest stable c0 at this Ts is 2000 rad/s"):
        PassivityController.tuned(mass=1.5, inertia=INERTIA, estimator=estimator_filters.binomial(2, 2000.0)).check_sample_time(1e-3)
    PassivityController.tuned(mass=1.5, inertia=INERTIA, estimator=estimator_filters.binomial(2, 1999.0)).check_sample_time(1e-3)
    PassivityController.tuned(mass=1.5, inertia=INERTIA).check_sample_time(1.0)   # no estimator: nothing to check
    # a pole so slow that 1 + p Ts rounds to 1 is not unstable: the test is on Ts, exactly
    PassivityController.tuned(mass=1.5, inertia=INERTIA, estimator=estimator_filters.butterworth(2, 1e-14)).check_sample_time(1e-3)


def test_loop_names_the_estimator_when_its_estimate_drives_the_position_loop_past_its_limit():
    # the same reproducer with the up-front check switched off: the loop itself reports the estimator
    ctrl = UncheckedPassivity.tuned(mass=1.5, inertia=INERTIA, estimator=estimator_filters.butterworth(2, 1500.0))
    result = simulate(ctrl, planning.course_trajectory(), t_final=30.0, **EXERCISE_4)
    assert result.status == passivity.STATUS_ESTIMATE_PAST_LIMIT != STATUS_MU_Z_LIMIT
    assert "in-loop estimator (Butterworth r=2, ωc=1500 rad/s)" in result.reason
    assert "0.0100 s" in result.reason and np.abs(result.w_hat).max() > 15.0


def test_fast_descent_without_estimate_is_still_the_position_loop():
    # a real planner-limit stop with the estimator in the loop is not blamed on the estimator
    plan = planning.RestToRest((0.0, 0.0, -10.0), (0.0, 0.0, -2.0), 2.2)
    ctrl = PassivityController.tuned(mass=1.2, inertia=INERTIA, estimator=estimator_filters.butterworth(2, 5.0))
    result = simulate(ctrl, plan, t_final=3.0)
    assert result.status == STATUS_MU_Z_LIMIT and "mu_z >= g" in result.reason


@pytest.mark.parametrize("value", [1e9, np.nan])
def test_kernel_reports_an_exploding_or_non_finite_estimate(value):
    ctrl = PassivityController.tuned(mass=1.5, inertia=INERTIA, estimator=estimator_filters.butterworth(2, 5.0))
    params, memory = ctrl.params, ctrl.initial_memory()
    memory[passivity.MEMORY_HEAD_LAYOUT.offsets.estimator_started] = 1.0   # running, with a blown-up state
    memory[passivity._GAMMA:] = value
    kernel = getattr(ctrl.kernel, "__func__", ctrl.kernel)
    ref = np.zeros(18)
    ref[2] = -1.0
    log = np.zeros(sum(int(np.prod(s)) for _, s in ctrl.log_layout))
    status = kernel(1, 1e-3, 1e-3, ref[0:3].copy(), np.zeros(3), np.eye(3), np.zeros(3), ref, np.zeros(4),
                    params, memory, np.zeros(4), log)
    assert status == passivity.STATUS_ESTIMATOR_DIVERGED
    assert "Butterworth r=2" in ctrl.status_messages[status] and "diverged" in ctrl.status_messages[status]


# --------------------------------------------------------------------------- runaway flights (item 8)

class NeverSampled:
    """A plan that fails the test if the simulator samples it (i.e. starts allocating)."""

    def sample(self, t):
        raise AssertionError("simulate sampled the plan of a flight it should have refused")


def test_runaway_flight_is_refused_before_anything_is_allocated():
    # issue 12 reproducer: t_final = 1e6 s at 1 kHz, ~1 TB; its first failure was a 7.45 GiB np.arange
    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"too long for memory_budget = 2 GB: t_final = 1e\+06 s at Ts = 0.001 s "
                                         r"is 1e\+09 samples, whose arrays would take about 824 GB"):
        simulate(GeometricController.course_template(), NeverSampled(), t_final=1e6)
    assert time.perf_counter() - start < 5.0
    with pytest.raises(ValueError, match="memory_budget"):
        simulate(GeometricController.course_template(), NeverSampled(), t_final=1e300, Ts=1e-300)
    # the budget is a keyword: 10 s fits 2 GB but not 1 MB
    with pytest.raises(ValueError, match="memory_budget = 1 MB"):
        simulate(GeometricController.course_template(), NeverSampled(), t_final=10.0, memory_budget=1e6)
    assert simulate(GeometricController.course_template(), planning.hover(), t_final=0.1, memory_budget=1e6).completed
    with pytest.raises(ValueError, match="memory_budget must be a positive"):
        simulate(GeometricController.course_template(), planning.hover(), t_final=0.1, memory_budget=0.0)


def test_flight_bytes_is_the_measured_peak_within_a_few_percent():
    # tracemalloc sees numpy's buffers: the estimate is close to, and not below, the real peak
    controller = GeometricController.course_template()
    simulate(controller, planning.course_trajectory(), t_final=0.1)     # compiled or loaded beforehand
    planning.clear_sample_cache()
    tracemalloc.start()
    try:
        simulate(controller, planning.course_trajectory(), t_final=30.0)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    estimate = flight_bytes(30001, sum(int(np.prod(s)) for _, s in GEOMETRIC_LOG))
    assert 0.9 * estimate <= peak <= estimate, (peak, estimate)
    assert MEMORY_BUDGET == 2e9


def test_runaway_work_is_refused():
    # the memory budget bounds the samples; substeps bounds the work per sample (2**62 would never end)
    for substeps in (2 ** 62, 10_001):
        with pytest.raises(ValueError, match="substeps must be at most 10000"):
            simulate(GeometricController.course_template(), NeverSampled(), t_final=0.01, substeps=substeps)
    with pytest.raises(ValueError, match="substeps must be a positive integer"):
        simulate(GeometricController.course_template(), NeverSampled(), t_final=0.01, substeps=True)


@pytest.mark.parametrize("t_final, Ts", [(5e-4, 1e-3), (1e-12, 1e-3), (0.009, 0.01)])
def test_flight_shorter_than_one_sample_is_refused(t_final, Ts):
    with pytest.raises(ValueError, match=r"t_final \(.* s\) must be at least one sample time Ts"):
        simulate(GeometricController.course_template(), planning.hover(), t_final=t_final, Ts=Ts)


def test_planner_cache_is_bounded_by_bytes(monkeypatch):
    # issue 12: four 1000 s flights at 1 kHz left ~1.3 GB behind in the planner's cache (8 entries)
    assert 4 * planning.sampling_bytes(1_000_001) > 1.2e9
    assert planning.sampling_bytes(1_000_001) > planning.SAMPLE_CACHE_BYTES    # such a sampling is not kept
    planning.clear_sample_cache()
    monkeypatch.setattr(planning, "SAMPLE_CACHE_BYTES", 1_000_000)
    plan = planning.course_trajectory()
    grids = [np.arange(1_001) * 1e-3 * (1 + i / 10) for i in range(5)]        # 0.30 MB each
    first = plan.sample(grids[0])
    assert plan.sample(grids[0]) is first                                    # cached
    for t in grids[1:]:
        plan.sample(t)
        assert planning.sample_cache_bytes() <= 1_000_000
    assert planning.sample_cache_bytes() == 3 * planning.sampling_bytes(1_001)
    assert plan.sample(grids[0]) is not first                                # the oldest went first
    big = np.arange(10_001) * 1e-3                                           # 3.0 MB: above the bound
    assert plan.sample(big) is not plan.sample(big)
    assert planning.sample_cache_bytes() <= 1_000_000
    planning.clear_sample_cache()
    assert planning.sample_cache_bytes() == 0

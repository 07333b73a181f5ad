"""Speed of the closed-loop simulator on the exercise 5 flight (30 s at 1 kHz).

Goal (issue 18): re-simulating the template flight takes at most 15 ms on the course machine (2 cores).
Prints the import/compile-or-cache-load time, the first call, the median over repeated
runs and simulated seconds per wall-clock second, for each geometric controller mode; the
RPY-based controllers (hierarchical, passivity with and without the in-loop estimator) on the
22 s comparison flight against the geometric controller on the same flight (issue 18's goal:
at most twice its time); a controller written as a Python function, interpreted and compiled
(``simulate(f, ..., compile=True)``); and the plain-Python path on a short flight for comparison.

With ``--breakdown``, where one sample's time goes on the template flight: the controller kernel
called through the loop's first-class function type, the same kernel called directly, one RK4 step of
the plant, the Newton-Schulz projection, the loop around a kernel that does nothing (plant, logging
and the call), and ``simulate`` as a whole (the rest is the Python side: checks, arrays, the result).

Run: ``python benchmarks/bench_simulation.py [--repeats 15] [--breakdown]``.  For the cold compile time
(no cache) point numba at an empty cache: ``NUMBA_CACHE_DIR=$(mktemp -d) python benchmarks/bench_simulation.py``.
"""
import argparse
import statistics
import time

import numpy as np

t_import = time.perf_counter()
import os                                                                # noqa: E402
import platform                                                          # noqa: E402

from multirotor_lib import course
from multirotor_lib.physics import estimator_filters, planning           # noqa: E402
from multirotor_lib.controllers.hierarchical import HierarchicalController  # noqa: E402
from multirotor_lib.controllers.passivity import PassivityController      # noqa: E402
from multirotor_lib.controllers.geometric import GeometricController  # noqa: E402  (compiles or loads cache)
from multirotor_lib.sim.simulation import Plant, simulate                  # noqa: E402
t_import = time.perf_counter() - t_import

GOAL_SECONDS = 0.015


def timed(function):
    """Wall-clock seconds of one call."""
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


def cpu_timed(function):
    """CPU seconds of one call (differs from wall time when other processes share the cores)."""
    start = time.process_time()
    function()
    return time.process_time() - start


def kernel_loop(kernel, table, params, memory, states, out_cmd, out_log):
    """A controller kernel alone over a recorded flight: ``states`` rows ``[p, v, R (row-major), w]``,
    Ts = 1 ms, the previous command zero (compiled by the breakdowns, directly or through the loop's type)."""
    p, v, w, R = np.empty(3), np.empty(3), np.empty(3), np.empty((3, 3))
    u_prev = np.zeros(out_cmd.shape[1])
    for k in range(table.shape[0]):
        x = states[k]
        for i in range(3):
            p[i], v[i], w[i] = x[i], x[3 + i], x[15 + i]
            R[i, 0], R[i, 1], R[i, 2] = x[6 + 3 * i], x[7 + 3 * i], x[8 + 3 * i]
        kernel(k, k * 1e-3, 1e-3, p, v, R, w, table[k], u_prev, params, memory, out_cmd[k], out_log[k])
    return 0


def breakdown(repeats, t_final):
    """CPU nanoseconds per sample of each part of the template flight's step (medians of ``repeats``)."""
    from numba import njit, types
    from multirotor_lib.sim import simulation
    from multirotor_lib.sim import plant
    from multirotor_lib.protocol import KERNEL_SIGNATURE, controller_kernel
    from multirotor_lib.sim.kernel_checks import check_controller
    from multirotor_lib.sim.simulation import CommandReplay

    controller = GeometricController.course_template()
    plan = planning.course_trajectory()
    flight = simulate(controller, plan, t_final=t_final)
    n = flight.t.size
    states = np.ascontiguousarray(np.column_stack([flight.p, flight.v, flight.R.reshape(-1, 9), flight.w]))
    table = np.array(plan.sample(flight.t).table())
    log = np.zeros((n, sum(int(np.prod(shape)) for _, shape in controller.log_layout)))

    direct = njit(kernel_loop)
    array_2d = types.float64[:, ::1]
    through_type = njit(types.int64(types.FunctionType(KERNEL_SIGNATURE), array_2d, types.float64[::1],
                                    types.float64[::1], array_2d, array_2d, array_2d))(kernel_loop)

    @njit
    def rk4_loop(x, n, inertia, inertia_inv):
        state = plant.load_state(x)
        for k in range(n):
            state = plant.rk4_state(state, 1e-3, (0.0, 0.0, -11.8), (0.01, -0.02, 0.003), (0.0, 0.0, 0.0),
                                         (0.0, 0.0, 0.0), 1.2, 9.81, inertia, inertia_inv)
        plant.store_state(state, x)
        return x

    @njit
    def projection_loop(states):
        total = 0.0
        for k in range(states.shape[0]):
            x = states[k]
            projected, _ = plant.newton_schulz((x[6] + 1e-13, x[7], x[8], x[9], x[10], x[11], x[12], x[13],
                                                      x[14]))
            total += projected[0]
        return total

    kernel = check_controller(controller).kernel
    inertia = plant.rows_of(controller.inertia)
    inertia_inv = plant.rows_of(np.linalg.inv(controller.inertia))
    replay = CommandReplay([[controller.mass * 9.81, 0.0, 0.0, 0.0]], mass=controller.mass, inertia=controller.inertia)
    parts = {
        "controller kernel, through the loop's function type": lambda: through_type(
            kernel, table, controller.params, controller.initial_memory(), states, np.empty((n, 4)), log),
        "controller kernel, called directly": lambda: direct(
            kernel, table, controller.params, controller.initial_memory(), states, np.empty((n, 4)), log),
        "RK4 step of the plant (4 rate evaluations)": lambda: rk4_loop(states[0].copy(), n, inertia, inertia_inv),
        "Newton-Schulz projection of R": lambda: projection_loop(states),
        "simulate with a kernel that does nothing (replay)": lambda: simulate(replay, plan, t_final=t_final),
        "simulate, template flight": lambda: simulate(controller, plan, t_final=t_final),
    }
    print(f"per-sample breakdown of the {t_final:g} s template flight ({n} samples), CPU ns per sample, "
          f"median of {repeats}:")
    for label, run in parts.items():
        run()
        median = statistics.median(cpu_timed(run) for _ in range(repeats))
        print(f"  {label:>52}: {median / n * 1e9:6.0f} ns")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--t-final", type=float, default=30.0)
    parser.add_argument("--breakdown", action="store_true", help="where one sample's time goes")
    args = parser.parse_args()
    plan = planning.course_trajectory()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, load average {load:.1f}")
    print(f"import + compile/cache-load of the kernels: {t_import * 1e3:8.1f} ms")
    for mode in ("template", "ideal"):
        controller = GeometricController.course_template(mode=mode)
        run = lambda: simulate(controller, plan, t_final=args.t_final)   # noqa: E731
        first = timed(run)
        times = [timed(run) for _ in range(args.repeats)]
        cpu = statistics.median(cpu_timed(run) for _ in range(args.repeats))
        median = statistics.median(times)
        verdict = "OK" if median <= GOAL_SECONDS else "ABOVE GOAL"
        print(f"{mode:>9}: first call {first * 1e3:6.1f} ms | wall median of {args.repeats} {median * 1e3:5.1f} ms "
              f"(min {min(times) * 1e3:5.1f}, CPU {cpu * 1e3:5.1f}) | {args.t_final / median:5.0f} simulated s "
              f"per s | goal {GOAL_SECONDS * 1e3:.0f} ms: {verdict}")
    vehicle = course.TEMPLATE_QUADROTOR
    rpy = {"geometric (ideal, tuned)": GeometricController.tuned(mass=vehicle.mass, inertia=vehicle.inertia),
           "hierarchical": HierarchicalController.tuned(mass=vehicle.mass, inertia=vehicle.inertia),
           "passivity": PassivityController.tuned(mass=vehicle.mass, inertia=vehicle.inertia),
           "passivity + estimator": PassivityController.tuned(mass=vehicle.mass, inertia=vehicle.inertia,
                                                                estimator=estimator_filters.butterworth(2, 5.0))}
    reference = None
    for name, controller in rpy.items():
        run = lambda: simulate(controller, plan, t_final=22.0)   # noqa: E731
        run()
        median = statistics.median(timed(run) for _ in range(args.repeats))
        reference = median if reference is None else reference
        print(f"{name:>24}, 22 s flight: wall median {median * 1e3:6.1f} ms = {median / reference:4.2f} x geometric "
              f"(goal <= 2 x)")

    hover_thrust = vehicle.mass * 9.81

    def hover(t, state, reference):
        """A height PD with an attitude PD: the shape of a student's controller function."""
        u_T = hover_thrust + 6.0 * (state.p[2] - reference.p_d[2]) + 4.0 * (state.v[2] - reference.v_d[2])
        return (u_T, -0.5 * state.R[2, 1] - 0.2 * state.w[0], 0.5 * state.R[2, 0] - 0.2 * state.w[1],
                -0.1 * state.w[2])
    options = dict(t_final=args.t_final, plant=Plant(mass=vehicle.mass, inertia=vehicle.inertia))
    interpreted = timed(lambda: simulate(hover, planning.hover((0.0, 0.0, -1.0)), **options))
    compile_first = timed(lambda: simulate(hover, planning.hover((0.0, 0.0, -1.0)), compile=True, **options))
    compiled = timed(lambda: simulate(hover, planning.hover((0.0, 0.0, -1.0)), compile=True, **options))
    print(f"Python function controller, {args.t_final:g} s flight: interpreted {interpreted:.2f} s | compiled "
          f"{compiled * 1e3:.0f} ms (first call with its compilation {compile_first:.1f} s)")
    short = 0.5
    controller = GeometricController.course_template()
    python_time = timed(lambda: simulate(controller, plan, t_final=short, jit=False))
    print(f"pure Python (jit=False), {short} s flight: {python_time * 1e3:.0f} ms "
          f"-> {short / python_time:.1f} simulated s per s")
    if args.breakdown:
        breakdown(args.repeats, args.t_final)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"load average after the runs: {load:.1f}")


if __name__ == "__main__":
    main()

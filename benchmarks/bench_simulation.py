"""Speed of the closed-loop simulator on the exercise 5 flight (30 s at 1 kHz).

Goal: re-simulating the template flight takes under 50 ms on the course machine (2 cores).
Prints the import/compile-or-cache-load time, the first call, the median over repeated
runs and simulated seconds per wall-clock second, for each geometric controller mode; the
RPY-based controllers (hierarchical, passivity with and without the in-loop estimator) on the
22 s comparison flight against the geometric controller on the same flight (issue 18's goal:
at most twice its time); a controller written as a Python function, interpreted and compiled
(``simulate(f, ..., compile=True)``); and the plain-Python path on a short flight for comparison.

Run: ``python benchmarks/bench_simulation.py [--repeats 15]``.  For the cold compile time
(no cache) point numba at an empty cache: ``NUMBA_CACHE_DIR=$(mktemp -d) python benchmarks/bench_simulation.py``.
"""
import argparse
import statistics
import time

t_import = time.perf_counter()
import os                                                                # noqa: E402
import platform                                                          # noqa: E402

from multirotor_lib import course, estimation, planning                  # noqa: E402
from multirotor_lib.controllers.hierarchical import HierarchicalController  # noqa: E402
from multirotor_lib.controllers.passivity import PassivityController      # noqa: E402
from multirotor_lib.controllers.geometric import GeometricController  # noqa: E402  (compiles or loads cache)
from multirotor_lib.simulation import simulate                         # noqa: E402
t_import = time.perf_counter() - t_import

GOAL_SECONDS = 0.050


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


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--t-final", type=float, default=30.0)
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
        verdict = "OK" if median < GOAL_SECONDS else "ABOVE GOAL"
        print(f"{mode:>9}: first call {first * 1e3:6.1f} ms | wall median of {args.repeats} {median * 1e3:5.1f} ms "
              f"(min {min(times) * 1e3:5.1f}, CPU {cpu * 1e3:5.1f}) | {args.t_final / median:5.0f} simulated s "
              f"per s | goal {GOAL_SECONDS * 1e3:.0f} ms: {verdict}")
    vehicle = course.TEMPLATE_QUADROTOR
    rpy = {"geometric (ideal, tuned)": GeometricController.tuned(mass=vehicle.mass, inertia=vehicle.inertia),
           "hierarchical": HierarchicalController.tuned(mass=vehicle.mass, inertia=vehicle.inertia),
           "passivity": PassivityController.tuned(mass=vehicle.mass, inertia=vehicle.inertia),
           "passivity + estimator": PassivityController.tuned(mass=vehicle.mass, inertia=vehicle.inertia,
                                                                estimator=estimation.butterworth(2, 5.0))}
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
    options = dict(t_final=args.t_final, mass=vehicle.mass, inertia=vehicle.inertia)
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


if __name__ == "__main__":
    main()

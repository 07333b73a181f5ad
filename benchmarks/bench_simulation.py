"""Speed of the closed-loop simulator on the exercise 5 flight (30 s at 1 kHz).

Goal: re-simulating the template flight takes under 50 ms on the course machine (2 cores).
Prints the import/compile-or-cache-load time, the first call, the median over repeated
runs and simulated seconds per wall-clock second, for each controller mode, and the
plain-Python path on a short flight for comparison.

Run: ``python benchmarks/bench_simulation.py [--repeats 15]``.  For the cold compile time
(no cache) point numba at an empty cache: ``NUMBA_CACHE_DIR=$(mktemp -d) python benchmarks/bench_simulation.py``.
"""
import argparse
import statistics
import time

t_import = time.perf_counter()
from multirotor_lib import planning                                     # noqa: E402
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
    short = 0.5
    controller = GeometricController.course_template()
    python_time = timed(lambda: simulate(controller, plan, t_final=short, jit=False))
    print(f"pure Python (jit=False), {short} s flight: {python_time * 1e3:.0f} ms "
          f"-> {short / python_time:.1f} simulated s per s")


if __name__ == "__main__":
    main()

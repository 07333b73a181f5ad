"""Print the run time of every scenario of exercise 2 (fast and full forms) and of one 30 s flight per
controller.  Goal: each scenario well under a second in fast mode (MULTIROTOR_FAST=1, as in CI).

    python benchmarks/bench_scenarios.py
"""
import time

from multirotor_lib.experiments import comparison, scenarios
from multirotor_lib.physics import planning
from multirotor_lib.sim.simulation import simulate


def main():
    scenarios.run_scenario(3, fast=True)           # load the compiled kernels once
    print("30 s template flight at Ts = 1 ms (30001 samples):")
    for kind in comparison.CONTROLLERS:
        controller = comparison.make_controller(kind)
        start = time.perf_counter()
        simulate(controller, planning.course_trajectory(), t_final=30.0)
        elapsed = time.perf_counter() - start
        print(f"  {kind:22s} {elapsed:6.3f} s   ({1e6 * elapsed / 30001:5.2f} us per sample)")
    for fast in (True, False):
        print(f"scenarios, {'fast' if fast else 'full'} form: wall time (time inside simulate), runs")
        for number in scenarios.SCENARIOS:
            start = time.perf_counter()
            result = scenarios.run_scenario(number, fast=fast)
            wall = time.perf_counter() - start
            print(f"  {number}. {result.title:40s} {wall:6.3f} s ({result.runtime:6.3f} s)  {len(result.runs):2d}")


if __name__ == "__main__":
    main()

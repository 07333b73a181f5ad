"""Speed of the tilting quadrotor's 30 s flight (2024/25 exercise 5) in the compiled loop.

Goal: a 30 s flight at 1 kHz (the template's Voliro controller, the consistent plant) takes under
50 ms on the course machine (2 cores). Prints the machine, the import/compile-or-cache-load time,
the first call, the median wall and CPU times over repeated runs of ``simulation.simulate`` alone
and of ``voliro_kernel.fly_tilting`` (the flight by name, as the notebook and the panel call it),
and, for scale on a shared machine, exercise 5's geometric flight in the same loop at the same moment.

Run: ``python benchmarks/bench_tilting.py [--repeats 15]``.
"""
import argparse
import os
import platform
import statistics
import time

t_import = time.perf_counter()
from multirotor_lib import attitude_planning, planning                         # noqa: E402
from multirotor_lib.controllers.geometric import GeometricController           # noqa: E402
from multirotor_lib.controllers.voliro_kernel import VoliroController, fly_tilting  # noqa: E402
from multirotor_lib.simulation import simulate                                  # noqa: E402
t_import = time.perf_counter() - t_import

GOAL_SECONDS = 0.050


def timed(function, clock=time.perf_counter):
    start = clock()
    function()
    return clock() - start


def machine():
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    return (f"{platform.node()} | {platform.machine()} {platform.processor() or ''} | {os.cpu_count()} CPUs | "
            f"Python {platform.python_version()} | load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--t-final", type=float, default=30.0)
    args = parser.parse_args()
    print("machine:", machine())
    print(f"import + compile/cache-load of the kernels: {t_import * 1e3:8.1f} ms")
    plan = attitude_planning.tilted_hover_trajectory()
    geometric = GeometricController.course_template()
    flights = [("geometric (ex. 5)", "simulate", lambda: simulate(geometric, planning.course_trajectory(),
                                                                    t_final=args.t_final))]
    for plant in ("consistent", "template"):
        controller = VoliroController(model=plant, plant=plant)
        flights += [(f"{plant} plant", "simulate", lambda c=controller: simulate(c, plan, t_final=args.t_final)),
                    (f"{plant} plant", "fly_tilting", lambda p=plant: fly_tilting(plan, plant=p, t_final=args.t_final))]
    for label, name, run in flights:
        first = timed(run)
        wall = [timed(run) for _ in range(args.repeats)]
        cpu = statistics.median(timed(run, time.process_time) for _ in range(args.repeats))
        median = statistics.median(wall)
        verdict = "OK" if median < GOAL_SECONDS else "ABOVE GOAL"
        print(f"{label:>18}, {name:>11}: first {first * 1e3:6.1f} ms | median of {args.repeats} "
              f"{median * 1e3:6.1f} ms (min {min(wall) * 1e3:5.1f}, CPU {cpu * 1e3:5.1f}) | "
              f"{args.t_final / median:5.0f} simulated s per s | goal {GOAL_SECONDS * 1e3:.0f} ms: {verdict}")
    print("machine after the runs:", machine())

if __name__ == "__main__":
    main()

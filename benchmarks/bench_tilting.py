"""Speed of the tilting quadrotor's 30 s flight (2024/25 exercise 5) in the compiled loop.

Goal: a 30 s flight at 1 kHz (the template's Voliro controller, the consistent plant) takes under
50 ms on the course machine (2 cores). Prints the machine, the import/compile-or-cache-load time,
the first call, the median wall and CPU times over repeated runs of ``simulation.simulate`` alone
and of ``tilting_flight.fly_tilting`` (the flight by name, as the notebook and the panel call it),
and, for scale on a shared machine, exercise 5's geometric flight in the same loop at the same moment
(each flight's CPU time is also given as a multiple of the geometric flight's: a figure that the
neighbours' load changes less than the times themselves).

With ``--breakdown``, where the consistent plant's flight spends its time: ``fly_tilting`` as a whole,
the part inside the compiled loop (``simulation._closed_loop``) and the part outside it (sampling the
plan into the reference table, the checks, the result arrays and the :class:`TiltingFlight`), the page
faults per flight (the loop's first writes into freshly mapped result arrays: on the course machine, a
virtual one, a flight with about 2,500 of them, 10 MB, the size of its log, took 10-30 ms longer than
one that reused freed memory; which of the two happens depends on what the process allocated before:
after geometric flights, for instance), and per sample the Voliro kernel and the tilting actuator,
each called through the loop's function type on the flight's own states and commands (the rest of the
loop is the plant's RK4 step, the projection of R, the copies and the checks).

Run: ``python benchmarks/bench_tilting.py [--repeats 15] [--breakdown]``.
"""
import argparse
import os
import platform
import statistics
import time

try:
    import resource                                # page-fault counts (POSIX only)
except ImportError:
    resource = None

t_import = time.perf_counter()
from multirotor_lib.physics import attitude_planning, planning                         # noqa: E402
from multirotor_lib.controllers.geometric import GeometricController           # noqa: E402
from multirotor_lib.controllers.voliro_kernel import VoliroController  # noqa: E402
from multirotor_lib.experiments.tilting_flight import fly_tilting  # noqa: E402
from multirotor_lib.sim.simulation import simulate                                  # noqa: E402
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


def cpu_median(function, repeats):
    """Median CPU seconds of ``repeats`` calls (after one call to warm up)."""
    function()
    return statistics.median(timed(function, time.process_time) for _ in range(repeats))


def breakdown(repeats, t_final):
    """Print where the consistent plant's flight spends its CPU time (medians of ``repeats``)."""
    import numpy as np
    from numba import njit, types
    from bench_simulation import kernel_loop     # the kernel alone over a recorded flight, as for exercise 5
    from multirotor_lib.sim import simulation
    from multirotor_lib.controllers import voliro_kernel

    plan = attitude_planning.tilted_hover_trajectory()
    flight = fly_tilting(plan, t_final=t_final)
    n = flight.t.size
    loop, in_loop, whole = simulation._closed_loop, [], []

    def timed_loop(*args):                       # simulate looks the loop up at each call
        start = time.process_time()
        try:
            return loop(*args)
        finally:
            in_loop.append(time.process_time() - start)
    simulation._closed_loop = timed_loop
    try:                                         # the whole and its loop timed in the same runs
        fly_tilting(plan, t_final=t_final)
        in_loop.clear()
        faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt if resource else 0
        whole = [timed(lambda: fly_tilting(plan, t_final=t_final), time.process_time) for _ in range(repeats)]
        faults = (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults) / repeats if resource else float("nan")
    finally:
        simulation._closed_loop = loop
    total, inside = statistics.median(whole), statistics.median(in_loop)
    outside = statistics.median(a - b for a, b in zip(whole, in_loop))
    print(f"breakdown of fly_tilting, consistent plant, {t_final:g} s ({n} samples), CPU, median of {repeats}:")
    print(f"  {'fly_tilting as a whole':>58}: {total * 1e3:6.1f} ms")
    print(f"  {'inside the compiled loop':>58}: {inside * 1e3:6.1f} ms ({inside / n * 1e9:4.0f} ns per sample)")
    print(f"  {'outside it (plan sampling, checks, arrays, the flight)':>58}: {outside * 1e3:6.1f} ms")
    print(f"  {'page faults per flight (first touch of fresh arrays)':>58}: {faults:6.0f}")

    controller = voliro_kernel.VoliroController()
    states = np.ascontiguousarray(np.column_stack([flight.p, flight.v, flight.R.reshape(-1, 9), flight.w]))
    table = np.array(plan.sample(flight.t).table())
    commands = np.ascontiguousarray(np.column_stack([flight.u_w, flight.alpha]))
    log, out_cmd, out_wrench = np.zeros((n, voliro_kernel.LOG_SIZE)), np.empty((n, 8)), np.empty((n, 6))

    def actuator_loop(actuator, commands, params, out_wrench):
        refused = 0
        for k in range(commands.shape[0]):
            refused += actuator(commands[k], params, out_wrench[k])
        return refused
    array_2d, array_1d = types.float64[:, ::1], types.float64[::1]
    kernel_through_type = njit(types.int64(types.FunctionType(simulation.KERNEL_SIGNATURE), array_2d, array_1d,
                                           array_1d, array_2d, array_2d, array_2d))(kernel_loop)
    actuator_through_type = njit(types.int64(types.FunctionType(simulation.ACTUATOR_SIGNATURE), array_2d,
                                             array_1d, array_2d))(actuator_loop)
    parts = {
        "Voliro kernel, through the loop's function type": lambda: kernel_through_type(
            voliro_kernel.voliro_kernel, table, controller.params, controller.initial_memory(), states, out_cmd, log),
        "tilting actuator G(alpha) u_w, through the function type": lambda: actuator_through_type(
            voliro_kernel.tilting_actuator, commands, controller.actuator.params, out_wrench),
    }
    for label, run in parts.items():
        print(f"  {label:>58}: {cpu_median(run, repeats) / n * 1e9:6.0f} ns per sample")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--t-final", type=float, default=30.0)
    parser.add_argument("--breakdown", action="store_true", help="where the flight's time goes")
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
    geometric_cpu = None
    for label, name, run in flights:
        first = timed(run)
        wall = [timed(run) for _ in range(args.repeats)]
        cpu = statistics.median(timed(run, time.process_time) for _ in range(args.repeats))
        geometric_cpu = geometric_cpu or cpu      # the first flight: the scale of this moment's machine
        median = statistics.median(wall)
        verdict = "OK" if median < GOAL_SECONDS else "ABOVE GOAL"
        print(f"{label:>18}, {name:>11}: first {first * 1e3:6.1f} ms | median of {args.repeats} "
              f"{median * 1e3:6.1f} ms (min {min(wall) * 1e3:5.1f}, CPU {cpu * 1e3:5.1f}, {cpu / geometric_cpu:4.2f} x "
              f"geometric) | {args.t_final / median:5.0f} simulated s per s | goal {GOAL_SECONDS * 1e3:.0f} ms: {verdict}")
    if args.breakdown:
        breakdown(args.repeats, args.t_final)
    print("machine after the runs:", machine())

if __name__ == "__main__":
    main()

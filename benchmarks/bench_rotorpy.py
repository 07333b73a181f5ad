"""This project's simulator beside RotorPy's, in one process: simulated steps per wall-clock second.

RotorPy (a Python multirotor simulator: SciPy's ``solve_ivp`` for the rigid body, per-rotor
dynamics, a geometric SE(3) controller) is the closest project of its kind. Its own basic example
flies its ``SE3Control`` with the Crazyflie's parameters on a horizontal circle
(``ThreeDCircularTraj``, 2 m radius, 0.2 Hz) for 30 s at its default 100 Hz; here that flight and this project's exercise 5 template flight (30 s at
1 kHz, the course's geometric controller, one RK4 step per sample) run in the same process, one
after the other, several times, and the medians give each simulator's steps per second and their
ratio. The two simulators integrate different models (RotorPy's is richer: rotor speed dynamics,
drag), so the ratio compares what each costs per simulated step, not two equal computations.

Where RotorPy is not installed, the script says how to install it and measures only this project's
flight. RotorPy is not a dependency of the project:

    python -m venv /tmp/rotorpy && /tmp/rotorpy/bin/pip install rotorpy -e .
    /tmp/rotorpy/bin/python benchmarks/bench_rotorpy.py

Run: ``python benchmarks/bench_rotorpy.py [--repeats 5]``.
"""
import argparse
import os
import platform
import statistics
import time

import numpy as np

from multirotor_lib.physics import planning
from multirotor_lib.controllers.geometric import GeometricController
from multirotor_lib.sim.simulation import simulate

T_FINAL = 30.0          # s, both flights
ROTORPY_RATE = 100      # Hz, RotorPy's Environment default (its basic example keeps it)
OURS_TS = 1e-3          # s, the course template's sample time


def rotorpy_flight():
    """RotorPy's basic example, without plots: (steps, wall seconds)."""
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.environments import Environment
    from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
    from rotorpy.vehicles.crazyflie_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor

    environment = Environment(vehicle=Multirotor(quad_params), controller=SE3Control(quad_params),
                              trajectory=ThreeDCircularTraj(radius=np.array([2.0, 2.0, 0.0]),
                                                            freq=np.array([0.2, 0.2, 0.0])), sim_rate=ROTORPY_RATE, safety_margin=0.25)
    started = time.perf_counter()
    result = environment.run(t_final=T_FINAL, use_mocap=False, terminate=False, plot=False,
                             animate_bool=False, verbose=False)
    seconds = time.perf_counter() - started
    return len(result["time"]), seconds


def our_flight(plan):
    """The exercise 5 template flight: (steps, wall seconds)."""
    controller = GeometricController.course_template()
    started = time.perf_counter()
    result = simulate(controller, plan, t_final=T_FINAL, Ts=OURS_TS)
    seconds = time.perf_counter() - started
    if result.reason != "completed":
        raise SystemExit(f"the template flight did not complete: {result.reason}")
    return len(result.t), seconds


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="runs of each flight (default 5)")
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error(f"--repeats must be at least 1, got {args.repeats}")

    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.python_implementation()} "
          f"{platform.python_version()}, load average {os.getloadavg()[0]:.1f} (1 min)")
    plan = planning.course_trajectory()
    our_flight(plan)        # compile or load the cache, outside the timing
    ours = [our_flight(plan) for _ in range(args.repeats)]
    ours_steps, ours_seconds = ours[0][0], statistics.median(s for _, s in ours)
    ours_rate = ours_steps / ours_seconds
    print(f"this project: {ours_steps} steps (30 s at 1 kHz) in {1e3 * ours_seconds:.1f} ms (median of "
          f"{args.repeats}): {ours_rate:,.0f} steps/s")

    try:
        import rotorpy  # noqa: F401
    except ImportError:
        print("RotorPy is not installed: skipped. Install it beside this project in a venv of its own,\n"
              "  python -m venv /tmp/rotorpy && /tmp/rotorpy/bin/pip install rotorpy -e .\n"
              "and run this script with /tmp/rotorpy/bin/python.")
        return
    from importlib.metadata import version
    rotorpy_flight()        # imports and first-call costs outside the timing
    theirs = [rotorpy_flight() for _ in range(args.repeats)]
    theirs_steps, theirs_seconds = theirs[0][0], statistics.median(s for _, s in theirs)
    theirs_rate = theirs_steps / theirs_seconds
    print(f"RotorPy {version('rotorpy')}: {theirs_steps} steps (30 s at {ROTORPY_RATE} Hz, SE3Control on "
          f"a 2 m circle) in {1e3 * theirs_seconds:.0f} ms (median of {args.repeats}): {theirs_rate:,.0f} steps/s")
    print(f"ratio: this project simulates {ours_rate / theirs_rate:,.0f} x RotorPy's steps per second "
          f"(issue 18's goal: at least 5,000 x)")


if __name__ == "__main__":
    main()

"""Compile the simulator's numba code once, so that the first notebook does not wait for it.

    python tools/compile_simulator.py            # compile (or load) everything
    python tools/compile_simulator.py --if-cold  # only when a compiled module's cache is cold

numba compiles the closed loop, the controllers' kernels and the estimators the first time they
run, and caches the machine code on disk (see ``multirotor_lib.compile_notice``). This script first
removes cached code made from older sources (``multirotor_tools.numba_cache``), then runs
each of them once on a short flight: the three controllers of exercise 2, the lecture's
geometric controller, the Voliro controller of the tilting quadrotor, a controller written as a
Python function (as the workbook's answers are), and both realisations of the wrench estimator. On a warm cache it only loads what is cached.

The README's set-up command runs it (its time counts in the set-up); the test suite runs it once
before its workers start when the cache is cold, so that two workers and their notebook kernels do
not compile the same code at the same time. Two runs at once (CI's locked and newest test runs
share one cache) take turns: the second waits for the first, then finds the cache warm.
"""
import argparse
import contextlib
import hashlib
import importlib
import importlib.util
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _hover(t, state, reference):
    """The smallest controller function: hover thrust, no torque (flown through the interpreted path)."""
    return [1.2 * 9.81, 0.0, 0.0, 0.0]


def compile_all(*, say=print):
    """Fly and estimate once with every compiled path; returns the seconds it took. A cold cache
    prints the package's compile notice first (``multirotor_lib.compile_notice``)."""
    start = time.perf_counter()
    from multirotor_lib.physics import estimation, estimator_filters, planning
    from multirotor_lib.experiments import flightlog, scenarios, tuning
    from multirotor_lib.sim import simulation
    from multirotor_lib.experiments.tilting_flight import fly_tilting
    runs = scenarios.scenario_1_nominal(fast=True).runs     # hierarchical, passivity, geometric
    tuning.lecture_flight("nominal", t_final=0.5)           # the course template's geometric controller
    fly_tilting(t_final=0.2)                                # the Voliro controller
    simulation.simulate(_hover, planning.hover((0.0, 0.0, -1.0)), t_final=0.01,   # a Python function
                        plant=simulation.Plant(mass=1.2, inertia=(0.02, 0.02, 0.04)))   # (a workbook answer)
    log = flightlog.from_simulation(runs[-1].result)
    for form in estimation.FORMS:                           # the course's cascade, the robust sections
        estimation.estimate_wrench(log, estimator_filters.butterworth(2, 5.0), form=form)
    for source in compiling_modules():                      # what compiles at import (aero's rotor gains, ...)
        importlib.import_module(_module_name(source))
    seconds = time.perf_counter() - start
    say(f"the simulator's compiled code is cached ({seconds:.0f} s)")
    return seconds


def compiling_modules():
    """The source of every library module that compiles numba code (it calls ``announce(__file__)``)."""
    root = Path(importlib.util.find_spec("multirotor_lib").origin).parent
    return sorted(path for path in root.rglob("*.py") if "\nannounce(__file__)" in path.read_text())


def _module_name(source):
    root = Path(importlib.util.find_spec("multirotor_lib").origin).parent
    return ".".join(("multirotor_lib",) + source.relative_to(root).with_suffix("").parts)


def cache_is_cold():
    """True when any of the library's compiled modules would compile again (a fresh clone, or a source
    changed): a notebook's first cell would then wait, and say so."""
    from multirotor_lib.compile_notice import cache_is_cold as cold
    return any(cold(source) for source in compiling_modules())


@contextlib.contextmanager
def one_at_a_time(*, say=print):
    """Hold an exclusive lock (one per installed package) while compiling; a second run waits here."""
    try:
        import fcntl
    except ImportError:         # Windows: no lock, at worst both compile
        yield
        return
    package = Path(__file__).resolve().parents[1]
    lock = Path(tempfile.gettempdir()) / f"multirotor_lib-compile-{hashlib.sha256(str(package).encode()).hexdigest()[:12]}.lock"
    with open(lock, "a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            say("another run is compiling the simulator; waiting for it")
            fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def main(argv=None):
    """The command line (module docstring); an unknown option is an error (exit status 2), not ignored."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--if-cold", action="store_true", help="only compile when a compiled module's cache is cold")
    args = parser.parse_args(argv)
    from multirotor_tools.numba_cache import drop_stale_caches
    with one_at_a_time():
        drop_stale_caches()
        if not args.if_cold or cache_is_cold():
            compile_all()
    return 0


if __name__ == "__main__":
    sys.exit(main())

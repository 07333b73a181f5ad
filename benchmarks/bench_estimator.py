"""Timing of the exercise 4 wrench estimator on a 30001-sample flight (30 s at 1 ms), 6 channels.

Run: ``python benchmarks/bench_estimator.py``. Uses the course workspace named by
MULTIROTOR_WORKSPACE when there is one, else the project's synthetic flight (it says which,
and why).
Prints the median of repeated runs (after a warm-up that compiles the numba kernels); the
machine's other load shows as a spread between runs, so compare figures from one run.
"""
import time

import numpy as np

from multirotor_lib import config
from multirotor_lib.physics import estimation, estimator_filters
from multirotor_lib.experiments import flightlog


def median_ms(function, *, repeats=25):
    function()  # warm-up (numba compilation / cache load)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(times))


def main():
    path = config.workspace_path()
    if path is not None:
        log = flightlog.load_workspace(path, edition=flightlog.guess_edition(path))
    else:
        named = config.named_workspace()
        if named is not None:
            print(f"${config.WORKSPACE_VARIABLE} names {str(named)!r}, which is not a file: "
                  "timing the synthetic flight instead")
        else:
            print(f"${config.WORKSPACE_VARIABLE} is not set: timing the synthetic flight")
        start = time.perf_counter()
        log = flightlog.synthetic_flight()
        print(f"synthetic flight (first call, includes compilation): {time.perf_counter() - start:.2f} s")
        print(f"synthetic flight (simulation only): {median_ms(flightlog.synthetic_flight, repeats=5):.1f} ms")
    print(f"flight: {log}")
    def fresh_terms():
        estimation._TERMS_CACHE.clear()  # time the computation, not the per-log memo
        return estimation.momentum_terms(log)

    print(f"momentum_terms(log)  q, L (N, 6), computed once per log: {median_ms(fresh_terms):7.2f} ms")
    q, L = estimation.momentum_terms(log)
    print(f"{'r':>4} | {'course cascade':>15} | {'robust SOS':>11} | {'SOS tustin':>11} | {'estimate_wrench (robust, q, L remembered)':>42}")
    for r in (1, 2, 3, 7, 10, 15, 50, 100):
        filt = estimator_filters.butterworth(r, 5.0 if r >= 50 else 1.0)
        try:
            cascade = f"{median_ms(lambda: estimation.cascade_estimate(q, L, log.Ts, filt.K)):12.2f} ms"
        except estimation.EstimatorDivergedError:
            cascade = "     diverges"
        robust = median_ms(lambda: estimation.sos_estimate(q, L, log.Ts, filt))
        tustin = median_ms(lambda: estimation.sos_estimate(q, L, log.Ts, filt, discretization="tustin"))
        full = median_ms(lambda: estimation.estimate_wrench(log, filt))
        print(f"{r:>4} | {cascade:>15} | {robust:8.2f} ms | {tustin:8.2f} ms | {full:39.2f} ms")


if __name__ == "__main__":
    main()

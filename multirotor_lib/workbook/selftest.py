"""The library's own answers to the workbook exercises, run through the checks (a self-test and the grader's
warm-up: the first run compiles and caches the numba code the checks use)."""
import numpy as np


def reference_answers():
    """{name: function} answering each exercise with the library's reference."""
    from multirotor_lib.physics import aero, airframe, allocation, dynamics, estimation, estimator_filters
    from multirotor_lib.controllers import hierarchical
    from multirotor_lib.workbook import voliro as voliro_workbook

    def step(gamma, w_hat, q_k, q_k1, L_k, K, Ts):
        new = estimation.observer_step(np.ascontiguousarray(gamma, dtype=float), np.asarray(K, dtype=float), Ts,
                                       np.asarray(q_k1) - np.asarray(q_k), np.asarray(L_k, dtype=float))
        return new, new[-1]

    def voliro_allocation(wrench, l, c_f, c_m):   # voliro.allocate's numbers, its pseudo-inverse cached per vehicle
        return voliro_workbook.reference_allocation(wrench, l, c_f, c_m)

    return {
        "degrees_of_freedom": lambda n, held: airframe.degrees_of_freedom(n, held=held),
        "allocation_matrix": lambda l, c_T, c_Q: allocation.allocation_matrix(airframe.octocopter(l), c_T, c_Q),
        "coriolis_matrix": lambda eta, eta_dot, I_b: dynamics.C_matrix(eta, eta_dot, I_b),
        "outer_loop_inversion": lambda mu, psi_d, m, g: hierarchical.thrust_and_attitude(np.asarray(mu, float), psi_d, m, g),
        "ground_effect_ratio": aero.ground_effect_ratio,
        "butterworth_gains": lambda r, wc: estimator_filters.butterworth(r, wc).K,
        "estimator_step": step,
        "voliro_allocation": voliro_allocation,
    }


def run_reference_checks(*, plot=False, flight=True):
    """Every workbook check on the reference answers; raises CheckFailed if one of them fails (strict mode)."""
    import contextlib
    import io
    import os
    from unittest import mock
    from multirotor_lib.workbook import (allocation, coriolis, dof, estimator, geometric, ground_effect,
                                         outer_loop, voliro)
    from multirotor_lib.workbook.feedback import STRICT
    answers = reference_answers()
    with contextlib.redirect_stdout(io.StringIO()), mock.patch.dict(os.environ, {STRICT: "1"}):
        dof.check_degrees_of_freedom(answers["degrees_of_freedom"])
        allocation.check_allocation_matrix(answers["allocation_matrix"], plot=plot)
        coriolis.check_coriolis_matrix(answers["coriolis_matrix"], plot=plot)
        outer_loop.check_outer_loop_inversion(answers["outer_loop_inversion"], plot=plot)
        ground_effect.check_ground_effect_ratio(answers["ground_effect_ratio"], plot=plot)
        estimator.check_butterworth_gains(answers["butterworth_gains"], plot=plot)
        estimator.check_estimator_step(answers["estimator_step"])
        voliro.check_voliro_allocation(answers["voliro_allocation"], plot=plot)
        if flight:
            geometric.check_geometric_controller(geometric.reference_command, t_final=0.2, plot=plot)
            estimator.check_estimate(answers["estimator_step"], flight=estimator.course_flight(2.0), plot=plot)
            voliro.check_voliro_flight(answers["voliro_allocation"], t_final=0.2, plot=plot)

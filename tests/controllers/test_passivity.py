"""Passivity-based controller (exercise 2, after Ruggiero et al. RAS 2015): equilibrium, tracking,
the closed-loop energy of the angular part, and the exercise 4 estimator running in the loop.

What the energy tests check, and why it must hold.  With ``nu = e_dot + sigma e`` and the torque
``tau_b = Q^-T (M eta_r_ddot + C eta_r_dot - D_0 nu - K_0 e)`` the RPY model
``M eta_ddot + C eta_dot = Q^T tau_b + tau_e`` becomes ``M nu_dot + C nu + D_0 nu + K_0 e = tau_e``
(``C eta_dot - C eta_r_dot = C nu`` because C is built with the measured eta_dot).  For
``V = 1/2 nu^T M nu + 1/2 e^T K_0 e``::

    V_dot = nu^T M nu_dot + 1/2 nu^T M_dot nu + e^T K_0 e_dot
          = -nu^T D_0 nu + nu^T (M_dot/2 - C) nu - nu^T K_0 e + e^T K_0 (nu - sigma e) + nu^T tau_e
          = -nu^T D_0 nu - sigma e^T K_0 e + nu^T tau_e          iff  nu^T (M_dot - 2C) nu = 0 for all nu,

i.e. iff ``M_dot - 2C`` is skew-symmetric -- true for the default factorisation of C, not for the
course's.  The tests evaluate ``V_dot`` from the controller's torque and the independent model of
:mod:`multirotor_lib.physics.dynamics` (``M_dot`` by central differences of ``M_matrix``, not from C) and
compare it with the right-hand side; then integrate the continuous closed loop and check that V
never increases without disturbance.
"""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from multirotor_lib.physics import dynamics, estimation, estimator_filters, planning, rotations
from multirotor_lib.controllers import hierarchical as h
from multirotor_lib.controllers.passivity import PassivityController, attitude_torque, passivity_gains
from multirotor_lib.sim.simulation import Plant, simulate

MASS, INERTIA = 1.2, (1.2416, 1.2416, 2 * 1.2416)        # exercise 5's vehicle (COURSE.md)
I_B = np.diag(INERTIA)
RNG = np.random.default_rng(5)
K_0, D_0, SIGMA = np.diag([60.0, 80.0, 100.0]), np.diag([8.0, 9.0, 12.0]), 4.0


def eta_ddot_of_model(eta, eta_dot, tau_b, tau_e):
    """RPY model (dynamics module): eta_ddot = M^-1 (Q^T tau_b + tau_e - C eta_dot)."""
    M = dynamics.M_matrix(eta, I_B)
    C = dynamics.C_matrix(eta, eta_dot, I_B)
    return np.linalg.solve(M, rotations.Q_matrix(eta).T @ tau_b + tau_e - C @ eta_dot)


def M_dot_numeric(eta, eta_dot, step=1e-6):
    return (dynamics.M_matrix(eta + step * eta_dot, I_B) - dynamics.M_matrix(eta - step * eta_dot, I_B)) / (2 * step)


def energy_rate(form, eta, eta_dot, eta_d, eta_d_dot, eta_d_ddot, tau_e):
    """(V_dot from the closed loop, -nu^T D nu - sigma e^T K e + nu^T tau_e)."""
    course = form == "course"
    tau_tilde, e, e_dot, nu = attitude_torque(eta, eta_dot, eta_d, eta_d_dot, eta_d_ddot, I_B, K_0, D_0,
                                              SIGMA, course)
    tau_b = np.linalg.solve(rotations.Q_matrix(eta).T, tau_tilde)
    eta_ddot = eta_ddot_of_model(eta, eta_dot, tau_b, tau_e)
    e_ddot = eta_ddot - eta_d_ddot
    nu_dot = e_ddot + SIGMA * e_dot
    M = dynamics.M_matrix(eta, I_B)
    V_dot = nu @ M @ nu_dot + 0.5 * nu @ M_dot_numeric(eta, eta_dot) @ nu + e @ K_0 @ e_dot
    return V_dot, -nu @ D_0 @ nu - SIGMA * e @ K_0 @ e + nu @ tau_e


def random_case():
    eta = RNG.uniform([-1.0, -1.0, -3.0], [1.0, 1.0, 3.0])
    eta_d = eta + RNG.normal(scale=0.3, size=3)
    return eta, RNG.normal(scale=2.0, size=3), eta_d, RNG.normal(size=3), RNG.normal(size=3)


@pytest.mark.parametrize("tau_e", [np.zeros(3), np.array([0.3, -0.2, 0.5])], ids=["undisturbed", "disturbed"])
def test_energy_rate_identity_of_the_angular_closed_loop(tau_e):
    for _ in range(30):
        V_dot, expected = energy_rate("skew", *random_case(), tau_e)
        assert V_dot == pytest.approx(expected, rel=1e-6, abs=1e-7)


def test_the_course_coriolis_form_breaks_the_energy_identity():
    # same torque law with C_course: nu^T (M_dot/2 - C_course) nu != 0 when nu is not eta_dot
    worst = max(abs(np.subtract(*energy_rate("course", *random_case(), np.zeros(3)))) for _ in range(30))
    assert worst > 1e-2


def test_energy_never_increases_along_the_continuous_closed_loop():
    # RPY model integrated by scipy; constant attitude set point, so eta_d_dot = eta_d_ddot = 0
    eta_d = np.array([0.2, -0.3, 0.5])

    def closed_loop(t, x):
        eta, eta_dot = x[:3], x[3:]
        tau_tilde = attitude_torque(eta, eta_dot, eta_d, np.zeros(3), np.zeros(3), I_B, K_0, D_0, SIGMA, False)[0]
        tau_b = np.linalg.solve(rotations.Q_matrix(eta).T, tau_tilde)
        return np.concatenate([eta_dot, eta_ddot_of_model(eta, eta_dot, tau_b, np.zeros(3))])

    x0 = np.array([-0.6, 0.5, -0.4, 3.0, -2.0, 1.5])
    sol = solve_ivp(closed_loop, (0.0, 4.0), x0, rtol=1e-11, atol=1e-12, dense_output=True)
    t = np.linspace(0.0, 4.0, 2001)
    X = sol.sol(t).T
    e = X[:, :3] - eta_d
    nu = X[:, 3:] + SIGMA * e
    M = dynamics.M_matrix(X[:, :3], I_B)
    V = 0.5 * np.einsum("ni,nij,nj->n", nu, M, nu) + 0.5 * np.einsum("ni,ij,nj->n", e, K_0, e)
    assert np.all(np.diff(V) <= 1e-10 * V[0]), "V must be non-increasing"
    assert V[-1] < 1e-6 * V[0], "and decrease to zero (V_dot is negative definite in (nu, e))"


def test_sampled_flight_loses_its_attitude_energy():
    # the SO(3) plant sampled at 1 ms: the logged V_angular of a hover with an attitude error decays
    ctrl = PassivityController.tuned(mass=MASS, inertia=INERTIA)
    result = simulate(ctrl, planning.hover((0.0, 0.0, -1.0)), t_final=3.0, R0=rotations.rpy_to_R([0.5, -0.4, 0.3]))
    V = result.V_angular
    assert V.max() <= V[0] * (1 + 1e-9) and V[-1] < 1e-8 * V[0]


def hover_call(controller, *, psi=0.3, p=(0.4, -0.2, -1.0)):
    """Two kernel calls at a hover with zero error; returns the last command."""
    params, memory = controller.params, controller.initial_memory()
    kernel = getattr(controller.kernel, "__func__", controller.kernel)   # a class attribute binds
    ref = np.zeros(18)
    ref[0:3], ref[15] = p, psi
    R = np.ascontiguousarray(rotations.Rz(psi))
    width = sum(int(np.prod(s)) for _, s in controller.log_layout)
    cmd = np.zeros(4)
    for k in range(2):
        u_prev, cmd, log = cmd, np.zeros(4), np.zeros(width)
        status = kernel(k, k * 1e-3, 1e-3, np.array(p, dtype=float), np.zeros(3), R, np.zeros(3), ref, u_prev,
                        params, memory, cmd, log)
        assert status == 0
    return cmd


@pytest.mark.parametrize("estimator", [None, estimator_filters.butterworth(2, 5.0)], ids=["plain", "estimator"])
def test_equilibrium_hover_gives_m_g_and_zero_torque(estimator):
    cmd = hover_call(PassivityController.tuned(mass=MASS, inertia=INERTIA, estimator=estimator))
    assert cmd[0] == pytest.approx(MASS * dynamics.GRAVITY, rel=1e-14)
    np.testing.assert_allclose(cmd[1:], 0.0, atol=1e-12)


def test_tracks_the_template_trajectory():
    result = simulate(PassivityController.tuned(mass=MASS, inertia=INERTIA), planning.course_trajectory(),
                      t_final=25.0)
    assert result.completed
    assert np.abs(result.e_p).max() < 1e-4 and np.abs(result.e_p[-1]).max() < 1e-8


def test_tuned_gains_give_the_chosen_characteristic_polynomial():
    # J nu_dot + D nu + K e = 0, nu = e_dot + sigma e  ->  J s^2 + (J sigma + D) s + (D sigma + K)
    K, D = passivity_gains(3.0, 0.9, 1.2, 1.5, "position")
    assert (1.5 * 1.2 + D) / 1.5 == pytest.approx(2 * 0.9 * 3.0)
    assert (D * 1.2 + K) / 1.5 == pytest.approx(9.0)
    with pytest.raises(ValueError, match="sigma"):
        passivity_gains(3.0, 0.9, 5.4, 1.5, "position")


def test_in_loop_estimator_recovers_exercise_4_wrench_and_matches_the_offline_cascade():
    # exercise 4's conditions: model 1.5 kg, true 1.25 kg, 0.5 N along x and y, 0.2 N m about body z.
    # COURSE.md: f_hat -> [0.5, 0.5, -2.4525] N (= f_e + (m - m_true)(p_ddot - g e3) at rest).
    filt = estimator_filters.butterworth(2, 5.0)
    ctrl = PassivityController.tuned(mass=1.5, inertia=INERTIA, estimator=filt)
    result = simulate(ctrl, planning.course_trajectory(), t_final=25.0, plant=Plant(mass=1.25),
                      wrench=(0.5, 0.5, 0.0, 0.0, 0.0, 0.2))
    np.testing.assert_allclose(result.w_hat[-1, :3], [0.5, 0.5, -2.4525], atol=1e-6)
    eta = result.eta
    body_torque = np.linalg.solve(rotations.Q_matrix(eta[-1]).T, result.w_hat[-1, 3:])
    np.testing.assert_allclose(body_torque, [0.0, 0.0, 0.2], atol=1e-6)
    assert np.abs(result.e_p[-1]).max() < 1e-6, "the compensation removes the static error"
    # the same numbers from exercise 4's offline cascade on the flight's q and L (dynamics module)
    eta_dot = result.eta_dot
    q = dynamics.generalized_momentum(1.5, INERTIA, eta, result.v, eta_dot)
    C = dynamics.C_matrix(eta, eta_dot, INERTIA)
    L = np.concatenate([1.5 * dynamics.GRAVITY * dynamics.E3 - result.u_T[:, None] * result.R[:, :, 2],
                        np.einsum("nji,nj->ni", C, eta_dot)
                        + np.einsum("nji,nj->ni", rotations.Q_matrix(eta), result.tau)], axis=1)
    offline = estimation.cascade_estimate(q, L, 1e-3, filt.K)
    np.testing.assert_allclose(result.w_hat, offline, atol=1e-9)


def test_fast_descent_reports_the_mu_z_limit():
    plan = planning.RestToRest((0.0, 0.0, -10.0), (0.0, 0.0, -2.0), 2.2)
    result = simulate(PassivityController.tuned(mass=MASS, inertia=INERTIA), plan, t_final=3.0)
    assert result.status == h.STATUS_MU_Z_LIMIT and "mu_z >= g" in result.reason


def test_bad_options_are_named():
    with pytest.raises(TypeError, match="estimator"):
        PassivityController.tuned(mass=MASS, inertia=INERTIA, estimator=3)
    with pytest.raises(ValueError, match="coriolis_form"):
        PassivityController.tuned(mass=MASS, inertia=INERTIA, coriolis_form="other")
    with pytest.raises(ValueError, match="sigma"):
        PassivityController(mass=MASS, inertia=INERTIA, K_p=1.0, D_p=1.0, sigma_p=0.0, K_0=1.0, D_0=1.0, sigma=1.0)


def test_pure_python_twin_gives_the_same_flight():
    # the plain-Python path (simulate(jit=False)) runs the same equations, estimator included
    ctrl = PassivityController.tuned(mass=1.5, inertia=INERTIA, estimator=estimator_filters.butterworth(2, 5.0))
    options = dict(t_final=0.05, plant=Plant(mass=1.25), wrench=(0.5, 0.5, 0.0, 0.0, 0.0, 0.2),
                   R0=rotations.rpy_to_R([0.2, 0.1, 0.0]))
    fast = simulate(ctrl, planning.course_trajectory(), **options)
    slow = simulate(ctrl, planning.course_trajectory(), jit=False, **options)
    np.testing.assert_allclose(slow.u_cmd, fast.u_cmd, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(slow.w_hat, fast.w_hat, rtol=1e-10, atol=1e-12)

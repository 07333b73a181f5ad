"""Hierarchical controller (exercise 2): the numba RPY helpers against multirotor_lib.physics.dynamics, the
outer-loop inversion, the differentiating filter, equilibrium, tracking, feedback linearisation and
the singularity reports."""
import numpy as np
import pytest
import scipy.signal

from multirotor_lib.physics import dynamics, planning, rotations
from multirotor_lib.controllers import hierarchical as h
from multirotor_lib.controllers import rpy_cascade
from multirotor_lib.controllers.hierarchical import HierarchicalController
from multirotor_lib.sim.simulation import simulate

MASS, INERTIA = 1.2, (1.2416, 1.2416, 2 * 1.2416)        # exercise 5's vehicle (COURSE.md)
RNG = np.random.default_rng(2)
# a full (non-diagonal) inertia as well, so that no product of inertia is silently dropped
FULL_INERTIA = np.array([[0.9, 0.05, -0.02], [0.05, 1.1, 0.03], [-0.02, 0.03, 1.6]])


def random_states(n=20):
    eta = RNG.uniform([-np.pi, -1.4, -np.pi], [np.pi, 1.4, np.pi], size=(n, 3))
    return eta, RNG.normal(scale=2.0, size=(n, 3))


@pytest.mark.parametrize("I_b", [np.diag(INERTIA), FULL_INERTIA], ids=["course", "full"])
def test_numba_rpy_model_matches_dynamics_module(I_b):
    for eta, eta_dot in zip(*random_states()):
        np.testing.assert_allclose(rpy_cascade.rpy_Q(eta), rotations.Q_matrix(eta), atol=1e-14)
        np.testing.assert_allclose(rpy_cascade.rpy_Q_dot(eta, eta_dot), rotations.Q_dot(eta, eta_dot), atol=1e-14)
        np.testing.assert_allclose(rpy_cascade.rpy_Q_inv(eta), np.linalg.inv(rotations.Q_matrix(eta)), rtol=1e-10,
                                   atol=1e-10)
        np.testing.assert_allclose(rpy_cascade.rpy_M(eta, I_b), dynamics.M_matrix(eta, I_b), atol=1e-13)
        for course, form in ((False, "skew"), (True, "course")):
            C = dynamics.C_matrix(eta, eta_dot, I_b, form=form)
            np.testing.assert_allclose(rpy_cascade.rpy_C(eta, eta_dot, I_b, course), C, atol=1e-12)
            x = RNG.normal(size=3)
            np.testing.assert_allclose(rpy_cascade.rpy_C_times(eta, eta_dot, I_b, x, course), C @ x, atol=1e-12)
        np.testing.assert_allclose(rpy_cascade.rpy_M_times(eta, I_b, eta_dot), dynamics.M_matrix(eta, I_b) @ eta_dot,
                                   atol=1e-12)
        y = RNG.normal(size=3)
        np.testing.assert_allclose(rpy_cascade.rpy_C_transpose_times(eta, eta_dot, I_b, y),
                                   dynamics.C_matrix(eta, eta_dot, I_b).T @ y, atol=1e-12)


def test_numba_rpy_angles_match_rotations_module():
    for eta, _ in zip(*random_states()):
        R = rotations.rpy_to_R(eta)
        np.testing.assert_allclose(rpy_cascade.R_from_rpy(eta), R, atol=1e-14)
        np.testing.assert_allclose(rpy_cascade.rpy_from_R(R), rotations.R_to_rpy(R), atol=1e-12)
    assert rpy_cascade.wrap_angle(3 * np.pi / 2) == pytest.approx(-np.pi / 2)
    assert rpy_cascade.wrap_angle(-0.1) == pytest.approx(-0.1)


def test_outer_loop_inversion_realises_the_virtual_acceleration():
    # m mu = m g e3 - u_T R(phi_d, theta_d, psi_d) e3 must hold for any mu with mu_z < g
    g = dynamics.GRAVITY
    for _ in range(50):
        mu = RNG.normal(scale=5.0, size=3)
        mu[2] = min(mu[2], g - 0.5)
        psi_d = RNG.uniform(-np.pi, np.pi)
        u_T, phi_d, theta_d = h.thrust_and_attitude(mu, psi_d, MASS, g)
        R_d = rotations.rpy_to_R([phi_d, theta_d, psi_d])
        np.testing.assert_allclose(MASS * mu, MASS * g * dynamics.E3 - u_T * R_d[:, 2], atol=1e-11)


def test_differentiating_filter_follows_the_continuous_filter():
    # W(s) = w_f^2 / (s^2 + 2 zeta w_f s + w_f^2) on a sine: the discrete x, x_dot, x_ddot equal the
    # continuous filter's output and its derivatives (lsim of W, sW, s^2 W) to O(Ts^2)
    w_f, zeta, Ts = 40.0, 0.8, 1e-3
    t = np.arange(0.0, 2.0, Ts)
    u = np.sin(3.0 * t)
    x, x_dot, x_ddot = np.zeros_like(t), np.zeros_like(t), np.zeros_like(t)
    for k in range(1, t.size):
        x[k], x_dot[k], x_ddot[k] = rpy_cascade.lowpass_differentiator_step(x[k - 1], x_dot[k - 1], u[k - 1], u[k],
                                                                  w_f, zeta, Ts)
    den = [1.0, 2 * zeta * w_f, w_f ** 2]
    for num, discrete in (([w_f ** 2], x), ([w_f ** 2, 0.0], x_dot)):
        _, continuous, _ = scipy.signal.lsim((num, den), u, t)
        np.testing.assert_allclose(discrete, continuous, atol=2e-3 * np.abs(continuous).max())
    # after the transient: the derivatives of sin(3t), delayed by the filter's phase at 3 rad/s
    late = t > 1.0
    response = w_f ** 2 / ((3j) ** 2 + 2 * zeta * w_f * 3j + w_f ** 2)
    expected_rate = np.abs(response) * 3.0 * np.cos(3.0 * t + np.angle(response))
    np.testing.assert_allclose(x_dot[late], expected_rate[late], atol=5e-3)


def hover_call(controller, *, psi=0.3, p=(0.4, -0.2, -1.0)):
    """One kernel call at a hover with zero error (second sample, so the filter is running)."""
    params, memory = controller.params, controller.initial_memory()
    kernel = getattr(controller.kernel, "__func__", controller.kernel)   # a class attribute binds
    ref = np.zeros(18)
    ref[0:3], ref[15] = p, psi
    R = rotations.Rz(psi)
    width = sum(int(np.prod(s)) for _, s in controller.log_layout)
    for k in range(2):
        cmd, log = np.zeros(4), np.zeros(width)
        status = kernel(k, k * 1e-3, 1e-3, np.array(p, dtype=float), np.zeros(3), np.ascontiguousarray(R),
                        np.zeros(3), ref, np.zeros(4), params, memory, cmd, log)
        assert status == 0
    return cmd


def test_equilibrium_hover_gives_m_g_and_zero_torque():
    ctrl = HierarchicalController.tuned(mass=MASS, inertia=INERTIA)
    cmd = hover_call(ctrl)
    assert cmd[0] == pytest.approx(MASS * dynamics.GRAVITY, rel=1e-14)
    np.testing.assert_allclose(cmd[1:], 0.0, atol=1e-12)


def test_tracks_the_template_trajectory():
    ctrl = HierarchicalController.tuned(mass=MASS, inertia=INERTIA)
    result = simulate(ctrl, planning.course_trajectory(), t_final=25.0)
    assert result.completed
    assert np.abs(result.e_p).max() < 1e-4, "gentle trajectory, exact model: sub-0.1 mm tracking"
    assert np.abs(result.e_p[-1]).max() < 1e-8


def test_inner_loop_linearises_the_rpy_dynamics():
    # with the torque applied, the RPY model's eta_ddot = M^-1 (Q^T tau - C eta_dot) equals
    # nu = eta_d_ddot - K_e_dot e_eta_dot - K_e e_eta at every sample
    ctrl = HierarchicalController.tuned(mass=MASS, inertia=INERTIA)
    result = simulate(ctrl, planning.hover((0.0, 0.0, -1.0)), t_final=1.0,
                      R0=rotations.rpy_to_R([0.4, -0.3, 0.2]), w0=(0.5, 0.2, -0.3))
    eta, eta_dot = result.log["eta"], result.eta_dot
    M = dynamics.M_matrix(eta, INERTIA)
    C = dynamics.C_matrix(eta, eta_dot, INERTIA)
    rhs = np.einsum("nji,nj->ni", rotations.Q_matrix(eta), result.tau) - np.einsum("nij,nj->ni", C, eta_dot)
    eta_ddot = np.linalg.solve(M, rhs[..., None])[..., 0]
    nu = (result.eta_d_ddot - result.e_eta_dot @ ctrl.K_e_dot.T - result.e_eta @ ctrl.K_e.T)
    np.testing.assert_allclose(eta_ddot, nu, rtol=1e-9, atol=1e-9)


def test_fast_descent_reports_the_mu_z_limit_with_its_time():
    # 8 m down in 2.2 s: the plan's acceleration passes g at t_cross; mu_z follows it
    plan = planning.RestToRest((0.0, 0.0, -10.0), (0.0, 0.0, -2.0), 2.2)
    ctrl = HierarchicalController.tuned(mass=MASS, inertia=INERTIA)
    result = simulate(ctrl, plan, t_final=4.0)
    t = np.arange(4001) * 1e-3
    t_cross = t[np.argmax(plan.sample(t).a[:, 2] >= dynamics.GRAVITY)]
    assert result.status == h.STATUS_MU_Z_LIMIT and not result.completed
    assert "mu_z >= g" in result.reason and "t = " in result.reason
    t_stop = len(result.t) * 1e-3
    assert abs(t_stop - t_cross) < 0.05
    assert np.all(np.isfinite(result.u_cmd)), "the run stops before any NaN"


def test_measured_pitch_at_the_singularity_is_reported_at_once():
    ctrl = HierarchicalController.tuned(mass=MASS, inertia=INERTIA)
    result = simulate(ctrl, planning.hover((0.0, 0.0, -1.0)), t_final=1.0,
                      R0=rotations.rpy_to_R([0.0, np.radians(89.0), 0.0]))
    assert result.status == h.STATUS_PITCH_SINGULAR
    assert "t = 0.0000 s" in result.reason and "Q(eta) is singular" in result.reason


def test_desired_pitch_at_the_singularity_is_reported():
    # a dive with a dash: the thrust direction turns horizontal, theta_d -> 90 deg before mu_z = g
    plan = planning.RestToRest((0.0, 0.0, -10.0), (3.0, 3.0, -2.0), 2.0)
    result = simulate(HierarchicalController.tuned(mass=MASS, inertia=INERTIA), plan, t_final=2.0)
    assert result.status == h.STATUS_DESIRED_PITCH
    assert np.degrees(np.abs(result.eta_d[:, 1]).max()) > 80.0


def test_without_feedforward_the_filtered_derivatives_are_not_used():
    plan = planning.RestToRest((0.0, 0.0, -1.0), (2.0, 2.0, -2.0), 3.0)
    ctrl = HierarchicalController.tuned(mass=MASS, inertia=INERTIA, attitude_feedforward=False)
    result = simulate(ctrl, plan, t_final=3.0)
    np.testing.assert_array_equal(result.eta_d_dot[:, :2], 0.0)
    np.testing.assert_array_equal(result.eta_d_ddot[:, :2], 0.0)
    with_feedforward = simulate(HierarchicalController.tuned(mass=MASS, inertia=INERTIA), plan, t_final=3.0)
    assert np.abs(with_feedforward.eta_d_dot[:, :2]).max() > 0.01


def test_pure_python_twin_gives_the_same_flight():
    ctrl = HierarchicalController.tuned(mass=MASS, inertia=INERTIA)
    options = dict(t_final=0.05, R0=rotations.rpy_to_R([0.2, 0.1, 0.0]))
    fast = simulate(ctrl, planning.course_trajectory(), **options)
    slow = simulate(ctrl, planning.course_trajectory(), jit=False, **options)
    np.testing.assert_allclose(slow.u_cmd, fast.u_cmd, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("bad, message", [
    (dict(mass=-1.0), "mass"), (dict(K_p=-1.0), "K_p"), (dict(K_e_dot=[1.0, 2.0]), "K_e_dot"),
    (dict(max_pitch=np.pi / 2), "max_pitch"), (dict(filter_frequency=0.0), "filter_frequency"),
])
def test_bad_parameters_are_named(bad, message):
    options = dict(mass=MASS, inertia=INERTIA, K_p=9.0, K_v=6.0, K_e=225.0, K_e_dot=30.0)
    options.update(bad)
    with pytest.raises(ValueError, match=message):
        HierarchicalController(**options)
    with pytest.raises(TypeError, match="attitude_feedforward"):
        HierarchicalController.tuned(mass=MASS, inertia=INERTIA, attitude_feedforward=1)

"""The RPY model of the course: M = Q^T I_b Q, C = Q^T S(Q eta_dot) I_b Q + Q^T I_b Q_dot."""
import numpy as np
import pytest
import sympy as sp

from multirotor_lib.physics import dynamics

I_B = np.array([1.2416, 1.2416, 2 * 1.2416])  # the course's inertia [kg m^2]
RNG = np.random.default_rng(1)


@pytest.fixture(scope="module")
def symbolic():
    model = dynamics.rpy_model_symbolic()
    args = list(model["eta"]) + list(model["eta_dot"]) + list(model["I"])
    return model, {name: sp.lambdify(args, model[name], "numpy") for name in ("Q", "Q_dot", "M", "C", "C_course")}


def test_symbolic_and_numeric_models_agree(symbolic):
    _, f = symbolic
    for _ in range(10):
        eta, eta_dot = RNG.uniform(-1.4, 1.4, 3), RNG.normal(size=3)
        args = (*eta, *eta_dot, *I_B)
        assert np.allclose(f["M"](*args), dynamics.M_matrix(eta, I_B))
        assert np.allclose(f["C"](*args), dynamics.C_matrix(eta, eta_dot, I_B))
        assert np.allclose(f["C_course"](*args), dynamics.C_matrix(eta, eta_dot, I_B, form="course"))


def test_both_factorisations_give_the_same_coriolis_torque():
    for _ in range(10):
        eta, eta_dot = RNG.uniform(-1.4, 1.4, 3), RNG.normal(size=3)
        assert np.allclose(dynamics.C_matrix(eta, eta_dot, I_B) @ eta_dot,
                           dynamics.C_matrix(eta, eta_dot, I_B, form="course") @ eta_dot)


def test_rpy_model_matches_the_euler_equations():
    # M eta_ddot + C eta_dot = Q^T tau must reproduce I w_dot + w x I w = tau with w = Q eta_dot.
    from multirotor_lib.physics.rotations import Q_matrix, Q_dot
    I = np.diag(I_B)
    for _ in range(10):
        eta, eta_dot, tau = RNG.uniform(-1.2, 1.2, 3), RNG.normal(size=3), RNG.normal(size=3)
        eta_ddot = np.linalg.solve(dynamics.M_matrix(eta, I_B),
                                   Q_matrix(eta).T @ tau - dynamics.C_matrix(eta, eta_dot, I_B) @ eta_dot)
        w = Q_matrix(eta) @ eta_dot
        w_dot = Q_dot(eta, eta_dot) @ eta_dot + Q_matrix(eta) @ eta_ddot
        assert np.allclose(I @ w_dot + np.cross(w, I @ w), tau)


def test_symbolic_Q_dot_contains_cos_theta_not_cos_theta_dot(symbolic):
    # A public solution had cos(theta_dot) where cos(theta) belongs.
    model, _ = symbolic
    phi, theta, psi = model["eta"]
    dphi, dtheta, dpsi = model["eta_dot"]
    assert model["Q_dot"][0, 2] == -sp.cos(theta) * dtheta
    assert not model["Q_dot"].has(sp.cos(dtheta))


def test_M_dot_minus_2C_is_skew_symmetric_symbolically(symbolic):
    model, _ = symbolic
    eta, eta_dot = model["eta"], model["eta_dot"]
    M_dot = sum((model["M"].diff(eta[i]) * eta_dot[i] for i in range(3)), sp.zeros(3, 3))
    N = M_dot - 2 * model["C"]
    assert sp.simplify(N + N.T) == sp.zeros(3, 3)
    # With a spherical inertia the course's factorisation is skew too (S(w) I = I S(w)).
    Ixx, Iyy, Izz = model["I"]
    N_course = (M_dot - 2 * model["C_course"]).subs({Iyy: Ixx, Izz: Ixx})
    assert sp.simplify(N_course + N_course.T) == sp.zeros(3, 3)


def _M_dot_minus_2C(eta, eta_dot, form):
    h = 1e-6
    M_dot = (dynamics.M_matrix(eta + h * eta_dot, I_B) - dynamics.M_matrix(eta - h * eta_dot, I_B)) / (2 * h)
    return M_dot - 2 * dynamics.C_matrix(eta, eta_dot, I_B, form=form)


def test_M_dot_minus_2C_is_skew_symmetric_numerically():
    for _ in range(20):
        eta, eta_dot = RNG.uniform(-1.4, 1.4, 3), RNG.normal(size=3)
        N = _M_dot_minus_2C(eta, eta_dot, "skew")
        assert np.abs(N + N.T).max() < 1e-6


def test_course_form_is_only_passive_along_eta_dot():
    # Finding: with I_xx = I_yy != I_zz the course's C gives eta_dot^T (M_dot - 2C) eta_dot = 0
    # but M_dot - 2C is not skew-symmetric, so M_dot != C + C^T (which the estimator needs).
    eta, eta_dot = np.array([0.3, -0.4, 0.2]), np.array([0.5, 0.7, -0.9])
    N = _M_dot_minus_2C(eta, eta_dot, "course")
    assert abs(eta_dot @ N @ eta_dot) < 1e-6
    assert np.abs(N + N.T).max() > 1e-2


def test_vectorised_matrices_match_single_samples():
    etas, rates = RNG.uniform(-1, 1, (5, 3)), RNG.normal(size=(5, 3))
    C = dynamics.C_matrix(etas, rates, I_B)
    assert C.shape == (5, 3, 3)
    assert np.allclose(C[2], dynamics.C_matrix(etas[2], rates[2], I_B))
    q = dynamics.generalized_momentum(1.5, I_B, etas, rates, rates)
    assert q.shape == (5, 6)
    assert np.allclose(q[2, 3:], dynamics.M_matrix(etas[2], I_B) @ rates[2])


def test_bad_inertia_is_rejected():
    with pytest.raises(ValueError, match="I_b"):
        dynamics.M_matrix([0, 0, 0], [1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match="I_b"):
        dynamics.M_matrix([0, 0, 0], np.ones((2, 2)))


def test_coriolis_form_difference_is_the_gyroscopic_torque_in_eta_space():
    # (C - C_course)^T eta_dot = -Q^T (w x I_b w), w = Q eta_dot: zero along the flight only for a
    # spherical inertia (or no rotation), so the two forms give the estimator different L
    from multirotor_lib.physics.rotations import Q_matrix
    I = np.diag(I_B)
    for _ in range(10):
        eta, eta_dot = RNG.uniform(-1.4, 1.4, 3), RNG.normal(size=3)
        w = Q_matrix(eta) @ eta_dot
        expected = -Q_matrix(eta).T @ np.cross(w, I @ w)
        assert np.allclose(dynamics.coriolis_form_difference(eta, eta_dot, I_B), expected)
        assert np.allclose(dynamics.coriolis_form_difference(eta, eta_dot, (2.0, 2.0, 2.0)), 0.0)
    etas, rates = RNG.uniform(-1, 1, (4, 3)), RNG.normal(size=(4, 3))
    batch = dynamics.coriolis_form_difference(etas, rates, I_B)
    assert batch.shape == (4, 3) and np.allclose(batch[1], dynamics.coriolis_form_difference(etas[1], rates[1], I_B))


def test_each_rotation_helper_matches_the_symbolic_model(symbolic):
    # one numpy version (arrays of samples) and one numba version (one sample) of Q, Q_dot, Q^-1, skew
    from multirotor_lib.physics import rotations
    from multirotor_lib.controllers import kernel_math, rpy_cascade
    model, f = symbolic
    args = list(model["eta"]) + list(model["eta_dot"]) + list(model["I"])
    Q_inv = sp.lambdify(args, model["Q"].inv(), "numpy")
    eta, eta_dot = RNG.uniform(-1.4, 1.4, (6, 3)), RNG.normal(size=(6, 3))
    symbolic_values = {name: np.array([fn(*e, *d, *I_B) for e, d in zip(eta, eta_dot)])
                       for name, fn in (("Q", f["Q"]), ("Q_dot", f["Q_dot"]), ("Q_inv", Q_inv))}
    numpy_values = {"Q": rotations.Q_matrix(eta), "Q_dot": rotations.Q_dot(eta, eta_dot), "Q_inv": rotations.Q_inv(eta)}
    numba_values = {"Q": [rpy_cascade.rpy_Q(e) for e in eta],
                    "Q_dot": [rpy_cascade.rpy_Q_dot(e, d) for e, d in zip(eta, eta_dot)],
                    "Q_inv": [rpy_cascade.rpy_Q_inv(e) for e in eta]}
    for name, expected in symbolic_values.items():
        np.testing.assert_allclose(numpy_values[name], expected, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(np.array(numba_values[name]), expected, atol=1e-12, err_msg=name)
    # the skew matrix: numpy stack, sympy, and the numba cross product it stands for
    w, x = RNG.normal(size=(6, 3)), RNG.normal(size=(6, 3))
    np.testing.assert_allclose((rotations.hat(w) @ x[..., None])[..., 0], np.cross(w, x), atol=1e-14)
    np.testing.assert_allclose([kernel_math.cross(a, b) for a, b in zip(w, x)], np.cross(w, x), atol=1e-14)
    a, b, c = sp.symbols("a b c")
    assert rotations.hat(sp.Matrix([a, b, c])) * sp.Matrix([1, 2, 3]) == sp.Matrix([a, b, c]).cross(sp.Matrix([1, 2, 3]))

"""Rotations and RPY kinematics (course conventions, COURSE.md 'Conventions')."""
import numpy as np
import pytest

from multirotor_lib.physics import rotations as rot

RNG = np.random.default_rng(0)


def random_eta(n):
    return np.column_stack([RNG.uniform(-np.pi, np.pi, n), RNG.uniform(-1.5, 1.5, n), RNG.uniform(-np.pi, np.pi, n)])


def test_hat_is_cross_product_and_vee_inverts_it():
    for _ in range(10):
        a, b = RNG.normal(size=3), RNG.normal(size=3)
        assert np.allclose(rot.hat(a) @ b, np.cross(a, b))
        assert np.allclose(rot.vee(rot.hat(a)), a)
        assert np.allclose(rot.hat(a), -rot.hat(a).T)


def test_rpy_is_Rz_Ry_Rx_and_round_trips():
    for eta in random_eta(20):
        R = rot.rpy_to_R(eta)
        assert np.allclose(R, rot.Rz(eta[2]) @ rot.Ry(eta[1]) @ rot.Rx(eta[0]))
        assert np.allclose(rot.R_to_rpy(R), eta)


def test_small_roll_tilts_body_y_downwards():
    # FRD/NED: positive roll rotates the right wing (body +y) down (towards world +z).
    y_b = rot.rpy_to_R([0.1, 0.0, 0.0])[:, 1]
    assert y_b[2] > 0


def test_Q_maps_rpy_rates_to_body_rates():
    # omega_b = vee(R^T R_dot), computed by finite differences of R(eta(t)).
    for eta in random_eta(10):
        eta_dot = RNG.normal(size=3)
        h = 1e-6
        R_dot = (rot.rpy_to_R(eta + h * eta_dot) - rot.rpy_to_R(eta - h * eta_dot)) / (2 * h)
        omega = rot.vee(rot.rpy_to_R(eta).T @ R_dot)
        assert np.allclose(rot.Q_matrix(eta) @ eta_dot, omega, atol=1e-7)
        assert np.allclose(rot.omega_to_eta_dot(eta, omega), eta_dot, atol=1e-6)


def test_Q_dot_is_the_time_derivative_of_Q():
    for eta in random_eta(10):
        eta_dot = RNG.normal(size=3)
        h = 1e-6
        numeric = (rot.Q_matrix(eta + h * eta_dot) - rot.Q_matrix(eta - h * eta_dot)) / (2 * h)
        assert np.allclose(rot.Q_dot(eta, eta_dot), numeric, atol=1e-7)


def test_Q_is_vectorised_over_samples():
    etas = random_eta(7)
    stacked = rot.Q_matrix(etas)
    assert stacked.shape == (7, 3, 3)
    assert np.allclose(stacked[3], rot.Q_matrix(etas[3]))


@pytest.mark.parametrize("theta", [np.pi / 2, -np.pi / 2])
def test_rpy_singularity_is_reported(theta):
    eta = [0.2, theta, 0.1]
    with pytest.raises(rot.SingularAttitudeError, match="singularity"):
        rot.Q_inv(eta)
    with pytest.raises(rot.SingularAttitudeError, match="singularity"):
        rot.R_to_rpy(rot.rpy_to_R(eta))
    # The explicit flag returns an attitude with the same rotation.
    eta_alt = rot.R_to_rpy(rot.rpy_to_R(eta), allow_singular=True)
    assert np.allclose(rot.rpy_to_R(eta_alt), rot.rpy_to_R(eta), atol=1e-6)


def test_bad_inputs_name_the_argument():
    with pytest.raises(ValueError, match="eta"):
        rot.rpy_to_R([0.0, 1.0])
    with pytest.raises(ValueError, match="eta"):
        rot.Q_matrix([np.nan, 0.0, 0.0])
    with pytest.raises(ValueError, match="not a rotation"):
        rot.check_rotation(2 * np.eye(3))


def test_projection_to_SO3_repairs_drift_and_keeps_handedness():
    R = rot.rpy_to_R([0.3, 0.2, -0.5])
    drifted = R + 1e-3 * RNG.normal(size=(3, 3))
    P = rot.project_to_SO3(drifted)
    assert np.allclose(P.T @ P, np.eye(3)) and np.isclose(np.linalg.det(P), 1.0)
    assert np.abs(P - R).max() < 5e-3
    reflection = np.diag([1.0, 1.0, -1.0])
    assert np.isclose(np.linalg.det(rot.project_to_SO3(reflection)), 1.0)


def test_attitude_error_angle():
    assert np.isclose(rot.attitude_error_angle(rot.Rx(np.radians(178)), np.eye(3)), np.radians(178))

"""Tests of multirotor_lib.physics.attitude_planning: the 2024/25 template's plan (COURSE.md, "The 2024/25 edition").

Position (0, 0, -1) -> (1, 1, -4) m and attitude I -> Rz(pi) Ry(pi/4) Rx(pi/4) about the fixed axis of
R_0^T R_f, both on the 7th-order rest-to-rest law over 20 s, then a 10 s hold.
"""
import numpy as np
import pytest

from multirotor_lib.physics import attitude_planning as ap
from multirotor_lib.physics.planning import polynomial_time_law
from multirotor_lib.physics.rotations import R_to_rpy, Rx, Ry, Rz, vee

R_F = Rz(np.pi) @ Ry(np.pi / 4) @ Rx(np.pi / 4)
PLAN = ap.tilted_hover_trajectory()
T = np.linspace(0.0, 30.0, 3001)
REF = PLAN.sample(T)


def test_boundary_conditions_rest_to_rest():
    start, end, hold = 0, np.searchsorted(T, 20.0), -1
    assert np.allclose(REF.p[start], [0, 0, -1]) and np.allclose(REF.p[end], [1, 1, -4])
    assert np.allclose(REF.R[start], np.eye(3)) and np.allclose(REF.R[end], R_F) and np.allclose(REF.R[hold], R_F)
    for k in (start, end, hold):
        for x in (REF.v, REF.a, REF.omega, REF.omega_dot):
            assert np.allclose(x[k], 0, atol=1e-12)
    assert np.allclose(REF.R[end:], R_F) and np.allclose(REF.p[end:], [1, 1, -4])
    rpy = REF.rpy
    assert np.allclose([R_to_rpy(REF.R[i]) for i in (0, 700, 1500)], rpy[[0, 700, 1500]])
    roll, pitch, yaw = np.degrees(R_to_rpy(REF.R[-1]))
    assert roll == pytest.approx(45) and pitch == pytest.approx(45) and abs(yaw) == pytest.approx(180)


def test_attitude_turns_about_the_fixed_axis_on_the_7th_order_law():
    k, theta_f = PLAN.attitude.axis, PLAN.attitude.angle
    k_ref, theta_ref = ap.axis_angle(R_F)
    assert np.allclose(k, k_ref) and theta_f == pytest.approx(theta_ref)
    assert np.allclose(ap.rotation_about(k, theta_f), R_F)
    law = polynomial_time_law(T, duration=20.0, order=7)
    attitude = PLAN.attitude.sample(T)
    assert np.allclose(attitude.theta, theta_f * law[:, 0]) and np.allclose(attitude.theta_dot, theta_f * law[:, 1])
    for i in (100, 700, 1500):
        axis, angle = ap.axis_angle(REF.R[i])            # R_0 = I: R_d itself is Rot(k, theta)
        assert np.allclose(axis, k) and angle == pytest.approx(attitude.theta[i])
    # body rates along the same axis: w_d = k theta_dot, w_d_dot = k theta_ddot
    assert np.allclose(REF.omega, np.outer(attitude.theta_dot, k))
    assert np.allclose(REF.omega_dot, np.outer(attitude.theta_ddot, k))


def test_omega_d_matches_a_finite_difference_of_R_d():
    """w_d = vee(R_d^T R_d_dot) with R_d_dot by central differences; w_d_dot by differences of w_d."""
    h = 1e-4
    for t in (1.0, 5.0, 10.0, 13.7, 19.0):
        ref = PLAN.sample(np.array([t - h, t, t + h]))
        R_dot = (ref.R[2] - ref.R[0]) / (2 * h)
        assert np.allclose(vee(ref.R[1].T @ R_dot), ref.omega[1], atol=1e-7), t
        assert np.allclose((ref.omega[2] - ref.omega[0]) / (2 * h), ref.omega_dot[1], atol=1e-7), t
        assert np.allclose((ref.p[2] - ref.p[0]) / (2 * h), ref.v[1], atol=1e-7), t


def test_the_plan_from_a_non_identity_start():
    """R_d = R_0 Rot(k, theta): the body rates stay along k, as w_d = R_d^T R_0 k theta_dot says."""
    R_0 = Rz(0.4) @ Rx(-0.3)
    attitude = ap.FixedAxisAttitude(R_0, R_F, 10.0)
    ref = attitude.sample(np.array([0.0, 4.0, 4.0 + 1e-5, 10.0]))
    assert np.allclose(ref.R[0], R_0) and np.allclose(ref.R[-1], R_F)
    R_dot = (ref.R[2] - ref.R[1]) / 1e-5
    assert np.allclose(vee(ref.R[1].T @ R_dot), ref.omega[1], atol=1e-4)
    assert np.allclose(ref.omega[1] / np.linalg.norm(ref.omega[1]), attitude.axis)


def test_table_layout():
    table = REF.table()
    assert table.shape == (T.size, ap.POSE_REFERENCE_WIDTH)
    columns = ap.POSE_REFERENCE_COLUMNS
    assert np.allclose(table[:, columns["p_d"]], REF.p) and np.allclose(table[:, columns["a_d"]], REF.a)
    assert np.allclose(table[1500, columns["R_d"]].reshape(3, 3), REF.R[1500])
    assert np.allclose(table[:, columns["w_d_dot"]], REF.omega_dot)
    assert not table.flags.writeable


def test_rotation_angle_of_the_template_attitude():
    """R_0^T R_f turns by 163.16 deg: below pi, so its axis is unique."""
    assert np.degrees(PLAN.attitude.angle) == pytest.approx(163.158, abs=1e-3)


def test_no_attitude_motion_and_bad_arguments():
    still = ap.FixedAxisAttitude(np.eye(3), np.eye(3), 5.0).sample(np.array([0.0, 2.0, 6.0]))
    assert np.allclose(still.R, np.eye(3)) and np.allclose(still.omega, 0)
    with pytest.raises(ValueError, match="R_end is not a rotation matrix"):
        ap.FixedAxisAttitude(np.eye(3), 2 * np.eye(3), 5.0)
    with pytest.raises(ValueError, match="duration must be a positive number"):
        ap.FixedAxisAttitude(np.eye(3), R_F, -1.0)
    with pytest.raises(ValueError, match="order must be one of"):
        ap.FixedAxisAttitude(np.eye(3), R_F, 1.0, order=4)
    with pytest.raises(TypeError, match="position must be a planning.RestToRest"):
        ap.PosePlan((0, 0, 0), ap.FixedAxisAttitude(np.eye(3), R_F, 1.0))
    with pytest.raises(ValueError, match="axis must be a unit 3-vector"):
        ap.rotation_about([1.0, 1.0, 0.0], 0.3)

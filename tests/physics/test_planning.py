"""Rest-to-rest polynomial planning: boundary conditions per order, holds, derivatives, bad input."""
import numpy as np
import pytest

from multirotor_lib.physics import planning


@pytest.mark.parametrize("order", planning.ORDERS)
def test_boundary_conditions_per_order(order):
    T = 3.0
    law = planning.polynomial_time_law(np.array([0.0, T]), duration=T, order=order)
    np.testing.assert_allclose(law[:, 0], [0.0, 1.0], atol=1e-12)
    n_zero = (order - 1) // 2          # 3: velocity; 5: + acceleration; 7: + jerk
    np.testing.assert_allclose(law[:, 1:1 + n_zero], 0.0, atol=1e-12)
    if n_zero < 4:                     # the first free derivative does NOT vanish at the start
        assert abs(law[0, 1 + n_zero]) > 1e-3


@pytest.mark.parametrize("order", planning.ORDERS)
def test_derivatives_match_finite_differences(order):
    T, h = 2.0, 1e-5
    t = np.linspace(0.1, 1.9, 7)
    law = planning.polynomial_time_law(t, duration=T, order=order)
    plus = planning.polynomial_time_law(t + h, duration=T, order=order)
    minus = planning.polynomial_time_law(t - h, duration=T, order=order)
    np.testing.assert_allclose((plus[:, :4] - minus[:, :4]) / (2 * h), law[:, 1:5], rtol=1e-6, atol=1e-6)


def test_known_coefficients_textbook():
    # Siciliano et al., Robotics, sec. 4.2.1: cubic 3t^2 - 2t^3; quintic 10t^3 - 15t^4 + 6t^5
    np.testing.assert_allclose(planning.time_law_coefficients(3), [0, 0, 3, -2])
    np.testing.assert_allclose(planning.time_law_coefficients(7), [0, 0, 0, 0, 35, -84, 70, -20])


def test_course_trajectory_endpoints_hold_and_yaw():
    t = np.arange(0.0, 30.0 + 1e-9, 1e-3)
    ref = planning.course_trajectory().sample(t)
    np.testing.assert_allclose(ref.p[0], [0.0, 0.0, -1.0])
    after = t >= 20.0
    np.testing.assert_allclose(ref.p[after], np.tile([1.0, 1.0, -4.0], (after.sum(), 1)), atol=1e-12)
    for name in ("v", "a", "j", "s"):
        assert np.all(getattr(ref, name)[t > 20.0] == 0.0), name
    np.testing.assert_allclose(ref.psi[-1], np.radians(20.0))
    assert np.all(ref.psi_dot[t > 20.0] == 0.0)
    # symmetric law: half-way at t = 10 s, peak speed there
    k = np.argmin(abs(t - 10.0))
    np.testing.assert_allclose(ref.p[k], [0.5, 0.5, -2.5], atol=1e-12)
    assert np.argmax(np.linalg.norm(ref.v, axis=1)) == k
    table = ref.table()
    assert table.shape == (t.size, planning.REFERENCE_WIDTH)
    np.testing.assert_array_equal(table[:, planning.REFERENCE_COLUMNS["a_d"]], ref.a)
    np.testing.assert_array_equal(table[:, planning.REFERENCE_COLUMNS["psi_d_ddot"]], ref.psi_ddot)


def test_start_time_rests_before():
    ref = planning.rest_to_rest(np.array([0.0, 0.5, 1.0, 3.0]), (0, 0, 0), (1, 0, 0), duration=2.0,
                                t_start=1.0)
    np.testing.assert_allclose(ref.p[:, 0], [0.0, 0.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(ref.v[:3], 0.0)


def test_hover_is_constant():
    ref = planning.hover((1.0, 2.0, -3.0), psi=0.3).sample(np.linspace(0, 5, 11))
    np.testing.assert_allclose(ref.p, np.tile([1.0, 2.0, -3.0], (11, 1)))
    assert np.all(ref.v == 0) and np.all(ref.psi == 0.3)


@pytest.mark.parametrize("duration", [0.0, -1.0, np.nan])
def test_bad_duration_is_a_clear_error(duration):
    with pytest.raises(ValueError, match="duration must be a positive"):
        planning.RestToRest((0, 0, 0), (1, 1, 1), duration)
    with pytest.raises(ValueError, match="duration"):
        planning.polynomial_time_law(np.array([0.0]), duration=duration)


def test_bad_order_and_points():
    with pytest.raises(ValueError, match="order must be one of"):
        planning.polynomial_time_law(np.array([0.0]), duration=1.0, order=4)
    with pytest.raises(ValueError, match="p_end must be a finite 3-vector"):
        planning.RestToRest((0, 0, 0), (1, np.inf, 0), 1.0)


def test_sampled_reference_refuses_another_grid():
    ref = planning.course_trajectory().sample(np.linspace(0, 1, 11))
    assert ref.sample(np.linspace(0, 1, 11)) is ref
    with pytest.raises(ValueError, match="another time grid"):
        ref.sample(np.linspace(0, 2, 11))


def test_planner_limit_duration():
    # peak |s''| of the rest-to-rest laws: 6 (cubic, at the ends), 10/sqrt(3) (quintic), 7.513 (order 7)
    assert planning.peak_time_law_acceleration(3) == pytest.approx(6.0)
    assert planning.peak_time_law_acceleration(5) == pytest.approx(10 / np.sqrt(3))
    T = planning.minimum_duration(8.0, 0.8 * 9.81)
    t = np.linspace(0.0, T, 20001)
    a = planning.RestToRest((0, 0, -10), (0, 0, -2), T).sample(t).a[:, 2]
    assert a.max() == pytest.approx(0.8 * 9.81, rel=1e-6)
    with pytest.raises(ValueError, match="a_max"):
        planning.minimum_duration(8.0, 0.0)

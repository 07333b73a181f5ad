"""Exercise 2's comparison harness (multirotor_lib.experiments.comparison): matched closed loops, metrics, tables."""
import numpy as np
import pytest

from multirotor_lib.experiments import comparison, scenarios
from multirotor_lib import course
from multirotor_lib.physics import planning, rotations
from multirotor_lib.experiments.comparison import Flight, LoopDesign
from multirotor_lib.physics.dynamics import GRAVITY
from multirotor_lib.sim.simulation import simulate


def test_matched_tuning_gives_the_same_linear_position_loop():
    # a 1 cm vertical step at hover (no tilt needed): the three controllers share the linearised
    # position loop s^2 + 2 zeta_p omega_p s + omega_p^2, so all follow its step response
    flight = Flight(name="step", plan=planning.hover((0.0, 0.0, -1.0)), t_final=3.0)
    tuning = LoopDesign(omega_a=60.0, filter_frequency=200.0)
    curves = []
    for kind in comparison.THREE:
        ctrl = comparison.make_controller(kind, tuning=tuning)
        curves.append(simulate(ctrl, flight.plan, t_final=3.0, p0=(0.0, 0.0, -0.99)).e_p[:, 2])
    t = np.arange(3001) * 1e-3
    expected = 0.01 * (1 + 3.0 * t) * np.exp(-3.0 * t)      # critically damped, omega_p = 3 rad/s
    for curve in curves:
        np.testing.assert_allclose(curve, expected, atol=2e-5)


def test_hover_metrics_are_exact():
    flight = Flight(name="hover", plan=planning.hover((0.0, 0.0, -1.0)), t_final=2.0)
    row = comparison.run(flight, "passivity").metrics
    mg = course.TEMPLATE_QUADROTOR.mass * GRAVITY
    assert row.outcome == "completed" and row.t_stop is None
    assert row.peak_thrust == pytest.approx(mg) and row.min_thrust == pytest.approx(mg)
    assert row.total_thrust == pytest.approx(mg * 2.001), "integral of the held command over 2001 samples"
    assert row.rms_position_error == 0.0 and row.peak_torque == 0.0


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="kind"):
        comparison.make_controller("lqr")
    with pytest.raises(TypeError, match="tuning"):
        comparison.make_controller("geometric", tuning={"omega_p": 3})
    with pytest.raises(TypeError, match="flight"):
        comparison.run("hover", "geometric")


def test_the_three_controllers_are_built_from_one_design():
    design = LoopDesign(omega_p=2.0, omega_a=12.0)
    geometric = comparison.make_controller("geometric", tuning=design)
    m, I_b = course.TEMPLATE_QUADROTOR.mass, course.TEMPLATE_QUADROTOR.I_b
    np.testing.assert_allclose(geometric.K_p, m * 4.0 * np.eye(3))
    np.testing.assert_allclose(geometric.K_v, 2.0 * 2.0 * m * np.eye(3))
    np.testing.assert_allclose(geometric.K_R, 144.0 * I_b)
    np.testing.assert_allclose(geometric.K_w, 2.0 * 12.0 * I_b)
    assert geometric.mode == "ideal" and geometric.initial_thrust == pytest.approx(m * GRAVITY)
    for kind in comparison.CONTROLLERS:
        assert comparison.make_controller(kind, tuning=design).mass == m


def test_attitude_error_angles_agree_with_the_single_sample_angle():
    rng = np.random.default_rng(3)
    eta = rng.uniform(-1.2, 1.2, (50, 3))
    R = np.stack([rotations.rpy_to_R(e) for e in eta])
    R_d = np.stack([rotations.rpy_to_R(e) for e in eta[::-1]])
    angles = rotations.attitude_error_angles(R, R_d)
    np.testing.assert_allclose(angles, [rotations.attitude_error_angle(a, b) for a, b in zip(R, R_d)], atol=1e-12)
    np.testing.assert_allclose(rotations.attitude_error_angles(R, R), 0.0, atol=1e-7)   # arccos near 1: ~sqrt(eps)
    flipped = np.stack([rotations.Rx(np.radians(178.0))] * 2)
    np.testing.assert_allclose(rotations.attitude_error_angles(flipped, np.stack([np.eye(3)] * 2)), np.radians(178.0))
    with pytest.raises(ValueError, match="R and R_d"):
        rotations.attitude_error_angles(np.eye(3), np.eye(3))


def test_tables_show_one_row_per_run():
    runs = comparison.compare(Flight(name="hover", plan=planning.hover(), t_final=0.5))
    table = comparison.MetricsTable(r.metrics for r in runs)
    text = str(table)
    assert "peak u_T [N]" in text and "variant" not in text, "no empty variant column"
    assert len(text.splitlines()) == 2 + 3 and len(table) == 3
    assert table._repr_html_().count("<tr>") == 1 + 3
    assert [r.kind for r in runs] == list(comparison.THREE)


def test_names_no_longer_clash_with_modules():
    # the harness's design and metrics are not named like the tuning and metrics modules
    assert not hasattr(comparison, "Tuning") and not hasattr(comparison, "Metrics")
    assert not hasattr(scenarios, "Tuning") and not hasattr(scenarios, "Metrics")

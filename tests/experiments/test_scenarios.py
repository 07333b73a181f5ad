"""The claims of exercise 2's seven scenarios (COURSE.md, exercise 2).

The scenarios run in their fast form (as in CI); each test asserts the behaviour the notebook's
claims table states."""
import numpy as np
import pytest

from multirotor_lib import course
from multirotor_lib.experiments import scenarios
from multirotor_lib.experiments.comparison import THREE
from multirotor_lib.controllers import hierarchical as h
from multirotor_lib.physics.dynamics import GRAVITY

RPY_BASED = ("hierarchical", "passivity")


@pytest.fixture(scope="module")
def results():
    return {n: scenarios.run_scenario(n, fast=True) for n in scenarios.SCENARIOS}


def test_scenario_1_all_three_track(results):
    result = results[1]
    assert [r.kind for r in result.runs] == list(THREE)
    for r in result.runs:
        assert r.metrics.outcome == "completed"
        assert r.metrics.peak_position_error < 1e-4 and r.metrics.final_position_error < 1e-6


def test_scenario_2_degradation_and_recovery(results):
    result = results[2]
    predicted = result.facts["predicted_error"]
    np.testing.assert_allclose(predicted, [0.5 / 13.5, 0.5 / 13.5, -0.25 * GRAVITY / 13.5])
    for kind in RPY_BASED:
        np.testing.assert_allclose(result.get(kind).result.e_p[-1], predicted, rtol=1e-3)
    np.testing.assert_allclose(result.get("geometric", "template mode").result.e_p[-1], predicted, rtol=1e-3)
    ideal = result.get("geometric", "").result.e_p[-1]
    assert np.abs(ideal[:2]).min() > 1.5 * predicted[0], "model-based feedforward with the wrong mass"
    recovered = result.get("passivity+estimator")
    assert recovered.metrics.final_position_error < 1e-6
    np.testing.assert_allclose(result.facts["final_estimate"][:3], [0.5, 0.5, -2.4525], atol=1e-5)


def test_scenario_3_and_5_share_one_cause(results):
    # with the 88 deg pitch guard moved to 89.9 deg the dive stops on scenario 5's mu_z >= g report
    facts = results[3].facts
    guarded = results[3].get("hierarchical").metrics.t_stop
    assert facts["unguarded_status"] == h.STATUS_MU_Z_LIMIT
    assert 0.0 < facts["unguarded_t_stop"] - guarded < 0.01 and facts["unguarded_t_stop"] <= facts["t_cross"]


def test_singularity_sweep_shows_the_growth_near_90_deg():
    spinning, still = scenarios.singularity_sweep(yaw_rate=2.0), scenarios.singularity_sweep(yaw_rate=0.0)
    theta = np.radians(spinning["pitches"])
    secant = 1.0 / np.cos(theta)
    # phi_dot = r tan(theta), psi_dot = r / cos(theta) for a body yaw rate r at zero roll
    np.testing.assert_allclose(spinning["eta_dot"], np.stack([2.0 * np.tan(theta), 0 * theta, 2.0 * secant], 1),
                               atol=1e-9)
    near = slice(-4, None)
    slope = lambda y: np.polyfit(np.log(secant[near]), np.log(y[near]), 1)[0]
    assert slope(np.linalg.norm(spinning["eta_dot"], axis=1)) == pytest.approx(1.0, abs=0.02)
    # hierarchical: the rate's share of the torque is I_b Q_dot eta_dot = (0, I_yy r^2 tan theta, 0) - K_w-like damping
    rate_part = spinning["hierarchical"] - still["hierarchical"]
    np.testing.assert_allclose(rate_part[:, 1], course.TEMPLATE_QUADROTOR.inertia[1] * 4.0 * np.tan(theta), rtol=1e-6)
    assert slope(np.linalg.norm(spinning["passivity"], axis=1)) == pytest.approx(2.0, abs=0.1), \
        "Q^-T times a damping term ~ 1/cos"
    geometric = np.linalg.norm(spinning["geometric"] - still["geometric"], axis=1)
    assert geometric.max() < 1.01 * geometric.min(), "geometric: the rate's torque does not depend on the pitch"


def test_scenario_7_inertia_error(results):
    result = results[7]
    assert [r.metrics.outcome for r in result.runs] == ["completed"] * len(result.runs)
    assert result.get("geometric", "model +30 %").flight.plant_inertia == course.TEMPLATE_QUADROTOR.inertia
    assert result.get("geometric", "model +30 %").result.e_p.shape[0] == 3001
    for label in result.facts["labels"][1:]:
        hierarchical, passivity = result.facts["hierarchical"][label][0], result.facts["passivity"][label][0]
        assert hierarchical > 0.1, "a 30 % model error must move the attitude by a visible amount"
        assert 0.85 < passivity / hierarchical < 1.15, "same forcing, same deviation: passivity is no more robust"
    exact = result.get("hierarchical", "exact model")
    # arccos of a trace near 3 resolves ~1e-6 deg: the floor of the metric, far below the deviations
    assert scenarios.attitude_deviation(exact, exact).max() < 1e-5


def test_products_of_inertia_keep_the_matrix_valid():
    J = scenarios.products_of_inertia(course.TEMPLATE_QUADROTOR.inertia, 0.3)
    assert np.allclose(J, J.T) and np.all(np.linalg.eigvalsh(J) > 0)
    assert J[0, 1] == pytest.approx(0.3 * 1.2416) and J[0, 2] == pytest.approx(0.3 * np.sqrt(2) * 1.2416)


def test_scenario_3_rpy_singularity_versus_geometric(results):
    result = results[3]
    t_cross = result.facts["t_cross"]
    assert 0.2 < t_cross < 0.5
    for kind in RPY_BASED:
        r = result.get(kind)
        assert r.metrics.outcome == "singularity" and r.result.status == h.STATUS_DESIRED_PITCH
        assert r.metrics.t_stop <= t_cross
    geometric = result.get("geometric").metrics
    assert geometric.outcome == "completed" and result.facts["geometric_max_tilt"] > 110.0
    assert geometric.min_thrust > 0.0 and geometric.final_position_error < 1e-3


def test_scenario_4_thrust_versus_attitude_error(results):
    facts = results[4].facts
    angles = np.radians(facts["angles"])
    mg = course.TEMPLATE_QUADROTOR.mass * GRAVITY
    for kind in RPY_BASED:
        np.testing.assert_allclose(facts[f"{kind}_first_thrust"], mg)
        assert np.all(np.diff(facts[f"{kind}_peak_thrust"]) > 0), "peak thrust grows with the error"
    np.testing.assert_allclose(facts["geometric_first_thrust"], mg * np.cos(angles), atol=1e-9)
    large = angles >= np.radians(150)
    assert np.all(facts["geometric_peak_thrust"][large] < facts["hierarchical_peak_thrust"][large])
    for r in results[4].runs:
        if r.kind == "geometric":
            res = r.result
            norm_A = np.linalg.norm(res.A, axis=1)
            cosine = np.einsum("ni,ni->n", res.R_d[:, :, 2], res.R[:, :, 2])
            np.testing.assert_allclose(res.u_T_now, norm_A * cosine, rtol=1e-9, atol=1e-9)


def test_scenario_5_planner_limit(results):
    result = results[5]
    fast_label, limited_label = result.variants
    t_cross = result.facts[fast_label]["t_cross"]
    for kind in RPY_BASED:
        r = result.get(kind, fast_label)
        assert r.result.status == h.STATUS_MU_Z_LIMIT and abs(r.metrics.t_stop - t_cross) < 0.02
    assert result.get("geometric", fast_label).metrics.min_thrust < 0.0, "only with negative thrust"
    assert result.facts[limited_label]["t_cross"] is None
    for kind in THREE:
        m = result.get(kind, limited_label).metrics
        assert m.outcome == "completed" and m.peak_position_error < 1e-2 and m.min_thrust > 0.0


def test_scenario_6_time_scale_separation(results):
    result = results[6]
    ratios = result.facts["ratios"]
    assert ratios[0] >= 5 and ratios[-1] <= 1
    rms_ff, rms_no_ff = [], []
    for ratio in ratios:
        variant = f"omega_a/omega_p = {ratio:g}"
        with_ff = result.get("hierarchical", variant).metrics
        assert with_ff.outcome == "completed" and with_ff.peak_position_error < 0.05
        rms_ff.append(with_ff.rms_position_error)
        rms_no_ff.append(result.get("hierarchical", variant + ", no feedforward").metrics)
        assert result.get("geometric", variant).metrics.outcome == "completed"
    assert np.all(np.diff(rms_ff) > 0), "a slower inner loop costs accuracy"
    assert rms_no_ff[0].outcome == "completed" and rms_no_ff[0].peak_position_error < 0.1
    assert rms_no_ff[-1].outcome != "completed", "no separation, no feedforward: the cascade fails"


def test_tables_show_one_row_per_run(results):
    table = results[4].table
    text = str(table)
    assert "peak u_T [N]" in text and "variant" in text
    assert len(text.splitlines()) == 2 + len(results[4].runs)
    html = table._repr_html_()
    assert html.count("<tr>") == 1 + len(results[4].runs)
    assert "variant" not in str(results[1].table), "no empty variant column"


def test_figures_draw_one_line_per_run_and_mark_the_stops(results):
    import matplotlib.pyplot as plt
    result = results[3]
    fig = scenarios.plot_scenario(result)
    first = fig.axes[0]
    solid = [line for line in first.lines if line.get_marker() in ("None", "")]
    crosses = [line for line in first.lines if line.get_marker() == "x"]
    assert len(solid) == len(result.runs)
    assert len(crosses) == sum(r.metrics.outcome != "completed" for r in result.runs) == 2
    plt.close(fig)
    fig = scenarios.plot_bandwidth_sweep(results[6])
    assert len([line for line in fig.axes[0].lines if line.get_marker() == "o"]) == 3
    plt.close(fig)
    fig = scenarios.plot_thrust_versus_attitude_error(results[4])
    assert len(fig.axes) == 2
    plt.close(fig)
    fig = scenarios.plot_inertia_deviation(results[7])
    assert len(fig.axes[0].lines) == 3 and len(fig.axes[1].patches) == 3 * (len(results[7].facts["labels"]) - 1)
    plt.close(fig)
    with pytest.raises(ValueError, match="quantities"):
        scenarios.plot_runs(result.runs, quantities=("speed",))


def test_scenario_run_and_number_checks():
    with pytest.raises(ValueError, match="number"):
        scenarios.run_scenario(8)


def test_scenario_flights_are_the_documented_ones():
    assert scenarios.scenario_flight(2).plant_mass == 1.25
    assert scenarios.scenario_flight(4, roll_error=90.0).initial_rpy[0] == pytest.approx(np.pi / 2)
    plan = scenarios.scenario_flight(5, descent_peak=0.8).plan
    t = np.linspace(0.0, plan.duration, 5001)
    assert plan.sample(t).a[:, 2].max() == pytest.approx(0.8 * GRAVITY, rel=1e-5)
    with pytest.raises(ValueError, match="number"):
        scenarios.scenario_flight(0)

"""Exercise 3's figure functions (multirotor_lib.plotting.surface): each draws what it is given, and only that."""
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from multirotor_lib.physics import aero, airframe, estimation, estimator_filters, planning
from multirotor_lib.experiments import flightlog
from multirotor_lib.plotting import surface
from multirotor_lib.sim import simulation  # noqa: E402
from multirotor_lib.controllers.geometric import GeometricController  # noqa: E402


@pytest.fixture(scope="module")
def descent():
    octo = airframe.octocopter(0.4)
    ground = aero.ground_plane(0.12, z_ground=0.0)
    plan = planning.RestToRest((0.0, 0.0, -1.0), (0.0, 0.0, -0.15), 2.0)
    return simulation.simulate(GeometricController.lee_2010(mode="ideal"), plan, t_final=3.0,
                               rotor_hook=aero.rotor_hook(octo, ground, kappa=0.02))


def test_thrust_gain_draws_percent_gains_on_a_log_axis():
    z = np.linspace(1.0, 8.0, 30)
    one, two = aero.ground_effect_ratio(z, 1.0), aero.ground_effect_ratio(z, 0.5)
    fig = surface.plot_thrust_gain(z, {"a": one, "b": two}, dashed=("b",), marks={"mark": 2.0}, title="t")
    ax = fig.axes[0]
    a, b, mark = ax.lines
    np.testing.assert_allclose(a.get_ydata(), 100 * (one - 1))
    assert a.get_linestyle() == "-" and b.get_linestyle() == "--"
    assert list(mark.get_xdata()) == [2.0, 2.0] and ax.get_yscale() == "log" and ax.get_title() == "t"
    plt.close(fig)


def test_tilt_moment_is_drawn_in_degrees():
    phi = np.radians([-5.0, 0.0, 5.0])
    fig = surface.plot_tilt_moment(phi, {"ground": np.array([0.1, 0.0, -0.1])})
    np.testing.assert_allclose(fig.axes[0].lines[0].get_xdata(), [-5.0, 0.0, 5.0])
    plt.close(fig)


def test_descent_force_and_ledge_figures_draw_the_flight(descent):
    fig = surface.plot_ground_descent(descent, predicted_height=0.2, weight=42.6, height_limits=(0, 0.6))
    height = fig.axes[0].lines[0]
    np.testing.assert_array_equal(height.get_ydata(), -descent.p[:, 2])
    np.testing.assert_array_equal(fig.axes[1].lines[1].get_ydata(), descent.u_T_applied)
    assert fig.axes[0].get_ylim() == (0, 0.6)
    plt.close(fig)
    log = flightlog.from_simulation(descent, inputs="commanded")
    estimate = estimation.estimate_wrench(log, estimator_filters.butterworth(2, 5.0))
    added = aero.aerodynamic_wrench(descent)
    fig = surface.plot_surface_force(descent.t, added, estimate, estimate_label="estimate")
    truth, estimated = fig.axes[0].lines
    np.testing.assert_array_equal(truth.get_ydata(), added[:, 2])
    assert estimated.get_label() == "estimate" and "ground" in truth.get_label()
    plt.close(fig)
    fig = surface.plot_ledge_hover(descent)
    np.testing.assert_allclose(fig.axes[1].lines[0].get_ydata(), 1000 * descent.p[:, 0])
    plt.close(fig)


def test_ceiling_stiffness_marks_the_gain_and_the_critical_distance():
    h = np.linspace(0.1, 0.6, 20)
    fig = surface.plot_ceiling_stiffness(h, 1.0 / h, k_p_z=5.0, h_crit=0.2)
    curve, gain, critical = fig.axes[0].lines
    assert list(gain.get_ydata()) == [5.0, 5.0] and list(critical.get_xdata()) == [0.2, 0.2]
    plt.close(fig)

"""Lee, Leok and McClamroch (CDC 2010), case I: the reference, the paper's rotor map, the bound
of its attractiveness result, and the closed loop of the project's controller on the helix."""
import numpy as np
import pytest

from multirotor_lib.physics import lee2010, planning, rotations
from multirotor_lib.controllers.geometric import GeometricController
from multirotor_lib.sim.simulation import simulate

HELIX = lee2010.EllipticHelix()


def test_helix_is_the_paper_formula_and_its_derivatives_are_consistent():
    t = np.linspace(0.0, 2.0, 2001)
    ref = HELIX.sample(t)
    expected = np.column_stack([0.4 * t, 0.4 * np.sin(np.pi * t), 0.6 * np.cos(np.pi * t)])
    np.testing.assert_allclose(ref.p, expected, atol=1e-15)
    np.testing.assert_allclose(ref.psi, np.pi * t)
    # each derivative is the numerical derivative of the one before (central differences)
    h = t[1] - t[0]
    for lower, upper in ((ref.p, ref.v), (ref.v, ref.a), (ref.a, ref.j), (ref.j, ref.s)):
        numeric = (lower[2:] - lower[:-2]) / (2 * h)
        scale = np.abs(upper).max() + 1.0
        assert np.abs(numeric - upper[1:-1]).max() < 1e-4 * scale
    # b1_d = [cos pi t, sin pi t, 0] is the controller's x_c = [cos psi_d, sin psi_d, 0]
    np.testing.assert_allclose(np.cos(ref.psi), np.cos(np.pi * t), atol=1e-12)


def test_rotor_map_is_the_wrench_of_four_rotors_on_the_body_axes():
    A = lee2010.rotor_allocation()
    d, c = lee2010.ARM, lee2010.C_TAU_F
    # rotor i at p_i, thrust f_i along -b3: moment p_i x (-f_i e3) = f_i [-p_y, p_x, 0]
    positions = np.array([[d, 0, 0], [0, d, 0], [-d, 0, 0], [0, -d, 0]])
    moments = np.cross(positions, [0.0, 0.0, -1.0])
    np.testing.assert_allclose(A[1:3], moments[:, :2].T, atol=1e-15)
    np.testing.assert_allclose(A[3], [-c, c, -c, c])
    assert np.linalg.matrix_rank(A) == 4


def test_attractiveness_bound_at_178_degrees():
    # 2 k_R (2 - Psi(0)) / lambda_max(J) with Psi(0) = 1 - cos(178 deg)
    psi0 = 1 - np.cos(np.radians(178.0))
    by_hand = np.sqrt(2 * 8.81 * (2 - psi0) / 0.1377)
    assert lee2010.attractiveness_rate_bound(np.radians(178.0)) == pytest.approx(by_hand, rel=1e-12)
    assert lee2010.attractiveness_rate_bound(np.radians(178.0)) == pytest.approx(0.279, abs=5e-4)
    assert lee2010.attractiveness_rate_bound(np.pi) == pytest.approx(0.0, abs=1e-6)


@pytest.fixture(scope="module")
def case_one():
    return simulate(GeometricController.lee_2010(mode="ideal"), HELIX, t_final=6.0,
                    p0=(0.0, 0.0, 0.0), R0=np.eye(3))


def test_case_one_converges_within_a_few_seconds(case_one):
    r = case_one
    assert r.completed
    error = np.linalg.norm(r.e_p, axis=1)
    assert error[0] == pytest.approx(0.6)               # x(0) = 0, x_d(0) = [0, 0, 0.6]
    assert error[r.t >= 3.0].max() < 2e-3
    assert r.Psi[0] < 1.0 and np.all(r.Psi[1:] < r.Psi[0])
    assert r.Psi[r.t >= 2.0].max() < 1e-6


def test_case_one_residual_is_the_sample_and_hold():
    # the paper's law is continuous; at Ts the residual tracking error is O(Ts)
    ctrl = GeometricController.lee_2010(mode="ideal")
    residual = []
    for Ts in (1e-3, 5e-4):
        r = simulate(ctrl, HELIX, t_final=6.0, Ts=Ts, p0=(0.0, 0.0, 0.0), R0=np.eye(3))
        residual.append(np.abs(r.e_p[r.t >= 4.0]).max())
    assert residual[1] / residual[0] == pytest.approx(0.5, abs=0.05)


def test_flip_starts_inside_the_attractiveness_region():
    lee = GeometricController.lee_2010()
    r = simulate(lee, planning.hover((0.0, 0.0, 0.0)), t_final=0.01, R0=rotations.Rx(np.radians(178.0)))
    assert np.linalg.norm(r.e_w[0]) < lee2010.attractiveness_rate_bound(np.radians(178.0))


def test_plot_lee_case_draws_four_panels(case_one):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from multirotor_lib.plotting.flight import plot_lee_case
    fig = plot_lee_case(case_one.until(1.0))
    assert len(fig.axes) == 4
    plt.close(fig)

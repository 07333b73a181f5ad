"""Ground and ceiling effect (exercise 3): formulas against hand computations, far field,
domain errors, the rotor-level gains against the closed forms, and the sign of the tilt moment."""
import numpy as np
import pytest

from multirotor_lib.physics import aero, airframe
from multirotor_lib.physics.dynamics import GRAVITY
from multirotor_lib.protocol import RotorHook


# ---------------------------------------------------------------------------------------------
# single rotor, Cheeseman & Bennett: 1 / (1 - (rho / 4z)^2)

def test_single_rotor_hand_values():
    # rho = 1: z = 0.5 -> (1/2)^2 = 1/4 -> 1/(3/4) = 4/3
    #          z = 1   -> (1/4)^2 = 1/16 -> 16/15
    #          z = 2   -> (1/8)^2 = 1/64 -> 64/63 = 1.01587 (one diameter: +1.6 %, COURSE.md)
    ratios = aero.ground_effect_ratio([0.5, 1.0, 2.0], 1.0)
    np.testing.assert_allclose(ratios, [4 / 3, 16 / 15, 64 / 63], rtol=1e-14)
    assert ratios.shape == (3,)
    assert 0.0158 < aero.ground_effect_ratio(0.2, 0.1) - 1 < 0.0160


def test_single_rotor_scalar_in_scalar_out_and_shape_kept():
    assert isinstance(aero.ground_effect_ratio(1.0, 1.0), float)
    assert aero.ground_effect_ratio(np.full((2, 3), 1.0), 1.0).shape == (2, 3)


def test_single_rotor_depends_on_z_over_rho_only():
    # the formula is dimensionless in z / rho: scaling both leaves the ratio unchanged
    z = np.linspace(0.3, 5.0, 20)
    np.testing.assert_allclose(aero.ground_effect_ratio(z, 1.0), aero.ground_effect_ratio(0.12 * z, 0.12))


def test_single_rotor_far_field_tends_to_one_and_decreases():
    z = np.geomspace(0.3, 1e4, 200)
    r = aero.ground_effect_ratio(z, 1.0)
    assert np.all(np.diff(r) < 0), "the gain must shrink with height"
    assert r[-1] - 1 < 1e-8                     # (1/4e4)^2 = 6.25e-10
    assert np.all(r > 1)


def test_height_for_gain_inverts_the_ratio():
    # gain 1.6 %: z = (rho/4) sqrt(1.016/0.016) = 0.25 * 7.969 rho = 1.992 rho -- "about one diameter"
    z = aero.ground_effect_height_for_gain(0.016, 0.1)
    assert z == pytest.approx(0.1992, abs=1e-4)
    assert aero.ground_effect_ratio(z, 0.1) == pytest.approx(1.016, rel=1e-12)


@pytest.mark.parametrize("z", [0.25, 0.1, 0.0, [1.0, 0.25]])
def test_single_rotor_refuses_heights_at_or_below_rho_over_4(z):
    with pytest.raises(ValueError, match=r"z \(rotor height above the ground\)"):
        aero.ground_effect_ratio(z, 1.0)


def test_single_rotor_refuses_negative_and_non_finite_heights():
    with pytest.raises(ValueError, match="negative"):
        aero.ground_effect_ratio(-1.0, 1.0)
    with pytest.raises(ValueError, match="finite"):
        aero.ground_effect_ratio([1.0, np.nan], 1.0)
    with pytest.raises(TypeError, match="z"):
        aero.ground_effect_ratio("high", 1.0)


@pytest.mark.parametrize("rho", [0.0, -0.1, np.inf])
def test_single_rotor_refuses_bad_radius(rho):
    with pytest.raises(ValueError, match="rho"):
        aero.ground_effect_ratio(1.0, rho)


# ---------------------------------------------------------------------------------------------
# multirotor, Sanchez-Cuevas, Heredia & Ollero 2017

def test_multirotor_hand_values():
    # z = 1, rho = 1, d = sqrt(96): d^2 + 4z^2 = 100 -> 100^1.5 = 1000; 2 d^2 + 4 z^2 = 196 -> 196^1.5 = 2744
    # own 1/16 = 0.0625, neighbours 1/1000 = 0.001, diagonal 0.5/2744 = 0.000182216
    # sum 0.063682216 -> ratio 1 / 0.936317784 = 1.0680135
    d = np.sqrt(96.0)
    expected = 1 / (1 - 1 / 16 - 1 / 1000 - 0.5 / 2744)
    assert expected == pytest.approx(1.0680135, abs=1e-7)
    assert aero.multirotor_ground_effect_ratio(1.0, 1.0, d) == pytest.approx(expected, rel=1e-14)
    # body term with K_b = 1, b = sqrt(12): b^2 + 4 = 16 -> 64; 2 K_b z rho^2 / 64 = 1/32
    # sum 0.094932216 -> 1 / 0.905067784 = 1.1048896
    with_body = aero.multirotor_ground_effect_ratio(1.0, 1.0, d, K_b=1.0, b=np.sqrt(12.0))
    assert with_body == pytest.approx(1 / (1 - 1 / 16 - 1 / 1000 - 0.5 / 2744 - 1 / 32), rel=1e-14)
    assert with_body == pytest.approx(1.1048896, abs=1e-7)


def test_multirotor_exceeds_single_rotor_and_tends_to_it_when_rotors_are_far_apart():
    z = np.linspace(0.3, 3.0, 30)
    single = aero.ground_effect_ratio(z, 1.0)
    assert np.all(aero.multirotor_ground_effect_ratio(z, 1.0, 3.0) > single)
    np.testing.assert_allclose(aero.multirotor_ground_effect_ratio(z, 1.0, 1e5), single, rtol=1e-12)


def test_multirotor_far_field():
    assert aero.multirotor_ground_effect_ratio(1e4, 1.0, 2.5, K_b=2.0) - 1 < 1e-8


def test_multirotor_domain_errors():
    with pytest.raises(ValueError, match="rho/4"):
        aero.multirotor_ground_effect_ratio(0.25, 1.0, 2.5)
    # z = 0.3 > rho/4 but rotors only 0.01 apart: own (1/1.2)^2 = 0.694, neighbours 0.3/0.36^1.5 = 1.39
    # -> the denominator is negative: refused, not a negative "ratio"
    with pytest.raises(ValueError, match="denominator"):
        aero.multirotor_ground_effect_ratio(0.3, 1.0, 0.01)
    with pytest.raises(ValueError, match=r"d \(distance between neighbouring rotors\)"):
        aero.multirotor_ground_effect_ratio(1.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="K_b"):
        aero.multirotor_ground_effect_ratio(1.0, 1.0, 2.5, K_b=-1.0)
    with pytest.raises(ValueError, match="negative"):
        aero.multirotor_ground_effect_ratio(-2.0, 1.0, 2.5)


# ---------------------------------------------------------------------------------------------
# ceiling: 1 / (1 - (1/k1) (rho / (z + k2))^2)

def test_ceiling_hand_values():
    # rho = 0.1, z = 0.1, k1 = 3, k2 = 0: (1)^2 / 3 -> 1 / (2/3) = 1.5
    assert aero.ceiling_effect_ratio(0.1, 0.1, k1=3.0, k2=0.0) == pytest.approx(1.5, rel=1e-14)
    # k2 = 0.1 m: (0.1/0.2)^2 / 3 = 1/12 -> 12/11
    assert aero.ceiling_effect_ratio(0.1, 0.1, k1=3.0, k2=0.1) == pytest.approx(12 / 11, rel=1e-14)
    # k1 = 2, k2 = 0.05, z = [0.15, 0.45]: (0.1/0.2)^2/2 = 1/8 -> 8/7; (0.1/0.5)^2/2 = 1/50 -> 50/49
    np.testing.assert_allclose(aero.ceiling_effect_ratio([0.15, 0.45], 0.1, k1=2.0, k2=0.05), [8 / 7, 50 / 49])


def test_ceiling_far_field_and_monotone():
    z = np.geomspace(0.1, 1e3, 100)
    r = aero.ceiling_effect_ratio(z, 0.1)
    assert np.all(np.diff(r) < 0) and np.all(r > 1)
    assert r[-1] - 1 < 1e-8


def test_ceiling_domain_errors():
    with pytest.raises(ValueError, match="negative"):
        aero.ceiling_effect_ratio(-0.01, 0.1)
    # k1 = 3, k2 = 0: the denominator vanishes at z = rho / sqrt(3) = 0.0577 m
    aero.ceiling_effect_ratio(0.058, 0.1, k1=3.0, k2=0.0)
    with pytest.raises(ValueError, match=r"rho/sqrt\(k1\) - k2"):
        aero.ceiling_effect_ratio(0.0577, 0.1, k1=3.0, k2=0.0)
    with pytest.raises(ValueError, match="k1"):
        aero.ceiling_effect_ratio(1.0, 0.1, k1=0.0)
    with pytest.raises(ValueError, match="rho"):
        aero.ceiling_effect_ratio(1.0, -0.1)


# ---------------------------------------------------------------------------------------------
# ceiling: the negative spring and the critical distance

def test_ceiling_stiffness_is_m_g_times_derivative_of_inverse_ratio():
    m, rho, k1, k2 = 1.5, 0.12, 2.5, 0.02
    z = np.linspace(0.12, 0.6, 9)
    step = 1e-6
    inverse = lambda h: 1 / aero.ceiling_effect_ratio(h, rho, k1=k1, k2=k2)   # noqa: E731
    numeric = m * GRAVITY * (inverse(z + step) - inverse(z - step)) / (2 * step)
    np.testing.assert_allclose(aero.ceiling_negative_stiffness(z, rho, mass=m, k1=k1, k2=k2), numeric, rtol=1e-6)


def test_ceiling_critical_distance_cancels_k_p():
    # 2 m g rho^2 / (k1 k_p) = 2 * 2 * 9.81 * 0.0144 / (3 * 30) = 0.0062784 -> cube root 0.184480 m
    z_crit = aero.ceiling_critical_distance(mass=2.0, k_p_z=30.0, rho=0.12, k1=3.0, k2=0.0)
    assert z_crit == pytest.approx(0.184480, abs=1e-6)
    assert aero.ceiling_negative_stiffness(z_crit, 0.12, mass=2.0, k1=3.0, k2=0.0) == pytest.approx(30.0)
    assert aero.ceiling_critical_distance(mass=2.0, k_p_z=30.0, rho=0.12, k1=3.0, k2=0.05) == \
        pytest.approx(z_crit - 0.05)


def test_ground_hover_equilibrium_floats_above_set_point():
    m, k_p, rho = 1.2, 20.0, 0.1
    ratio = lambda h: aero.ground_effect_ratio(h, rho)   # noqa: E731
    h = aero.hover_equilibrium_distance(0.15, mass=m, k_p_z=k_p, thrust_ratio=ratio, surface="ground")
    assert h > 0.15
    # the force balance r(h) (m g + k_p (z_d - h)) = m g holds
    assert ratio(h) * (m * GRAVITY + k_p * (0.15 - h)) == pytest.approx(m * GRAVITY, rel=1e-10)
    # far from the ground the offset vanishes
    far = aero.hover_equilibrium_distance(5.0, mass=m, k_p_z=k_p, thrust_ratio=ratio, surface="ground")
    assert far - 5.0 < 1e-4


def test_ceiling_hover_equilibrium_disappears_below_the_critical_set_point():
    m, k_p, rho, k1, k2 = 2.0, 30.0, 0.12, 3.0, 0.0
    ratio = lambda h: aero.ceiling_effect_ratio(h, rho, k1=k1, k2=k2)   # noqa: E731
    z_crit = aero.ceiling_critical_distance(mass=m, k_p_z=k_p, rho=rho, k1=k1, k2=k2)
    # set point whose equilibrium is exactly z_crit: z_d = z_crit + m g rho^2 / (k_p k1 (z_crit + k2)^2)
    z_d_min = z_crit + m * GRAVITY * rho ** 2 / (k_p * k1 * (z_crit + k2) ** 2)
    h = aero.hover_equilibrium_distance(1.01 * z_d_min, mass=m, k_p_z=k_p, thrust_ratio=ratio, surface="ceiling")
    assert z_crit < h < 1.01 * z_d_min
    assert ratio(h) * (m * GRAVITY + k_p * (h - 1.01 * z_d_min)) == pytest.approx(m * GRAVITY, rel=1e-9)
    with pytest.raises(ValueError, match="pulls the vehicle into the ceiling"):
        aero.hover_equilibrium_distance(0.99 * z_d_min, mass=m, k_p_z=k_p, thrust_ratio=ratio, surface="ceiling")


def test_hover_equilibrium_argument_errors():
    ratio = lambda h: aero.ground_effect_ratio(h, 0.1)   # noqa: E731
    with pytest.raises(ValueError, match="surface"):
        aero.hover_equilibrium_distance(0.2, mass=1.0, k_p_z=10.0, thrust_ratio=ratio, surface="wall")
    with pytest.raises(ValueError, match="k_p_z"):
        aero.hover_equilibrium_distance(0.2, mass=1.0, k_p_z=-10.0, thrust_ratio=ratio, surface="ground")
    with pytest.raises(TypeError, match="thrust_ratio"):
        aero.hover_equilibrium_distance(0.2, mass=1.0, k_p_z=10.0, thrust_ratio=1.1, surface="ground")


# ---------------------------------------------------------------------------------------------
# rotor-level gains (numba) against the closed forms

def test_ground_gain_of_level_square_layout_is_the_sanchez_cuevas_formula():
    # four rotors on a square: two neighbours at d, one diagonal at sqrt(2) d -- the paper's layout
    frame = airframe.quadrotor_x(0.25)
    d = frame.neighbour_distance
    assert d == pytest.approx(0.25 * np.sqrt(2))
    rho = 0.1
    for height in (0.05, 0.1, 0.3, 1.0):
        positions = aero.rotor_world_positions(frame, position=(1.0, -2.0, -height))
        for K_b in (0.0, 1.5):
            gain = aero.ground_plane(rho, z_ground=0.0, neighbour_images=True, K_b=K_b)
            ratios = aero.rotor_thrust_ratios(gain, positions)
            # b = distance rotor -> centre = arm length = d / sqrt(2), the formula's default
            expected = aero.multirotor_ground_effect_ratio(height, rho, d, K_b=K_b)
            np.testing.assert_allclose(ratios, expected, rtol=1e-12)


def test_ground_gain_own_image_is_the_single_rotor_formula_at_each_rotor_height():
    frame = airframe.octocopter(0.4)
    positions = aero.rotor_world_positions(frame, position=(0.0, 0.0, 2.0), eta=(0.2, -0.1, 0.7))
    gain = aero.ground_plane(0.12, z_ground=2.5, neighbour_images=False)
    np.testing.assert_allclose(aero.rotor_thrust_ratios(gain, positions),
                               aero.ground_effect_ratio(2.5 - positions[:, 2], 0.12), rtol=1e-14)


def test_ground_gain_counts_all_octocopter_images():
    # an octocopter has 7 other rotors, at 2 l sin(k pi / 8), k = 1..7: more images than the square formula
    frame = airframe.octocopter(0.4)
    rho, h = 0.12, 0.2
    ratios = aero.rotor_thrust_ratios(aero.ground_plane(rho, z_ground=h), aero.rotor_world_positions(frame))
    separations = 2 * 0.4 * np.sin(np.arange(1, 8) * np.pi / 8)
    s = (rho / (4 * h)) ** 2 + np.sum(rho ** 2 * 2 * h / (4 * (separations ** 2 + 4 * h ** 2) ** 1.5))
    np.testing.assert_allclose(ratios, 1 / (1 - s), rtol=1e-12)
    assert np.all(ratios > aero.multirotor_ground_effect_ratio(h, rho, frame.neighbour_distance))


def test_ceiling_and_ledge_gains_match_the_formulas():
    frame = airframe.quadrotor_plus(0.3)
    positions = aero.rotor_world_positions(frame, position=(0.05, 0.0, -1.0), eta=(0.0, 0.15, 0.0))
    ceiling = aero.ceiling_plane(0.1, z_ceiling=-1.25, k1=2.0, k2=0.01)
    np.testing.assert_allclose(aero.rotor_thrust_ratios(ceiling, positions),
                               aero.ceiling_effect_ratio(positions[:, 2] + 1.25, 0.1, k1=2.0, k2=0.01))
    step = aero.ledge(0.1, z_ledge=-0.7, x_edge=0.0)
    ratios = aero.rotor_thrust_ratios(step, positions)
    over = positions[:, 0] < 0.0
    assert over.sum() == 1                          # the rear rotor only (x = 0.05 - 0.3 cos 0.15)
    np.testing.assert_allclose(ratios[over], aero.ground_effect_ratio(-0.7 - positions[over, 2], 0.1))
    np.testing.assert_allclose(ratios[~over], 1.0, atol=1e-7)   # ground 1000 m below


def test_rotor_gains_refuse_contact():
    frame = airframe.quadrotor_x(0.25)
    low = aero.rotor_world_positions(frame, position=(0.0, 0.0, -0.02))
    with pytest.raises(ValueError, match="rho/4"):
        aero.rotor_thrust_ratios(aero.ground_plane(0.1, z_ground=0.0), low)
    with pytest.raises(ValueError, match="drawn into the ceiling"):
        aero.rotor_thrust_ratios(aero.ceiling_plane(0.1, z_ceiling=-0.03), low)
    with pytest.raises(ValueError, match="above it"):          # a rotor above the ceiling plane
        aero.rotor_thrust_ratios(aero.ceiling_plane(0.1, z_ceiling=0.0), low)
    with pytest.raises(ValueError, match="rho/4"):
        aero.rotor_thrust_ratios(aero.ledge(0.1, z_ledge=0.0, x_edge=1.0), low)


def test_rotor_gain_constructors_check_arguments():
    with pytest.raises(ValueError, match="rho"):
        aero.ground_plane(0.0)
    with pytest.raises(TypeError, match="neighbour_images"):
        aero.ground_plane(0.1, neighbour_images=1)
    with pytest.raises(ValueError, match="k1"):
        aero.ceiling_plane(0.1, z_ceiling=-2.0, k1=-1.0)
    with pytest.raises(ValueError, match="x_edge"):
        aero.ledge(0.1, z_ledge=0.0, x_edge=np.nan)
    with pytest.raises(ValueError, match=r"shape \(n, 3\)"):
        aero.rotor_thrust_ratios(aero.ground_plane(0.1), np.zeros((4, 2)))


# ---------------------------------------------------------------------------------------------
# static tilt moment: its sign

def test_tilt_moment_hand_value_quadrotor_plus_roll():
    # quadrotor +, l = 0.25, ground 0.5 m below the centre, rho = 0.1, own images, roll 30 deg:
    # right rotor (0, l, 0) -> world z = l sin 30 = 0.125 (lower): height 0.375, r = 1/(1 - (0.1/1.5)^2) = 225/224
    # left rotor: height 0.625, r = 1/(1 - 0.04^2) = 625/624; front and rear stay at 0.5
    # tau_x = sum(-y_i T_i) = -0.25 (225/224 - 625/624) = -7.1543e-4 N m (thrust per rotor 1 N)
    frame = airframe.quadrotor_plus(0.25)
    result = aero.tilt_moment(frame, (np.radians(30), 0.0, 0.0), 0.5, rho=0.1, neighbour_images=False)
    assert result.tau_b[0] == pytest.approx(-0.25 * (225 / 224 - 625 / 624), rel=1e-12)
    assert result.tau_b[0] == pytest.approx(-7.1543e-4, abs=1e-8)
    np.testing.assert_allclose(result.tau_b[1:], 0.0, atol=1e-15)
    np.testing.assert_allclose(np.sort(0.5 - result.rotor_positions[:, 2]), [0.375, 0.5, 0.5, 0.625])


@pytest.mark.parametrize("preset", ["quadrotor_x", "quadrotor_plus", "hexarotor", "octocopter"])
@pytest.mark.parametrize("neighbour_images", [False, True])
def test_ground_moment_restores_and_ceiling_moment_destabilises(preset, neighbour_images):
    frame = airframe.PRESETS[preset](0.3)
    for axis in (0, 1):                       # roll, then pitch
        for angle in (0.15, -0.15):
            eta = np.zeros(3)
            eta[axis] = angle
            ground = aero.tilt_moment(frame, eta, 0.4, rho=0.1, neighbour_images=neighbour_images)
            ceiling = aero.tilt_moment(frame, eta, 0.4, rho=0.1, surface="ceiling")
            # roll right wing down (phi > 0) -> tau_x < 0 near the ground (rolls back) ...
            assert ground.tau_b[axis] * angle < 0, f"{preset}: ground effect must oppose the tilt {eta}"
            # ... and tau_x > 0 near the ceiling (rolls further)
            assert ceiling.tau_b[axis] * angle > 0, f"{preset}: ceiling effect must increase the tilt {eta}"
            # the lowest rotor gains most near the ground, the highest near the ceiling
            z = ground.rotor_positions[:, 2]             # NED: the lowest rotor has the largest z
            assert ground.ratios[np.argmax(z)] == ground.ratios.max()
            assert ceiling.ratios[np.argmin(z)] == ceiling.ratios.max()


def test_level_vehicle_has_no_moment_and_gains_thrust():
    frame = airframe.octocopter(0.3)
    result = aero.tilt_moment(frame, np.zeros(3), 0.3, rho=0.1, thrust_per_rotor=2.0, kappa=0.02,
                              neighbour_images=False)
    np.testing.assert_allclose(result.tau_b, 0.0, atol=1e-12)
    assert result.u_T == pytest.approx(16.0 * aero.ground_effect_ratio(0.3, 0.1))
    with_images = aero.tilt_moment(frame, np.zeros(3), 0.3, rho=0.1, thrust_per_rotor=2.0)
    assert with_images.u_T == pytest.approx(16.0 * aero.level_thrust_ratio(frame, aero.ground_plane(0.1), -0.3))


def test_level_thrust_ratio_of_a_square_is_the_paper_formula_over_heights():
    frame = airframe.quadrotor_x(0.25)
    heights = np.array([0.06, 0.2, 0.5])
    np.testing.assert_allclose(aero.level_thrust_ratio(frame, aero.ground_plane(0.1, z_ground=1.0), 1.0 - heights),
                               aero.multirotor_ground_effect_ratio(heights, 0.1, frame.neighbour_distance),
                               rtol=1e-12)


def test_rotor_hook_gives_the_simulator_s_rotor_hook():
    frame = airframe.hexarotor(0.3)
    gain = aero.ground_plane(0.1)
    hook = aero.rotor_hook(frame, gain, kappa=0.02)
    assert isinstance(hook, RotorHook) and hook.rotor_gain is gain.rotor_gain
    np.testing.assert_array_equal(hook.rotor_positions, frame.positions)
    np.testing.assert_array_equal(hook.rotor_gain_params, gain.rotor_gain_params)
    assert hook.allocation.shape == (4, 6) and not hook.allocation.flags.writeable   # frozen: simulate copies
    # allocation with c_T = 1: equal unit thrusts give u_T = 6 and no moment
    np.testing.assert_allclose(hook.allocation @ np.ones(6), [6.0, 0.0, 0.0, 0.0], atol=1e-12)
    with pytest.raises(ValueError, match="kappa"):
        aero.rotor_hook(frame, aero.ground_plane(0.1), kappa=0.0)
    with pytest.raises(TypeError, match="RotorGain"):
        aero.rotor_hook(frame, aero.ground_rotor_gain, kappa=0.02)


def test_tilt_moment_argument_errors():
    frame = airframe.octocopter(0.3)
    with pytest.raises(ValueError, match="surface"):
        aero.tilt_moment(frame, np.zeros(3), 0.3, rho=0.1, surface="floor")
    with pytest.raises(ValueError, match="height"):
        aero.tilt_moment(frame, np.zeros(3), -0.3, rho=0.1)
    # a 60 deg roll lowers the right rotor by 0.3 sin 60 = 0.26 m: 0.02 m left, below rho/4 = 0.025 m
    with pytest.raises(ValueError, match="rho/4"):
        aero.tilt_moment(frame, (np.radians(60), 0.0, 0.0), 0.28, rho=0.1)


# ---------------------------------------------------------------------------------------------
# closed loop: the geometric controller (it ignores the effect) with rotor-level actuation

@pytest.fixture(scope="module")
def closed_loop():
    from multirotor_lib.physics import planning
    from multirotor_lib.sim import simulation
    from multirotor_lib.controllers.geometric import GeometricController
    # Lee et al. 2010's vehicle and gains (4.34 kg, k_x = 16 m); "ideal": w_d is the rate of R_d along the flight
    controller = GeometricController.lee_2010(mode="ideal")
    return simulation, planning, controller, airframe.octocopter(0.4)


def test_closed_loop_descent_to_the_ground_is_stable_and_floats_as_predicted(closed_loop):
    simulation, planning, controller, frame = closed_loop
    rho, z_d = 0.12, 0.15
    ground = aero.ground_plane(rho, z_ground=0.0)
    plan = planning.RestToRest((0.0, 0.0, -2.0), (0.0, 0.0, -z_d), 8.0)
    result = simulation.simulate(controller, plan, t_final=14.0, rotor_hook=aero.rotor_hook(frame, ground, kappa=0.02))
    assert result.completed, result.reason
    height = -result.p[:, 2]
    assert height.min() > rho / 4, "the vehicle must not reach the ground"
    # the static prediction: r(h) (m g + k_p (z_d - h)) = m g with the octocopter's image sum
    k_p_z = controller.K_p[2, 2]
    ratio = lambda h: aero.level_thrust_ratio(frame, ground, -h)   # noqa: E731
    h_eq = aero.hover_equilibrium_distance(z_d, mass=controller.mass, k_p_z=k_p_z, thrust_ratio=ratio,
                                           surface="ground")
    assert h_eq - z_d > 0.02, "the ground effect lifts the vehicle above its set point"
    assert height[-1] == pytest.approx(h_eq, abs=1e-4)
    assert np.abs(result.v[-1000:]).max() < 1e-3, "settled: no oscillation left near the ground"
    # the controller commands less thrust than the weight: the ground supplies the rest
    weight = controller.mass * GRAVITY
    assert result.u_T[-1] == pytest.approx(weight / ratio(h_eq), rel=1e-4)
    assert result.u_T_applied[-1] == pytest.approx(weight, rel=1e-4)
    # the extra force the rotors deliver, seen from outside, points up (NED: negative z)
    extra = aero.aerodynamic_wrench(result)
    assert extra[-1, 2] == pytest.approx(-(weight - result.u_T[-1]), rel=1e-6)


def test_closed_loop_ceiling_hover_holds_beyond_the_critical_set_point_only(closed_loop):
    simulation, planning, controller, frame = closed_loop
    rho, z_ceiling = 0.12, -3.0
    m, k_p_z = controller.mass, controller.K_p[2, 2]
    ceiling = aero.ceiling_plane(rho, z_ceiling=z_ceiling)
    z_crit = aero.ceiling_critical_distance(mass=m, k_p_z=k_p_z, rho=rho)
    k1 = aero.CEILING_K1_ILLUSTRATIVE
    z_d_min = z_crit + m * GRAVITY * rho ** 2 / (k_p_z * k1 * z_crit ** 2)      # k2 = 0
    ratio = lambda h: aero.level_thrust_ratio(frame, ceiling, z_ceiling + h)   # noqa: E731
    hook = aero.rotor_hook(frame, ceiling, kappa=0.02)
    z_d = 1.1 * z_d_min
    plan = planning.RestToRest((0.0, 0.0, z_ceiling + 1.0), (0.0, 0.0, z_ceiling + z_d), 5.0)
    result = simulation.simulate(controller, plan, t_final=10.0, rotor_hook=hook)
    distance = result.p[-1, 2] - z_ceiling
    expected = aero.hover_equilibrium_distance(z_d, mass=m, k_p_z=k_p_z, thrust_ratio=ratio, surface="ceiling")
    assert z_crit < expected < z_d
    assert distance == pytest.approx(expected, abs=1e-4), "pulled toward the ceiling, to the predicted distance"
    plan = planning.RestToRest((0.0, 0.0, z_ceiling + 1.0), (0.0, 0.0, z_ceiling + 0.95 * z_d_min), 5.0)
    with pytest.raises((ValueError, simulation.SimulationDiverged), match="drawn into the ceiling"):
        simulation.simulate(controller, plan, t_final=10.0, rotor_hook=hook)


def test_closed_loop_half_over_a_ledge_pitches_toward_the_open_side(closed_loop):
    simulation, planning, controller, frame = closed_loop
    step = aero.ledge(0.12, z_ledge=0.0, x_edge=0.0)     # ground under x < 0 only: rotors 4, 5, 6
    result = simulation.simulate(controller, planning.hover((0.0, 0.0, -0.2)), t_final=6.0,
                                 rotor_hook=aero.rotor_hook(frame, step, kappa=0.02))
    assert result.completed, result.reason
    static = aero.surface_moment(frame, step, position=result.p[-1], eta=result.eta[-1],
                                 thrust_per_rotor=result.u_T[-1] / 8, kappa=0.02)
    assert static.tau_b[1] < 0, "the rotors over the ledge (x < 0) lift the tail: nose-down moment"
    assert result.eta[:, 1].min() < 0, "the vehicle pitches nose down, toward the open side"
    assert result.p[-1, 0] > 0, "and drifts toward the open side before the position loop holds it"
    # steady state: the attitude loop balances the moment with a proportional error e_R = tau / K_R
    assert result.e_R[-1, 1] == pytest.approx(static.tau_b[1] / controller.K_R[1, 1], rel=0.02)


def test_rotor_gains_plain_python_twins_agree_with_the_compiled_ones():
    # simulate(..., jit=False) runs the gains' py_func: both must compute the same numbers
    frame = airframe.octocopter(0.4)
    positions = aero.rotor_world_positions(frame, position=(0.02, 0.0, -0.3), eta=(0.1, -0.05, 0.3))
    for gain in (aero.ground_plane(0.12, K_b=0.5), aero.ceiling_plane(0.12, z_ceiling=-0.7, k1=2.0, k2=0.01),
                 aero.ledge(0.12, z_ledge=0.0, x_edge=0.0)):
        np.testing.assert_allclose(gain.rotor_gain.py_func(positions, gain.rotor_gain_params),
                                   aero.rotor_thrust_ratios(gain, positions), rtol=1e-14)


def test_a_flight_into_a_step_stops_saying_when_and_keeps_the_flight(closed_loop):
    # Near the ground the image model's cushion keeps a descending vehicle above rho/4; flying level
    # into a step higher than the rotors is what leaves the model's domain.
    simulation, planning, controller, frame = closed_loop
    rho, x_edge = 0.12, 1.0
    step = aero.ledge(rho, z_ledge=0.0, x_edge=x_edge, z_far=-0.5)    # ground 0.5 m higher beyond x = 1 m
    plan = planning.RestToRest((0.0, 0.0, -0.3), (2.0, 0.0, -0.3), 4.0)
    with pytest.raises(simulation.SimulationDiverged, match=r"t = \d+\.\d+ s: rotor thrust gain") as stop:
        simulation.simulate(controller, plan, t_final=6.0, rotor_hook=aero.rotor_hook(frame, step, kappa=0.02))
    flight = stop.value.result
    assert 0.0 < stop.value.t < 6.0 and flight.t[-1] <= stop.value.t
    front_rotor_x = flight.p[-1, 0] + (flight.R[-1] @ frame.positions.T)[0].max()
    assert front_rotor_x == pytest.approx(x_edge, abs=0.01), "it stops as the first rotor crosses the edge"


# ----------------------------------------------------------------------------- issue 12, item 11

@pytest.mark.parametrize("k_p_z, k2, words", [
    (30.0, 0.5, "at or above the ceiling"),        # z_crit = 0.1845 - 0.5 < 0: a negative distance
    (1e6, 0.0, "inside the zone"),                 # z_crit = 0.0057 m < rho/sqrt(k1) = 0.069 m
    (2000.0, -0.05, "inside the zone"),            # z_crit = 0.0955 m < rho/sqrt(k1) - k2 = 0.119 m
])
def test_ceiling_critical_distance_never_returns_a_distance_outside_the_model(k_p_z, k2, words):
    with pytest.raises(ValueError, match=f"no critical distance for k_p_z.*{words}.*stays below k_p_z"):
        aero.ceiling_critical_distance(mass=2.0, k_p_z=k_p_z, rho=0.12, k1=3.0, k2=k2)


def test_ceiling_critical_distance_inside_the_domain_is_unchanged():
    z_crit = aero.ceiling_critical_distance(mass=2.0, k_p_z=30.0, rho=0.12, k1=3.0, k2=-0.02)
    assert z_crit == np.cbrt(2 * 2.0 * GRAVITY * 0.12 ** 2 / (3.0 * 30.0)) + 0.02
    assert z_crit > 0.12 / np.sqrt(3.0) + 0.02
    assert aero.ceiling_negative_stiffness(z_crit, 0.12, mass=2.0, k1=3.0, k2=-0.02) == pytest.approx(30.0)


@pytest.mark.parametrize("surface", ["ground", "ceiling"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -1.0, 0.0])
def test_a_bad_thrust_ratio_is_named_for_its_own_surface(surface, bad):
    """A NaN ratio over the ground used to give the ceiling's 'pulls the vehicle into the ceiling'."""
    with pytest.raises(ValueError, match=f"thrust_ratio returned .* from the {surface}") as caught:
        aero.hover_equilibrium_distance(0.2, mass=1.0, k_p_z=10.0, thrust_ratio=lambda h: bad, surface=surface)
    assert "ceiling effect outgrows" not in str(caught.value)


def test_a_ground_ratio_that_turns_nan_away_from_the_set_point_is_named():
    ratio = lambda h: aero.ground_effect_ratio(h, 0.1) if h < 0.21 else np.nan   # noqa: E731
    # the equilibrium would be near 0.23 m: the walk from 0.2 m meets the NaN first
    with pytest.raises(ValueError, match=r"thrust_ratio returned nan at h = 0\.21.* from the ground"):
        aero.hover_equilibrium_distance(0.2, mass=1.0, k_p_z=5.0, thrust_ratio=ratio, surface="ground")


def test_a_ground_ratio_below_one_is_refused_with_a_ground_message():
    with pytest.raises(ValueError, match="ground effect adds thrust"):
        aero.hover_equilibrium_distance(0.2, mass=1.0, k_p_z=10.0, thrust_ratio=lambda h: 0.9, surface="ground")


def test_a_set_point_outside_the_ratios_model_is_named():
    ratio = lambda h: aero.ground_effect_ratio(h, 0.4)   # noqa: E731  (singular at rho/4 = 0.1 m)
    with pytest.raises(ValueError, match="not defined at the set point h_d = 0.05"):
        aero.hover_equilibrium_distance(0.05, mass=1.0, k_p_z=10.0, thrust_ratio=ratio, surface="ground")
    with pytest.raises(TypeError, match="thrust_ratio must return a number"):
        aero.hover_equilibrium_distance(0.2, mass=1.0, k_p_z=10.0, thrust_ratio=lambda h: None, surface="ground")

"""Tests of multirotor_lib.physics.allocation: wrench map, rank, null space, inverse allocation, sympy derivation.

Sign references are derived here from the geometry (cross products written out in each
test), not copied: the course's NED derivation gives, for a flat rotor at
l [cos a, sin a, 0], tau = p x (-T e3) = l T [-sin a, cos a, 0] and -Q in tau_z for a
rotor turning clockwise seen from above.
"""
import numpy as np
import pytest
import sympy as sp

from multirotor_lib.physics import airframe as af
from multirotor_lib.physics import allocation as al

C_T, C_Q = 1.2e-5, 2.0e-7   # illustrative coefficients [N s^2/rad^2], [N m s^2/rad^2]
L = 0.3                      # illustrative arm length [m]
FLAT = ["quadrotor_plus", "quadrotor_x", "hexarotor", "octocopter"]


def presets(labelling="clockwise"):
    return {name: af.PRESETS[name](L, labelling=labelling) for name in sorted(af.PRESETS)}


# ----------------------------------------------------------------------------- forward map

@pytest.mark.parametrize("labelling", ["clockwise", "counterclockwise"])
def test_wrench_columns_from_first_principles(labelling):
    """Each column = [c_T a; c_T p x a + s c_Q a], checked rotor by rotor with explicit components."""
    for name, frame in presets(labelling).items():
        W = al.wrench_matrix(frame, C_T, C_Q)
        assert W.shape == (6, frame.n_rotors)
        for i, r in enumerate(frame.rotors):
            (px, py, pz), (ax, ay, az) = r.position, r.axis
            moment = [py * az - pz * ay, pz * ax - px * az, px * ay - py * ax]
            expected = np.concatenate([C_T * r.axis, C_T * np.array(moment) + r.spin * C_Q * r.axis])
            np.testing.assert_allclose(W[:, i], expected, atol=1e-18, err_msg=f"{name} rotor {i + 1}")


def test_flat_rotor_signs_match_course_formula():
    """tau_i = l T_i [-sin a_i, cos a_i, 0]; clockwise rotor (odd) -> -c_Q in tau_z."""
    frame = af.octocopter(L)
    A = al.allocation_matrix(frame, C_T, C_Q)
    a = np.arctan2(frame.positions[:, 1], frame.positions[:, 0])
    np.testing.assert_allclose(A[0], C_T)
    np.testing.assert_allclose(A[1], -L * C_T * np.sin(a), atol=1e-18)
    np.testing.assert_allclose(A[2], L * C_T * np.cos(a), atol=1e-18)
    np.testing.assert_allclose(A[3], [-C_Q, C_Q] * 4)


def test_allocation_rows_are_minus_fz_and_torques():
    for frame in presets().values():
        W, A = al.wrench_matrix(frame, C_T, C_Q), al.allocation_matrix(frame, C_T, C_Q)
        np.testing.assert_array_equal(A[0], -W[2])
        np.testing.assert_array_equal(A[1:], W[3:])


def test_thrust_mode_with_unit_coefficient():
    """c_T = 1, c_Q = kappa: the map takes rotor thrusts [N]; total thrust = sum of thrusts."""
    frame = af.octocopter(L)
    thrusts = np.arange(1.0, 9.0)
    A = al.allocation_matrix(frame, 1.0, 0.016)
    assert (A @ thrusts)[0] == pytest.approx(thrusts.sum())


@pytest.mark.parametrize("c_T, c_Q, words", [(0.0, 1e-7, "c_T"), (-1.0, 1e-7, "c_T"), (1e-5, -1e-7, "c_Q"),
                                              (np.nan, 1e-7, "c_T"), (1e-5, "x", "c_Q")])
def test_bad_coefficients(c_T, c_Q, words):
    with pytest.raises(ValueError, match=words):
        al.wrench_matrix(af.octocopter(), c_T, c_Q)


def test_bad_airframe_argument():
    with pytest.raises(TypeError, match="airframe"):
        al.allocation_matrix("octocopter", C_T, C_Q)


# ----------------------------------------------------------------------------- labelling

@pytest.mark.parametrize("name", ["quadrotor_plus", "quadrotor_x", "hexarotor", "octocopter", "tilted_hexarotor"])
def test_labelling_gives_a_column_permutation(name):
    """Counter-clockwise rotor j (0-based) sits where clockwise rotor (-j mod n) sits:
    a_1 - j 360/n = a_1 + (n - j) 360/n; its spin (-1)^j equals (-1)^(n-j) for even n."""
    cw = al.allocation_matrix(af.PRESETS[name](L), C_T, C_Q)
    ccw = al.allocation_matrix(af.PRESETS[name](L, labelling="counterclockwise"), C_T, C_Q)
    n = cw.shape[1]
    perm = [(-j) % n for j in range(n)]        # [0, n-1, n-2, ..., 1]
    np.testing.assert_allclose(ccw, cw[:, perm], atol=1e-15)
    assert not np.allclose(ccw, cw)             # the numbering really differs


def test_octocopter_between_arms_permutation_too():
    cw = al.allocation_matrix(af.octocopter(L, x_axis_on="between"), C_T, C_Q)
    ccw = al.allocation_matrix(af.octocopter(L, x_axis_on="between", labelling="counterclockwise"), C_T, C_Q)
    np.testing.assert_allclose(ccw, cw[:, [0, 7, 6, 5, 4, 3, 2, 1]], atol=1e-15)


# ----------------------------------------------------------------------------- rank / null space

@pytest.mark.parametrize("name", FLAT)
def test_coplanar_presets_rank_four(name):
    frame = af.PRESETS[name](L)
    result = al.analyse(frame, C_T, C_Q)
    assert result.rank == 4 and result.allocation_rank == 4
    assert not result.fully_actuated and result.underactuated
    assert result.redundancy == frame.n_rotors - 4
    # f_x and f_y are not reachable: orthogonal to the controllable directions
    for k in (0, 1):
        e = np.zeros(6)
        e[k] = 1.0
        np.testing.assert_allclose(result.controllable_directions.T @ e, 0.0, atol=1e-12)
    # orthonormal bases, null space maps to zero wrench
    B = result.controllable_directions
    np.testing.assert_allclose(B.T @ B, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(result.wrench_map @ result.null_space, 0.0, atol=1e-16)


def test_tilted_hexarotor_is_fully_actuated():
    result = al.analyse(af.tilted_hexarotor(L, np.radians(20)), C_T, C_Q)
    assert result.rank == 6 and result.fully_actuated and result.redundancy == 0
    assert result.uncontrollable_directions.shape == (6, 0)


def test_tilt_zero_hexarotor_falls_back_to_rank_four():
    assert al.analyse(af.hexarotor(L, tilt=0.0), C_T, C_Q).rank == 4
    assert al.analyse(af.hexarotor(L, tilt=np.radians(5)), C_T, C_Q).rank == 6


def test_null_space_change_leaves_wrench_unchanged():
    frame = af.octocopter(L)
    result = al.analyse(frame, C_T, C_Q)
    hover = np.full(8, 4.0e5)
    change = 1.0e5 * result.null_space[:, 0] / np.max(np.abs(result.null_space[:, 0]))
    W = result.wrench_map
    np.testing.assert_allclose(W @ (hover + change), W @ hover, rtol=1e-12, atol=1e-9)
    assert np.max(np.abs(change)) == pytest.approx(1.0e5)


# ----------------------------------------------------------------------------- inverse allocation

MASS, G = 2.0, 9.81   # illustrative octocopter mass [kg], the course's g


def test_octocopter_hover_needs_equal_speeds():
    frame = af.octocopter(L)
    sol = al.rotor_speeds_for([MASS * G, 0, 0, 0], frame, C_T, C_Q)
    assert sol.ok and sol.message == "ok"
    np.testing.assert_allclose(sol.squared_speeds, MASS * G / (8 * C_T), rtol=1e-12)
    np.testing.assert_allclose(sol.speeds, np.sqrt(MASS * G / (8 * C_T)), rtol=1e-12)
    np.testing.assert_allclose(sol.thrusts, MASS * G / 8, rtol=1e-12)


def test_pure_yaw_speeds_up_counterclockwise_rotors():
    """tau_z = sum_i -s_i c_Q w_i^2, so d tau_z / d w_i^2 = -s_i c_Q: a positive yaw torque
    (nose to the right) needs the counter-clockwise (even, s = -1) rotors faster and the
    clockwise (odd) ones slower, by the same amount (the total thrust is unchanged)."""
    frame = af.octocopter(L)
    hover = al.rotor_speeds_for([MASS * G, 0, 0, 0], frame, C_T, C_Q).squared_speeds
    sol = al.rotor_speeds_for([MASS * G, 0, 0, 0.05], frame, C_T, C_Q)
    delta = sol.squared_speeds - hover
    assert sol.ok
    assert np.all(np.sign(delta) == -frame.spins)
    np.testing.assert_allclose(np.abs(delta), np.abs(delta[0]), rtol=1e-10)
    np.testing.assert_allclose(delta, -frame.spins * 0.05 / (8 * C_Q), rtol=1e-10)


@pytest.mark.parametrize("labelling", ["clockwise", "counterclockwise"])
def test_pure_roll_raises_left_rotors(labelling):
    """tau_x of a flat rotor = (p x (-e3))_x c_T = -p_y c_T: rotors on the left (p_y < 0) give
    positive roll torque (FRD: right side down), so they need more thrust."""
    frame = af.octocopter(L, labelling=labelling)
    hover = al.rotor_speeds_for([MASS * G, 0, 0, 0], frame, C_T, C_Q).squared_speeds
    delta = al.rotor_speeds_for([MASS * G, 0.1, 0, 0], frame, C_T, C_Q).squared_speeds - hover
    roll_lever = np.cross(frame.positions, [0.0, 0.0, -1.0])[:, 0]  # = -p_y
    np.testing.assert_array_equal(np.sign(np.round(delta, 6)), np.sign(np.round(roll_lever, 12)))
    left, right = frame.positions[:, 1] < -1e-9, frame.positions[:, 1] > 1e-9
    assert np.all(delta[left] > 0) and np.all(delta[right] < 0)
    np.testing.assert_allclose(delta[~left & ~right], 0.0, atol=1e-6)


def test_pure_pitch_raises_front_rotors():
    """tau_y = (p x (-e3))_y c_T = p_x c_T: nose-up pitch needs the front rotors faster."""
    frame = af.quadrotor_x(L)
    hover = al.rotor_speeds_for([MASS * G, 0, 0, 0], frame, C_T, C_Q).squared_speeds
    delta = al.rotor_speeds_for([MASS * G, 0, 0.1, 0], frame, C_T, C_Q).squared_speeds - hover
    assert np.all(np.sign(delta) == np.sign(frame.positions[:, 0]))


def test_negative_speed_is_reported_not_clipped():
    frame = af.octocopter(L)
    sol = al.rotor_speeds_for([1.0, 0, 0, 0.5], frame, C_T, C_Q)   # big yaw, little thrust
    assert not sol.feasible and not sol.ok and sol.reachable
    assert np.any(sol.squared_speeds < 0)                            # not clipped
    assert np.all(np.isnan(sol.speeds[sol.squared_speeds < 0]))
    assert "rotor 1" in sol.message and "negative" in sol.message
    with pytest.raises(al.InfeasibleCommandError, match="negative"):
        al.rotor_speeds_for([1.0, 0, 0, 0.5], frame, C_T, C_Q, strict=True)


def test_speed_limit_is_reported():
    frame = af.octocopter(L)
    w_hover = np.sqrt(MASS * G / (8 * C_T))
    sol = al.rotor_speeds_for([MASS * G, 0, 0, 0], frame, C_T, C_Q, w_max=0.9 * w_hover)
    assert not sol.feasible and len(sol.violations) == 8 and "above w_max" in sol.message
    sol = al.rotor_speeds_for([MASS * G, 0, 0, 0], frame, C_T, C_Q, w_min=1.1 * w_hover, w_max=2 * w_hover)
    assert not sol.feasible and "below w_min" in sol.message


def test_unreachable_wrench_is_reported():
    """A lateral body force cannot be produced by a flat multirotor (rank 4)."""
    frame = af.octocopter(L)
    sol = al.rotor_speeds_for([1.0, 0, -MASS * G, 0, 0, 0], frame, C_T, C_Q)
    assert not sol.reachable and "f_x" in sol.message
    assert sol.residual[0] == pytest.approx(-1.0)
    with pytest.raises(al.InfeasibleCommandError, match="reachable"):
        al.rotor_speeds_for([1.0, 0, -MASS * G, 0, 0, 0], frame, C_T, C_Q, strict=True)


def test_tilted_hexarotor_produces_lateral_force_at_level_attitude():
    frame = af.tilted_hexarotor(L, np.radians(20))
    wrench = [1.0, -0.5, -MASS * G, 0, 0, 0]
    sol = al.rotor_speeds_for(wrench, frame, C_T, C_Q)
    assert sol.ok, sol.message
    np.testing.assert_allclose(al.wrench_matrix(frame, C_T, C_Q) @ sol.squared_speeds, wrench, atol=1e-9)


def test_bounded_method_uses_the_null_space():
    """Only rotor 3 spinning is a valid octocopter state; its minimum-norm pseudo-inverse
    reconstruction needs negative speeds, the bounded solve finds a feasible one."""
    frame = af.octocopter(L)
    A = al.allocation_matrix(frame, 1.0, 0.02)
    command = A @ np.array([0, 0, 6.0, 0, 0, 0, 0, 0])
    assert not al.rotor_speeds_for(command, frame, 1.0, 0.02).feasible
    sol = al.rotor_speeds_for(command, frame, 1.0, 0.02, method="bounded")
    assert sol.ok, sol.message
    assert np.all(sol.squared_speeds >= 0)
    np.testing.assert_allclose(A @ sol.squared_speeds, command, atol=1e-9)


@pytest.mark.parametrize("kwargs, words", [(dict(command=[1, 2, 3]), "command"),
                                           (dict(command=[np.nan, 0, 0, 0]), "finite"),
                                           (dict(w_min=-1.0), "w_min"), (dict(w_max=0.0), "w_max"),
                                           (dict(method="inv"), "method")])
def test_inverse_rejects_bad_input(kwargs, words):
    args = dict(command=[10.0, 0, 0, 0])
    args.update(kwargs)
    command = args.pop("command")
    with pytest.raises(ValueError, match=words):
        al.rotor_speeds_for(command, af.octocopter(), C_T, C_Q, **args)


def test_inverse_uses_pseudo_inverse_for_non_square_maps():
    """Octocopter map is 4 x 8: the solution is the minimum-norm one (orthogonal to the null space)."""
    frame = af.octocopter(L)
    sol = al.rotor_speeds_for([MASS * G, 0.1, -0.05, 0.02], frame, C_T, C_Q)
    N = al.analyse(frame, C_T, C_Q).null_space
    np.testing.assert_allclose(N.T @ sol.squared_speeds, 0.0, atol=1e-6)


# ----------------------------------------------------------------------------- symbolic

@pytest.mark.parametrize("labelling", ["clockwise", "counterclockwise"])
def test_symbolic_equals_numeric_for_every_preset(labelling):
    for name, frame in presets(labelling).items():
        d = al.allocation_symbolic(frame)
        W_sym = d.numeric("wrench", l=L, c_T=C_T, c_Q=C_Q)
        A_sym = d.numeric("allocation", l=L, c_T=C_T, c_Q=C_Q)
        np.testing.assert_allclose(W_sym, al.wrench_matrix(frame, C_T, C_Q), atol=1e-15, err_msg=name)
        np.testing.assert_allclose(A_sym, al.allocation_matrix(frame, C_T, C_Q), atol=1e-15, err_msg=name)


def test_symbolic_octocopter_from_rotor_count():
    d = al.allocation_symbolic(8)
    l, c_T, c_Q = d.l, d.c_T, d.c_Q
    half = sp.sqrt(2) / 2
    assert d.allocation.shape == (4, 8) and d.wrench_map.shape == (6, 8)
    assert list(d.allocation[0, :]) == [c_T] * 8
    assert list(d.allocation[1, :]) == [0, -half * c_T * l, -c_T * l, -half * c_T * l,
                                        0, half * c_T * l, c_T * l, half * c_T * l]
    assert list(d.allocation[3, :]) == [-c_Q, c_Q] * 4
    np.testing.assert_allclose(d.numeric(l=L, c_T=C_T, c_Q=C_Q),
                               al.allocation_matrix(af.octocopter(L), C_T, C_Q), atol=1e-15)
    assert d.allocation.rank() == 4


def test_symbolic_wrench_is_map_times_squared_speeds():
    d = al.allocation_symbolic(6)
    assert sp.simplify(d.wrench - d.wrench_map * d.squared_speeds) == sp.zeros(6, 1)


def test_symbolic_tilt_symbol_and_preset_name():
    beta = sp.Symbol("beta")
    d = al.allocation_symbolic(6, tilt=beta)
    assert d.extra_symbols == (beta,)
    tilt = np.radians(20)
    np.testing.assert_allclose(d.numeric("wrench", l=L, c_T=C_T, c_Q=C_Q, beta=tilt),
                               al.wrench_matrix(af.tilted_hexarotor(L, tilt), C_T, C_Q), atol=1e-15)
    with pytest.raises(ValueError, match="beta"):
        d.numeric("wrench", l=L, c_T=C_T, c_Q=C_Q)
    by_name = al.allocation_symbolic("quadrotor_x", labelling="counterclockwise")
    np.testing.assert_allclose(by_name.numeric(l=L, c_T=C_T, c_Q=C_Q),
                               al.allocation_matrix(af.quadrotor_x(L, labelling="counterclockwise"), C_T, C_Q),
                               atol=1e-15)
    with pytest.raises(ValueError, match="unknown preset"):
        al.allocation_symbolic("triangle")


def test_steps_latex_lists_every_rotor():
    lines = al.allocation_symbolic(8).steps_latex()
    assert len(lines) == 1 + 2 * 8 + 2
    assert r"\text{clockwise}" in lines[1] and r"\text{counter-clockwise}" in lines[3]
    assert "u_T" in lines[-1]


def test_tilted_hexarotor_loses_yaw_where_thrust_moment_cancels_drag():
    """Rotor 1 (spin +1, tilt +beta, at [l, 0, 0], axis [0, sin b, -cos b]):
    tau_z = c_T (p x a)_z + c_Q a_z = c_T l sin b - c_Q cos b, and the alternate rotors give the
    negative of it. At tan b* = c_Q / (c_T l) the whole yaw row vanishes: rank 5; at -b* they add up."""
    beta_star = np.arctan(C_Q / (C_T * L))
    W = al.wrench_matrix(af.tilted_hexarotor(L, beta_star), C_T, C_Q)
    np.testing.assert_allclose(W[5], 0.0, atol=1e-18)
    assert al.analyse(af.tilted_hexarotor(L, beta_star), C_T, C_Q).rank == 5
    assert al.analyse(af.tilted_hexarotor(L, -beta_star), C_T, C_Q).rank == 6
    d = al.allocation_symbolic(6, tilt=sp.Symbol("beta"))
    assert sp.simplify(d.wrench_map[5, 0] - (d.c_T * d.l * sp.sin(sp.Symbol("beta"))
                                            - d.c_Q * sp.cos(sp.Symbol("beta")))) == 0


def test_matrix_latex_rounds_and_rejects_vectors():
    text = al.matrix_latex([[1.23456, 0.0], [1e-20, -2.0]], digits=3)
    assert "1.23" in text and "1.2346" not in text and "10^{-20}" not in text
    with pytest.raises(ValueError, match="2-D"):
        al.matrix_latex([1.0, 2.0])


# ----------------------------------------------------------------------------- issue 12: no silent wrong answers

def test_bounded_solve_that_needs_negative_speeds_is_not_feasible():
    """Issue 12, item 10: a strong yaw with little thrust needs negative squared speeds. The bounded
    solve stops those rotors at w = 0 and misses the command: that is infeasible, not 'unreachable'."""
    frame = af.quadrotor_plus(0.25)
    sol = al.rotor_speeds_for([20.0, 0, 0, 5.0], frame, 1.0, 0.02, method="bounded")
    assert not sol.feasible and not sol.ok
    assert sol.reachable, "the command is in the reachable wrench space: only the limits stop it"
    assert "not in the reachable wrench space" not in sol.message
    assert "rotor limits" in sol.message and "negative squared speed" in sol.message
    assert [v.split()[1] for v in sol.violations] == ["1", "3"]
    assert np.all(sol.squared_speeds >= 0), "the bounded solution itself stays within the limits"
    with pytest.raises(al.InfeasibleCommandError, match="rotor limits"):
        al.rotor_speeds_for([20.0, 0, 0, 5.0], frame, 1.0, 0.02, method="bounded", strict=True)


def test_bounded_solve_at_saturation_is_not_feasible():
    frame = af.octocopter(L)
    w_hover = np.sqrt(MASS * G / (8 * C_T))
    sol = al.rotor_speeds_for([MASS * G, 0, 0, 0], frame, C_T, C_Q, w_max=0.9 * w_hover, method="bounded")
    assert not sol.feasible and sol.reachable and not sol.ok
    assert "saturated at w_max" in sol.message and len(sol.violations) == 8
    assert "not in the reachable wrench space" not in sol.message
    assert sol.residual[0] == pytest.approx(MASS * G * (0.81 - 1), rel=1e-9), "u_T short by 19 %"


def test_bounded_solve_of_an_unreachable_wrench_is_neither_reachable_nor_feasible():
    frame = af.octocopter(L)
    sol = al.rotor_speeds_for([1.0, 0, -MASS * G, 0, 0, 0], frame, C_T, C_Q, method="bounded")
    assert not sol.reachable and not sol.feasible
    assert "not in the reachable wrench space" in sol.message and "f_x" in sol.message
    assert "rotor limits" not in sol.message, "the limits do not bind here: the lateral force alone is missing"


def test_bounded_solve_of_a_reachable_command_is_unchanged():
    frame = af.octocopter(L)
    pinv = al.rotor_speeds_for([MASS * G, 0.1, -0.05, 0.02], frame, C_T, C_Q)
    bounded = al.rotor_speeds_for([MASS * G, 0.1, -0.05, 0.02], frame, C_T, C_Q, method="bounded")
    assert bounded.ok and bounded.message == "ok" and bounded.violations == ()
    np.testing.assert_allclose(bounded.achieved, pinv.achieved, atol=1e-9)


@pytest.mark.parametrize("limits", [dict(w_max=1e200), dict(w_min=1e200, w_max=2e200), dict(w_min=1e160)])
def test_huge_speed_limits_are_a_value_error_not_an_overflow(limits):
    """Issue 12, item 11: w_max = 1e200 raised a raw OverflowError from w_max ** 2."""
    for method in ("pinv", "bounded"):
        with pytest.raises(ValueError, match="w_m(ax|in) must be .*square is finite"):
            al.rotor_speeds_for([10.0, 0, 0, 0], af.octocopter(), C_T, C_Q, method=method, **limits)


def test_the_largest_allowed_w_max_still_works():
    sol = al.rotor_speeds_for([10.0, 0, 0, 0], af.octocopter(), C_T, C_Q, w_max=1e150, method="bounded")
    assert sol.ok


def test_matrix_latex_shows_nan_and_infinity_instead_of_zeros():
    """Issue 12, item 11: NaN or inf in the matrix printed every entry as 0."""
    text = al.matrix_latex([[np.nan, 1.5], [np.inf, -np.inf]])
    assert text == r"\left[\begin{matrix}\text{NaN} & 1.5\\\infty & -\infty\end{matrix}\right]"
    assert "1.5" in al.matrix_latex([[np.inf, 1.5]]), "an infinite entry must not zero the finite ones"
    assert al.matrix_latex([[np.nan, np.nan]]).count("NaN") == 2
    with pytest.raises(ValueError, match="digits"):
        al.matrix_latex([[1.0]], digits=0)


def test_matrix_latex_of_finite_matrices_is_unchanged():
    A = al.allocation_matrix(af.octocopter(L), C_T, C_Q)
    assert al.matrix_latex(A) == (
        r"\left[\begin{matrix}1.2 \cdot 10^{-5} & 1.2 \cdot 10^{-5} & 1.2 \cdot 10^{-5} & 1.2 \cdot 10^{-5} & "
        r"1.2 \cdot 10^{-5} & 1.2 \cdot 10^{-5} & 1.2 \cdot 10^{-5} & 1.2 \cdot 10^{-5}\\0 & -2.55 \cdot "
        r"10^{-6} & -3.6 \cdot 10^{-6} & -2.55 \cdot 10^{-6} & 0 & 2.55 \cdot 10^{-6} & 3.6 \cdot 10^{-6} & "
        r"2.55 \cdot 10^{-6}\\3.6 \cdot 10^{-6} & 2.55 \cdot 10^{-6} & 0 & -2.55 \cdot 10^{-6} & -3.6 \cdot "
        r"10^{-6} & -2.55 \cdot 10^{-6} & 0 & 2.55 \cdot 10^{-6}\\-2.0 \cdot 10^{-7} & 2.0 \cdot 10^{-7} & "
        r"-2.0 \cdot 10^{-7} & 2.0 \cdot 10^{-7} & -2.0 \cdot 10^{-7} & 2.0 \cdot 10^{-7} & -2.0 \cdot "
        r"10^{-7} & 2.0 \cdot 10^{-7}\end{matrix}\right]")


@pytest.mark.parametrize("tol", [-1, 0, 0.0, 1e-40, np.nan, np.inf])
def test_analyse_refuses_a_tolerance_that_counts_round_off(tol):
    """Issue 12, item 11: analyse(tol=-1) called a flat octocopter fully actuated (rank 6)."""
    with pytest.raises(ValueError, match="tol"):
        al.analyse(af.octocopter(L), C_T, C_Q, tol=tol)
    with pytest.raises(TypeError, match="tol"):
        al.analyse(af.octocopter(L), C_T, C_Q, tol="1e-9")


def test_analyse_with_a_sensible_tolerance_is_unchanged():
    default = al.analyse(af.octocopter(L), C_T, C_Q)
    assert al.analyse(af.octocopter(L), C_T, C_Q, tol=1e-12).rank == default.rank == 4
    assert al.analyse(af.tilted_hexarotor(L, np.radians(20)), C_T, C_Q, tol=1e-9).rank == 6


def test_allocation_uses_only_airframe_s_public_names():
    import ast
    import inspect

    from multirotor_lib.physics import allocation
    tree = ast.parse(inspect.getsource(allocation))
    private = [alias.name for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
               for alias in node.names if alias.name.startswith("_")]
    assert not private, f"allocation imports private names: {private}"


def test_exact_geometry_values_are_the_surds_of_a_regular_layout_and_floats_otherwise():
    """The sympy derivation of an Airframe turns its unit vectors into exact numbers where they
    are ±cos(k π/12) or simple fractions, and keeps other values (a 20° tilt's sine) as Floats."""
    from multirotor_lib.physics.allocation import _exact
    for k in range(13):
        for sign in (1, -1):
            exact = sign * sp.cos(k * sp.pi / 12)
            got = _exact(float(exact))
            assert not got.has(sp.Float) and sp.simplify(got - exact) == 0, (k, sign, got)
    assert _exact(1 / 3) == sp.Rational(1, 3) and _exact(-0.25) == sp.Rational(-1, 4)
    tilt = float(sp.sin(sp.pi / 9))     # sin 20°: no surd of the layout
    assert isinstance(_exact(tilt), sp.Float) and float(_exact(tilt)) == tilt
    assert isinstance(_exact(0.1 + 1e-9), sp.Float), "1e-9 away from 1/10 is not 1/10"

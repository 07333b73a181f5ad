"""Tests of multirotor_lib.physics.tilting: G(alpha) symbolic vs numeric, the template's map entry by entry, ranks.

Sign references are written out here from the geometry (cross products by hand), not copied
from the module: rotor i at l [cos a_i, sin a_i, 0], axis -e3 turned about its arm by alpha_i,
thrust c_f u_w along the axis, drag torque s_i c_m u_w along the axis (s_i = +1 clockwise seen
from above). The template's facts are those of COURSE.md ("The 2024/25 edition").
"""
import numpy as np
import pytest
import sympy as sp

from multirotor_lib.physics import airframe as af
from multirotor_lib.physics import allocation as al
from multirotor_lib.physics import tilting as tl

V = tl.TEMPLATE_VEHICLE
RNG = np.random.default_rng(15)
RANDOM_TILTS = RNG.uniform(-np.pi, np.pi, size=(20, 4))


def test_template_vehicle_facts():
    """COURSE.md: m = 1.32 kg, c_f = 1.65776e-5, c_m = 2.1792e-7, l = 0.45, hover u_w = 195281.58."""
    assert V.mass == 1.32 and V.c_f == 1.65776e-5 and V.c_m == 2.1792e-7 and V.arm_length == 0.45
    assert np.allclose(V.I_b, np.diag([0.0154, 0.0154, 0.0263]))
    assert V.hover_squared_speed == pytest.approx(195281.58, abs=0.01)
    assert np.allclose(V.positions, [[0.45, 0, 0], [0, 0.45, 0], [-0.45, 0, 0], [0, -0.45, 0]])


def test_axis_is_minus_e3_rotated_about_the_arm():
    """n_i = Rot(r_i, alpha) (-e3), written with scipy's rotation, for every rotor."""
    from scipy.spatial.transform import Rotation
    alpha = np.array([0.3, -0.7, 1.1, 2.0])
    axes = tl.rotor_axes(alpha, V)
    for i in range(4):
        expected = Rotation.from_rotvec(alpha[i] * V.radial[i]).apply([0, 0, -1.0])
        assert np.allclose(axes[i], expected, atol=1e-15), f"rotor {i + 1}"
    assert np.allclose(np.linalg.norm(axes, axis=1), 1.0)


def test_columns_from_first_principles():
    """Each column = [c_f n; c_f p x n + s c_m n], with the cross product written out component-wise."""
    for alpha in RANDOM_TILTS[:5]:
        G = tl.wrench_map(alpha, V)
        for i, (a, spin) in enumerate(zip(V.arm_angles, V.spins)):
            s, c = np.sin(alpha[i]), np.cos(alpha[i])
            n = np.array([-s * np.sin(a), s * np.cos(a), -c])
            px, py = V.arm_length * np.cos(a), V.arm_length * np.sin(a)
            p_cross_n = np.array([py * n[2], -px * n[2], px * n[1] - py * n[0]])
            expected = np.concatenate([V.c_f * n, V.c_f * p_cross_n + spin * V.c_m * n])
            assert np.allclose(G[:, i], expected, rtol=1e-12, atol=1e-20), f"rotor {i + 1}"


def test_symbolic_equals_numeric():
    d = tl.wrench_map_symbolic(V)
    assert d.G.shape == (6, 4)
    for alpha in RANDOM_TILTS:
        assert np.allclose(d.numeric(alpha=alpha, vehicle=V), tl.wrench_map(alpha, V), rtol=1e-12, atol=1e-20)


def test_symbolic_agrees_with_exercise_1_derivation_untilted():
    """At alpha = 0 the map is exercise 1's allocation.allocation_symbolic wrench map ('+' quadrotor, clockwise)."""
    d = tl.wrench_map_symbolic(V)
    fixed = al.allocation_symbolic(4, labelling="clockwise", first_spin=+1)
    rename = {fixed.l: d.l, fixed.c_T: d.c_f, fixed.c_Q: d.c_m}
    assert sp.simplify(d.subs(alpha=[0, 0, 0, 0]) - fixed.wrench_map.subs(rename)) == sp.zeros(6, 4)


def test_numeric_agrees_with_allocation_wrench_matrix():
    """An airframe.Airframe with the tilted axes gives the same map through allocation.wrench_matrix."""
    for alpha in RANDOM_TILTS[:5]:
        axes = tl.rotor_axes(alpha, V)
        frame = af.Airframe([(p, n, s) for p, n, s in zip(V.positions, axes, V.spins)], name="tilted")
        assert np.allclose(al.wrench_matrix(frame, V.c_f, V.c_m), tl.wrench_map(alpha, V), rtol=1e-12, atol=1e-20)


def test_batch_shapes():
    G = tl.wrench_map(RANDOM_TILTS, V)
    assert G.shape == (20, 6, 4)
    assert np.allclose(G[7], tl.wrench_map(RANDOM_TILTS[7], V))
    u = RNG.uniform(1e5, 2e5, size=(20, 4))
    assert np.allclose(tl.body_wrench(u, RANDOM_TILTS, V)[3], G[3] @ u[3])


def test_hover_and_pure_yaw():
    """Untilted: equal speeds give -m g along z_b and no torque; the c_m-only yaw pattern (+,-,+,-)."""
    u = np.full(4, V.hover_squared_speed)
    assert np.allclose(tl.body_wrench(u, np.zeros(4), V), [0, 0, -V.mass * V.g, 0, 0, 0])
    # rotors 1, 3 clockwise give -c_m in tau_z: slowing them and speeding 2, 4 yaws positively
    w = tl.body_wrench(u + np.array([-1, 1, -1, 1]) * 1e3, np.zeros(4), V)
    assert w[5] == pytest.approx(4 * V.c_m * 1e3) and np.allclose(w[:5], [0, 0, -V.mass * V.g, 0, 0])


def test_loop_forms_agree_with_numpy():
    """The scalar-loop forms (for a numba kernel) against the numpy maps, both plants."""
    ca, sa = np.cos(V.arm_angles), np.sin(V.arm_angles)
    out, w = np.empty((6, 4)), np.empty(6)
    u = np.array([1.9e5, 2.0e5, 2.1e5, 1.8e5])
    for template, reference in ((False, tl.wrench_map), (True, tl.template_wrench_map)):
        for alpha in RANDOM_TILTS[:5]:
            tl.wrench_map_into(out, alpha, ca, sa, V.spin_array, V.arm_length, V.c_f, V.c_m, template)
            assert np.allclose(out, reference(alpha, V), rtol=1e-12, atol=1e-20)
            tl.body_wrench_into(w, u, alpha, ca, sa, V.spin_array, V.arm_length, V.c_f, V.c_m, template)
            assert np.allclose(w, reference(alpha, V) @ u, rtol=1e-12, atol=1e-12)


def test_body_wrench_loop_compiles_with_numba():
    """numba.njit compiles body_wrench_into unchanged (the plant's form); one compile, both plants."""
    import numba
    wrench_into = numba.njit(tl.body_wrench_into)
    ca, sa = np.cos(V.arm_angles), np.sin(V.arm_angles)
    w, u, alpha = np.empty(6), np.array([1.9e5, 2.0e5, 2.1e5, 1.8e5]), RANDOM_TILTS[1]
    for template, reference in ((False, tl.wrench_map), (True, tl.template_wrench_map)):
        wrench_into(w, u, alpha, ca, sa, V.spin_array, V.arm_length, V.c_f, V.c_m, template)
        assert np.allclose(w, reference(alpha, V) @ u, rtol=1e-12, atol=1e-12)


# ----------------------------------------------------------------------------- the template's map

def test_template_numeric_equals_its_symbolic_form():
    d = tl.wrench_map_symbolic(V)
    f = sp.lambdify((d.l, d.c_f, d.c_m, *d.alpha), tl.template_wrench_map_symbolic())
    for alpha in RANDOM_TILTS[:5]:
        assert np.allclose(np.array(f(V.arm_length, V.c_f, V.c_m, *alpha), dtype=float),
                           tl.template_wrench_map(alpha, V), rtol=1e-12, atol=1e-20)


def test_template_columns_1_and_3_are_clockwise_rotors_on_the_x_arm():
    """COURSE.md: columns 1 and 3 are the wrench of a rotor at (+-l, 0, 0), axis -e3 tilted about its arm, clockwise."""
    d = tl.wrench_map_symbolic(V)
    T = tl.template_wrench_map_symbolic()
    for col in (0, 2):
        assert sp.simplify(T[:, col] - d.G[:, col]) == sp.zeros(6, 1)
        assert V.spins[col] == 1 and np.allclose(V.positions[col], [0.45 * (1 - col), 0, 0])


def test_template_entries_differ_exactly_in_columns_2_and_4_torques():
    """Entry by entry: only tau_x and tau_z of columns 2 and 4 differ, and there the template is alpha -> -alpha."""
    d = tl.wrench_map_symbolic(V)
    T = tl.template_wrench_map_symbolic()
    differing = {(row, col) for row in range(6) for col in range(4) if sp.simplify(T[row, col] - d.G[row, col]) != 0}
    assert differing == {(3, 1), (5, 1), (3, 3), (5, 3)}
    listed = tl.template_differences()
    assert [(e.row - 1, e.column - 1) for e in listed] == sorted(differing, key=lambda rc: (rc[1], rc[0]))
    assert all(e.opposite_tilt for e in listed)
    a2, a4 = d.alpha[1], d.alpha[3]
    expected = {(4, 2): -2 * d.c_m * sp.sin(a2), (6, 2): -2 * d.c_f * d.l * sp.sin(a2),
                (4, 4): 2 * d.c_m * sp.sin(a4), (6, 4): -2 * d.c_f * d.l * sp.sin(a4)}
    for e in listed:
        assert sp.simplify(e.difference - expected[(e.row, e.column)]) == 0, str(e)
    # the force rows of columns 2, 4 are those of +alpha; their torque rows those of -alpha
    flipped = d.G.subs({a2: -a2, a4: -a4})
    for col in (1, 3):
        assert sp.simplify(T[:3, col] - d.G[:3, col]) == sp.zeros(3, 1)
        assert sp.simplify(T[3:, col] - flipped[3:, col]) == sp.zeros(3, 1)


def test_template_columns_2_and_4_are_no_rotor_on_the_y_arm():
    """No position (0, y, 0) and spin make p x f + s c_m n equal the template's column 2 (or 4) for all alpha."""
    d = tl.wrench_map_symbolic(V)
    T = tl.template_wrench_map_symbolic()
    y = sp.Symbol("y", real=True)
    for col in (1, 3):
        a = d.alpha[col]
        n = T[:3, col] / d.c_f            # the force rows give the axis
        for spin in (1, -1):
            torque = sp.Matrix([0, y, 0]).cross(d.c_f * n) + spin * d.c_m * n
            residual = (torque - T[3:, col]).applyfunc(sp.expand)
            # must vanish identically in alpha: the cos and sin coefficients give equations in y
            equations = [residual[k].coeff(f) for k in range(3) for f in (sp.sin(a), sp.cos(a))]
            assert sp.solve(equations, y, dict=True) == [], f"column {col + 1}, spin {spin}"


def test_template_and_consistent_agree_untilted_and_differ_when_tilted():
    assert np.allclose(tl.template_wrench_map(np.zeros(4), V), tl.wrench_map(np.zeros(4), V))
    alpha = np.array([0.0, 0.5, 0.0, 0.0])
    difference = tl.template_wrench_map(alpha, V) - tl.wrench_map(alpha, V)
    assert difference[5, 1] == pytest.approx(-2 * V.c_f * V.arm_length * np.sin(0.5))
    assert difference[3, 1] == pytest.approx(-2 * V.c_m * np.sin(0.5))
    assert np.count_nonzero(np.abs(difference) > 1e-15) == 2
    assert np.allclose(tl.plant_wrench_map(alpha, V, model="template"), tl.template_wrench_map(alpha, V))


def test_template_map_refuses_another_layout():
    other = tl.TiltingQuadrotor(spins=(-1, 1, -1, 1))
    with pytest.raises(ValueError, match="template's G"):
        tl.template_wrench_map(np.zeros(4), other)
    with pytest.raises(ValueError, match="model must be one of"):
        tl.plant_wrench_map(np.zeros(4), V, model="simulink")


# ----------------------------------------------------------------------------- rank

def test_frozen_rank_is_at_most_four_and_four_at_hover():
    assert tl.wrench_map_rank(np.zeros(4), V) == 4
    for alpha in RANDOM_TILTS:
        assert tl.wrench_map_rank(alpha, V) <= 4


def test_frozen_rank_drops_to_three_every_rotor_horizontal_and_on_the_drop_curve():
    assert tl.wrench_map_rank(np.full(4, np.pi / 2), V) == 3
    assert tl.wrench_map_rank([np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2], V) == 3
    for a in (-1.0, 0.0, 0.3, 1.2):
        for model in tl.MODELS:
            b = tl.rank_drop_partner(a, V, model=model)
            assert tl.wrench_map_rank([a, b, a, b], V, model=model) == 3, (a, model)
            assert tl.wrench_map_rank([a, b + 0.05, a, b], V, model=model) == 4, (a, model)
    # near hover: the partner is 2 c_m / (l c_f) = 0.0584 rad away in tan
    assert np.tan(tl.rank_drop_partner(0.0, V)) == pytest.approx(-2 * V.c_m / (V.arm_length * V.c_f))


def test_actuation_rank_is_six_whenever_every_rotor_spins():
    u = np.full(4, V.hover_squared_speed)
    for alpha in RANDOM_TILTS:
        for model in tl.MODELS:
            assert tl.actuation_rank(alpha, u, V, model=model) == 6
    assert tl.actuation_rank(np.zeros(4), [1.0, 0.0, 1.0, 0.0], V) == 5
    # on the frozen rank-3 set, moving the tilts still gives all six directions
    assert tl.actuation_rank(np.full(4, np.pi / 2), u, V) == 6


def test_actuation_jacobian_matches_finite_differences():
    alpha, u = RANDOM_TILTS[0], RNG.uniform(1e5, 2e5, 4)
    J = tl.actuation_jacobian(alpha, u, V)
    h = 1e-6
    for i in range(4):
        da = np.zeros(4)
        da[i] = h
        fd = (tl.body_wrench(u, alpha + da, V) - tl.body_wrench(u, alpha - da, V)) / (2 * h)
        assert np.allclose(J[:, 4 + i], fd, rtol=1e-6, atol=1e-8)
        du = np.zeros(4)
        du[i] = 1.0
        assert np.allclose(J[:, i], tl.body_wrench(du, alpha, V))


def test_rank_scan():
    scan = tl.rank_scan(np.radians([0.0, 30.0, 90.0]), V)
    assert scan.frozen_rank.tolist() == [4, 4, 3]
    assert scan.actuation_rank.tolist() == [6, 6, 6]
    assert np.allclose(scan.drops(), np.full((1, 4), np.pi / 2))


# ----------------------------------------------------------------------------- argument checks

@pytest.mark.parametrize("kwargs, match", [
    ({"mass": -1.0}, "mass must be a positive"),
    ({"c_m": -1e-7}, "c_m must be a non-negative"),
    ({"inertia": (1.0, 1.0)}, "inertia must be the 3 positive"),
    ({"spins": (1, 1, 1)}, "spins must give one spin per arm"),
    ({"spins": (1, 2, 1, -1)}, r"spins\[1\] \(rotor 2\)"),
    ({"arm_angles": (0.0, 0.0, 1.0, 2.0), "spins": (1, -1, 1, -1)}, "rotors 1 and 2 coincide"),
])
def test_vehicle_rejects_bad_parameters(kwargs, match):
    with pytest.raises((TypeError, ValueError), match=match):
        tl.TiltingQuadrotor(**kwargs)


def test_maps_reject_bad_tilts():
    with pytest.raises(ValueError, match=r"alpha must have shape \(4,\)"):
        tl.wrench_map(np.zeros(3), V)
    with pytest.raises(ValueError, match="alpha must be finite"):
        tl.wrench_map([0.0, np.nan, 0.0, 0.0], V)
    with pytest.raises(TypeError, match="vehicle must be a tilting.TiltingQuadrotor"):
        tl.wrench_map(np.zeros(4), "quadrotor")
    with pytest.raises(ValueError, match="u_w must be finite squared rotor speeds"):
        tl.body_wrench(np.zeros(3), np.zeros(4), V)


def test_actuation_rank_with_stopped_rotors():
    """J = A blockdiag(P_i), det P_i = c_f^2 u_w,i: rank 6 while every rotor spins; a stopped rotor's tilt does
    nothing. One stopped: still 6; two opposite stopped: 6 at generic tilts, 5 at alpha = 0 (with 1 and 3 stopped
    only their lateral forces made f_y); three: 5; all four: the frozen map's 4."""
    hover = np.full(4, V.hover_squared_speed)
    tilts = RNG.uniform(-np.pi, np.pi, size=(30, 4))
    expected = {(): (6, 6), (0,): (6, 6), (0, 1): (6, 6), (0, 2): (6, 5), (1, 3): (6, 5), (0, 1, 2): (5, 5),
                (0, 1, 2, 3): (4, 4)}
    for stopped, (generic, untilted) in expected.items():
        u = hover.copy()
        u[list(stopped)] = 0.0
        assert {tl.actuation_rank(a, u, V) for a in tilts} == {generic}, stopped
        assert tl.actuation_rank(np.zeros(4), u, V) == untilted, stopped
    # the factorisation itself
    alpha, u = RANDOM_TILTS[3], RNG.uniform(1e5, 2e5, 4)
    from multirotor_lib.physics import voliro as vo
    P = np.zeros((8, 8))
    for i in range(4):
        c, s = np.cos(alpha[i]), np.sin(alpha[i])
        P[[i, 4 + i], i] = V.c_f * np.array([c, s])                       # d(F_v, F_l)/d u_w,i
        P[[i, 4 + i], 4 + i] = V.c_f * u[i] * np.array([-s, c])           # d(F_v, F_l)/d alpha_i
    assert np.allclose(vo.component_matrix(V) @ P, tl.actuation_jacobian(alpha, u, V), rtol=1e-10, atol=1e-15)

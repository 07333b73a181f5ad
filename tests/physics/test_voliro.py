"""Tests of multirotor_lib.physics.voliro: the Voliro allocation (Kamel et al., IEEE RAM 2018) and the full-pose controller.

The vehicle is the 2024/25 template's (COURSE.md): m = 1.32 kg, c_f = 1.65776e-5 N s^2,
c_m = 2.1792e-7 N m s^2, l = 0.45 m, rotors on +x, +y, -x, -y, spins +, -, +, -.
"""
import numpy as np
import pytest

from multirotor_lib.physics import tilting as tl
from multirotor_lib.physics import voliro as vo
from multirotor_lib.physics.rotations import Rx, Ry, Rz, hat

V = tl.TEMPLATE_VEHICLE
W_HOVER = np.array([0.0, 0.0, -V.mass * V.g, 0.0, 0.0, 0.0])
R_TILTED = Rz(np.pi) @ Ry(np.pi / 4) @ Rx(np.pi / 4)
RNG = np.random.default_rng(5)


# ----------------------------------------------------------------------------- the component map

@pytest.mark.parametrize("model", tl.MODELS)
def test_component_map_reproduces_G(model):
    """A [c_f u cos a; c_f u sin a] = G(alpha) u for any tilts and speeds."""
    A = vo.component_matrix(V, model=model)
    assert A.shape == (6, 8) and np.linalg.matrix_rank(A) == 6
    for _ in range(10):
        alpha, u = RNG.uniform(-np.pi, np.pi, 4), RNG.uniform(0, 3e5, 4)
        components = np.concatenate([V.c_f * u * np.cos(alpha), V.c_f * u * np.sin(alpha)])
        assert np.allclose(A @ components, tl.body_wrench(u, alpha, V, model=model), rtol=1e-12, atol=1e-12)


def test_component_columns_from_geometry():
    """Vertical column: [-e3; p x (-e3) + s (c_m/c_f)(-e3)]; lateral: [t; p x t + s (c_m/c_f) t]."""
    A = vo.component_matrix(V)
    k = V.c_m / V.c_f
    for i in range(4):
        p, t, s = V.positions[i], V.tangential[i], V.spins[i]
        down = np.array([0.0, 0.0, -1.0])
        assert np.allclose(A[:, i], np.concatenate([down, np.cross(p, down) + s * k * down]))
        assert np.allclose(A[:, 4 + i], np.concatenate([t, np.cross(p, t) + s * k * t]))


def test_null_space_and_minimum_norm():
    """The null space is 2-D; the pseudo-inverse's components have no part in it, and adding any null
    direction keeps the wrench but raises the norm (= c_f^2 sum u_w^2)."""
    A, N = vo.component_matrix(V), vo.component_null_space(V)
    assert N.shape == (8, 2) and np.allclose(A @ N, 0, atol=1e-12) and np.allclose(N.T @ N, np.eye(2))
    wrench = np.array([1.0, -2.0, -12.0, 0.1, -0.05, 0.02])
    sol = vo.allocate(wrench, V)
    assert np.allclose(N.T @ sol.components, 0, atol=1e-12)
    for z in RNG.normal(size=(5, 2)):
        other = sol.components + N @ z
        assert np.allclose(A @ other, wrench)
        assert np.linalg.norm(other) > np.linalg.norm(sol.components)
    assert np.sum(sol.u_w ** 2) * V.c_f ** 2 == pytest.approx(np.sum(sol.components ** 2))


# ----------------------------------------------------------------------------- allocation

@pytest.mark.parametrize("model", tl.MODELS)
def test_round_trip_reproduces_the_wrench(model):
    """G(alpha(u)) u_w^2 = the requested wrench, both plants, random wrenches."""
    for _ in range(20):
        wrench = W_HOVER + RNG.normal(scale=[3, 3, 3, 0.3, 0.3, 0.1])
        sol = vo.allocate(wrench, V, model=model)
        assert sol.feasible and sol.message == "ok"
        assert np.allclose(tl.body_wrench(sol.u_w, sol.alpha, V, model=model), wrench, rtol=1e-10, atol=1e-10)
        assert np.allclose(sol.residual, 0, atol=1e-10) and np.all(sol.u_w >= 0)
        assert np.allclose(sol.speeds ** 2, sol.u_w)


def test_units_of_u_w():
    """u_w = |F| / c_f is a SQUARED speed: the template's hover 195281.58 rad^2/s^2, w = 441.9 rad/s."""
    sol = vo.allocate(W_HOVER, V)
    assert np.allclose(sol.u_w, 195281.58, atol=0.01)
    assert np.allclose(sol.speeds, 441.906, atol=1e-3)
    assert np.allclose(sol.F_v, V.mass * V.g / 4) and np.allclose(sol.F_l, 0, atol=1e-12)


def test_hover_gives_zero_tilt_and_equal_speeds():
    for model in tl.MODELS:
        sol = vo.allocate(W_HOVER, V, model=model)
        assert np.allclose(sol.alpha, 0, atol=1e-12) and np.allclose(sol.u_w, V.hover_squared_speed)


def test_pure_lateral_force_gives_the_expected_tilts():
    """f_y = 2 N at hover thrust: rotors 1 and 3 (on the x arm, whose tangents are +-y) lean, 2 and 4 stay.

    Rotor 1 gives F_l = +1 N, rotor 3 F_l = -1 N (its tangent is -y); their drag torques (c_m/c_f per N,
    both about +y) are balanced by F_v,1 - F_v,3 = -2 c_m / (c_f l); F_v,1 + F_v,3 = m g / 2.
    """
    sol = vo.allocate([0, 2.0, -V.mass * V.g, 0, 0, 0], V)
    assert np.allclose(sol.F_l, [1.0, 0.0, -1.0, 0.0], atol=1e-12)
    delta = -2 * V.c_m / (V.c_f * V.arm_length)
    quarter = V.mass * V.g / 4
    F_v1, F_v3 = quarter + delta / 2, quarter - delta / 2
    assert np.allclose(sol.F_v, [F_v1, quarter, F_v3, quarter])
    assert np.allclose(sol.alpha, [np.arctan2(1, F_v1), 0, np.arctan2(-1, F_v3), 0], atol=1e-12)
    assert np.degrees(sol.alpha[0]) == pytest.approx(17.31, abs=0.01)
    # a force along x is produced by rotors 2 and 4 instead (tangents -x and +x)
    sol_x = vo.allocate([2.0, 0, -V.mass * V.g, 0, 0, 0], V)
    assert np.allclose(sol_x.F_l[[0, 2]], 0, atol=1e-12) and np.allclose(sol_x.F_l[[1, 3]], [-1, 1])


def test_limits_are_reported_never_clipped():
    wrench = [0, 2.0, -V.mass * V.g, 0, 0, 0]
    free = vo.allocate(wrench, V)
    limited = vo.allocate(wrench, V, alpha_max=np.radians(10), w_max=450.0, w_min=443.0)
    assert not limited.feasible
    assert np.allclose(limited.alpha, free.alpha) and np.allclose(limited.u_w, free.u_w)   # nothing clipped
    text = "\n".join(limited.violations)
    assert "rotor 1: alpha = +17.31 deg beyond the tilt limit +-10 deg" in text
    assert "rotor 3: alpha = -17.02 deg beyond the tilt limit +-10 deg" in text
    assert "rotor 1: w = 450.2 rad/s above w_max = 450 rad/s" in text
    assert "rotor 2: w = 441.9 rad/s below w_min = 443 rad/s" in text
    assert len(limited.violations) == 6 and limited.message.startswith("infeasible: ")
    with pytest.raises(ValueError, match="rotor 1: alpha"):
        vo.allocate(wrench, V, alpha_max=np.radians(10), strict=True)
    assert vo.allocate(wrench, V, alpha_max=np.radians(20), w_max=500.0).feasible


@pytest.mark.parametrize("kwargs, match", [
    ({"wrench": [0, 0, -1]}, "wrench must be a finite 6-vector"),
    ({"wrench": [0, 0, np.nan, 0, 0, 0]}, "wrench must be a finite 6-vector"),
    ({"wrench": W_HOVER, "alpha_max": -1.0}, "alpha_max must be None"),
    ({"wrench": W_HOVER, "w_max": 100.0, "w_min": 200.0}, "w_min must be below w_max"),
    ({"wrench": W_HOVER, "model": "simulink"}, "model must be one of"),
])
def test_allocate_rejects_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        vo.allocate(vehicle=V, **kwargs)


# ----------------------------------------------------------------------------- controller math

def test_errors_follow_the_template():
    R_d = Rz(0.3)
    R = R_d @ Rx(0.2)
    w, w_d = np.array([0.1, -0.2, 0.3]), np.array([0.0, 0.1, 0.5])
    e = vo.pose_errors([1, 2, 3], [0, 1, 0], R, w, [1, 1, 1], [0, 0, 0], R_d, w_d)
    assert np.allclose(e.e_p, [0, 1, 2]) and np.allclose(e.e_v, [0, 1, 0])
    assert np.allclose(e.e_R, [np.sin(0.2), 0, 0])
    assert np.allclose(e.e_w, w - R.T @ R_d @ w_d)


def test_wrench_inverts_the_plant():
    """With the commanded wrench, the plant's accelerations are the desired ones: m p_ddot = m g e3 + R f_b,
    I_b w_dot = -S(w) I_b w + tau_b."""
    R, w = Rz(0.4) @ Ry(-0.3) @ Rx(0.2), np.array([0.3, -0.1, 0.2])
    a_c, w_dot_c = np.array([0.5, -1.0, 2.0]), np.array([1.0, 2.0, -3.0])
    wrench = vo.body_wrench_command(a_c, w_dot_c, R, w, V)
    p_ddot = V.g * np.array([0, 0, 1.0]) + R @ wrench[:3] / V.mass
    w_dot = np.linalg.solve(V.I_b, -hat(w) @ V.I_b @ w + wrench[3:])
    assert np.allclose(p_ddot, a_c) and np.allclose(w_dot, w_dot_c)


def test_angular_feedforward_is_the_derivative_of_the_reference_rate():
    """e_w_dot = w_dot - d/dt(R^T R_d w_d): with zero errors the commanded w_dot_c keeps e_w = 0 (finite difference)."""
    R_d0, R0 = Rz(0.3), Rz(0.3) @ Rx(0.1)
    w, w_d, w_d_dot = np.array([0.2, -0.1, 0.4]), np.array([0.1, 0.3, -0.2]), np.array([0.5, -0.4, 0.3])
    zero = vo.PoseErrors(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    _, w_dot_c = vo.desired_accelerations(zero, R0, w, np.zeros(3), R_d0, w_d, w_d_dot, vo.VoliroGains())
    from scipy.linalg import expm
    h = 1e-6
    R1, R_d1 = R0 @ expm(hat(w) * h), R_d0 @ expm(hat(w_d) * h)
    rate = (R1.T @ R_d1 @ (w_d + h * w_d_dot) - R0.T @ R_d0 @ w_d) / h
    assert np.allclose(w_dot_c, rate, atol=1e-5)


def test_hover_at_the_tilted_attitude():
    """The template's last 10 s: at p_d = (1, 1, -4), R = R_d = Rz(pi) Ry(pi/4) Rx(pi/4), at rest.

    The wrench balances gravity (R f_b = -m g e3, tau_b = 0); the allocation's rotors all spin
    near hover speed (465-544 rad/s vs 442) with tilts of 62-72 deg that make the total thrust vertical.
    """
    p, z = np.array([1.0, 1.0, -4.0]), np.zeros(3)
    for model in tl.MODELS:
        cmd = vo.voliro_control(p, z, R_TILTED, z, p, z, z, R_TILTED, z, z, V, model=model)
        assert np.allclose(cmd.wrench[:3], -V.mass * V.g * R_TILTED.T @ [0, 0, 1]) and np.allclose(cmd.wrench[3:], 0)
        assert np.allclose(cmd.wrench[:3], V.mass * V.g * np.array([np.sqrt(0.5), -0.5, -0.5]))
        achieved = tl.body_wrench(cmd.u_w, cmd.alpha, V, model=model)
        assert np.allclose(R_TILTED @ achieved[:3], [0, 0, -V.mass * V.g], atol=1e-9)
        assert np.allclose(achieved[3:], 0, atol=1e-9)
        assert cmd.allocation.feasible
        speeds = np.sqrt(cmd.u_w)
        assert speeds.min() > 460 and speeds.max() < 550 and speeds.max() / speeds.min() < 1.2
        assert np.all((np.abs(np.degrees(cmd.alpha)) > 60) & (np.abs(np.degrees(cmd.alpha)) < 75))
        for e in (cmd.errors.e_p, cmd.errors.e_v, cmd.errors.e_R, cmd.errors.e_w):
            assert np.allclose(e, 0)
    consistent = vo.voliro_control(p, z, R_TILTED, z, p, z, z, R_TILTED, z, z, V)
    assert np.allclose(np.degrees(consistent.alpha), [-62.11, -72.03, 64.79, 69.05], atol=0.01)
    # rotors 2 and 4 lean the same way along body x (tangents -x, +x): F_l,2 = -F_l,4
    assert np.allclose(consistent.allocation.F_l[1], -consistent.allocation.F_l[3])


def test_consistent_commands_on_the_template_plant_at_the_tilted_hover():
    """Allocating with the consistent map and flying the template's plant leaves a roll torque
    2 (c_m / c_f) (F_l,4 - F_l,2) = 0.24 N m at the tilted hover (its yaw terms cancel, F_l,2 = -F_l,4)."""
    p, z = np.array([1.0, 1.0, -4.0]), np.zeros(3)
    cmd = vo.voliro_control(p, z, R_TILTED, z, p, z, z, R_TILTED, z, z, V)
    error = tl.body_wrench(cmd.u_w, cmd.alpha, V, model="template") - cmd.wrench
    F_l = cmd.allocation.F_l
    assert error[3] == pytest.approx(2 * V.c_m / V.c_f * (F_l[3] - F_l[1]))
    assert error[3] == pytest.approx(0.2407, abs=1e-4)
    assert np.allclose(np.delete(error, 3), 0, atol=1e-9)


def test_gains_validation():
    assert vo.VoliroGains(K_p=5.0).K_p == (5.0, 5.0, 5.0)
    with pytest.raises(ValueError, match="K_R must be 3 non-negative"):
        vo.VoliroGains(K_R=(1.0, -1.0, 1.0))


def test_model_mismatch_loses_the_yaw_authority():
    """Allocating with one map and flying the other plant keeps 0.09 % of a commanded yaw torque
    (both make yaw by a common lateral swirl, which rotors 2 and 4 reverse in the template's map),
    and leaks 2 c_m / c_f N m of roll per newton of body-x force."""
    yaw = W_HOVER + np.array([0, 0, 0, 0, 0, 0.1])
    for allocate_with, plant in (("consistent", "template"), ("template", "consistent")):
        sol = vo.allocate(yaw, V, model=allocate_with)
        achieved = tl.body_wrench(sol.u_w, sol.alpha, V, model=plant)
        assert achieved[5] / 0.1 == pytest.approx(8.53e-4, rel=1e-2)
        assert np.allclose(tl.body_wrench(sol.u_w, sol.alpha, V, model=allocate_with), yaw)
    sol = vo.allocate(W_HOVER + np.array([1.0, 0, 0, 0, 0, 0]), V)
    error = tl.body_wrench(sol.u_w, sol.alpha, V, model="template") - sol.wrench
    assert error[3] == pytest.approx(2 * V.c_m / V.c_f) and np.allclose(np.delete(error, 3), 0, atol=1e-9)


@pytest.mark.parametrize("model", tl.MODELS)
def test_symbolic_component_map_equals_numeric(model):
    d = tl.wrench_map_symbolic(V)
    A = vo.component_matrix_symbolic(V, model=model)
    numeric = np.array(A.subs({d.l: V.arm_length, d.c_f: V.c_f, d.c_m: V.c_m}), dtype=float)
    assert np.allclose(numeric, vo.component_matrix(V, model=model), rtol=1e-12, atol=1e-15)
    assert not any(a in A.free_symbols for a in d.alpha)     # constant: no tilt left in it


def test_loop_allocation_compiles_and_agrees():
    """allocate_into (the compiled controller's form) gives allocate's speeds and tilts, under numba too."""
    import numba
    compiled = numba.njit(vo.allocate_into)
    for model in tl.MODELS:
        P = np.linalg.pinv(vo.component_matrix(V, model=model))
        for _ in range(5):
            wrench = W_HOVER + RNG.normal(scale=[3, 3, 3, 0.3, 0.3, 0.1])
            sol = vo.allocate(wrench, V, model=model)
            for f in (vo.allocate_into, compiled):
                u, a = np.empty(4), np.empty(4)
                f(u, a, wrench, P, V.c_f)
                assert np.allclose(u, sol.u_w, rtol=1e-12) and np.allclose(a, sol.alpha, atol=1e-12)

"""The geometric controller (Lee, Leok, McClamroch, CDC 2010) in the course's NED form."""
import numpy as np
import pytest

from multirotor_lib.physics import planning, rotations
from multirotor_lib.controllers.geometric import GeometricController, gain_matrix
from multirotor_lib.physics.dynamics import GRAVITY
from multirotor_lib.sim.simulation import Plant, SimulationDiverged, simulate

PLAN = planning.course_trajectory()
HOVER = planning.hover((0.0, 0.0, -1.0))
# the seed's gains (COURSE.md, exercise 5)
K_P, K_V, K_R, K_W = np.diag([50.0, 50, 100]), 5 * np.eye(3), np.diag([100.0, 100, 200]), np.diag([30.0, 30, 5])


def final_errors(result):
    return {name: float(np.abs(getattr(result, name)[-1]).max()) for name in ("e_p", "e_v", "e_R", "e_w")}


@pytest.mark.parametrize("mode", ["template", "ideal"])
def test_course_trajectory_final_errors_below_1e6(mode):
    # COURSE.md: the seed's gains converge to errors below 1e-6 at 30 s (checked, not assumed)
    result = simulate(GeometricController.course_template(mode=mode), PLAN, t_final=30.0)
    assert result.completed and result.t[-1] == pytest.approx(30.0)
    for name, value in final_errors(result).items():
        assert value < 1e-6, (name, value)
    # ... and they track during the motion too (not only after the hold)
    assert np.abs(result.e_p).max() < (2e-5 if mode == "template" else 1e-6)
    assert result.orthonormality_error.max() < 1e-14


def test_template_and_ideal_differ_by_the_discrete_scheme_only():
    template = simulate(GeometricController.course_template(), PLAN, t_final=10.0)
    ideal = simulate(GeometricController.course_template(mode="ideal"), PLAN, t_final=10.0)
    # the backward difference lags the analytic w_d by about Ts/2: small, but not zero
    difference = np.abs(template.w_d[10:] - ideal.w_d[10:]).max()
    assert 1e-8 < difference < 1e-2 * np.abs(ideal.w_d).max()
    np.testing.assert_allclose(template.p, ideal.p, atol=5e-5)


def test_startup_spike_comes_from_the_12N_initial_delay():
    controller = GeometricController.course_template()
    m, Ts = controller.mass, 1e-3
    hover_thrust = m * GRAVITY
    assert hover_thrust == pytest.approx(11.772)
    result = simulate(controller, PLAN, t_final=1.0, Ts=Ts)
    # the delay's initial value is applied during the first sample, then the computed hover thrust
    assert result.u_T[0] == 12.0
    assert result.u_T[1] == pytest.approx(hover_thrust, abs=1e-12)
    # the excess (12 - 11.772) N pushes the vehicle UP (-z in NED) for one sample
    assert result.v[1, 2] == pytest.approx(-(12.0 - hover_thrust) / m * Ts, rel=1e-9)
    assert np.argmax(np.abs(result.u_T - hover_thrust)) == 0       # the largest thrust deviation
    # without the delay there is no spike: the ideal controller starts at the hover thrust
    ideal = simulate(GeometricController.course_template(mode="ideal"), PLAN, t_final=1.0)
    assert ideal.u_T[0] == pytest.approx(hover_thrust, abs=1e-12)
    assert abs(ideal.v[1, 2]) < 1e-9
    # same initial thrust as the hover: the template's spike disappears too
    no_spike = simulate(GeometricController.course_template(initial_thrust=hover_thrust), PLAN, t_final=1.0)
    assert np.abs(no_spike.e_v).max() < np.abs(result.e_v).max() / 10


@pytest.mark.parametrize("mode", ["template", "ideal"])
def test_hover_recovers_from_position_and_yaw_errors(mode):
    # the template's backward difference starts from R_bd(-1) = I, so R_bd(0) must be I: start at the
    # reference, perturb the body rates only; the analytic controller takes any start
    if mode == "template":
        psi, kwargs = 0.0, dict(w0=(0.3, -0.2, 0.4))
    else:
        psi, kwargs = 0.5, dict(p0=(0.5, -0.3, -0.5), R0=rotations.rpy_to_R([0.3, 0.2, 1.0]), w0=(0.1, 0.2, -0.3))
    result = simulate(GeometricController.course_template(mode=mode), planning.hover((0, 0, -1), psi=psi),
                      t_final=30.0, **kwargs)
    for name, value in final_errors(result).items():
        assert value < 1e-6, (name, value)
    np.testing.assert_allclose(result.eta[-1, 2], psi, atol=1e-6)


def test_template_start_away_from_identity_kicks_w_d():
    # the first backward difference (R_bd(0) - I)/Ts is huge when R_bd(0) is tilted: a documented limit
    with pytest.raises(SimulationDiverged, match="angular velocity"):
        simulate(GeometricController.course_template(), HOVER, t_final=1.0, p0=(0.05, 0.0, -1.0))


def test_ideal_w_d_is_the_derivative_of_R_d_along_the_flight():
    # during a transient the analytic w_d, w_d_dot must equal the numerical rates of the logged R_d
    result = simulate(GeometricController.course_template(mode="ideal"), PLAN, t_final=3.0, w0=(0.2, -0.1, 0.3))
    Ts, R_d = 1e-3, result.R_d
    R_d_dot = (R_d[2:] - R_d[:-2]) / (2 * Ts)
    W = np.swapaxes(R_d[1:-1], 1, 2) @ R_d_dot
    w_numeric = np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], axis=1)
    assert np.abs(result.w_d).max() > 1e-2                 # a real transient
    np.testing.assert_allclose(w_numeric, result.w_d[1:-1], atol=1e-5)
    w_dot_numeric = (result.w_d[2:] - result.w_d[:-2]) / (2 * Ts)
    np.testing.assert_allclose(w_dot_numeric, result.w_d_dot[1:-1], atol=3e-4)


def test_reference_only_feedforward_is_unstable_with_the_template_gains():
    # dropping the feedback part of R_bd's rate from w_d: the attitude loop's damping then resists
    # the rotation it should follow, and the position loop (sqrt(50/1.2) = 6.5 rad/s) goes unstable
    ideal = simulate(GeometricController.course_template(mode="ideal"), HOVER, t_final=20.0, p0=(0.1, 0, -1))
    reference = simulate(GeometricController.course_template(mode="reference"), HOVER, t_final=20.0,
                         p0=(0.1, 0, -1))
    assert np.abs(ideal.e_p[-1]).max() < 1e-6
    assert np.abs(reference.e_p[-1]).max() > 0.1             # grew from the 0.1 m start


def test_u_T_is_A_projected_on_the_thrust_axis():
    # u_T = -A^T R e3 = |A| z_bd^T z_b: it shrinks with the attitude error
    result = simulate(GeometricController.course_template(mode="ideal"), HOVER, t_final=2.0,
                      R0=rotations.rpy_to_R([0.6, 0.0, 0.0]))
    z_bd, z_b = result.R_d[:, :, 2], result.R[:, :, 2]
    np.testing.assert_allclose(result.u_T, np.linalg.norm(result.A, axis=1) * np.sum(z_bd * z_b, axis=1))
    np.testing.assert_allclose(result.u_T[0], 1.2 * GRAVITY * np.cos(0.6), rtol=1e-12)


def test_steady_error_under_mass_and_force_mismatch():
    """No integral action: at rest, thrust A balances m_true g e3 + f_e, so
    -K_p e_p - m_ctrl g e3 = -m_true g e3 - f_e  ->  e_p = K_p^-1 ((m_true - m_ctrl) g e3 + f_e),
    and the torque balance -K_R e_R + tau_e = 0 gives e_R = K_R^-1 tau_e (derived here, verified below)."""
    controller = GeometricController.course_template()
    m_true, f_e, tau_e = 1.25, np.array([0.5, 0.5, 0.0]), np.array([0.0, 0.0, 0.2])   # COURSE.md's flight
    result = simulate(controller, PLAN, t_final=30.0, plant=Plant(mass=m_true), wrench=np.concatenate([f_e, tau_e]))
    expected = np.linalg.solve(K_P, (m_true - controller.mass) * GRAVITY * np.array([0, 0, 1.0]) + f_e)
    np.testing.assert_allclose(expected, [0.01, 0.01, 0.004905])
    np.testing.assert_allclose(result.e_p[-1], expected, atol=1e-9)
    np.testing.assert_allclose(result.e_R[-1], np.linalg.solve(K_R, tau_e), atol=1e-9)
    assert np.abs(result.v[-1]).max() < 1e-9


def test_ideal_mode_mass_error_only_gives_the_same_offset():
    # a vertical model error keeps the model's acceleration vertical: R_bd does not turn, w_d = 0
    result = simulate(GeometricController.course_template(mode="ideal"), PLAN, t_final=30.0, plant=Plant(mass=1.25))
    np.testing.assert_allclose(result.e_p[-1], [0, 0, 0.05 * GRAVITY / 100], atol=1e-9)


def test_ideal_mode_feedforward_inherits_a_horizontal_force():
    # at rest the model believes a = g e3 - u_T z_b / m = -f_e / m, hence A_dot = -K_v a: a fictitious w_d
    f_e = np.array([0.5, 0.5, 0.0])
    result = simulate(GeometricController.course_template(mode="ideal"), PLAN, t_final=30.0,
                      wrench=np.concatenate([f_e, np.zeros(3)]))
    assert np.abs(result.v[-1]).max() < 1e-9                         # it is an equilibrium...
    assert np.abs(result.e_R[-1]).max() > 1e-2                      # ... with an attitude bias
    A, R_d = result.A[-1], result.R_d[-1]
    A_dot = K_V @ f_e / 1.2
    z_bd_dot = -(np.eye(3) - np.outer(R_d[:, 2], R_d[:, 2])) @ A_dot / np.linalg.norm(A)
    w_d = result.w_d[-1]
    # z_bd_dot = R_d S(w_d) e3, i.e. R_d^T z_bd_dot = (w_d,y, -w_d,x, 0)
    np.testing.assert_allclose(R_d.T @ z_bd_dot, [w_d[1], -w_d[0], 0.0], atol=1e-9)


def test_lee_2010_recovers_from_178_degrees():
    # Lee, Leok, McClamroch (CDC 2010) example vehicle and gains, initial attitude error 178 deg
    controller = GeometricController.lee_2010()
    assert controller.mass == 4.34
    np.testing.assert_allclose(np.diag(controller.K_p), 16 * 4.34)
    np.testing.assert_allclose(np.diag(controller.K_w), 2.54)
    result = simulate(controller, planning.hover((0.0, 0.0, 0.0)), t_final=10.0, R0=rotations.Rx(np.radians(178)))
    # Psi = 1/2 tr(I - R_d^T R) = 1 - cos(angle): just below its maximum 2
    assert result.Psi[0] == pytest.approx(1 - np.cos(np.radians(178)), rel=1e-9)
    assert result.Psi[0] < 2.0
    assert result.u_T[0] < 0                                   # |A| z_bd^T z_b with z_b nearly -z_bd
    assert result.Psi[-1] < 1e-10
    for name, value in final_errors(result).items():
        assert value < 1e-6, (name, value)
    t_recovered = result.t[np.argmax(result.Psi < 1e-3)]
    assert 0.5 < t_recovered < 5.0


def test_free_fall_reference_stops_the_controller_cleanly():
    t = np.arange(0, 1001) * 1e-3
    zeros = np.zeros((t.size, 3))
    falling = planning.Reference(t=t, p=np.tile([0, 0, -1.0], (t.size, 1)) + 0.5 * GRAVITY * np.outer(t ** 2, [0, 0, 1]),
                                 v=GRAVITY * np.outer(t, [0, 0, 1]), a=np.tile([0, 0, GRAVITY], (t.size, 1)),
                                 j=zeros, s=zeros, psi=t * 0, psi_dot=t * 0, psi_ddot=t * 0)
    result = simulate(GeometricController.course_template(mode="ideal"), falling, t_final=1.0)
    assert not result.completed and result.status == 1
    assert "free fall" in result.reason and result.t.size == 0


@pytest.mark.parametrize("mode", ["template", "ideal"])
def test_jit_and_python_agree(mode):
    controller = GeometricController.course_template(mode=mode)
    fast = simulate(controller, PLAN, t_final=0.2, w0=(0.01, 0.02, -0.01))
    slow = simulate(controller, PLAN, t_final=0.2, w0=(0.01, 0.02, -0.01), jit=False)
    np.testing.assert_allclose(slow.u_cmd, fast.u_cmd, rtol=0, atol=1e-11)
    np.testing.assert_allclose(slow.w_d_dot, fast.w_d_dot, rtol=0, atol=1e-9)


def test_gains_accept_scalars_vectors_matrices():
    np.testing.assert_array_equal(gain_matrix(2.0, "K_p"), 2 * np.eye(3))
    np.testing.assert_array_equal(gain_matrix([1, 2, 3], "K_p"), np.diag([1.0, 2, 3]))
    full = np.array([[2.0, 0.5, 0], [0.5, 2, 0], [0, 0, 1]])
    np.testing.assert_array_equal(gain_matrix(full, "K_p"), full)
    controller = GeometricController.course_template(K_p=full)
    np.testing.assert_array_equal(controller.params[13:22], full.ravel())


@pytest.mark.parametrize("name, value, message", [
    ("K_p", (50, -50, 100), "K_p must be positive"),
    ("K_v", 0.0, "K_v must be positive"),
    ("K_R", [[1, 2, 0], [0, 1, 0], [0, 0, 1]], "K_R must be positive"),   # not symmetric
    ("K_w", (1, 2), "K_w must be a scalar, 3 diagonal entries or a 3x3"),
    ("K_p", (np.nan, 1, 1), "K_p must be finite"),
])
def test_bad_gains_are_rejected_by_name(name, value, message):
    with pytest.raises(ValueError, match=message):
        GeometricController.course_template(**{name: value})


def test_bad_mode_mass_inertia():
    with pytest.raises(ValueError, match="mode must be one of"):
        GeometricController.course_template(mode="fast")
    with pytest.raises(ValueError, match="mass must be a positive"):
        GeometricController.course_template(mass=0.0)
    with pytest.raises(ValueError, match="positive definite"):
        GeometricController.course_template(inertia=(1.0, -1.0, 1.0))
    with pytest.raises(ValueError, match="initial_thrust"):
        GeometricController.course_template(initial_thrust=np.inf)


def test_tuned_gains_give_the_chosen_characteristic_polynomials():
    # linearised at hover: m s^2 + K_v s + K_p and I_b s^2 + K_w s + K_R per axis
    I_b = np.diag([1.2416, 1.2416, 2.4832])
    ctrl = GeometricController.tuned(mass=1.2, inertia=I_b, omega_p=2.0, zeta_p=0.8, omega_a=12.0, zeta_a=0.9)
    for axis in range(3):
        assert np.allclose(np.roots([1.2, ctrl.K_v[axis, axis], ctrl.K_p[axis, axis]]),
                           np.roots([1.0, 2 * 0.8 * 2.0, 4.0]))
        assert np.allclose(np.roots([I_b[axis, axis], ctrl.K_w[axis, axis], ctrl.K_R[axis, axis]]),
                           np.roots([1.0, 2 * 0.9 * 12.0, 144.0]))
    assert ctrl.mode == "ideal" and ctrl.initial_thrust == pytest.approx(1.2 * 9.81)
    assert GeometricController.tuned(mass=1.2, inertia=I_b, mode="template").mode == "template"
    with pytest.raises(ValueError, match="attitude loop natural frequency"):
        GeometricController.tuned(mass=1.2, inertia=I_b, omega_a=-1.0)


@pytest.mark.parametrize("kwargs, match", [({"mass": "1.2"}, "mass must be a positive finite number"),
                                           ({"initial_thrust": -1.0}, r"initial_thrust .* \[N\]"),
                                           ({"gravity": np.nan}, r"gravity .* \[m/s\^2\]")])
def test_constructor_arguments_are_checked_by_the_shared_helpers(kwargs, match):
    with pytest.raises((TypeError, ValueError), match=match):
        GeometricController.course_template(**kwargs) if "gravity" not in kwargs else \
            GeometricController(mass=1.2, inertia=(1.0, 1.0, 2.0), K_p=1.0, K_v=1.0, K_R=1.0, K_w=1.0, **kwargs)

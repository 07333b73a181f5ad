"""The SO(3) plant, the sampled loop and its calling convention, the RPY model's consistency."""
import numpy as np
import pytest
import sympy as sp
from numba import njit
from numba.core.registry import CPUDispatcher
from scipy.integrate import solve_ivp

from multirotor_lib.physics import dynamics, planning, rotations
from multirotor_lib.sim import simulation
from multirotor_lib.sim import plant
from multirotor_lib.controllers.geometric import GeometricController
from multirotor_lib import protocol
from multirotor_lib.protocol import RotorHook, controller_kernel
from multirotor_lib.sim.simulation import CommandReplay, Plant, SimulationDiverged, simulate

# exercise 5's vehicle (COURSE.md)
MASS, INERTIA = 1.2, np.diag([1.2416, 1.2416, 2 * 1.2416])
HOVER = planning.hover((0.0, 0.0, -1.0))


def replay(commands, **kwargs):
    return CommandReplay(commands, mass=kwargs.pop("mass", MASS), inertia=kwargs.pop("inertia", INERTIA))


def smooth_commands(n, Ts, *, thrust=MASS * dynamics.GRAVITY):
    """Smooth, non-trivial inputs exciting all three axes (for model comparisons)."""
    t = np.arange(n) * Ts
    return np.column_stack([thrust + 0.5 * np.sin(2 * t), 0.02 * np.sin(3 * t), 0.03 * np.cos(2.5 * t),
                            0.01 * np.sin(1.7 * t + 0.3)])


# --------------------------------------------------------------------------- plant pieces

def test_plant_rates_match_the_equations():
    rng = np.random.default_rng(1)
    R = rotations.rpy_to_R([0.3, -0.2, 1.0])
    p, v, w = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    u_T, tau, f_e, tau_e = 13.0, rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    x = np.concatenate([p, v, R.ravel(), w])
    dx = np.empty(18)
    model = plant.PlantModel(MASS, INERTIA, np.linalg.inv(INERTIA), 9.81)
    plant.plant_rates(x, np.array([0.0, 0.0, -u_T]), tau, f_e, tau_e, model, dx)
    np.testing.assert_allclose(dx[0:3], v)
    np.testing.assert_allclose(dx[3:6], 9.81 * dynamics.E3 - u_T / MASS * R @ dynamics.E3 + f_e / MASS)
    np.testing.assert_allclose(dx[6:15].reshape(3, 3), R @ rotations.hat(w))
    np.testing.assert_allclose(dx[15:18], np.linalg.solve(INERTIA, -np.cross(w, INERTIA @ w) + tau + tau_e))
    # the full body wrench: p_ddot = g e3 + (R f_b + f_e)/m
    f_b = rng.normal(size=3)
    plant.plant_rates(x, f_b, tau, f_e, tau_e, model, dx)
    np.testing.assert_allclose(dx[3:6], 9.81 * dynamics.E3 + (R @ f_b + f_e) / MASS)


@pytest.mark.parametrize("size", [1e-12, 1e-6, 1e-3, 0.3])
def test_orthonormalise_is_the_svd_projection(size):
    rng = np.random.default_rng(7)
    for _ in range(5):
        R = rotations.rpy_to_R(rng.uniform(-1.5, 1.5, 3)) + size * rng.normal(size=(3, 3))
        expected = rotations.project_to_SO3(R)
        projected = R.copy()
        plant.orthonormalise(projected)
        np.testing.assert_allclose(projected, expected, atol=1e-13)
        rotations.check_rotation(projected, tol=1e-14)


def test_free_fall_is_exact_parabola():
    # zero thrust: p = p0 + g t^2 e3 / 2 (RK4 integrates a quadratic exactly)
    result = simulate(replay([[0.0, 0, 0, 0]]), HOVER, t_final=1.0)
    np.testing.assert_allclose(result.p[:, 2], -1.0 + 0.5 * 9.81 * result.t ** 2, atol=1e-12)
    np.testing.assert_allclose(result.a, np.tile([0.0, 0.0, 9.81], (result.t.size, 1)))


def test_torque_free_rotation_conserves_energy_and_momentum():
    # asymmetric body spinning near its intermediate axis: a hard case for the integrator
    inertia = np.diag([0.08, 0.0845, 0.1377])
    result = simulate(CommandReplay([[0.0, 0, 0, 0]], mass=1.0, inertia=inertia), HOVER, t_final=5.0,
                      w0=(0.1, 3.0, 0.1), substeps=2)
    energy = 0.5 * np.einsum("ni,ij,nj->n", result.w, inertia, result.w)
    momentum_world = np.einsum("nij,nj->ni", result.R, result.w @ inertia)
    np.testing.assert_allclose(energy, energy[0], rtol=1e-8)
    np.testing.assert_allclose(momentum_world, np.tile(momentum_world[0], (result.t.size, 1)), atol=1e-8)
    assert result.orthonormality_error.max() < 1e-14


# --------------------------------------------------------------------------- RPY model

def test_Mdot_minus_2C_is_skew_symmetric_numerically():
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(5):
        eta, eta_dot = rng.uniform(-1.2, 1.2, 3), rng.normal(size=3)
        M_dot = (dynamics.M_matrix(eta + h * eta_dot, INERTIA) - dynamics.M_matrix(eta - h * eta_dot, INERTIA)) / (2 * h)
        N = M_dot - 2 * dynamics.C_matrix(eta, eta_dot, INERTIA)
        np.testing.assert_allclose(N + N.T, 0.0, atol=1e-7)


def test_Mdot_minus_2C_is_skew_symmetric_symbolically():
    model = dynamics.rpy_model_symbolic()
    eta, eta_dot, M, C = model["eta"], model["eta_dot"], model["M"], model["C"]
    M_dot = sum((M.diff(eta[i]) * eta_dot[i] for i in range(3)), sp.zeros(3, 3))
    N = M_dot - 2 * C
    assert sp.simplify(N + N.T) == sp.zeros(3, 3)


def test_rpy_model_and_so3_model_fly_the_same():
    """Same inputs (held over each sample) into both models: eta and p agree (course RPY model vs SO(3))."""
    Ts, t_final = 1e-2, 2.0
    n = int(round(t_final / Ts)) + 1
    commands = smooth_commands(n, Ts)
    f_e, tau_e = np.array([0.3, -0.2, 0.1]), np.array([0.01, -0.02, 0.015])   # tau_e in BODY axes
    eta0 = np.array([0.1, -0.05, 0.2])
    result = simulate(replay(commands), HOVER, t_final=t_final, Ts=Ts, R0=rotations.rpy_to_R(eta0),
                      wrench=np.concatenate([f_e, tau_e]), substeps=10)

    def rpy_rates(t, y, u_T, tau):
        eta, p_dot, eta_dot = y[3:6], y[6:9], y[9:12]
        R = rotations.Rz(eta[2]) @ rotations.Ry(eta[1]) @ rotations.Rx(eta[0])
        p_ddot = 9.81 * dynamics.E3 - u_T / MASS * R @ dynamics.E3 + f_e / MASS
        Q = rotations.Q_matrix(eta)
        # M eta_ddot + C eta_dot = Q^T (tau + tau_e): the body torque mapped to eta-space
        rhs = Q.T @ (tau + tau_e) - dynamics.C_matrix(eta, eta_dot, INERTIA) @ eta_dot
        eta_ddot = np.linalg.solve(dynamics.M_matrix(eta, INERTIA), rhs)
        return np.concatenate([p_dot, eta_dot, p_ddot, eta_ddot])

    y = np.concatenate([[0, 0, -1.0], eta0, np.zeros(6)])
    eta_rpy, p_rpy = [eta0], [y[:3]]
    for k in range(n - 1):           # sample by sample: each interval has constant inputs
        y = solve_ivp(rpy_rates, (k * Ts, (k + 1) * Ts), y, args=(commands[k, 0], commands[k, 1:]),
                      rtol=1e-10, atol=1e-12, method="DOP853").y[:, -1]
        eta_rpy.append(y[3:6])
        p_rpy.append(y[:3])
    np.testing.assert_allclose(result.eta, np.array(eta_rpy), atol=1e-8)
    np.testing.assert_allclose(result.p, np.array(p_rpy), atol=1e-8)
    assert np.ptp(result.eta, axis=0).min() > 0.01       # the flight really rotated about every axis


# --------------------------------------------------------------------------- loop and result

def test_result_series_are_consistent():
    result = simulate(GeometricController.course_template(), planning.course_trajectory(), t_final=5.0)
    n = result.t.size
    assert n == 5001 and result.completed and result.reason == "completed"
    np.testing.assert_allclose(result.t[1] - result.t[0], 1e-3)
    for k in (0, 1234, n - 1):
        np.testing.assert_allclose(result.eta[k], rotations.R_to_rpy(result.R[k]), atol=1e-12)
        np.testing.assert_allclose(result.eta_dot[k], rotations.omega_to_eta_dot(result.eta[k], result.w[k]))
    # the model accelerations are the derivatives of the velocities (central differences, Ts^2 accuracy)
    dv = (result.v[2:] - result.v[:-2]) / (2e-3)
    np.testing.assert_allclose(dv, 0.5 * (result.a[1:-1] + result.a[:-2]), atol=5e-3)
    np.testing.assert_allclose(result.e_p, result.p - result.p_d)
    np.testing.assert_array_equal(result.u_cmd, result.u_applied)
    assert result.R_d.shape == (n, 3, 3) and result.Psi.shape == (n,)
    with pytest.raises(AttributeError, match="controller logs"):
        result.e_eta


def test_until_cuts_every_series():
    result = simulate(GeometricController.course_template(), planning.course_trajectory(), t_final=2.0)
    first = result.until(0.5)
    assert first.t.size == 501 and first.t[-1] == pytest.approx(0.5)
    np.testing.assert_array_equal(first.eta, result.eta[:501])
    np.testing.assert_array_equal(first.R_d, result.R_d[:501])
    np.testing.assert_array_equal(first.p_d, result.p_d[:501])


def test_constant_external_wrench_acts_in_world_and_body_frames():
    eta0 = np.array([0.0, 0.0, 0.5])                   # yawed: body and world axes differ
    wrench = np.array([0.6, -0.3, 0.0, 0.0, 0.0, 0.0])
    result = simulate(replay([[MASS * 9.81, 0, 0, 0]]), HOVER, t_final=1.0, R0=rotations.rpy_to_R(eta0),
                      wrench=wrench)
    np.testing.assert_allclose(result.v[-1], wrench[:3] / MASS * 1.0, atol=1e-12)   # world force
    # a body torque tau_e acts exactly like the same commanded torque
    torque = [0.01, -0.02, 0.03]
    by_wrench = simulate(replay([[MASS * 9.81, 0, 0, 0]]), HOVER, t_final=1.0, wrench=[0, 0, 0, *torque])
    by_command = simulate(replay([[MASS * 9.81, *torque]]), HOVER, t_final=1.0)
    np.testing.assert_allclose(by_wrench.R, by_command.R, atol=1e-15)
    np.testing.assert_allclose(by_wrench.w_dot[0], np.linalg.solve(INERTIA, torque))


def test_time_varying_wrench_is_sampled_on_the_grid():
    def gust(t):
        return np.column_stack([np.where(t >= 0.5, 1.2, 0.0), np.zeros((t.size, 5))])
    result = simulate(replay([[MASS * 9.81, 0, 0, 0]]), HOVER, t_final=1.0, wrench=gust)
    np.testing.assert_array_equal(result.f_e[:, 0], gust(result.t)[:, 0])
    np.testing.assert_allclose(result.v[-1, 0], 1.2 / MASS * 0.5, atol=1e-12)
    assert np.all(result.v[result.t <= 0.5, 0] == 0.0)
    with pytest.raises(ValueError, match=r"wrench\(t\) must return an array of shape"):
        simulate(replay([[MASS * 9.81, 0, 0, 0]]), HOVER, t_final=1.0, wrench=lambda t: np.zeros(6))


def test_mismatched_plant_parameters_are_used():
    light = simulate(replay([[MASS * 9.81, 0, 0, 0]]), HOVER, t_final=1.0, plant=Plant(mass=1.0))
    np.testing.assert_allclose(light.a[0], [0.0, 0.0, 9.81 - MASS * 9.81 / 1.0])
    np.testing.assert_allclose(light.p[-1, 2], -1.0 + 0.5 * (9.81 - MASS * 9.81) * 1.0, atol=1e-12)


@controller_kernel
def _echo_kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log):
    # a test controller: hovers, logs what the loop hands over, stops when told to
    out_cmd[0] = params[0]
    out_cmd[1] = float(k)                          # a command that changes each sample
    out_cmd[2] = 0.0
    out_cmd[3] = 0.0
    out_log[0] = u_prev[1]
    out_log[1] = t
    out_log[2] = Ts
    out_log[3] = ref_row[15]
    memory[0] += 1.0
    out_log[4] = memory[0]
    if params[1] >= 0 and k == int(params[1]):
        return 3
    if params[2] > 0 and k == 5:
        out_cmd[0] = np.nan
    return 0


class Echo:
    kernel = _echo_kernel
    log_layout = (("u_prev_1", ()), ("t_seen", ()), ("Ts_seen", ()), ("psi_seen", ()), ("calls", ()))
    status_messages = {3: "asked to stop"}

    def __init__(self, *, stop_at=-1, nan=False):
        self.params = np.array([0.0, float(stop_at), float(nan)])
        self.mass, self.inertia = MASS, 1e6 * np.eye(3)     # huge inertia: the torque barely turns it

    def initial_memory(self):
        return np.zeros(1)


def test_kernel_receives_the_calling_convention():
    result = simulate(Echo(), planning.hover(psi=0.25), t_final=0.02, Ts=2e-3)
    np.testing.assert_allclose(result.t_seen, result.t)
    assert np.all(result.Ts_seen == 2e-3) and np.all(result.psi_seen == 0.25)
    np.testing.assert_array_equal(result.u_prev_1, np.concatenate([[0.0], np.arange(result.t.size - 1)]))
    np.testing.assert_array_equal(result.calls, np.arange(1, result.t.size + 1))   # memory persists


def test_controller_status_stops_cleanly_with_reason():
    result = simulate(Echo(stop_at=7), HOVER, t_final=1.0)
    assert not result.completed and result.status == 3
    assert "asked to stop" in result.reason and "0.0070 s" in result.reason
    assert result.t.size == 7 and np.all(np.isfinite(result.u_cmd))


def test_non_finite_command_is_reported_as_divergence():
    with pytest.raises(SimulationDiverged, match="command") as info:
        simulate(Echo(nan=True), HOVER, t_final=1.0)
    assert info.value.t == pytest.approx(0.005) and info.value.result.t.size == 5


def test_divergence_reports_time_quantity_and_partial_result():
    # no thrust: falls; |v| = g t passes 5 m/s at t = 0.51 s
    with pytest.raises(SimulationDiverged, match="velocity") as info:
        simulate(replay([[0.0, 0, 0, 0]]), HOVER, t_final=2.0, max_speed=5.0)
    assert info.value.t == pytest.approx(5.0 / 9.81, abs=1e-3)
    partial = info.value.result
    assert not partial.completed and np.all(np.linalg.norm(partial.v, axis=1) <= 5.0)
    with pytest.raises(SimulationDiverged, match="angular velocity"):
        simulate(replay([[MASS * 9.81, 5.0, 0, 0]]), HOVER, t_final=5.0, max_rate=2.0)
    with pytest.raises(SimulationDiverged, match="position"):
        simulate(replay([[0.0, 0, 0, 0]]), HOVER, t_final=5.0, max_position=3.0)


@pytest.mark.parametrize("kwargs, message", [
    ({"Ts": 0.0}, "Ts must be a positive"),
    ({"Ts": -1e-3}, "Ts must be a positive"),
    ({"t_final": 0.0}, "t_final must be a positive"),
    ({"t_final": 1.0005, "Ts": 1e-3}, "whole number of samples"),
    ({"mass": -1.0}, "mass must be a positive"),
    ({"mass": "heavy"}, "mass must be a positive finite number"),
    ({"p0": [0.0, np.nan, 0.0]}, "p0 must be finite"),
    ({"w0": [0.0, 0.0]}, r"w0 must have shape \(3,\)"),
    ({"R0": 2 * np.eye(3)}, "R0 is not a rotation"),
    ({"wrench": [1.0, 2.0]}, r"wrench must have shape \(6,\)"),
    ({"substeps": 0}, "substeps must be a positive integer"),
    ({"inertia": -np.eye(3)}, "positive definite"),
])
def test_bad_inputs_are_clear_errors(kwargs, message):
    options = {"t_final": 1.0, **kwargs}
    plant = {name: options.pop(name) for name in ("mass", "inertia") if name in options}
    with pytest.raises((ValueError, TypeError), match=message):
        simulate(GeometricController.course_template(), HOVER, plant=Plant(**plant), **options)


def test_bad_controller_and_reference_objects():
    with pytest.raises(TypeError, match="controller must have a 'kernel'"):
        simulate(object(), HOVER)
    with pytest.raises(TypeError, match="reference must be a plan"):
        simulate(GeometricController.course_template(), np.zeros((10, 18)))
    with pytest.raises(ValueError, match=r"commands must have shape \(N, 4\)"):
        CommandReplay(np.zeros((3, 3)))


# --------------------------------------------------------------------------- speed paths

def test_jit_and_pure_python_paths_agree():
    plan = planning.course_trajectory()
    wrench = np.array([0.5, 0.5, 0.0, 0.0, 0.0, 0.2])
    for mode in ("template", "ideal"):
        controller = GeometricController.course_template(mode=mode)
        kwargs = dict(t_final=0.3, wrench=wrench, plant=Plant(mass=1.25), w0=(0.01, -0.02, 0.03))
        fast, slow = simulate(controller, plan, **kwargs), simulate(controller, plan, jit=False, **kwargs)
        np.testing.assert_allclose(slow.p, fast.p, rtol=0, atol=1e-13)
        np.testing.assert_allclose(slow.R, fast.R, rtol=0, atol=1e-13)
        np.testing.assert_allclose(slow.u_cmd, fast.u_cmd, rtol=0, atol=1e-11)
        np.testing.assert_allclose(slow.e_R, fast.e_R, rtol=0, atol=1e-13)


def test_pure_python_twin_really_is_python():
    twin = simulation.pure_python(simulation._closed_loop)
    assert not isinstance(twin, CPUDispatcher)
    for name in ("rk4_state", "_projected_state", "orthonormalise", "load_state", "store_state", "_divergence_code"):
        assert not isinstance(twin.__globals__[name], CPUDispatcher), name
    # and, one module down, what the plant's twins call (sim/plant.py)
    for function, name in ((plant.rk4_state, "state_rates"), (plant.orthonormalise, "newton_schulz")):
        assert not isinstance(simulation.pure_python(function).__globals__[name], CPUDispatcher), name


def test_one_compiled_loop_serves_every_controller():
    simulate(Echo(), HOVER, t_final=0.01)
    simulate(GeometricController.course_template(), HOVER, t_final=0.01)
    simulate(replay([[1.0, 0, 0, 0]]), HOVER, t_final=0.01)
    assert len(simulation._closed_loop.signatures) == 1


# --------------------------------------------------------------------------- rotor hook

ARM = 0.25
QUAD_POSITIONS = ARM * np.array([[1.0, 1.0, 0.0], [-1.0, 1.0, 0.0], [-1.0, -1.0, 0.0], [1.0, -1.0, 0.0]]) / np.sqrt(2)
SPIN = np.array([1.0, -1.0, 1.0, -1.0])     # +1: spins clockwise seen from above (about +z_NED)
KAPPA = 0.02


def quad_allocation():
    # rotor i at r_i pushing -T_i e3: tau = r_i x (-T_i e3); drag torque -kappa T_i for clockwise (COURSE.md)
    columns = [np.concatenate([[1.0], np.cross(r, [0.0, 0.0, -1.0]), ]) for r in QUAD_POSITIONS]
    A = np.array(columns).T
    A[3] = -KAPPA * SPIN
    return A


@protocol.rotor_gain_function
def _scaled_gain(rotor_world_positions, params):
    return params[0] * np.ones(rotor_world_positions.shape[0])


@njit(cache=True)
def _height_gain(rotor_world_positions, params):
    # plain @njit works too: gain grows as a rotor gets closer to z = 0 (a toy "ground")
    return 1.0 + params[0] * np.exp(rotor_world_positions[:, 2])


def test_rotor_hook_unit_gain_gives_the_same_flight():
    controller, plan = GeometricController.course_template(), planning.course_trajectory()
    ideal = simulate(controller, plan, t_final=3.0)
    hooked = simulate(controller, plan, t_final=3.0,
                      rotor_hook=RotorHook(QUAD_POSITIONS, quad_allocation(), simulation.unit_rotor_gain))
    np.testing.assert_allclose(hooked.p, ideal.p, atol=1e-12)
    np.testing.assert_allclose(hooked.u_applied, hooked.u_cmd, atol=1e-12)


def test_rotor_hook_uniform_gain_scales_the_wrench():
    hooked = simulate(replay(smooth_commands(1001, 1e-3)), HOVER, t_final=1.0,
                      rotor_hook=RotorHook(QUAD_POSITIONS, quad_allocation(), _scaled_gain, [1.1]))
    np.testing.assert_allclose(hooked.u_applied, 1.1 * hooked.u_cmd, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(hooked.a[0, 2], 9.81 - 1.1 * hooked.u_cmd[0, 0] / MASS)


def test_rotor_hook_gain_at_world_positions_and_python_path():
    R0 = rotations.rpy_to_R([0.2, 0.0, 0.0])       # rolled: rotors at different heights
    kwargs = dict(t_final=0.05, R0=R0, rotor_hook=RotorHook(QUAD_POSITIONS, quad_allocation(), _height_gain, [0.3]))
    result = simulate(replay([[10.0, 0, 0, 0]]), HOVER, **kwargs)
    heights = (np.zeros(3) + QUAD_POSITIONS @ R0.T)[:, 2] + (-1.0)
    gains = 1.0 + 0.3 * np.exp(heights)
    thrusts = np.linalg.pinv(quad_allocation()) @ [10.0, 0, 0, 0]
    np.testing.assert_allclose(result.u_applied[0], quad_allocation() @ (gains * thrusts), atol=1e-12)
    assert abs(result.u_applied[0, 1]) > 1e-3      # unequal gains make a roll torque
    slow = simulate(replay([[10.0, 0, 0, 0]]), HOVER, jit=False, **kwargs)
    np.testing.assert_allclose(slow.u_applied, result.u_applied, atol=1e-13)


def test_rotor_hook_needs_all_parts_and_rank_4():
    with pytest.raises(ValueError, match="needs rotor_positions, allocation and rotor_gain together"):
        RotorHook(rotor_positions=QUAD_POSITIONS)
    with pytest.raises(ValueError, match=r"allocation must have shape \(4, n\)"):
        RotorHook(QUAD_POSITIONS, np.ones((4, 3)), _scaled_gain)
    with pytest.raises(ValueError, match="rank 4"):
        RotorHook(QUAD_POSITIONS, np.ones((4, 4)), _scaled_gain)
    with pytest.raises(TypeError, match="rotor_hook must be a protocol.RotorHook"):
        simulate(replay([[10.0, 0, 0, 0]]), HOVER, t_final=0.1, rotor_hook={"rotor_positions": QUAD_POSITIONS})


# --------------------------------------------------------------------------- report figures

def test_report_figures_draw_the_flight():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from multirotor_lib.plotting import flight as plotting
    result = simulate(GeometricController.course_template(), planning.course_trajectory(), t_final=2.0)
    figures = plotting.report_figures(result)
    assert set(figures) >= {"position_and_attitude", "tracking_errors", "attitude_errors", "inputs", "velocities",
                            "accelerations", "path_3d", "attitude_error_function"}
    z_line = figures["position_and_attitude"].axes[2].lines[0]
    np.testing.assert_array_equal(z_line.get_ydata(), result.p[:, 2])
    thrust_line = figures["inputs"].axes[0].lines[0]
    np.testing.assert_array_equal(thrust_line.get_ydata(), result.u_T)
    path = figures["path_3d"].axes[0].lines[1]          # flight, drawn east-north-up
    np.testing.assert_allclose(path.get_data_3d()[2], -result.p[:, 2])
    animation = plotting.animate(result, frames=3)
    assert "<script" in animation.to_jshtml()
    with pytest.raises(ValueError, match="frames must be an integer >= 2"):
        plotting.animate(result, frames=1)
    plt.close("all")

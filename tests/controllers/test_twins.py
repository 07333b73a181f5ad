"""The readable numpy twins against the compiled fast paths they mirror, on flights (issue 27.1).

Each twin is fed what its fast path saw in a compiled flight, sample by sample: the controller twins
the recorded states and reference rows (their own memory, from a fresh start), the plant twins the
recorded states and body wrenches.  The commands agree to 1e-12 of each command entry's largest value
(``u_T``, and ``tau`` as a vector), the plant's RK4 step to 1e-12 of each block's largest value, the
estimator's step bit for bit.  The docstrings of each pair name each other.
"""
from types import SimpleNamespace

import numpy as np
import pytest

from multirotor_lib import course
from multirotor_lib.physics import estimation, estimator_filters, planning
from multirotor_lib.experiments import flightlog
from multirotor_lib.sim import plant, plant_numpy, simulation
from multirotor_lib.controllers import (geometric, geometric_numpy, hierarchical, hierarchical_numpy,
                                        lecture_numpy, passivity, passivity_numpy, rpy_cascade, rpy_cascade_numpy)
from multirotor_lib.controllers.lecture import LectureController
from multirotor_lib.experiments import tuning
from multirotor_lib.physics.rotations import rpy_to_R
from multirotor_lib.controllers.geometric import GeometricController
from multirotor_lib.controllers.hierarchical import HierarchicalController
from multirotor_lib.controllers.numpy_common import ControllerSingularity
from multirotor_lib.controllers.passivity import PassivityController
from multirotor_lib.sim.function_controller import State
from multirotor_lib.physics.planning import REFERENCE_LAYOUT
from multirotor_lib.protocol import THRUST_TORQUE

VEHICLE = course.TEMPLATE_QUADROTOR          # exercise 5's vehicle, 1.2 kg
PLAN = planning.course_trajectory()          # exercise 5's trajectory
RTOL_COMMAND = 1e-12
#: The logs hold differences of nearly equal quantities (e_eta_dot = eta_dot - eta_d_dot, nu_eta), whose
#: relative rounding is larger than the commands'.
RTOL_LOG = 1e-10
#: Tracking errors compared against the scale of what they are differences of (their own is 1e-8 on a
#: good flight): Psi = 1/2 tr(I - R_d^T R) and e_R against a rotation's entries (1), e_w against |w|.
LOG_SCALE = {"Psi": lambda result: 1.0, "e_R": lambda result: 1.0, "e_w": lambda result: np.abs(result.w).max()}
STATE_BLOCKS = {"p": slice(0, 3), "v": slice(3, 6), "R": slice(6, 15), "w": slice(15, 18)}


# --------------------------------------------------------------------------- helpers

def relative_error(twin, fast, scale=0.0):
    """``max |twin - fast| / max(max |fast|, scale)`` (0 when both are zero)."""
    twin, fast = np.asarray(twin, dtype=float), np.asarray(fast, dtype=float)
    scale = max(np.abs(fast).max(), scale)
    difference = np.abs(twin - fast).max()
    return difference / scale if scale > 0 else (0.0 if difference == 0 else np.inf)


def replay_controller(twin, gains, memory, result):
    """Feed a compiled flight's states and reference rows to a controller twin: its commands (N, 4) and logs."""
    rows = PLAN.sample(result.t).table()
    commands, logs = [], []
    for k in range(result.t.size):
        state = State(result.p[k], result.v[k], result.R[k], result.w[k])
        reference = SimpleNamespace(**REFERENCE_LAYOUT.unpack(rows[k]))
        command, log = twin(state, reference, gains, memory, Ts=result.Ts)
        commands.append(command)
        logs.append(log)
    return np.array(commands), {name: np.array([log[name] for log in logs]) for name in logs[0]}


def assert_twin_flies_as_kernel(twin, gains, memory, result):
    commands, logs = replay_controller(twin, gains, memory, result)
    for name, columns in THRUST_TORQUE.columns.items():          # u_T, then tau as a vector
        error = relative_error(commands[:, columns], result.u_cmd[:, columns])
        assert error <= RTOL_COMMAND, (f"{twin.__name__}: {name} differs from {gains.kernel.__name__}'s by "
                                       f"{error:.2e} of its largest value")
    assert set(logs) == set(result.log), f"{twin.__name__} logs {sorted(logs)}, the kernel {sorted(result.log)}"
    for name, fast in result.log.items():
        error = relative_error(logs[name].reshape(fast.shape), fast, LOG_SCALE.get(name, lambda result: 0.0)(result))
        assert error <= RTOL_LOG, f"{twin.__name__}: log entry {name} differs by {error:.2e} of its largest value"


def fly(controller, t_final, **options):
    result = simulation.simulate(controller, PLAN, t_final=t_final, **options)
    assert result.completed, result.reason
    return result


# --------------------------------------------------------------------------- controllers

@pytest.fixture(scope="module")
def template_flight():
    """The course's geometric template (delays, backward differences) for 5 s of exercise 5."""
    ctrl = GeometricController.course_template()
    return ctrl, fly(ctrl, 5.0)


def test_geometric_twin_flies_the_course_template(template_flight):
    ctrl, result = template_flight
    assert_twin_flies_as_kernel(geometric_numpy.geometric_numpy, ctrl, geometric_numpy.geometric_memory(ctrl),
                                result)


@pytest.mark.parametrize("mode", ["ideal", "reference"])
def test_geometric_twin_flies_the_analytic_feedforward(mode):
    ctrl = GeometricController.course_template(mode=mode)
    assert_twin_flies_as_kernel(geometric_numpy.geometric_numpy, ctrl, geometric_numpy.geometric_memory(ctrl),
                                fly(ctrl, 2.0))


def test_hierarchical_twin_flies_as_its_kernel():
    ctrl = HierarchicalController.tuned(mass=VEHICLE.mass, inertia=VEHICLE.inertia)
    assert_twin_flies_as_kernel(hierarchical_numpy.hierarchical_numpy, ctrl, hierarchical_numpy.hierarchical_memory(),
                                fly(ctrl, 2.0))


@pytest.mark.parametrize("coriolis_form", ["skew", "course"])
def test_passivity_twin_flies_as_its_kernel(coriolis_form):
    ctrl = PassivityController.tuned(mass=VEHICLE.mass, inertia=VEHICLE.inertia, coriolis_form=coriolis_form)
    assert_twin_flies_as_kernel(passivity_numpy.passivity_numpy, ctrl, passivity_numpy.passivity_memory(ctrl),
                                fly(ctrl, 2.0 if coriolis_form == "skew" else 1.0))


def test_passivity_twin_with_its_estimator_flies_as_its_kernel():
    # exercise 4's conditions: a heavier plant than the model, a constant disturbance, the estimate fed back
    ctrl = PassivityController.tuned(mass=VEHICLE.mass, inertia=VEHICLE.inertia,
                                     estimator=estimator_filters.butterworth(2, 5.0))
    result = fly(ctrl, 2.0, plant=simulation.Plant(mass=1.25), wrench=[0.5, 0.5, 0.0, 0.0, 0.0, 0.2])
    assert np.abs(result.w_hat[-1]).max() > 0.1           # the estimator is at work
    assert_twin_flies_as_kernel(passivity_numpy.passivity_numpy, ctrl, passivity_numpy.passivity_memory(ctrl), result)


@pytest.mark.parametrize("noise, limits", [(True, False), (False, True), (True, True)],
                         ids=["noise", "rotor limits", "both"])
def test_lecture_twin_flies_as_its_kernel(noise, limits):
    """The lecture's sensor noise and yaw-last mixer, sample by sample (the noise drawn from the same seed)."""
    ctrl = LectureController(GeometricController.course_template(), seed=7,
                             noise=tuning.MEASUREMENT_NOISE if noise else None,
                             rotor_limits=tuning.ROTOR_THRUST_LIMITS if limits else None)
    result = fly(ctrl, 2.0, R0=rpy_to_R([np.radians(20.0), 0.0, 0.0]))   # a tilted start, as in the lecture view
    if limits:
        assert result.log["saturated"].any(), "the flight should saturate a rotor, or the mixer is not tested"
    assert_twin_flies_as_kernel(lecture_numpy.lecture_numpy, ctrl, lecture_numpy.lecture_memory(ctrl), result)


def test_yaw_last_mixer_gives_up_yaw_before_thrust():
    A = lecture_numpy.quad_x_allocation()
    wanted = np.array([12.0, 0.05, 0.0, 0.3])         # more yaw than 0.5-4.0 N a rotor can give
    T, saturated = lecture_numpy.yaw_last_mixer(wanted, A, 0.5, 4.0)
    given = A @ T
    assert saturated and np.all((T >= 0.5) & (T <= 4.0))
    assert np.allclose(given[:3], wanted[:3]), "thrust and roll/pitch torque are kept whole"
    assert 0.0 < given[3] < wanted[3], "only part of the yaw torque is given"
    T, saturated = lecture_numpy.yaw_last_mixer(np.array([12.0, 0.0, 0.0, 0.01]), A, 0.5, 4.0)
    assert not saturated and np.allclose(A @ T, [12.0, 0.0, 0.0, 0.01])


def test_twins_stop_where_their_kernels_stop():
    # free fall asked: the geometric law's A vanishes, the RPY laws' mu_z reaches g
    falling = SimpleNamespace(p_d=np.zeros(3), v_d=np.zeros(3), a_d=np.array([0.0, 0.0, 9.81]), j_d=np.zeros(3),
                              s_d=np.zeros(3), psi_d=0.0, psi_d_dot=0.0, psi_d_ddot=0.0)
    state = State(np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3))
    geo = GeometricController.course_template()
    hier = HierarchicalController.tuned(mass=VEHICLE.mass, inertia=VEHICLE.inertia)
    for twin, gains, memory, status in (
            (geometric_numpy.geometric_numpy, geo, geometric_numpy.geometric_memory(geo),
             geometric.STATUS_NO_THRUST_DIRECTION),
            (hierarchical_numpy.hierarchical_numpy, hier, hierarchical_numpy.hierarchical_memory(),
             rpy_cascade.STATUS_MU_Z_LIMIT)):
        with pytest.raises(ControllerSingularity) as error:
            twin(state, falling, gains, memory, Ts=1e-3)
        assert error.value.status == status and str(error.value) == gains.status_messages[status]


def test_rpy_pieces_equal_their_kernels():
    rng = np.random.default_rng(27)
    for _ in range(200):
        mu = rng.normal(size=3) - np.array([0.0, 0.0, 9.81])
        psi = rng.uniform(-np.pi, np.pi)
        np.testing.assert_allclose(rpy_cascade_numpy.thrust_and_attitude_numpy(mu, psi, 1.2, 9.81),
                                   rpy_cascade.thrust_and_attitude(mu, psi, 1.2, 9.81), rtol=1e-14, atol=1e-15)
        x, x_dot, u_prev, u = rng.normal(size=4)
        z, x_ddot = rpy_cascade_numpy.lowpass_differentiator_step_numpy(np.array([x, x_dot]), u_prev, u, 50.0, 1.0,
                                                                        1e-3)
        np.testing.assert_allclose([*z, x_ddot], rpy_cascade.lowpass_differentiator_step(x, x_dot, u_prev, u, 50.0,
                                                                                         1.0, 1e-3),
                                   rtol=1e-12, atol=1e-12)


# --------------------------------------------------------------------------- plant

def plant_of(result):
    return plant.PlantModel(result.mass, result.inertia, np.linalg.inv(result.inertia), result.gravity)


def flight_states(result):
    return np.concatenate([result.p, result.v, result.R.reshape(-1, 9), result.w], axis=1)


@pytest.fixture(scope="module")
def disturbed_flight():
    """A flight with an external wrench and a plant heavier than the controller believes."""
    ctrl = GeometricController.course_template()
    return fly(ctrl, 2.0, plant=simulation.Plant(mass=1.25), wrench=[0.5, 0.5, 0.0, 0.0, 0.0, 0.2])


@pytest.mark.parametrize("which", ["template", "disturbed"])
def test_plant_twin_rates_and_rk4_equal_the_compiled_step(which, template_flight, disturbed_flight):
    result = template_flight[1] if which == "template" else disturbed_flight
    model, X = plant_of(result), flight_states(result)
    I_b, I_b_inv = plant.rows_of(model.inertia), plant.rows_of(model.inertia_inv)
    twin_rates, fast_rates, twin_steps, fast_steps = [], [], [], []
    dx = np.empty(18)
    for k in range(0, X.shape[0] - 1, 5):
        f_b, tau_b = result.body_wrench[k, :3], result.body_wrench[k, 3:]
        f_e, tau_e = result.wrench[k, :3], result.wrench[k, 3:]
        twin_rates.append(plant_numpy.state_rates_numpy(X[k], f_b, tau_b, f_e, tau_e, model))
        plant.plant_rates(X[k], f_b, tau_b, f_e, tau_e, model, dx)
        fast_rates.append(dx.copy())
        twin_steps.append(plant_numpy.rk4_state_numpy(X[k], result.Ts, f_b, tau_b, f_e, tau_e, model))
        fast_steps.append(plant.rk4_state(tuple(X[k]), result.Ts, tuple(f_b), tuple(tau_b), tuple(f_e),
                                               tuple(tau_e), model.mass, model.gravity, I_b, I_b_inv))
    twin_rates, fast_rates = np.array(twin_rates), np.array(fast_rates)
    twin_steps, fast_steps = np.array(twin_steps), np.array(fast_steps)
    for block, columns in STATE_BLOCKS.items():
        for what, twin, fast in (("rates", twin_rates, fast_rates), ("RK4 step", twin_steps, fast_steps)):
            error = relative_error(twin[:, columns], fast[:, columns])
            assert error <= 1e-12, f"{what} of {block}: the twin differs by {error:.2e} of the largest value"


def test_plant_twin_step_replays_the_compiled_flight(template_flight):
    # the loop's step (RK4, then R back on SO(3)) from each recorded state lands on the next recorded state
    result = template_flight[1]
    model, X = plant_of(result), flight_states(result)
    steps = np.array([plant_numpy.plant_step_numpy(X[k], result.Ts, result.body_wrench[k, :3],
                                                   result.body_wrench[k, 3:], result.wrench[k, :3],
                                                   result.wrench[k, 3:], model) for k in range(X.shape[0] - 1)])
    for block, columns in STATE_BLOCKS.items():
        error = relative_error(steps[:, columns], X[1:, columns])
        # R: the twin projects by SVD, the loop by Newton-Schulz steps: the same rotation to round-off
        assert error <= (1e-14 if block == "R" else 1e-12), f"{block} differs by {error:.2e}"


# --------------------------------------------------------------------------- estimator

@pytest.fixture(scope="module")
def momentum():
    log = flightlog.synthetic_flight(t_final=3.0)
    q, L = estimation.momentum_terms(log)
    return np.array(q), np.array(L), log.Ts


@pytest.mark.parametrize("r", [1, 3, 8])
def test_observer_twin_and_the_cascade_are_the_compiled_step(momentum, r):
    q, L, Ts = momentum
    K = estimator_filters.butterworth(r, 2.0).K
    gamma_fast, gamma_twin = np.zeros((r, 6)), np.zeros((r, 6))
    w_hat = np.zeros_like(q)
    for k in range(q.shape[0] - 1):
        gamma_fast = estimation.observer_step(gamma_fast, K, Ts, q[k + 1] - q[k], L[k])
        gamma_twin = estimation.observer_step_numpy(gamma_twin, K, Ts, q[k + 1] - q[k], L[k])
        assert np.array_equal(gamma_twin, gamma_fast), f"step {k}: the numpy twin left the compiled step"
        w_hat[k + 1] = gamma_fast[-1]
    # the whole-log cascade runs the same recursion: the same estimate, bit for bit
    assert np.array_equal(estimation.cascade_estimate(q, L, Ts, K), w_hat)


# --------------------------------------------------------------------------- the pairs name each other

PAIRS = [
    (plant.state_rates, plant_numpy.state_rates_numpy),
    (plant.plant_rates, plant_numpy.state_rates_numpy),
    (plant.rk4_state, plant_numpy.rk4_state_numpy),
    (plant.rk4_step, plant_numpy.rk4_state_numpy),
    (simulation._closed_loop, plant_numpy.plant_step_numpy),
    (geometric.geometric_kernel, geometric_numpy.geometric_numpy),
    (geometric.unit_with_derivatives, geometric_numpy.unit_with_derivatives_numpy),
    (hierarchical.hierarchical_kernel, hierarchical_numpy.hierarchical_numpy),
    (passivity.passivity_kernel, passivity_numpy.passivity_numpy),
    (rpy_cascade.measured_rpy, rpy_cascade_numpy.measured_rpy_numpy),
    (rpy_cascade.thrust_and_attitude, rpy_cascade_numpy.thrust_and_attitude_numpy),
    (rpy_cascade.lowpass_differentiator_step, rpy_cascade_numpy.lowpass_differentiator_step_numpy),
    (rpy_cascade.attitude_reference, rpy_cascade_numpy.attitude_reference_numpy),
    (estimation.observer_step, estimation.observer_step_numpy),
    (estimation._observer_update_kernel, estimation.observer_step_numpy),
]


@pytest.mark.parametrize("fast, twin", PAIRS, ids=[twin.__name__ + "-" + fast.__name__ for fast, twin in PAIRS])
def test_each_docstring_names_its_twin(fast, twin):
    assert twin.__name__ in fast.__doc__, f"{fast.__name__}'s docstring does not name its twin {twin.__name__}"
    assert fast.__name__ in twin.__doc__, f"{twin.__name__}'s docstring does not name its fast path {fast.__name__}"

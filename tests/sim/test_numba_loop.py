"""What numba compiles, against its Python: R kept on SO(3) by Newton-Schulz, nothing allocated per
sample, the in-place estimator update, and the interpreted twins equal to the compiled code bit for bit."""
import numpy as np
import pytest
from numba import njit
from numba.core.runtime import _nrt_python, rtsys

from multirotor_lib.physics import attitude_planning, estimation, estimator_filters, planning, rotations
from multirotor_lib import course
from multirotor_lib.sim import simulation
from multirotor_lib.sim import plant
from multirotor_lib.controllers.geometric import GeometricController
from multirotor_lib.controllers.hierarchical import HierarchicalController
from multirotor_lib.controllers.passivity import PassivityController
from multirotor_lib.controllers.voliro_kernel import VoliroController
from multirotor_lib.protocol import controller_kernel
from multirotor_lib.sim.simulation import CommandReplay, simulate

VEHICLE = course.TEMPLATE_QUADROTOR
RNG = np.random.default_rng(18)
# an asymmetric body (Lee 2010's inertia): its intermediate axis makes a torque-driven tumble chaotic
TUMBLER_INERTIA = np.diag([0.0820, 0.0845, 0.1377])


def tumbling_torques(t):
    """Torques [N m] that spin the body up to tens of rad/s about all three axes, then keep it tumbling."""
    return np.column_stack([0.4 * np.sin(1.3 * t), 0.5 * np.cos(0.7 * t + 0.4), 0.3 * np.sin(0.9 * t + 1.0)])


def tumble(t_final=60.0):
    """A 60 s flight at 1 kHz whose rates reach about 30 rad/s: hover thrust, tumbling torques."""
    t = np.arange(int(round(t_final / 1e-3)) + 1) * 1e-3
    commands = np.column_stack([np.full(t.size, 1.0 * 9.81), tumbling_torques(t)])
    controller = CommandReplay(commands, mass=1.0, inertia=TUMBLER_INERTIA)
    return simulate(controller, planning.hover((0.0, 0.0, -1.0)), t_final=t_final, max_position=1e6,
                    max_speed=1e5, max_rate=1e3)


@njit(cache=True)
def _tumble_without_projection(x, torques, h, inertia, inertia_inv):
    """The same RK4 steps as the loop, with R never put back on SO(3): the final state (18,)."""
    state = plant.load_state(x)
    for k in range(torques.shape[0]):
        tau = (torques[k, 0], torques[k, 1], torques[k, 2])
        state = plant.rk4_state(state, h, (0.0, 0.0, -9.81), tau, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                     1.0, 9.81, inertia, inertia_inv)
    plant.store_state(state, x)
    return x


def test_R_stays_a_rotation_over_a_long_aggressive_flight():
    result = tumble()
    assert result.completed
    rates = np.linalg.norm(result.w, axis=1)
    assert rates.max() > 20.0, "the flight must be aggressive"
    assert result.orthonormality_error.max() < 2e-15
    np.testing.assert_allclose(np.linalg.det(result.R), 1.0, rtol=0, atol=5e-15)
    # the test can fail: the same RK4 steps without the projection drift far past round-off
    torques = tumbling_torques(result.t)
    final = _tumble_without_projection(np.concatenate([result.p[0], result.v[0], result.R[0].ravel(), result.w[0]]),
                                       torques[:-1], 1e-3, plant.rows_of(TUMBLER_INERTIA),
                                       plant.rows_of(np.linalg.inv(TUMBLER_INERTIA)))
    R = final[6:15].reshape(3, 3)
    drift = np.abs(R.T @ R - np.eye(3)).max()
    assert drift > 1e-10 and drift > 1e4 * result.orthonormality_error.max()


def test_the_projection_keeps_the_attitude_the_svd_would_give():
    # over the same tumble the projection is the SVD's polar factor to round-off: the flight equals one
    # in which R is projected by the SVD at every step (the pure-Python twin with the SVD swapped in)
    result = tumble(t_final=0.4)
    twin = simulation.pure_python(simulation._closed_loop)
    globals_ = twin.__globals__
    saved = globals_["_projected_state"]

    def svd_projected(x):
        projected = rotations.project_to_SO3(np.array(x[6:15]).reshape(3, 3)).ravel()
        return tuple(x[0:6]) + tuple(projected) + tuple(x[15:18]), True
    globals_["_projected_state"] = svd_projected
    try:
        reference = simulate(CommandReplay(result.u_cmd, mass=1.0, inertia=TUMBLER_INERTIA),
                             planning.hover((0.0, 0.0, -1.0)), t_final=0.4, jit=False, max_speed=1e5, max_rate=1e3)
    finally:
        globals_["_projected_state"] = saved
    np.testing.assert_allclose(reference.R, result.R, rtol=0, atol=1e-13)
    np.testing.assert_allclose(reference.w, result.w, rtol=0, atol=1e-12)


def test_one_newton_schulz_step_squares_the_drift_and_keeps_the_polar_factor():
    R0 = rotations.rpy_to_R([0.4, -1.1, 2.5])
    for size in (1e-4, 1e-6):
        E = size * RNG.normal(size=(3, 3))
        E = 0.5 * (E + E.T)                       # R0 (I + E): polar factor R0, drift about 2 |E|
        A = R0 @ (np.eye(3) + E)
        drift = np.abs(A.T @ A - np.eye(3)).max()
        projected, near = plant.newton_schulz(tuple(A.ravel()))
        assert near
        projected = np.array(projected).reshape(3, 3)
        np.testing.assert_allclose(projected, R0, rtol=0, atol=1e-14)
        assert np.abs(projected.T @ projected - np.eye(3)).max() < plant.ROTATION_TOLERANCE
        assert drift > 1e3 * plant.ROTATION_TOLERANCE   # there was something to correct


def test_newton_schulz_leaves_far_or_reflected_matrices_to_the_svd():
    R0 = rotations.rpy_to_R([0.1, 0.2, 0.3])
    far = R0 @ np.diag([1.05, 1.0, 1.0])                     # drift 0.1 > NEWTON_SCHULZ_RANGE
    reflected = R0 @ np.diag([1.0, 1.0, -1.0])                # orthogonal, det = -1
    for A in (far, reflected):
        projected, near = plant.newton_schulz(tuple(A.ravel()))
        assert not near and np.array_equal(np.array(projected), A.ravel())
        B = A.copy()
        plant.orthonormalise(B)                           # the SVD: the closest rotation
        np.testing.assert_allclose(B, rotations.project_to_SO3(A), atol=1e-13)
        assert np.linalg.det(B) == pytest.approx(1.0, abs=1e-14)
    # an exact rotation is returned as it is
    projected, near = plant.newton_schulz(tuple(R0.ravel()))
    assert near and np.abs(np.array(projected) - R0.ravel()).max() < 1e-15


def test_the_compiled_plant_step_and_its_python_twin_agree_bit_for_bit():
    R = rotations.rpy_to_R([0.3, -0.2, 1.0])
    x = tuple(np.concatenate([RNG.normal(size=6), R.ravel(), 5.0 * RNG.normal(size=3)]))
    inertia = ((0.08, 0.001, 0.0), (0.001, 0.0845, 0.002), (0.0, 0.002, 0.1377))
    args = (x, 1e-3, (0.1, 0.2, -12.0), (0.01, -0.02, 0.03), (0.3, 0.0, 0.0), (0.0, 0.0, 0.01), 1.2, 9.81,
            inertia, plant.rows_of(np.linalg.inv(np.array(inertia))))
    compiled, python = plant.rk4_state(*args), simulation.pure_python(plant.rk4_state)(*args)
    assert compiled == python
    assert plant._projected_state(compiled) == simulation.pure_python(plant._projected_state)(compiled)
    # and the array forms the tests and notebooks call are the same step
    state = np.array(x)
    model = plant.PlantModel(1.2, np.array(inertia), np.linalg.inv(np.array(inertia)), 9.81)
    plant.rk4_step(state, 1e-3, np.array(args[2]), np.array(args[3]), np.array(args[4]), np.array(args[5]), model)
    assert tuple(state) == compiled


def test_the_in_place_observer_update_is_the_readable_step_bit_for_bit():
    """observer_update (in place, what the kernels call) against the numpy twin's new array, an
    independent computation of the same recursion."""
    for r in (1, 2, 5):
        K = RNG.uniform(1.0, 40.0, r)                            # any positive gains
        gamma = RNG.normal(size=(r, 6))
        delta_q, L_k = RNG.normal(size=6), RNG.normal(size=6)
        stepped = estimation.observer_step_numpy(gamma, K, 1e-3, delta_q, L_k)
        for form in (lambda a: a, tuple):                        # arrays, or the tuples a kernel holds
            updated = gamma.copy()
            estimation.observer_update(updated, K, 1e-3, form(delta_q), form(L_k))
            assert np.array_equal(updated, stepped)
        python = gamma.copy()
        simulation.pure_python(estimation.observer_update)(python, K, 1e-3, delta_q, L_k)
        assert np.array_equal(python, stepped)
        assert not np.array_equal(stepped, gamma)


CONTROLLERS = {
    "geometric template": (GeometricController.course_template, planning.course_trajectory),
    "geometric ideal": (lambda: GeometricController.course_template(mode="ideal"), planning.course_trajectory),
    "hierarchical": (lambda: HierarchicalController.tuned(mass=VEHICLE.mass, inertia=VEHICLE.inertia),
                     planning.course_trajectory),
    "passivity + estimator": (lambda: PassivityController.tuned(mass=VEHICLE.mass, inertia=VEHICLE.inertia,
                                                                estimator=estimator_filters.butterworth(2, 5.0)),
                              planning.course_trajectory),
    "voliro": (VoliroController, attitude_planning.tilted_hover_trajectory),
}


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_the_compiled_loop_allocates_nothing_per_sample(name):
    # numba's runtime counts its allocations: a flight twice as long must allocate no more
    make, plan = CONTROLLERS[name]
    controller, reference = make(), plan()
    simulate(controller, reference, t_final=0.1)               # compiled or loaded beforehand
    was_enabled = _nrt_python.memsys_stats_enabled()
    _nrt_python.memsys_enable_stats()
    try:
        counts = []
        for t_final in (0.5, 1.0):
            before = rtsys.get_allocation_stats().alloc
            simulate(controller, reference, t_final=t_final)
            counts.append(rtsys.get_allocation_stats().alloc - before)
    finally:
        if not was_enabled:
            _nrt_python.memsys_disable_stats()
    assert counts[0] == counts[1], f"{name}: {counts[1] - counts[0]} allocations in 500 more samples"
    assert counts[0] < 100


@controller_kernel(params=1, memory=0, log=())
def _scribbling_kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log):
    """Hover thrust, zero torque; writes over the reference row it is handed."""
    out_cmd[0], out_cmd[1], out_cmd[2], out_cmd[3] = params[0], 0.0, 0.0, 0.0
    for i in range(ref_row.shape[0]):
        ref_row[i] = -1.0
    return 0


class Scribbler:
    kernel = _scribbling_kernel
    params = np.array([1.2 * 9.81])
    log_layout = ()
    mass, inertia = 1.2, np.diag([1.2416, 1.2416, 2.4832])

    def initial_memory(self):
        return np.zeros(0)


def test_the_loop_reads_the_reference_in_place_and_the_kernel_gets_a_copy():
    reference = planning.course_trajectory().sample(np.arange(101) * 1e-3)
    table = np.array(reference.table())               # a writable table the caller owns
    plan = type("Plan", (), {"sample": lambda self, t: type("Sampled", (), {
        "table": lambda self: table, "p": reference.p, "psi": reference.psi})()})()
    kept = table.copy()
    result = simulate(Scribbler(), plan, t_final=0.1)
    assert result.completed
    assert np.array_equal(table, kept) and table.flags.writeable


def test_a_step_too_coarse_for_newton_schulz_falls_back_to_the_svd():
    # a spin of 1500 rad/s at 1 kHz: one RK4 step shrinks the spinning plane by about 6 % (drift 0.11,
    # beyond NEWTON_SCHULZ_RANGE), so the loop takes the SVD; R stays a rotation and the twins agree
    controller = CommandReplay([[0.0, 0.0, 0.0, 0.0]], mass=1.0, inertia=np.diag([1.0, 1.0, 2.0]))
    options = dict(t_final=0.02, w0=(0.0, 0.0, 1500.0), max_rate=1e4, max_speed=1e4)
    fast = simulate(controller, planning.hover((0.0, 0.0, -1.0)), **options)
    slow = simulate(controller, planning.hover((0.0, 0.0, -1.0)), jit=False, **options)
    assert fast.orthonormality_error.max() < 1e-14
    np.testing.assert_allclose(np.linalg.det(fast.R), 1.0, atol=1e-14)
    np.testing.assert_allclose(slow.R, fast.R, rtol=0, atol=1e-13)
    # a single RK4 step of this spin, without a projection, is indeed far from SO(3)
    x = plant.load_state(np.concatenate([np.zeros(6), np.eye(3).ravel(), [0.0, 0.0, 1500.0]]))
    inertia = plant.rows_of(np.diag([1.0, 1.0, 2.0]))
    stepped = plant.rk4_state(x, 1e-3, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                   1.0, 0.0, inertia, plant.rows_of(np.diag([1.0, 1.0, 0.5])))
    R = np.array(stepped[6:15]).reshape(3, 3)
    assert np.abs(R.T @ R - np.eye(3)).max() > plant.NEWTON_SCHULZ_RANGE
    assert not plant.newton_schulz(stepped[6:15])[1]

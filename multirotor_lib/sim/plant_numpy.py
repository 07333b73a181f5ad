"""The plant and its RK4 step in plain numpy: the readable twins of :mod:`multirotor_lib.sim.plant`'s
compiled step.

The compiled loop integrates the rigid body on 18-tuples (``sim.plant.state_rates``,
``sim.plant.rk4_state``, unrolled so that a sample allocates nothing); the same equations are
written here as a student reads them on the slide (world frame NED, body frame FRD)::

    p_dot = v
    v_dot = g e3 + (R f_b + f_e) / m
    R_dot = R S(w)
    w_dot = I^-1 (-S(w) I w + tau_b + tau_e)

``f_b``, ``tau_b`` the body wrench [N, N m, body frame], ``f_e`` the external force [N, world frame],
``tau_e`` the external torque [N m, body frame].  The state is the simulator's
``x = [p, v, R (row-major), w]`` (18,).  One step of the loop is classical RK4 over ``h`` with the
inputs held, then ``R`` put back on SO(3) (its closest rotation, ``U diag(1, 1, det(U V^T)) V^T``
of the SVD; the compiled loop reaches the same matrix by Newton-Schulz steps).

``tests/controllers/test_twins.py`` flies the compiled loop and checks these twins against it, state by state.

>>> from multirotor_lib.sim.plant import PlantModel
>>> plant = PlantModel(1.2, np.diag([1.2416, 1.2416, 2.4832]), np.diag(1 / np.array([1.2416, 1.2416, 2.4832])), 9.81)
>>> hover = np.concatenate([[0.0, 0.0, -1.0], np.zeros(3), np.eye(3).ravel(), np.zeros(3)])
>>> f_b = np.array([0.0, 0.0, -1.2 * 9.81])             # thrust m g along -z_b: hovering
>>> float(np.abs(state_rates_numpy(hover, f_b, np.zeros(3), np.zeros(3), np.zeros(3), plant)).max())
0.0
"""
import numpy as np

from multirotor_lib.physics.rotations import hat, project_to_SO3

E3 = np.array([0.0, 0.0, 1.0])


def unpack_state(x):
    """``(p, v, R, w)`` of the simulator's state ``x = [p, v, R (row-major), w]`` (18,)."""
    x = np.asarray(x, dtype=float)
    return x[0:3], x[3:6], x[6:15].reshape(3, 3), x[15:18]


def pack_state(p, v, R, w):
    """The simulator's state ``[p, v, R (row-major), w]`` (18,) from its parts."""
    return np.concatenate([p, v, np.asarray(R).ravel(), w])


def state_rates_numpy(x, f_b, tau_b, f_e, tau_e, plant):
    """Time derivative of the state ``x = [p, v, R (row-major), w]`` (18,) under the body wrench (numpy).

    ``plant`` a :class:`~multirotor_lib.sim.plant.PlantModel` (``mass`` [kg], ``inertia`` (3, 3)
    [kg m^2], ``gravity`` [m/s^2]).  The readable twin of ``sim.plant.state_rates`` (the compiled
    form on 18-tuples, called by the loop) and ``sim.plant.plant_rates`` (the same on arrays).
    """
    p, v, R, w = unpack_state(x)
    m, I_b, g = plant.mass, np.asarray(plant.inertia), plant.gravity
    p_dot = v
    v_dot = g * E3 + (R @ f_b + f_e) / m
    R_dot = R @ hat(w)
    w_dot = np.linalg.solve(I_b, -np.cross(w, I_b @ w) + tau_b + tau_e)
    return pack_state(p_dot, v_dot, R_dot, w_dot)


def rk4_state_numpy(x, h, f_b, tau_b, f_e, tau_e, plant):
    """One classical Runge-Kutta step of :func:`state_rates_numpy` over ``h`` [s], inputs held: the new state (18,).

    The readable twin of ``sim.plant.rk4_state`` (compiled, on 18-tuples; ``sim.plant.rk4_step``
    on arrays).  ``R`` is not projected: :func:`plant_step_numpy` does that.
    """
    x = np.asarray(x, dtype=float)

    def f(state):
        return state_rates_numpy(state, f_b, tau_b, f_e, tau_e, plant)

    k1 = f(x)
    k2 = f(x + h / 2 * k1)
    k3 = f(x + h / 2 * k2)
    k4 = f(x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def plant_step_numpy(x, Ts, f_b, tau_b, f_e, tau_e, plant, *, substeps=1):
    """The plant over one sample ``Ts`` [s], as the simulator's loop advances it: ``substeps`` RK4 steps
    of ``Ts / substeps``, each followed by the projection of ``R`` onto SO(3) (SVD).

    The readable twin of the inner loop of ``simulation._closed_loop``
    (``sim.plant._projected_state(sim.plant.rk4_state(...))``, whose Newton-Schulz steps reach the
    same rotation as the SVD to round-off).
    """
    h = Ts / substeps
    for _ in range(substeps):
        x = rk4_state_numpy(x, h, f_b, tau_b, f_e, tau_e, plant)
        p, v, R, w = unpack_state(x)
        x = pack_state(p, v, project_to_SO3(R), w)
    return x

"""The plant: a rigid body on SO(3) in NED driven by the body wrench, and its RK4 step, compiled.

    p_ddot = g e3 + (R f_b + f_e) / m
    R_dot  = R S(w)
    w_dot  = I^-1 (-S(w) I w + tau_b + tau_e)

``f_e`` is an external force in the WORLD frame [N], ``tau_e`` an external torque in the BODY
frame [N m]. The state is ``x = [p, v, R (row-major), w]`` (:data:`STATE_SIZE` = 18). Inside the
loop the state and the constants are tuples (:func:`state_rates`, :func:`rk4_state`): a step
allocates nothing. After every step ``R`` is put back on SO(3) by Newton-Schulz steps
(:func:`newton_schulz`, :func:`orthonormalise`). The same plant in plain numpy, to read:
:mod:`multirotor_lib.sim.plant_numpy` (tests/controllers/test_twins.py checks the two equal).
"""
from typing import NamedTuple

import numpy as np
from numba import njit

from multirotor_lib.compile_notice import announce

announce(__file__)   # numba compiles this module's functions now, or loads them from its cache

STATE_SIZE = 18  #: plant state ``[p, v, R (row-major), w]``


class PlantModel(NamedTuple):
    """The rigid body's constants: ``mass`` [kg], ``inertia`` and its inverse (3, 3) [kg m^2], ``gravity`` [m/s^2]."""
    mass: float
    inertia: np.ndarray
    inertia_inv: np.ndarray
    gravity: float


class RK4Work(NamedTuple):
    """Scratch arrays of one RK4 step (each (18,)), kept for callers of :func:`rk4_step` (which no
    longer needs them: the stages are tuples)."""
    k1: np.ndarray
    k2: np.ndarray
    k3: np.ndarray
    k4: np.ndarray
    xs: np.ndarray


@njit(cache=True)
def rows_of(M):
    """A (3, 3) array by rows, as a tuple of 3-tuples."""
    return ((M[0, 0], M[0, 1], M[0, 2]), (M[1, 0], M[1, 1], M[1, 2]), (M[2, 0], M[2, 1], M[2, 2]))


@njit(cache=True)
def state_rates(x, f_b, tau_b, f_e, tau_e, mass, gravity, inertia, inertia_inv):
    """Time derivative of the state ``x = (p, v, R (row-major), w)`` (an 18-tuple) under the body wrench.

    ``p_dot = v``; ``v_dot = g e3 + (R f_b + f_e)/m``; ``R_dot = R S(w)``, i.e. each row
    ``r_i`` of R obeys ``r_i_dot = r_i x w``; ``w_dot = I^-1 (-w x I w + tau_b + tau_e)``.
    ``f_b``, ``tau_b`` body frame, ``f_e`` world, ``tau_e`` body (3-tuples or (3,) arrays);
    ``inertia`` and ``inertia_inv`` by rows (tuples).  Returns an 18-tuple: tuples stay in
    registers, so an RK4 step allocates and reference-counts nothing.  Readable twin (numpy):
    :func:`multirotor_lib.sim.plant_numpy.state_rates_numpy`.
    """
    (p0, p1, p2, v0, v1, v2, r00, r01, r02, r10, r11, r12, r20, r21, r22, w0, w1, w2) = x
    f0, f1, f2 = f_b[0], f_b[1], f_b[2]
    I0, I1, I2 = inertia
    J0, J1, J2 = inertia_inv
    Iw0 = I0[0] * w0 + I0[1] * w1 + I0[2] * w2
    Iw1 = I1[0] * w0 + I1[1] * w1 + I1[2] * w2
    Iw2 = I2[0] * w0 + I2[1] * w1 + I2[2] * w2
    net0 = tau_b[0] + tau_e[0] - (w1 * Iw2 - w2 * Iw1)              # tau_b + tau_e - w x I w
    net1 = tau_b[1] + tau_e[1] - (w2 * Iw0 - w0 * Iw2)
    net2 = tau_b[2] + tau_e[2] - (w0 * Iw1 - w1 * Iw0)
    return (v0, v1, v2,                                             # p_dot = v
            (r00 * f0 + r01 * f1 + r02 * f2 + f_e[0]) / mass,       # (R f_b + f_e)/m + g e3
            (r10 * f0 + r11 * f1 + r12 * f2 + f_e[1]) / mass,
            (r20 * f0 + r21 * f1 + r22 * f2 + f_e[2]) / mass + gravity,
            r01 * w2 - r02 * w1, r02 * w0 - r00 * w2, r00 * w1 - r01 * w0,     # r_i x w
            r11 * w2 - r12 * w1, r12 * w0 - r10 * w2, r10 * w1 - r11 * w0,
            r21 * w2 - r22 * w1, r22 * w0 - r20 * w2, r20 * w1 - r21 * w0,
            J0[0] * net0 + J0[1] * net1 + J0[2] * net2,            # I^-1 (...)
            J1[0] * net0 + J1[1] * net1 + J1[2] * net2,
            J2[0] * net0 + J2[1] * net1 + J2[2] * net2)


@njit(cache=True)
def plant_rates(x, f_b, tau_b, f_e, tau_e, plant, dx):
    """Time derivative ``dx`` (18,) of the state ``x = [p, v, R (row-major), w]`` (18,) under the body
    wrench: :func:`state_rates` on arrays, ``plant`` a :class:`PlantModel` (readable twin:
    :func:`multirotor_lib.sim.plant_numpy.state_rates_numpy`)."""
    rates = state_rates(load_state(x), f_b, tau_b, f_e, tau_e, plant.mass, plant.gravity,
                        rows_of(plant.inertia), rows_of(plant.inertia_inv))
    store_state(rates, dx)


@njit(cache=True)
def load_state(x):
    """The state array (18,) as an 18-tuple."""
    return (x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8], x[9], x[10], x[11], x[12], x[13], x[14],
            x[15], x[16], x[17])


@njit(cache=True)
def store_state(state, x):
    """Write the 18-tuple ``state`` into the array ``x`` (18,)."""
    for i in range(STATE_SIZE):
        x[i] = state[i]


@njit(cache=True)
def _plus_times(x, c, k):
    """``x + c k`` for 18-tuples (an RK4 stage)."""
    return (x[0] + c * k[0], x[1] + c * k[1], x[2] + c * k[2],
            x[3] + c * k[3], x[4] + c * k[4], x[5] + c * k[5],
            x[6] + c * k[6], x[7] + c * k[7], x[8] + c * k[8],
            x[9] + c * k[9], x[10] + c * k[10], x[11] + c * k[11],
            x[12] + c * k[12], x[13] + c * k[13], x[14] + c * k[14],
            x[15] + c * k[15], x[16] + c * k[16], x[17] + c * k[17])


@njit(cache=True)
def _rk4_combination(x, c, k1, k2, k3, k4):
    """``x + c (k1 + 2 k2 + 2 k3 + k4)`` for 18-tuples (``c = h/6``)."""
    return (x[0] + c * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            x[1] + c * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            x[2] + c * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
            x[3] + c * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
            x[4] + c * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
            x[5] + c * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
            x[6] + c * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6]),
            x[7] + c * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7]),
            x[8] + c * (k1[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8]),
            x[9] + c * (k1[9] + 2.0 * k2[9] + 2.0 * k3[9] + k4[9]),
            x[10] + c * (k1[10] + 2.0 * k2[10] + 2.0 * k3[10] + k4[10]),
            x[11] + c * (k1[11] + 2.0 * k2[11] + 2.0 * k3[11] + k4[11]),
            x[12] + c * (k1[12] + 2.0 * k2[12] + 2.0 * k3[12] + k4[12]),
            x[13] + c * (k1[13] + 2.0 * k2[13] + 2.0 * k3[13] + k4[13]),
            x[14] + c * (k1[14] + 2.0 * k2[14] + 2.0 * k3[14] + k4[14]),
            x[15] + c * (k1[15] + 2.0 * k2[15] + 2.0 * k3[15] + k4[15]),
            x[16] + c * (k1[16] + 2.0 * k2[16] + 2.0 * k3[16] + k4[16]),
            x[17] + c * (k1[17] + 2.0 * k2[17] + 2.0 * k3[17] + k4[17]))


@njit(cache=True)
def rk4_state(x, h, f_b, tau_b, f_e, tau_e, mass, gravity, inertia, inertia_inv):
    """One classical Runge-Kutta step of :func:`state_rates` over ``h`` [s] (inputs held): the new 18-tuple.

    Readable twin (numpy): :func:`multirotor_lib.sim.plant_numpy.rk4_state_numpy`.
    """
    k1 = state_rates(x, f_b, tau_b, f_e, tau_e, mass, gravity, inertia, inertia_inv)
    k2 = state_rates(_plus_times(x, 0.5 * h, k1), f_b, tau_b, f_e, tau_e, mass, gravity, inertia, inertia_inv)
    k3 = state_rates(_plus_times(x, 0.5 * h, k2), f_b, tau_b, f_e, tau_e, mass, gravity, inertia, inertia_inv)
    k4 = state_rates(_plus_times(x, h, k3), f_b, tau_b, f_e, tau_e, mass, gravity, inertia, inertia_inv)
    return _rk4_combination(x, h / 6.0, k1, k2, k3, k4)


@njit(cache=True)
def rk4_step(x, h, f_b, tau_b, f_e, tau_e, plant, work=None):
    """One classical Runge-Kutta step of :func:`plant_rates` (inputs held), in place on ``x`` (18,).

    ``plant`` a :class:`PlantModel`; ``work`` (an :class:`RK4Work`) is not needed any more.  Readable
    twin (numpy): :func:`multirotor_lib.sim.plant_numpy.rk4_state_numpy`.
    """
    store_state(rk4_state(load_state(x), h, f_b, tau_b, f_e, tau_e, plant.mass, plant.gravity,
                          rows_of(plant.inertia), rows_of(plant.inertia_inv)), x)


#: Drift ``max |R^T R - I|`` below which R counts as a rotation (a few units of round-off).
ROTATION_TOLERANCE = 1e-15
#: Largest drift that the Newton-Schulz iteration corrects; beyond it (or det R <= 0) the SVD is used.
NEWTON_SCHULZ_RANGE = 1e-2
#: Most Newton-Schulz steps per projection (each squares the drift: 1e-2 -> 1e-4 -> 1e-8 -> 1e-16).
NEWTON_SCHULZ_STEPS = 8


@njit(cache=True)
def newton_schulz(R):
    """Polar factor of a near-rotation ``R`` (a row-major 9-tuple): ``(R, near)``.

    The Newton-Schulz iteration ``R <- R (3 I - R^T R) / 2`` until ``max |R^T R - I|`` is below
    :data:`ROTATION_TOLERANCE` (at most :data:`NEWTON_SCHULZ_STEPS` steps; after an RK4 step, whose
    drift is at most about 1e-7, one or two, or none).  Each step maps ``R = U (I + E) V^T`` (E diagonal, small) to
    ``U (I - 3/2 E^2 - 1/2 E^3) V^T``: the polar factor ``U V^T`` is kept, the drift squared, and
    ``det R`` stays positive.  ``near`` is False, and R returned unchanged, when the drift exceeds
    :data:`NEWTON_SCHULZ_RANGE` or ``det R <= 0``: the caller then takes the SVD.
    """
    for step in range(NEWTON_SCHULZ_STEPS + 1):
        (r00, r01, r02, r10, r11, r12, r20, r21, r22) = R
        # Gram matrix R^T R (symmetric): column i of R dotted with column j
        g00 = r00 * r00 + r10 * r10 + r20 * r20
        g01 = r00 * r01 + r10 * r11 + r20 * r21
        g02 = r00 * r02 + r10 * r12 + r20 * r22
        g11 = r01 * r01 + r11 * r11 + r21 * r21
        g12 = r01 * r02 + r11 * r12 + r21 * r22
        g22 = r02 * r02 + r12 * r12 + r22 * r22
        drift = max(abs(g00 - 1.0), abs(g11 - 1.0), abs(g22 - 1.0), abs(g01), abs(g02), abs(g12))
        if step == 0 and (drift > NEWTON_SCHULZ_RANGE or _det3_rows(R) <= 0.0):
            return R, False             # a reflection, or far from SO(3)
        if drift < ROTATION_TOLERANCE:
            return R, True
        if step == NEWTON_SCHULZ_STEPS:
            break
        # G = (3 I - R^T R) / 2, then R <- R G row by row
        h00, h11, h22 = -0.5 * g00 + 1.5, -0.5 * g11 + 1.5, -0.5 * g22 + 1.5
        h01, h02, h12 = -0.5 * g01, -0.5 * g02, -0.5 * g12
        R = (r00 * h00 + r01 * h01 + r02 * h02, r00 * h01 + r01 * h11 + r02 * h12, r00 * h02 + r01 * h12 + r02 * h22,
             r10 * h00 + r11 * h01 + r12 * h02, r10 * h01 + r11 * h11 + r12 * h12, r10 * h02 + r11 * h12 + r12 * h22,
             r20 * h00 + r21 * h01 + r22 * h02, r20 * h01 + r21 * h11 + r22 * h12, r20 * h02 + r21 * h12 + r22 * h22)
    return R, True


@njit(cache=True)
def _det3_rows(R):
    """``det R`` of a row-major 9-tuple."""
    return (R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6])
            + R[2] * (R[3] * R[7] - R[4] * R[6]))


@njit(cache=True)
def orthonormalise(R):
    """Closest rotation ``U diag(1, 1, det(U V^T)) V^T`` to a near-rotation ``R`` (3, 3), in place.

    For a small drift (``max |R^T R - I| <= 1e-2``, ``det R > 0``) the same matrix, the polar factor
    ``U V^T``, is reached faster by :func:`newton_schulz`; farther from SO(3) the SVD itself is used.
    """
    projected, near = newton_schulz((R[0, 0], R[0, 1], R[0, 2], R[1, 0], R[1, 1], R[1, 2],
                                     R[2, 0], R[2, 1], R[2, 2]))
    if near:
        for i in range(3):
            for j in range(3):
                R[i, j] = projected[3 * i + j]
        return
    U, _, Vt = np.linalg.svd(R)
    D = np.eye(3)
    D[2, 2] = np.linalg.det(U @ Vt)
    R[:, :] = U @ D @ Vt


@njit(cache=True)
def _projected_state(x):
    """The 18-tuple state with its R put back on SO(3) by :func:`newton_schulz`: ``(state, near)``."""
    R, near = newton_schulz((x[6], x[7], x[8], x[9], x[10], x[11], x[12], x[13], x[14]))
    return (x[0], x[1], x[2], x[3], x[4], x[5], R[0], R[1], R[2], R[3], R[4], R[5], R[6], R[7], R[8],
            x[15], x[16], x[17]), near

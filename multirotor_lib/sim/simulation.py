"""Closed-loop simulation of a multirotor: rigid body on SO(3) in NED, sampled controller.

Plant (continuous time, world frame NED, body frame FRD; exercise 5's template, and the
tilting quadrotor of the 2024/25 edition), with the body wrench ``[f_b; tau_b]`` as input::

    p_ddot = g e3 + (R f_b + f_e) / m
    R_dot  = R S(w)
    w_dot  = I^-1 (-S(w) I w + tau_b + tau_e)

A multirotor whose rotors all push along ``-z_b`` has ``f_b = [0, 0, -u_T]`` and
``tau_b = tau``: ``p_ddot = g e3 - (u_T / m) R e3 + f_e / m``.  ``f_e`` is an external force
in the WORLD frame [N], ``tau_e`` an external torque in the BODY frame [N m].  The plant is
integrated with classical RK4 (``substeps`` steps per sample) and ``R`` is put back on SO(3)
after every step: its polar factor ``U V^T`` (the closest rotation, ``U diag(1, 1, det(U V^T)) V^T``
of the SVD) by Newton-Schulz steps (:func:`newton_schulz`), each of which squares the drift
``max |R^T R - I|``: one RK4 step leaves about ``(|w| h)^5 / 120`` (1e-7 at the loop's 100 rad/s
bound, 1e-15 at 1 rad/s and 1 kHz), which one or two steps bring down to round-off.  Inside the
loop the state and the plant's constants are tuples (:func:`state_rates`, :func:`rk4_state`): a
sample allocates nothing and counts no references, whatever the controller.  The same plant in
plain numpy, to read: :mod:`multirotor_lib.sim.plant_numpy` (``state_rates_numpy``, ``rk4_state_numpy``,
``plant_step_numpy``; tests/test_twins.py checks them against this compiled step).

Sampling: the controller runs at ``t_k = k Ts``; it sees the state sampled at
``t_k`` (zero-order hold on p, v, R, w) and its command is held over
``[t_k, t_k + Ts)``, as is the external wrench (evaluated on the grid before the loop).

Controller calling convention
-----------------------------
A controller is either a plain Python function (below) or any object with

* ``kernel``: a numba function compiled with :data:`KERNEL_SIGNATURE` (decorate it
  with :func:`controller_kernel`)::

      status = kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log)

  ``k`` sample index, ``t = k Ts`` [s], ``Ts`` [s]; ``p, v, w`` (3,) and ``R`` (3, 3) the
  measured state (copies: the kernel may not change the plant); ``ref_row`` (18,) the
  reference ``[p_d, v_d, a_d, j_d, s_d, psi_d, psi_d_dot, psi_d_ddot]``
  (:data:`multirotor_lib.physics.planning.REFERENCE_LAYOUT`; a kernel declaring another
  ``reference=`` layout reads that plan's rows, e.g. a full-pose plan's 24 values);
  ``u_prev`` the command the controller issued at sample k-1 (zeros at k = 0) -- with the
  state, all an in-loop estimator needs; ``params`` the controller's float64 parameters;
  ``memory`` its float64 state (delays, filters, estimates), updated in place; ``out_cmd``
  receives the command, laid out as the controller's ``output_layout``; ``out_log`` receives
  one row of diagnostics.  Return 0 to go on; a positive status stops the simulation cleanly
  (e.g. a controller singularity) and is reported in :attr:`SimulationResult.reason`.
* ``params``: 1-D float64 array; ``initial_memory()``: a fresh 1-D float64 array;
* ``log_layout``: tuple of ``(name, shape)`` pairs describing a log row, e.g.
  ``(("e_R", (3,)), ("R_d", (3, 3)))``; the result exposes them by name (``result.e_R``);
* optional ``output_layout``: what the command is --
  :data:`THRUST_TORQUE` ``[u_T, tau_x, tau_y, tau_z]`` [N, N m] (the default), :data:`BODY_WRENCH`
  ``[f_b (3), tau_b (3)]`` [N, N m, body frame], or rotor-level commands (any layout, e.g.
  ``[u_w (4), alpha (4)]`` of a tilting quadrotor) with ``actuator``, an :class:`ActuatorMap`
  whose compiled function (:func:`actuator_map`, :data:`ACTUATOR_SIGNATURE`) writes the body
  wrench they produce, ``G(alpha) u_w`` for instance;
* optional ``status_messages`` (dict status -> text), ``mass`` and ``inertia`` (default
  plant parameters), ``name``, and ``check_sample_time(Ts)``, called before the flight,
  which raises ValueError when the controller cannot run at ``Ts`` (e.g. an in-loop
  estimator whose discrete poles leave the unit circle).

A controller written as a Python function (:mod:`multirotor_lib.sim.function_controller`)::

    command = controller(t, state, reference)                    # or
    command = controller(t, state, reference, params, memory)    # simulate(..., params=, memory=)

``state`` has ``p, v, R, w``; ``reference`` the reference row's entries by name
(``reference.p_d``, ``reference.psi_d``); ``command`` a sequence of the output layout's size
(``[u_T, tau_x, tau_y, tau_z]`` unless declared otherwise with
``function_controller.FunctionController(f, output=BODY_WRENCH)`` or the decorator
``@function_controller.controller_function(...)``).  It runs interpreted by default (the
compiled loop calls it back at every sample: a 30 s flight at 1 kHz in a few seconds), or
compiled by numba with ``simulate(..., compile=True)`` when it is numba-compatible.  An
exception inside it, a command of the wrong shape or a non-finite command raises
:class:`ControllerError`, which names the function, the sample index and the time and holds
the flight until then.

Because the loop receives the kernel as a first-class function of a fixed type, one
compiled (and cached) loop serves every controller and every kind of output: no
recompilation per controller.

Sizes are checked before the compiled loop starts, because numba checks no bounds
(a kernel that writes past its log row or memory corrupts the interpreter's heap).  A
kernel declares the sizes it reads and writes,
``@controller_kernel(params=..., memory=..., log=..., output=..., reference=...)``, each a layout
(:class:`multirotor_lib.layout.Layout`, or any tuple of ``(name, shape)`` pairs; the kernel
reads its slots at the layout's ``offsets``), an int, or a function ``params -> int`` for a size that
depends on the parameters (e.g. on an estimator's order); :func:`simulate` refuses a
controller whose ``params``, ``initial_memory()`` or ``log_layout`` disagree with them
(:func:`check_controller`).  For a kernel that declares nothing, the constant
subscripts in its source (``params[2]``, ``out_log[0:5]``) give lower bounds that are
checked instead.  Indices a kernel computes at run time (``memory[i]``, ``out_log[k % n]``)
cannot be checked before the loop, and the compiled loop does not check them (that would cost
work at every sample): an index out of bounds reads garbage or overwrites other arrays, which
shows as a non-finite state ("diverged: state (non-finite)"), wrong numbers or a crash of the
process.  To find one, fly the same controller with ``simulate(..., jit=False)`` (plain Python:
numpy raises IndexError, reported as a :class:`ControllerError` naming the sample), or compile
the kernel with ``boundscheck=True`` while debugging.  A rotor gain declares its parameter count the same way,
``@rotor_gain_function(params=4)``, or has it read from its source.

Rotor hook (optional, for ``[u_T, tau]`` commands): with ``rotor_positions`` (n, 3) [m, body], an
``allocation`` matrix (4, n) mapping rotor thrusts to ``[u_T, tau]`` and a jitted
``rotor_gain(rotor_world_positions (n, 3), params) -> (n,)``, the command is
allocated to rotor thrusts by pseudo-inverse, each thrust multiplied by its gain at
the rotor's world position (evaluated at the sample), and the resulting ``[u_T, tau]``
is applied.

>>> from multirotor_lib.physics import planning
>>> from multirotor_lib.controllers.geometric import GeometricController
>>> ctrl = GeometricController.course_template()
>>> result = simulate(ctrl, planning.course_trajectory(), t_final=30.0)
>>> bool(np.abs(result.e_p[-1]).max() < 1e-6)
True
"""
import contextlib
import sys
from dataclasses import dataclass, field
from types import FunctionType as _PyFunction
from typing import Any, NamedTuple

import numpy as np
from numba import njit, types
from numba.core.errors import NumbaError
from numba.core.registry import CPUDispatcher

from multirotor_lib.checks import check_flag, finite_number, finite_vector, positive_number, real_array
from multirotor_lib.layout import as_layout
from multirotor_lib.physics.dynamics import GRAVITY, inertia_matrix
from multirotor_lib.physics.rotations import Q_inv
from multirotor_lib.protocol import (ACTUATOR_SIGNATURE, KERNEL_SIGNATURE, OUTPUT_BODY_WRENCH, OUTPUT_THRUST_TORQUE,
                                     ROTOR_GAIN_SIGNATURE, THRUST_TORQUE, _f8_1d, _f8_2d, _f8_2d_readonly,
                                     controller_kernel)
from multirotor_lib.sim.kernel_checks import (_check_compiled, _float_vector, _function_name, _loop_array,
                                             check_controller, source_index_needs)
from multirotor_lib.compile_notice import announce

announce(__file__)   # numba compiles this module's functions now, or loads them from its cache

STATE_SIZE = 18  #: plant state ``[p, v, R (row-major), w]``
#: Loop status codes below zero: divergence of the named quantity.
_DIVERGENCE = {-1: "state (non-finite)", -2: "position |p|", -3: "velocity |v|",
               -4: "angular velocity |w|", -5: "command (non-finite)",
               -6: "rotor thrust gain (non-finite: a rotor left the rotor-gain model's domain, "
                   "e.g. it reached the ground or was drawn into the ceiling)",
               -7: "actuator map (it refused the command or gave a non-finite wrench)"}


class SimulationDiverged(RuntimeError):
    """The simulated state (or a command) left its bounds; ``result`` holds the flight up to then.

    Attributes: ``t`` [s] when it was detected, ``quantity`` (text), ``result``.
    """

    def __init__(self, message, *, t, quantity, result):
        super().__init__(message)
        self.t, self.quantity, self.result = t, quantity, result


# --------------------------------------------------------------------------- plant (numba)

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


@njit(ROTOR_GAIN_SIGNATURE, cache=True)
def unit_rotor_gain(rotor_world_positions, params):
    """Ideal actuation: every rotor delivers its commanded thrust (gain 1)."""
    return np.ones(rotor_world_positions.shape[0])


@njit(ACTUATOR_SIGNATURE, cache=True)
def _no_actuator(command, params, out_wrench):
    """Placeholder actuator map of the controllers that command a wrench themselves (never called)."""
    return 1


@njit(cache=True)
def _actuate(cmd, p, R, rotor_positions, allocation, allocation_pinv, rotor_gain, rotor_params, applied):
    """``[u_T, tau]`` delivered by the rotors: allocate by pseudo-inverse, scale each thrust by its gain.

    Returns False (and applies nothing) when a gain is not finite: the rotor is outside the model.
    """
    thrusts = allocation_pinv @ cmd
    world = np.empty_like(rotor_positions)
    for i in range(rotor_positions.shape[0]):
        world[i] = p + R @ rotor_positions[i]
    gains = rotor_gain(world, rotor_params)
    if not np.all(np.isfinite(gains)):
        return False
    applied[:] = allocation @ (gains * thrusts)
    return True


@njit(cache=True)
def _divergence_code(x, limits):
    """0 if the state is finite and within ``limits = [|p|, |v|, |w|]``, else the status code."""
    p2, v2, w2, finite = 0.0, 0.0, 0.0, True
    for i in range(3):
        p2 += x[i] ** 2
        v2 += x[3 + i] ** 2
        w2 += x[15 + i] ** 2
    for i in range(STATE_SIZE):
        finite = finite and np.isfinite(x[i])
    if not finite:
        return -1
    if p2 > limits[0] ** 2:
        return -2
    if v2 > limits[1] ** 2:
        return -3
    if w2 > limits[2] ** 2:
        return -4
    return 0



_LOOP_SIGNATURE = types.UniTuple(types.int64, 2)(
    types.FunctionType(KERNEL_SIGNATURE), _f8_1d, _f8_1d,      # kernel, params, memory
    _f8_2d_readonly, _f8_2d,                                    # reference table (read only), wrench table
    _f8_1d, _f8_1d, types.int64[::1],                           # state x, u_prev (both carried), progress
    types.int64, types.int64, types.float64, types.int64,       # k_begin, k_end, Ts, substeps
    types.float64, _f8_2d, types.float64, _f8_1d,               # mass, inertia, gravity, limits
    types.int64, types.FunctionType(ACTUATOR_SIGNATURE), _f8_1d,  # output kind, actuator map, its params
    types.boolean, _f8_2d, _f8_2d, _f8_2d,                      # rotors on, positions, A, pinv(A)
    types.FunctionType(ROTOR_GAIN_SIGNATURE), _f8_1d,           # rotor gain, its params
    _f8_2d, _f8_2d, _f8_2d, _f8_2d)                             # out: state, cmd, body wrench, log


@njit(_LOOP_SIGNATURE, cache=True)
def _closed_loop(kernel, params, memory, reference, wrench, x, u_prev, progress, k_begin, k_end, Ts, substeps,
                 mass, inertia, gravity, limits, output_kind, actuator, actuator_params,
                 use_rotors, rotor_positions, allocation, allocation_pinv, rotor_gain, rotor_params,
                 out_state, out_cmd, out_wrench, out_log):
    """Fixed-step loop over the samples ``k_begin <= k < k_end``; returns ``(status, n_valid)``
    (status 0 done, > 0 controller, < 0 divergence); ``x`` and ``u_prev`` carry over between calls.

    Each sample: the controller's command, then the body wrench ``[f_b; tau_b]`` it means
    (``output_kind``: ``[u_T, tau]`` -> ``f_b = [0, 0, -u_T]``, through the rotor hook if on; a body
    wrench as it is; rotor-level commands through the actuator map), held over the sample.  The
    plant's step over a sample, in numpy to read: :func:`multirotor_lib.sim.plant_numpy.plant_step_numpy`.
    """
    n_samples = reference.shape[0]
    # the plant's constants and the state as tuples: the step allocates and reference-counts nothing
    I_b, I_b_inv = rows_of(inertia), rows_of(np.linalg.inv(inertia))
    p, v, w = np.empty(3), np.empty(3), np.empty(3)
    R = np.empty((3, 3))
    ref_row = np.empty(reference.shape[1])   # the kernel's copy of the reference row
    thrust_torque = np.empty(4)
    h = Ts / substeps
    for k in range(k_begin, k_end):
        progress[0] = k
        t = k * Ts
        state = out_state[k]
        for i in range(STATE_SIZE):          # zero-order hold: the controller sees x(t_k)
            state[i] = x[i]
        for i in range(3):
            p[i], v[i], w[i] = x[i], x[3 + i], x[15 + i]
            R[i, 0], R[i, 1], R[i, 2] = x[6 + 3 * i], x[7 + 3 * i], x[8 + 3 * i]
        for i in range(ref_row.shape[0]):
            ref_row[i] = reference[k, i]
        cmd = out_cmd[k]
        status = kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, cmd, out_log[k])
        if status != 0:
            return status, k
        for i in range(cmd.shape[0]):
            if not np.isfinite(cmd[i]):
                return -5, k
            u_prev[i] = cmd[i]
        applied = out_wrench[k]
        if output_kind == OUTPUT_THRUST_TORQUE:
            if use_rotors:
                if not _actuate(cmd, p, R, rotor_positions, allocation, allocation_pinv, rotor_gain,
                                rotor_params, thrust_torque):
                    return -6, k
                u_T, tau_x, tau_y, tau_z = thrust_torque[0], thrust_torque[1], thrust_torque[2], thrust_torque[3]
            else:
                u_T, tau_x, tau_y, tau_z = cmd[0], cmd[1], cmd[2], cmd[3]
            applied[0], applied[1], applied[2] = 0.0, 0.0, -u_T                  # f_b = [0, 0, -u_T]
            applied[3], applied[4], applied[5] = tau_x, tau_y, tau_z
        elif output_kind == OUTPUT_BODY_WRENCH:
            for i in range(6):
                applied[i] = cmd[i]
        else:
            if actuator(cmd, actuator_params, applied) != 0:
                return -7, k
            for i in range(6):
                if not np.isfinite(applied[i]):
                    return -7, k
        if k == n_samples - 1:
            break
        f_b, tau_b = (applied[0], applied[1], applied[2]), (applied[3], applied[4], applied[5])
        f_e, tau_e = (wrench[k, 0], wrench[k, 1], wrench[k, 2]), (wrench[k, 3], wrench[k, 4], wrench[k, 5])
        xt = load_state(x)
        for _ in range(substeps):
            xt, near = _projected_state(rk4_state(xt, h, f_b, tau_b, f_e, tau_e, mass, gravity, I_b, I_b_inv))
            if not near:                     # far from SO(3) (never after one RK4 step of a bounded rate)
                store_state(xt, x)
                orthonormalise(x[6:15].reshape((3, 3)))
                xt = load_state(x)
        store_state(xt, x)
        code = _divergence_code(x, limits)
        if code != 0:
            return code, k + 1
    return 0, k_end


# --------------------------------------------------------------------------- pure-Python twins

_PURE_GLOBALS = {}


def _pure_globals(module_globals):
    key = id(module_globals)
    if key not in _PURE_GLOBALS:
        twin = dict(module_globals)
        _PURE_GLOBALS[key] = twin
        for name, value in module_globals.items():
            if isinstance(value, CPUDispatcher):
                twin[name] = pure_python(value)
    return _PURE_GLOBALS[key]


def pure_python(function):
    """The plain-Python twin of a numba function: its ``py_func`` calling the twins of the jitted
    functions it uses (recursively).  Same source, interpreted: for tests of the compiled code.  The
    readable numpy forms are :mod:`multirotor_lib.sim.plant_numpy` and ``controllers/<name>_numpy.py``."""
    if not isinstance(function, CPUDispatcher):
        return function
    f = function.py_func
    return _PyFunction(f.__code__, _pure_globals(f.__globals__), f.__name__, f.__defaults__,
                       f.__closure__)


# --------------------------------------------------------------------------- result

@dataclass
class SimulationResult:
    """Time series of a closed-loop flight (N samples at ``t = k Ts``), SI units, NED/FRD.

    Arrays: ``t`` (N,), ``p, v, w`` (N, 3), ``R`` (N, 3, 3), ``u_cmd`` (N, n_u) the controller's
    output as it issued it (``[u_T, tau]`` for the default :data:`THRUST_TORQUE`; its entries by
    name in ``command``), ``body_wrench`` (N, 6) the plant's input ``[f_b; tau_b]`` (body frame:
    what the rotors delivered, through the rotor hook or the actuator map), ``u_applied`` (N, 4)
    its ``[u_T, tau_b]`` with ``u_T = -f_b,z`` (equal to ``u_cmd`` for a ``[u_T, tau]``
    controller without the rotor hook), ``wrench`` (N, 6) external ``[f_e (world), tau_e (body)]``,
    ``reference`` (the plan sampled on ``t``, e.g. :class:`~multirotor_lib.physics.planning.Reference`),
    ``log`` (dict of the controller's diagnostics, each (N, ...)); the log entries are also
    attributes (``result.e_R``).  ``completed`` is False when the controller stopped the run;
    ``reason`` says why.
    """
    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    R: np.ndarray
    w: np.ndarray
    u_cmd: np.ndarray
    body_wrench: np.ndarray
    wrench: np.ndarray
    reference: Any
    log: dict
    mass: float
    inertia: np.ndarray
    gravity: float
    Ts: float
    status: int = 0
    reason: str = "completed"
    controller_name: str = ""
    output_layout: tuple = THRUST_TORQUE
    _cache: dict = field(default_factory=dict, repr=False)

    def __getattr__(self, name):
        if name.startswith("_") or name == "log":
            raise AttributeError(name)
        if name in self.log:
            return self.log[name]
        raise AttributeError(f"SimulationResult has no attribute {name!r} (the controller logs "
                             f"{sorted(self.log)})")

    @property
    def completed(self):
        return self.status == 0

    def until(self, t_end):
        """The same flight cut at ``t <= t_end`` [s] (e.g. to plot or animate the first seconds)."""
        from dataclasses import replace
        n_keep = int(np.searchsorted(self.t, float(t_end) + 1e-12, side="right"))
        keep = slice(0, n_keep)
        arrays = {name: getattr(self, name)[keep] for name in ("t", "p", "v", "R", "w", "u_cmd", "body_wrench", "wrench")}
        return replace(self, **arrays, reference=_first_samples(self.reference, self.t.size, n_keep),
                       log={k: v[keep] for k, v in self.log.items()}, _cache={})

    # reference and errors
    @property
    def p_d(self):
        return self.reference.p

    @property
    def v_d(self):
        return self.reference.v

    @property
    def a_d(self):
        return self.reference.a

    @property
    def psi_d(self):
        return self.reference.psi

    @property
    def e_p(self):
        """Position error ``p - p_d`` [m]."""
        return self.p - self.reference.p

    @property
    def e_v(self):
        """Velocity error ``v - v_d`` [m/s]."""
        return self.v - self.reference.v

    # inputs
    @property
    def command(self):
        """The controller's commands by name (``output_layout``), e.g. ``command["u_T"]`` (N,)."""
        return as_layout(self.output_layout, "output_layout").unpack(self.u_cmd)

    @property
    def u_applied(self):
        """``[u_T, tau_b]`` of the plant's input, ``u_T = -f_b,z`` [N, N m] (N, 4)."""
        return np.column_stack([-self.body_wrench[:, 2], self.body_wrench[:, 3:6]])

    @property
    def u_T(self):
        """Commanded thrust [N] (of a ``[u_T, tau]`` controller; else ``-f_b,z`` of the plant's input)."""
        return self.u_cmd[:, 0] if self._thrust_torque else -self.body_wrench[:, 2]

    @property
    def tau(self):
        """Commanded body torque [N m] (of a ``[u_T, tau]`` controller; else ``tau_b`` of the plant's input)."""
        return self.u_cmd[:, 1:4] if self._thrust_torque else self.body_wrench[:, 3:6]

    @property
    def _thrust_torque(self):
        return tuple(self.output_layout) == tuple(THRUST_TORQUE)

    @property
    def u_T_applied(self):
        return -self.body_wrench[:, 2]

    @property
    def tau_applied(self):
        return self.body_wrench[:, 3:6]

    @property
    def f_b(self):
        """Body force of the plant's input [N] (body frame)."""
        return self.body_wrench[:, 0:3]

    @property
    def tau_b(self):
        """Body torque of the plant's input [N m]."""
        return self.body_wrench[:, 3:6]

    @property
    def f_e(self):
        """External force, world frame [N]."""
        return self.wrench[:, 0:3]

    @property
    def tau_e(self):
        """External torque, body frame [N m]."""
        return self.wrench[:, 3:6]

    # derived kinematics
    @property
    def eta(self):
        """Roll-pitch-yaw ``[phi, theta, psi]`` [rad] of R, unwrapped in time."""
        if "eta" not in self._cache:
            from scipy.spatial.transform import Rotation
            import warnings
            if len(self.t) == 0:
                return np.zeros((0, 3))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)   # gimbal lock, flagged in eta_dot
                zyx = Rotation.from_matrix(self.R).as_euler("ZYX")
            self._cache["eta"] = np.unwrap(zyx[:, ::-1], axis=0)
        return self._cache["eta"]

    @property
    def eta_dot(self):
        """RPY rates ``Q(eta)^-1 w`` [rad/s]; NaN where theta is at +-pi/2 (Q singular)."""
        return (Q_inv(self.eta, singular="nan") @ self.w[..., None])[..., 0]

    @property
    def a(self):
        """Linear acceleration ``g e3 + (R f_b + f_e)/m`` [m/s^2] (plant model, applied inputs; for
        ``f_b = [0, 0, -u_T]`` the familiar ``g e3 - (u_T/m) R e3 + f_e/m``)."""
        f_b = self.body_wrench[:, 0:3] / self.mass
        return (self.gravity * np.array([0.0, 0.0, 1.0]) + f_b[:, 2:3] * self.R[:, :, 2]
                + f_b[:, 0:1] * self.R[:, :, 0] + f_b[:, 1:2] * self.R[:, :, 1] + self.f_e / self.mass)

    @property
    def w_dot(self):
        """Angular acceleration ``I^-1 (-w x I w + tau + tau_e)`` [rad/s^2] (body)."""
        Iw = self.w @ self.inertia.T
        net = self.tau_applied + self.tau_e - np.cross(self.w, Iw)
        return np.linalg.solve(self.inertia, net.T).T

    @property
    def orthonormality_error(self):
        """``max |R^T R - I|`` per sample."""
        RtR = np.swapaxes(self.R, 1, 2) @ self.R
        return np.abs(RtR - np.eye(3)).max(axis=(1, 2))


# --------------------------------------------------------------------------- driver

def _read_only(table):
    """``table`` itself if it is read-only, else a read-only view of it (no copy)."""
    if table.flags.writeable:
        table = table.view()
        table.flags.writeable = False
    return table


def _wrench_table(wrench, t):
    if wrench is None:
        return np.zeros((t.size, 6))
    if callable(wrench):
        table = real_array(wrench(t), "wrench(t)", unit="N, N m")
        if table.shape != (t.size, 6):
            raise ValueError(f"wrench(t) must return an array of shape (len(t), 6) = ({t.size}, 6) "
                             f"[f_e world N, tau_e body N m], got {table.shape}")
    else:
        table = np.broadcast_to(finite_vector(wrench, "wrench", 6), (t.size, 6))
    if not np.all(np.isfinite(table)):
        raise ValueError("wrench must be finite at every sample")
    return _loop_array(table, dtype=float)


def _initial_state(reference, p0, v0, R0, w0):
    """Default: at the reference's first point, attitude its ``R[0]`` if it has one, else ``Rz(psi[0])``."""
    from multirotor_lib.physics.rotations import Rz, check_rotation
    p0 = reference.p[0] if p0 is None else finite_vector(p0, "p0")
    if R0 is None:
        R0 = np.array(reference.R[0], dtype=float) if hasattr(reference, "R") else Rz(reference.psi[0])
    else:
        R0 = check_rotation(R0, "R0")
    return np.concatenate([p0, finite_vector(v0, "v0"), R0.ravel(), finite_vector(w0, "w0")])


def _first_samples(reference, n_samples, n_keep):
    """The sampled reference cut to its first ``n_keep`` samples (every array field of length ``n_samples``)."""
    import dataclasses
    if n_keep == n_samples or not dataclasses.is_dataclass(reference):
        return reference
    cut = {f.name: getattr(reference, f.name)[:n_keep] for f in dataclasses.fields(reference)
           if isinstance(getattr(reference, f.name), np.ndarray) and getattr(reference, f.name).shape[:1] == (n_samples,)}
    return dataclasses.replace(reference, **cut)


#: Slots of a kernel's arguments (see KERNEL_SIGNATURE) whose sizes the controller sets.
class RotorHook(NamedTuple):
    """The rotor hook as the loop takes it (module docstring): ``on``, ``positions`` (n, 3) [m, body],
    ``allocation`` (4, n), its pseudo-inverse ``allocation_pinv`` (n, 4), the compiled ``gain`` and
    its ``gain_params``."""
    on: bool
    positions: np.ndarray
    allocation: np.ndarray
    allocation_pinv: np.ndarray
    gain: Any
    gain_params: np.ndarray


def _rotor_hook(rotor_positions, allocation, rotor_gain, rotor_gain_params, x0, jit=True):
    given = [rotor_positions is not None, allocation is not None, rotor_gain is not None]
    if not any(given):
        return RotorHook(False, np.zeros((1, 3)), np.zeros((4, 1)), np.zeros((1, 4)), unit_rotor_gain, np.zeros(1))
    if not all(given):
        raise ValueError("the rotor hook needs rotor_positions, allocation and rotor_gain together")
    _check_compiled(rotor_gain, ROTOR_GAIN_SIGNATURE, "rotor_gain", "@protocol.rotor_gain_function", jit)
    positions = _loop_array(real_array(rotor_positions, "rotor_positions", unit="m"))
    if positions.ndim != 2 or positions.shape[1] != 3:
        raise ValueError(f"rotor_positions must have shape (n, 3) [m, body frame], got {positions.shape}")
    A = _loop_array(real_array(allocation, "allocation"))
    if A.shape != (4, positions.shape[0]):
        raise ValueError(f"allocation must have shape (4, n) = (4, {positions.shape[0]}) mapping rotor "
                         f"thrusts to [u_T, tau], got {A.shape}")
    if np.linalg.matrix_rank(A) < 4:
        raise ValueError("allocation must have rank 4 to realise any [u_T, tau]")
    gain_params = np.zeros(1) if rotor_gain_params is None else \
        _float_vector(np.atleast_1d(rotor_gain_params), "rotor_gain_params")
    name = _function_name(rotor_gain)
    declared = getattr(rotor_gain, "params_size", None)
    code = getattr(getattr(rotor_gain, "py_func", rotor_gain), "__code__", None)
    argument = code.co_varnames[1] if code is not None and code.co_argcount == 2 else "params"
    need = source_index_needs(rotor_gain).get(argument, 0)
    given_size = 0 if rotor_gain_params is None else gain_params.size
    if declared is not None and given_size != declared:
        raise ValueError(f"rotor_gain_params has {given_size} values, but rotor_gain {name} declares {declared}")
    if given_size < need:
        raise ValueError(f"rotor_gain_params has {given_size} values, but rotor_gain {name} reads "
                         f"{argument}[{need - 1}] (at least {need} needed; the compiled loop checks no bounds); "
                         "pass the gain's own parameters, e.g. simulate(..., **aero.ground_plane(rho).as_kwargs())")
    gain_params = _loop_array(gain_params) if gain_params.size else np.zeros(1)
    # one call before the loop, at the rotors' first world positions: one float per rotor
    world = x0[0:3] + positions @ x0[6:15].reshape(3, 3).T
    try:
        probe = (rotor_gain if jit else pure_python(rotor_gain))(_loop_array(world), gain_params.copy())
    except NumbaError as error:
        raise TypeError(f"rotor_gain {name} does not compile with protocol.ROTOR_GAIN_SIGNATURE: "
                        f"{str(error).strip().splitlines()[0]}") from error
    if not isinstance(probe, np.ndarray) or probe.shape != (positions.shape[0],):
        raise ValueError(f"rotor_gain {name} must return one gain per rotor, shape ({positions.shape[0]},), got "
                         f"{getattr(probe, 'shape', type(probe).__name__)}")
    return RotorHook(True, positions, A, _loop_array(np.linalg.pinv(A)), rotor_gain, gain_params)


#: Float64 values held per sample at the peak of a flight, besides one log row: the time grid, the
#: planner's sampling (19) and its reference table (18, read by the loop in place), the wrench
#: table (6), state (18), command (4 for [u_T, tau]) and body wrench (6), and the planner's
#: temporaries.  Measured with tracemalloc on exercise 5's flight: 73 (tests/test_simulation_guards.py).
_VALUES_PER_SAMPLE = 74
#: Default of simulate's memory_budget [bytes].
MEMORY_BUDGET = 2e9
#: Most RK4 steps per sample simulate takes (the memory budget bounds the samples, this the work).
MAX_SUBSTEPS = 10_000


def flight_bytes(n_samples, log_width):
    """Bytes :func:`simulate` allocates for a flight of ``n_samples`` whose log rows hold ``log_width`` values.

    >>> round(flight_bytes(30001, 29) / 1e6, 1)   # exercise 5's flight, geometric controller [MB]
    24.7
    """
    return float(n_samples) * 8.0 * (_VALUES_PER_SAMPLE + log_width)


def _format_bytes(n):
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"


class ControllerError(RuntimeError):
    """The controller failed during the flight: it raised, or (a controller function) returned a command
    of the wrong shape or not finite.  The message names the function, the sample ``k`` and the time
    ``t`` [s]; ``result`` holds the flight before that sample (``__cause__`` the original exception)."""

    def __init__(self, message, *, k, t, result):
        super().__init__(message)
        self.k, self.t, self.result = k, t, result


def simulate(controller, reference, *, t_final=30.0, Ts=1e-3, substeps=1,
             p0=None, v0=(0.0, 0.0, 0.0), R0=None, w0=(0.0, 0.0, 0.0),
             mass=None, inertia=None, gravity=GRAVITY, wrench=None,
             rotor_positions=None, allocation=None, rotor_gain=None, rotor_gain_params=None,
             max_position=1e3, max_speed=1e2, max_rate=1e2, memory_budget=MEMORY_BUDGET, jit=True,
             params=None, memory=None, compile=None):
    """Fly ``controller`` along ``reference`` from 0 to ``t_final`` with a fixed step.

    Parameters
    ----------
    controller : object following the calling convention of this module, or a plain Python
        function ``(t, state, reference) -> command`` or ``(t, state, reference, params, memory)
        -> command`` (module docstring; :class:`~multirotor_lib.sim.function_controller.FunctionController`)
    reference : a plan with ``sample(t)`` giving a sampled reference with ``table()`` (e.g.
        :func:`planning.course_trajectory`)
    t_final, Ts : float
        Stop time and controller sample time [s]; samples at ``k Ts``, k = 0..round(t_final/Ts).
    substeps : int
        RK4 steps of the plant per sample (1 to :data:`MAX_SUBSTEPS`).
    p0, v0, R0, w0 : initial state (default: at the reference's start point, at rest,
        ``R0`` the reference's attitude, or ``Rz(psi_d(0))``).
    mass, inertia : plant parameters [kg], [kg m^2] (3x3 or principal moments); default
        the controller's ``mass``/``inertia`` -- set them to fly a mismatched plant.
    wrench : None, (6,) constant or callable ``t (N,) -> (N, 6)``: ``[f_e (world) N, tau_e (body) N m]``.
    rotor_positions, allocation, rotor_gain, rotor_gain_params : the rotor hook (module docstring).
    max_position, max_speed, max_rate : divergence bounds on |p| [m], |v| [m/s], |w| [rad/s].
    memory_budget : float
        Bytes the flight's arrays may take (default :data:`MEMORY_BUDGET`, 2 GB; about
        0.8 kB per sample, :func:`flight_bytes`): a longer flight is refused before anything is
        allocated.
    jit : False runs the same equations as plain Python (slow; for tests and reading).
    params, memory, compile : for a controller function only: what it receives as ``params`` and
        ``memory`` (``memory`` is copied for each flight), and ``compile=True`` to compile it with
        numba (then both must be 1-D float arrays); default interpreted.

    Returns
    -------
    SimulationResult

    Raises
    ------
    SimulationDiverged
        when the state leaves the bounds or turns non-finite (``exc.result`` holds the flight so far).
    ControllerError
        when the controller raises during the flight, or a controller function returns a command of
        the wrong shape or not finite (``exc.result`` holds the flight so far).
    TypeError, ValueError
        for a bad argument, before anything runs: a controller whose kernel is not compiled or whose
        sizes disagree with it (:func:`check_controller`), rotor-gain parameters the gain would read
        past, a flight above ``memory_budget``, ``t_final < Ts``.
    """
    jit = check_flag(jit, "jit")
    if compile is not None:
        compile = check_flag(compile, "compile")
    t_final = positive_number(t_final, "t_final", "s")
    Ts = positive_number(Ts, "Ts", "s")
    if t_final < Ts:
        raise ValueError(f"t_final ({t_final:g} s) must be at least one sample time Ts ({Ts:g} s)")
    if not isinstance(substeps, (int, np.integer)) or isinstance(substeps, bool) or substeps < 1:
        raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
    if substeps > MAX_SUBSTEPS:
        raise ValueError(f"substeps must be at most {MAX_SUBSTEPS} RK4 steps per sample (a step of Ts/{MAX_SUBSTEPS} "
                         f"or less); got {substeps}, which would keep the compiled loop busy for ages")
    budget = positive_number(memory_budget, "memory_budget", "bytes")
    if not hasattr(reference, "sample"):
        raise TypeError("reference must be a plan with a sample(t) method, e.g. planning.course_trajectory()")
    function_controller = sys.modules.get(f"{__package__}.function_controller")
    if function_controller is None and (any(option is not None for option in (params, memory, compile))
                                        or (callable(controller) and not hasattr(controller, "kernel"))):
        from multirotor_lib.sim import function_controller       # imported (and its call-back kernel loaded) when first needed
    is_function = function_controller is not None
    if is_function:
        controller = function_controller.as_controller(controller, params=params, memory=memory, compile=compile)
        is_function = isinstance(controller, function_controller.FunctionController)
    interpreted = is_function and not controller.compiled
    checked = controller.checked() if interpreted else check_controller(controller, jit=jit)
    params, memory, layout, log_width = checked.params, checked.memory, checked.log_layout, checked.log_width
    samples = t_final / Ts + 1.0
    needed = flight_bytes(samples, log_width)
    if not needed <= budget:
        raise ValueError(f"the flight is too long for memory_budget = {_format_bytes(budget)}: t_final = {t_final:g} s "
                         f"at Ts = {Ts:g} s is {samples:.4g} samples, whose arrays would take about "
                         f"{_format_bytes(needed)} ({flight_bytes(1, log_width):.0f} B per sample); shorten "
                         f"t_final, raise Ts, or pass a larger memory_budget [bytes]")
    n_samples = int(round(t_final / Ts)) + 1
    if abs((n_samples - 1) * Ts - t_final) > 1e-9 * max(1.0, t_final):
        raise ValueError(f"t_final ({t_final}) must be a whole number of samples Ts ({Ts})")
    check_sample_time = getattr(controller, "check_sample_time", None)
    if check_sample_time is not None:
        check_sample_time(Ts)
    mass = positive_number(getattr(controller, "mass", None) if mass is None else mass, "mass", "kg")
    inertia = getattr(controller, "inertia", None) if inertia is None else inertia
    if inertia is None:
        raise ValueError("inertia must be given (the controller does not define one) [kg m^2]")
    inertia = _loop_array(inertia_matrix(inertia))
    gravity = finite_number(gravity, "gravity", "m/s^2")
    limits = np.array([positive_number(max_position, "max_position", "m"), positive_number(max_speed, "max_speed", "m/s"),
                       positive_number(max_rate, "max_rate", "rad/s")])

    t = np.arange(n_samples) * Ts
    ref = reference.sample(t)
    if not callable(getattr(ref, "table", None)):
        raise TypeError(f"reference.sample(t) must return a sampled reference with a table() method (one row "
                        f"per sample, e.g. planning.course_trajectory().sample(t)), got {type(ref).__name__} "
                        f"{ref!r:.60}")
    ref_table = _read_only(np.ascontiguousarray(real_array(ref.table(), "reference.sample(t).table()")))  # the loop copies each row for the kernel
    if ref_table.shape != (n_samples, checked.reference_width):
        raise ValueError(f"reference.sample(t).table() must have one row of {checked.reference_width} values per "
                         f"sample (the reference row the controller reads), got shape {ref_table.shape}")
    if not np.all(np.isfinite(ref_table)):
        raise ValueError("reference.sample(t) must give finite values at every sample")
    wrench_table = _wrench_table(wrench, t)
    x = _initial_state(ref, p0, v0, R0, w0)
    hook = _rotor_hook(rotor_positions, allocation, rotor_gain, rotor_gain_params, x, jit)
    if hook.on and checked.output_kind != OUTPUT_THRUST_TORQUE:
        raise ValueError("the rotor hook (rotor_positions, allocation, rotor_gain) allocates [u_T, tau] commands; "
                         f"this controller commands {', '.join(checked.output_layout.names)}")
    actuator = checked.actuator
    actuator_function = _no_actuator if actuator is None else actuator.function
    actuator_params = np.zeros(1) if actuator is None else _loop_array(actuator.params)

    # rows are written by the loop; only the rows it completed are kept
    n_cmd = checked.output_layout.size
    out_state = np.empty((n_samples, STATE_SIZE))
    out_cmd = np.empty((n_samples, n_cmd))
    out_wrench = np.empty((n_samples, 6))
    out_log = np.zeros((n_samples, log_width))
    u_prev, progress = np.zeros(n_cmd), np.zeros(1, dtype=np.int64)

    kernel = checked.kernel
    loop, gain = _closed_loop, hook.gain
    if not jit:
        loop, kernel, gain = pure_python(_closed_loop), pure_python(kernel), pure_python(gain)
        actuator_function = pure_python(actuator_function)

    def fly(k_begin, k_end):
        return loop(kernel, params, memory, ref_table, wrench_table, x, u_prev, progress, k_begin, k_end, Ts,
                    int(substeps), mass, inertia, gravity, limits, checked.output_kind, actuator_function,
                    actuator_params, hook.on, hook.positions, hook.allocation, hook.allocation_pinv, gain,
                    hook.gain_params, out_state, out_cmd, out_wrench, out_log)

    def flight(n_keep, status, reason):
        kept = slice(0, n_keep)
        log = {}
        column = 0
        for name, shape in layout:
            width = int(np.prod(shape))
            log[name] = out_log[:n_keep, column:column + width].reshape((n_keep,) + tuple(shape))
            column += width
        return SimulationResult(
            t=t[kept], p=out_state[kept, 0:3], v=out_state[kept, 3:6],
            R=out_state[kept, 6:15].reshape(-1, 3, 3), w=out_state[kept, 15:18],
            u_cmd=out_cmd[kept], body_wrench=out_wrench[kept], wrench=wrench_table[kept],
            reference=_first_samples(ref, n_samples, n_keep), log=log, mass=mass, inertia=inertia,
            gravity=gravity, Ts=Ts, status=status, reason=reason,
            controller_name=str(getattr(controller, "name", type(controller).__name__)),
            output_layout=checked.output_layout)

    context = controller.flight(ref_table, params) if interpreted else contextlib.nullcontext()
    try:
        with context as interpreted_flight:
            status, n_valid = fly(0, n_samples)
    except NumbaError as error:
        raise TypeError(f"the compiled loop cannot call controller.kernel ({_function_name(kernel)}) with "
                        f"{KERNEL_SIGNATURE}: decorate it with @simulation.controller_kernel; numba says: "
                        f"{str(error).strip().splitlines()[0]}") from error
    except Exception as error:      # raised inside the controller (compiled or not): name it, when and where
        k = int(progress[0])
        what = getattr(controller, "label", None) or f"controller kernel {_function_name(kernel)}"
        raise ControllerError(f"{what} raised {type(error).__name__} at sample k = {k} (t = {k * Ts:.4f} s): "
                              f"{error}", k=k, t=k * Ts,
                              result=flight(k, 0, f"{type(error).__name__} at t = {k * Ts:.4f} s")) from error
    status, n_valid = int(status), int(n_valid)

    if status != 0 and is_function:
        failure = controller.failure(status, out_cmd[n_valid], n_valid, Ts, interpreted_flight)
        if failure is not None:
            message, cause = failure
            raise ControllerError(f"{controller.label} {message}", k=n_valid, t=n_valid * Ts,
                                  result=flight(n_valid, status, f"the controller function {message}")) from cause
    if status < 0:   # keep the complete samples before the blow-up
        n_keep = n_valid
        reason = f"diverged at t = {n_valid * Ts:.4f} s: {_DIVERGENCE[status]}"
    elif status > 0:
        n_keep = n_valid
        messages = getattr(controller, "status_messages", {}) or {}
        reason = (f"stopped by the controller at t = {n_valid * Ts:.4f} s: "
                  f"{messages.get(status, f'status {status}')}")
    else:
        n_keep, reason = n_samples, "completed"
    result = flight(n_keep, status, reason)
    if status < 0:
        hint = ""
        if status in (-1, -5) and jit and not is_function:
            hint = ("; if the kernel computes array indices at run time, an index out of bounds gives this too "
                    "(the compiled loop checks no bounds): fly it with simulate(..., jit=False) to have numpy "
                    "check them")
        raise SimulationDiverged(f"simulation {reason} (bounds |p| < {limits[0]:g} m, |v| < {limits[1]:g} "
                                 f"m/s, |w| < {limits[2]:g} rad/s){hint}", t=n_valid * Ts,
                                 quantity=_DIVERGENCE[status], result=result)
    return result


# --------------------------------------------------------------------------- open-loop replay

def _replay_params_size(params):
    """The replay's table is whole rows of 4 (at least one)."""
    return max(4, -(-params.size // 4) * 4)


@controller_kernel(params=_replay_params_size, memory=0, log=())
def _replay_kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log):
    n_rows = params.shape[0] // 4
    row = min(k, n_rows - 1)
    out_cmd[:] = params[4 * row:4 * row + 4]
    return 0


class CommandReplay:
    """Open-loop "controller" that plays a table of commands ``[u_T, tau]`` (N, 4), one row per sample.

    After the last row it holds the last command.  Useful to excite the plant with
    known inputs (model comparisons) and as the smallest example of the calling convention.
    """
    kernel = _replay_kernel
    log_layout = ()
    name = "command replay"

    def __init__(self, commands, *, mass=None, inertia=None):
        commands = real_array(commands, "commands", unit="N, N m")
        if commands.ndim != 2 or commands.shape[1] != 4 or commands.shape[0] == 0:
            raise ValueError(f"commands must have shape (N, 4) [u_T N, tau N m], got {commands.shape}")
        if not np.all(np.isfinite(commands)):
            raise ValueError("commands must be finite")
        self.params = _loop_array(commands.ravel())
        self.mass, self.inertia = mass, inertia

    def initial_memory(self):
        return np.zeros(0)

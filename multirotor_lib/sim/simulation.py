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
``plant_step_numpy``; tests/controllers/test_twins.py checks them against this compiled step).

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

The flown plant: ``simulate(..., plant=Plant(mass=1.25))`` (:class:`Plant`: mass [kg], inertia
[kg m^2], gravity [m/s^2]; what it leaves None is the controller's).  Rotor hook (optional, for
``[u_T, tau]`` commands): ``simulate(..., rotor_hook=protocol.RotorHook(rotor_positions, allocation,
rotor_gain, rotor_gain_params))`` allocates the command to rotor thrusts by pseudo-inverse,
multiplies each by its gain at the rotor's world position (evaluated at the sample) and applies
the resulting ``[u_T, tau]`` (:class:`multirotor_lib.protocol.RotorHook`;
:func:`multirotor_lib.physics.aero.rotor_hook` makes one near a surface).

>>> from multirotor_lib.physics import planning
>>> from multirotor_lib.controllers.geometric import GeometricController
>>> ctrl = GeometricController.course_template()
>>> result = simulate(ctrl, planning.course_trajectory(), t_final=30.0)
>>> bool(np.abs(result.e_p[-1]).max() < 1e-6)
True
"""
import contextlib
import sys
from dataclasses import dataclass
from types import FunctionType as _PyFunction
from typing import Any, NamedTuple

import numpy as np
from numba import njit, types
from numba.core.errors import NumbaError
from numba.core.registry import CPUDispatcher

from multirotor_lib.checks import check_flag, finite_number, finite_vector, positive_number, real_array
from multirotor_lib.physics.dynamics import GRAVITY, inertia_matrix
from multirotor_lib.protocol import (ACTUATOR_SIGNATURE, KERNEL_SIGNATURE, OUTPUT_BODY_WRENCH, OUTPUT_THRUST_TORQUE,
                                     ROTOR_GAIN_SIGNATURE, RotorHook, _f8_1d, _f8_2d, _f8_2d_readonly,
                                     _frozen_array, controller_kernel)
from multirotor_lib.sim.kernel_checks import (_check_compiled, _function_name, _loop_array, check_controller,
                                             source_index_needs)
from multirotor_lib.sim.plant import (STATE_SIZE, _projected_state, load_state, orthonormalise, rk4_state, rows_of,
                                     store_state)
from multirotor_lib.sim.result import ControllerError, SimulationDiverged, SimulationResult, _first_samples
from multirotor_lib.compile_notice import announce

announce(__file__)   # numba compiles this module's functions now, or loads them from its cache

#: Loop status codes below zero: divergence of the named quantity.
_DIVERGENCE = {-1: "state (non-finite)", -2: "position |p|", -3: "velocity |v|",
               -4: "angular velocity |w|", -5: "command (non-finite)",
               -6: "rotor thrust gain (non-finite: a rotor left the rotor-gain model's domain, "
                   "e.g. it reached the ground or was drawn into the ceiling)",
               -7: "actuator map (it refused the command or gave a non-finite wrench)"}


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


class _LoopRotors(NamedTuple):
    """The rotor hook as the loop takes it: ``on``, ``positions`` (n, 3) [m, body], ``allocation`` (4, n),
    its pseudo-inverse ``allocation_pinv`` (n, 4), the compiled ``gain`` and its ``gain_params``."""
    on: bool
    positions: np.ndarray
    allocation: np.ndarray
    allocation_pinv: np.ndarray
    gain: Any
    gain_params: np.ndarray


def _loop_rotors(hook, x0, jit=True):
    """The loop's copy of ``hook`` (a :class:`RotorHook` or None), checked against the flight: the gain
    callable by the loop, given the parameters it reads, one gain per rotor at the start ``x0``."""
    if hook is None:
        return _LoopRotors(False, np.zeros((1, 3)), np.zeros((4, 1)), np.zeros((1, 4)), unit_rotor_gain, np.zeros(1))
    if not isinstance(hook, RotorHook):
        raise TypeError(f"rotor_hook must be a protocol.RotorHook (or aero.rotor_hook(airframe, gain, kappa=...)), "
                        f"got {type(hook).__name__}")
    rotor_gain, positions = hook.rotor_gain, _loop_array(hook.rotor_positions)
    _check_compiled(rotor_gain, ROTOR_GAIN_SIGNATURE, "rotor_gain", "@protocol.rotor_gain_function", jit)
    name = _function_name(rotor_gain)
    code = getattr(getattr(rotor_gain, "py_func", rotor_gain), "__code__", None)
    argument = code.co_varnames[1] if code is not None and code.co_argcount == 2 else "params"
    need = source_index_needs(rotor_gain).get(argument, 0)
    given_size = 0 if hook.rotor_gain_params is None else hook.rotor_gain_params.size
    if given_size < need:
        raise ValueError(f"rotor_gain_params has {given_size} values, but rotor_gain {name} reads "
                         f"{argument}[{need - 1}] (at least {need} needed; the compiled loop checks no bounds); "
                         "pass the gain's own parameters, e.g. RotorHook(positions, allocation, "
                         "**aero.ground_plane(rho).as_kwargs())")
    gain_params = _loop_array(hook.rotor_gain_params) if given_size else np.zeros(1)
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
    A = _loop_array(hook.allocation)
    return _LoopRotors(True, positions, A, _loop_array(np.linalg.pinv(A)), rotor_gain, gain_params)


#: Float64 values held per sample at the peak of a flight, besides one log row: the time grid, the
#: planner's sampling (19) and its reference table (18, read by the loop in place), the wrench
#: table (6), state (18), command (4 for [u_T, tau]) and body wrench (6), and the planner's
#: temporaries.  Measured with tracemalloc on exercise 5's flight: 73 (tests/sim/test_simulate_arguments.py).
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


@dataclass(frozen=True, eq=False)
class Plant:
    """The flown rigid body: ``mass`` [kg], ``inertia`` [kg m^2] (3x3 or the 3 principal moments) and
    ``gravity`` [m/s^2]; a mass or inertia left None is the controller's.  Set them to fly a plant the
    controller does not know: ``simulate(controller, plan, plant=Plant(mass=1.25))``.

    >>> Plant(mass=1.25).mass, Plant().gravity
    (1.25, 9.81)
    """
    mass: Any = None
    inertia: Any = None
    gravity: Any = GRAVITY

    def __post_init__(self):
        if self.mass is not None:
            object.__setattr__(self, "mass", positive_number(self.mass, "mass", "kg"))
        if self.inertia is not None:
            object.__setattr__(self, "inertia", _frozen_array(inertia_matrix(self.inertia)))
        object.__setattr__(self, "gravity", finite_number(self.gravity, "gravity", "m/s^2"))

    def flown_with(self, controller):
        """This plant with ``controller``'s ``mass`` and ``inertia`` where it has None."""
        mass = positive_number(getattr(controller, "mass", None) if self.mass is None else self.mass, "mass", "kg")
        inertia = getattr(controller, "inertia", None) if self.inertia is None else self.inertia
        if inertia is None:
            raise ValueError("inertia must be given (the controller does not define one) [kg m^2]")
        return Plant(mass, inertia, self.gravity)


#: simulate's keywords of earlier versions, and what replaced each.
_REPLACED_KEYWORDS = {
    **{name: f"plant=simulation.Plant({name}=...) (mass [kg], inertia [kg m^2], gravity [m/s^2])"
       for name in ("mass", "inertia", "gravity")},
    **{name: "rotor_hook=protocol.RotorHook(rotor_positions, allocation, rotor_gain, rotor_gain_params), or "
             "rotor_hook=aero.rotor_hook(airframe, gain, kappa=...) near a surface"
       for name in ("rotor_positions", "allocation", "rotor_gain", "rotor_gain_params")}}


def _refuse_keywords(keywords):
    """The TypeError of a keyword simulate does not take, saying what replaced it if it was one of its own."""
    name = next(iter(keywords))
    if name in _REPLACED_KEYWORDS:
        raise TypeError(f"simulate() no longer takes {name}=: pass {_REPLACED_KEYWORDS[name]}")
    raise TypeError(f"simulate() got an unexpected keyword argument {name!r}")


def simulate(controller, reference, *, t_final=30.0, Ts=1e-3, substeps=1,
             p0=None, v0=(0.0, 0.0, 0.0), R0=None, w0=(0.0, 0.0, 0.0), plant=None, wrench=None, rotor_hook=None,
             max_position=1e3, max_speed=1e2, max_rate=1e2, memory_budget=MEMORY_BUDGET, jit=True,
             params=None, memory=None, compile=None, **removed):
    """Fly ``controller`` along ``reference`` from 0 to ``t_final`` with a fixed step.

    Four steps, each its own function: the arguments are checked (:func:`_checked_controller`,
    :func:`_checked_settings`), the flight's arrays prepared (:class:`_Flight`), the compiled loop
    run (:meth:`_Flight.run`), and its status turned into the result or an error (:meth:`_Flight.end`).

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
    plant : :class:`Plant` (mass [kg], inertia [kg m^2], gravity [m/s^2]); default None, the
        controller's ``mass``/``inertia`` and standard gravity -- set them to fly a mismatched plant.
    wrench : None, (6,) constant or callable ``t (N,) -> (N, 6)``: ``[f_e (world) N, tau_e (body) N m]``.
    rotor_hook : None, or a :class:`~multirotor_lib.protocol.RotorHook` (rotor-level actuation of
        ``[u_T, tau]`` commands; :func:`multirotor_lib.physics.aero.rotor_hook` near a surface).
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
        past, a flight above ``memory_budget``, ``t_final < Ts``; a keyword of earlier versions
        (``mass=``, ``rotor_gain=``, ...) is a TypeError saying what replaced it.
    """
    if removed:
        _refuse_keywords(removed)
    settings = _checked_settings(t_final, Ts, substeps, memory_budget, jit, compile, reference)
    controller, checked, interpreted, is_function = _checked_controller(controller, params, memory, settings)
    flight = _Flight(controller, checked, interpreted, is_function, reference, settings,
                     _checked_plant(controller, plant, max_position, max_speed, max_rate),
                     wrench=wrench, initial=(p0, v0, R0, w0), rotor_hook=rotor_hook)
    return flight.end(*flight.run())


class _Settings(NamedTuple):
    """The checked time grid and switches of one flight."""
    t_final: float
    Ts: float
    substeps: int
    budget: float
    jit: bool
    compile: Any

    @property
    def n_samples(self):
        """Samples ``k = 0..round(t_final / Ts)`` (read after the memory budget allowed the flight)."""
        return int(round(self.t_final / self.Ts)) + 1


def _checked_settings(t_final, Ts, substeps, memory_budget, jit, compile, reference):
    """Step 1a: the time grid, the flags and the plan's kind, checked (a clear error each)."""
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
    return _Settings(t_final, Ts, int(substeps), budget, jit, compile)


def _checked_controller(controller, params, memory, settings):
    """Step 1b: the controller as the loop flies it (a function wrapped, a kernel checked), and its
    flight's size against the memory budget; ``(controller, checked, interpreted, is_function)``."""
    function_controller = sys.modules.get(f"{__package__}.function_controller")
    if function_controller is None and (any(option is not None for option in (params, memory, settings.compile))
                                        or (callable(controller) and not hasattr(controller, "kernel"))):
        from multirotor_lib.sim import function_controller       # imported (and its call-back kernel loaded) when first needed
    is_function = function_controller is not None
    if is_function:
        controller = function_controller.as_controller(controller, params=params, memory=memory,
                                                       compile=settings.compile)
        is_function = isinstance(controller, function_controller.FunctionController)
    interpreted = is_function and not controller.compiled
    checked = controller.checked() if interpreted else check_controller(controller, jit=settings.jit)
    t_final, Ts = settings.t_final, settings.Ts
    samples = t_final / Ts + 1.0
    needed = flight_bytes(samples, checked.log_width)
    if not needed <= settings.budget:
        raise ValueError(f"the flight is too long for memory_budget = {_format_bytes(settings.budget)}: t_final = "
                         f"{t_final:g} s at Ts = {Ts:g} s is {samples:.4g} samples, whose arrays would take about "
                         f"{_format_bytes(needed)} ({flight_bytes(1, checked.log_width):.0f} B per sample); shorten "
                         f"t_final, raise Ts, or pass a larger memory_budget [bytes]")
    if abs((settings.n_samples - 1) * Ts - t_final) > 1e-9 * max(1.0, t_final):
        raise ValueError(f"t_final ({t_final}) must be a whole number of samples Ts ({Ts})")
    check_sample_time = getattr(controller, "check_sample_time", None)
    if check_sample_time is not None:
        check_sample_time(Ts)
    return controller, checked, interpreted, is_function


class _LoopPlant(NamedTuple):
    """The flown rigid body as the loop takes it and the divergence bounds ``[|p|, |v|, |w|]`` [m, m/s, rad/s]."""
    mass: float
    inertia: np.ndarray
    gravity: float
    limits: np.ndarray


def _checked_plant(controller, plant, max_position, max_speed, max_rate):
    """Step 1c: the plant (:class:`Plant`, its None the controller's) and the divergence bounds."""
    if plant is None:
        plant = Plant()
    elif not isinstance(plant, Plant):
        raise TypeError(f"plant must be a simulation.Plant(mass=..., inertia=..., gravity=...), "
                        f"got {type(plant).__name__}")
    plant = plant.flown_with(controller)
    limits = np.array([positive_number(max_position, "max_position", "m"), positive_number(max_speed, "max_speed", "m/s"),
                       positive_number(max_rate, "max_rate", "rad/s")])
    return _LoopPlant(plant.mass, _loop_array(plant.inertia), plant.gravity, limits)


class _Flight:
    """Step 2: one flight's arrays, prepared for the compiled loop: the reference table, the external
    wrench, the initial state, the rotor hook or actuator map, and the output rows the loop fills."""

    def __init__(self, controller, checked, interpreted, is_function, reference, settings, plant, *,
                 wrench, initial, rotor_hook):
        self.controller, self.checked, self.settings, self.plant = controller, checked, settings, plant
        self.interpreted, self.is_function = interpreted, is_function
        n_samples, Ts = settings.n_samples, settings.Ts
        self.t = np.arange(n_samples) * Ts
        self.ref = reference.sample(self.t)
        if not callable(getattr(self.ref, "table", None)):
            raise TypeError(f"reference.sample(t) must return a sampled reference with a table() method (one row "
                            f"per sample, e.g. planning.course_trajectory().sample(t)), got {type(self.ref).__name__} "
                            f"{self.ref!r:.60}")
        # the loop copies each row for the kernel
        self.ref_table = _read_only(np.ascontiguousarray(real_array(self.ref.table(), "reference.sample(t).table()")))
        if self.ref_table.shape != (n_samples, checked.reference_width):
            raise ValueError(f"reference.sample(t).table() must have one row of {checked.reference_width} values per "
                             f"sample (the reference row the controller reads), got shape {self.ref_table.shape}")
        if not np.all(np.isfinite(self.ref_table)):
            raise ValueError("reference.sample(t) must give finite values at every sample")
        self.wrench_table = _wrench_table(wrench, self.t)
        self.x = _initial_state(self.ref, *initial)
        self.hook = _loop_rotors(rotor_hook, self.x, settings.jit)
        if self.hook.on and checked.output_kind != OUTPUT_THRUST_TORQUE:
            raise ValueError("the rotor hook (rotor_positions, allocation, rotor_gain) allocates [u_T, tau] commands; "
                             f"this controller commands {', '.join(checked.output_layout.names)}")
        actuator = checked.actuator
        self.actuator_function = _no_actuator if actuator is None else actuator.function
        self.actuator_params = np.zeros(1) if actuator is None else _loop_array(actuator.params)

        # rows are written by the loop; only the rows it completed are kept
        n_cmd = checked.output_layout.size
        self.out_state = np.empty((n_samples, STATE_SIZE))
        self.out_cmd = np.empty((n_samples, n_cmd))
        self.out_wrench = np.empty((n_samples, 6))
        self.out_log = np.zeros((n_samples, checked.log_width))
        self.u_prev, self.progress = np.zeros(n_cmd), np.zeros(1, dtype=np.int64)
        self.kernel, self.loop, self.gain = checked.kernel, _closed_loop, self.hook.gain
        if not settings.jit:
            self.loop, self.kernel, self.gain = pure_python(_closed_loop), pure_python(self.kernel), pure_python(self.gain)
            self.actuator_function = pure_python(self.actuator_function)

    def fly(self, k_begin, k_end):
        """The compiled loop over samples ``[k_begin, k_end)``: ``(status, samples done)``."""
        c, h, plant = self.checked, self.hook, self.plant
        return self.loop(self.kernel, c.params, c.memory, self.ref_table, self.wrench_table, self.x, self.u_prev,
                         self.progress, k_begin, k_end, self.settings.Ts, self.settings.substeps, plant.mass,
                         plant.inertia, plant.gravity, plant.limits, c.output_kind, self.actuator_function,
                         self.actuator_params, h.on, h.positions, h.allocation, h.allocation_pinv, self.gain,
                         h.gain_params, self.out_state, self.out_cmd, self.out_wrench, self.out_log)

    def result(self, n_keep, status, reason):
        """Step 4: the first ``n_keep`` samples as a :class:`SimulationResult` (views, no copies)."""
        kept = slice(0, n_keep)
        log = {}
        column = 0
        for name, shape in self.checked.log_layout:
            width = int(np.prod(shape))
            log[name] = self.out_log[:n_keep, column:column + width].reshape((n_keep,) + tuple(shape))
            column += width
        out_state, plant = self.out_state, self.plant
        return SimulationResult(
            t=self.t[kept], p=out_state[kept, 0:3], v=out_state[kept, 3:6],
            R=out_state[kept, 6:15].reshape(-1, 3, 3), w=out_state[kept, 15:18],
            u_cmd=self.out_cmd[kept], body_wrench=self.out_wrench[kept], wrench=self.wrench_table[kept],
            reference=_first_samples(self.ref, self.settings.n_samples, n_keep), log=log, mass=plant.mass,
            inertia=plant.inertia, gravity=plant.gravity, Ts=self.settings.Ts, status=status, reason=reason,
            controller_name=str(getattr(self.controller, "name", type(self.controller).__name__)),
            output_layout=self.checked.output_layout)

    def run(self):
        """Step 3: fly every sample; ``(status, samples done, the interpreted flight's record)``. A
        kernel numba cannot call is a TypeError; an exception inside the controller a ControllerError."""
        controller, Ts = self.controller, self.settings.Ts
        context = controller.flight(self.ref_table, self.checked.params) if self.interpreted else contextlib.nullcontext()
        try:
            with context as interpreted_flight:
                status, n_valid = self.fly(0, self.settings.n_samples)
        except NumbaError as error:
            raise TypeError(f"the compiled loop cannot call controller.kernel ({_function_name(self.kernel)}) with "
                            f"{KERNEL_SIGNATURE}: decorate it with @protocol.controller_kernel; numba says: "
                            f"{str(error).strip().splitlines()[0]}") from error
        except Exception as error:      # raised inside the controller (compiled or not): name it, when and where
            k = int(self.progress[0])
            what = getattr(controller, "label", None) or f"controller kernel {_function_name(self.kernel)}"
            raise ControllerError(f"{what} raised {type(error).__name__} at sample k = {k} (t = {k * Ts:.4f} s): "
                                  f"{error}", k=k, t=k * Ts,
                                  result=self.result(k, 0, f"{type(error).__name__} at t = {k * Ts:.4f} s")) from error
        return int(status), int(n_valid), interpreted_flight

    def end(self, status, n_valid, interpreted_flight):
        """Step 4: the flight's status as its result, or the error that names when and why it stopped."""
        controller, Ts = self.controller, self.settings.Ts
        if status != 0 and self.is_function:
            failure = controller.failure(status, self.out_cmd[n_valid], n_valid, Ts, interpreted_flight)
            if failure is not None:
                message, cause = failure
                raise ControllerError(f"{controller.label} {message}", k=n_valid, t=n_valid * Ts,
                                      result=self.result(n_valid, status, f"the controller function {message}")) from cause
        if status < 0:   # keep the complete samples before the blow-up
            n_keep = n_valid
            reason = f"diverged at t = {n_valid * Ts:.4f} s: {_DIVERGENCE[status]}"
        elif status > 0:
            n_keep = n_valid
            messages = getattr(controller, "status_messages", {}) or {}
            reason = (f"stopped by the controller at t = {n_valid * Ts:.4f} s: "
                      f"{messages.get(status, f'status {status}')}")
        else:
            n_keep, reason = self.settings.n_samples, "completed"
        result = self.result(n_keep, status, reason)
        if status < 0:
            hint = ""
            if status in (-1, -5) and self.settings.jit and not self.is_function:
                hint = ("; if the kernel computes array indices at run time, an index out of bounds gives this too "
                        "(the compiled loop checks no bounds): fly it with simulate(..., jit=False) to have numpy "
                        "check them")
            limits = self.plant.limits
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

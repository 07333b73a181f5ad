"""The calling conventions of the compiled code the simulator flies: a controller kernel, a rotor
gain and an actuator map, their numba signatures, and the decorators that compile a function with
them and record the sizes it reads and writes.

The conventions themselves (what each argument means) are written in
:mod:`multirotor_lib.sim.simulation`'s docstring; this module only holds what a controller or a
surface model needs to be compiled, and the rotor hook it is flown with (:class:`RotorHook`), so
that the physics (a rotor gain of :mod:`multirotor_lib.physics.aero`) and the controllers do not
import the simulator.

>>> layout_size((("mass", ()), ("I_b", (3, 3))))
10
"""
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numba import njit, types

from multirotor_lib.checks import real_array
from multirotor_lib.layout import Layout, as_layout

_f8_1d = types.float64[::1]
_f8_2d = types.float64[:, ::1]
_f8_2d_readonly = types.Array(types.float64, 2, "C", readonly=True)

#: Type of a controller kernel (see the module docstring).
KERNEL_SIGNATURE = types.int64(
    types.int64, types.float64, types.float64,   # k, t, Ts
    _f8_1d, _f8_1d, _f8_2d, _f8_1d,              # p, v, R, w
    _f8_1d, _f8_1d,                              # ref_row, u_prev
    _f8_1d, _f8_1d,                              # params, memory
    _f8_1d, _f8_1d)                              # out_cmd, out_log
#: Type of a rotor gain function ``(rotor_world_positions (n, 3), params) -> (n,)``.
ROTOR_GAIN_SIGNATURE = _f8_1d(_f8_2d, _f8_1d)
#: Type of an actuator map ``(command (n_u,), params, out_wrench (6,)) -> status`` (0: done).
ACTUATOR_SIGNATURE = types.int64(_f8_1d, _f8_1d, _f8_1d)

#: A command ``[u_T, tau]`` [N, N m]: thrust along ``-z_b`` and body torque (the default output).
THRUST_TORQUE = Layout(("u_T", ()), ("tau", (3,)))
#: A command ``[f_b; tau_b]`` [N, N m]: the full body wrench, body frame.
BODY_WRENCH = Layout(("f_b", (3,)), ("tau_b", (3,)))


class KernelLayouts(NamedTuple):
    """The sizes a controller kernel reads and writes: ``params``, ``memory`` and one ``log`` row
    (each None if undeclared, an int, a layout -- a tuple of ``(name, shape)`` pairs -- or, for a
    size that depends on the parameters, a function ``params (1-D array) -> int``); ``output``, the
    layout of its command (None: :data:`THRUST_TORQUE`), and ``reference``, the layout of the
    reference row it reads (None: :data:`multirotor_lib.physics.planning.REFERENCE_LAYOUT`).
    """
    params: Any = None
    memory: Any = None
    log: Any = None
    output: Any = None
    reference: Any = None


def layout_size(declaration, params=None):
    """Number of float64 slots of a size declaration (see :class:`KernelLayouts`); None if undeclared.

    >>> layout_size((("mass", ()), ("I_b", (3, 3)))), layout_size(7), layout_size(lambda p: 2 * p.size, np.ones(3))
    (10, 7, 6)
    """
    if declaration is None:
        return None
    if callable(declaration):
        return int(declaration(params))
    if isinstance(declaration, (int, np.integer)) and not isinstance(declaration, bool):
        return int(declaration)
    return _layout_width(declaration, "layout")


def _layout_width(layout, name):
    """Total width of a tuple of ``(name, shape)`` pairs, checking each pair."""
    width = 0
    try:
        entries = tuple(layout)
    except TypeError:
        raise TypeError(f"{name} must be a tuple of (name, shape) pairs, got {layout!r}") from None
    for entry in entries:
        if (not isinstance(entry, tuple) or len(entry) != 2 or not isinstance(entry[0], str)
                or not isinstance(entry[1], tuple)
                or not all(isinstance(n, (int, np.integer)) and not isinstance(n, bool) and n >= 0
                           for n in entry[1])):
            raise TypeError(f"{name} must be a tuple of (name, shape) pairs with shape a tuple of "
                            f"non-negative ints, e.g. ((\"e_R\", (3,)), (\"Psi\", ())); got the entry {entry!r}")
        width += math.prod(int(n) for n in entry[1])
    return width


def controller_kernel(function=None, *, params=None, memory=None, log=None, output=None, reference=None):
    """Compile ``function`` as a controller kernel (numba, :data:`KERNEL_SIGNATURE`, cached).

    Used bare (``@controller_kernel``) or with the sizes the kernel reads and writes,
    ``@controller_kernel(params=PARAMS_LAYOUT, memory=MEMORY_LAYOUT, log=LOG_LAYOUT)``
    (:class:`KernelLayouts`), its command's layout ``output`` (:data:`THRUST_TORQUE`,
    :data:`BODY_WRENCH` or a rotor-level layout) and the ``reference`` row it reads;
    :func:`simulate` checks a controller's arrays against them.
    """
    layouts = KernelLayouts(params, memory, log, output, reference)

    def compile_kernel(f):
        kernel = njit(KERNEL_SIGNATURE, cache=True)(f)
        kernel.layouts = layouts
        return kernel
    return compile_kernel if function is None else compile_kernel(function)


def rotor_gain_function(function=None, *, params=None):
    """Compile ``function`` as a rotor gain (numba, :data:`ROTOR_GAIN_SIGNATURE`, cached).

    ``params``: the number of parameters it reads (``@rotor_gain_function(params=4)``), checked
    by :func:`simulate` against ``rotor_gain_params``; undeclared, it is read from the source.
    """
    def compile_gain(f):
        gain = njit(ROTOR_GAIN_SIGNATURE, cache=True)(f)
        gain.params_size = None if params is None else layout_size(params)
        return gain
    return compile_gain if function is None else compile_gain(function)


def actuator_map(function=None, *, params=None):
    """Compile ``function`` as an actuator map (numba, :data:`ACTUATOR_SIGNATURE`, cached).

    ``function(command (n_u,), params (1-D), out_wrench (6,)) -> status`` writes the body wrench
    ``[f_b; tau_b]`` the rotor-level ``command`` produces (e.g. ``G(alpha) u_w`` of a tilting
    quadrotor) and returns 0, or a non-zero status to stop the flight (a command outside the map's
    domain).  ``params``: the number of parameters it reads, checked against :class:`ActuatorMap`'s.
    """
    def compile_map(f):
        compiled = njit(ACTUATOR_SIGNATURE, cache=True)(f)
        compiled.params_size = None if params is None else layout_size(params)
        return compiled
    return compile_map if function is None else compile_map(function)


#: How a command becomes the body wrench (the loop's ``output_kind``).
OUTPUT_THRUST_TORQUE, OUTPUT_BODY_WRENCH, OUTPUT_ACTUATOR = 0, 1, 2


def _function_name(function):
    return getattr(getattr(function, "py_func", function), "__name__", repr(function))


def _float_vector(value, what):
    try:
        array = np.array(real_array(value, what), dtype=float, order="C")
    except (TypeError, ValueError) as error:
        raise TypeError(f"{what} must be a 1-D float array, got {type(value).__name__} ({error})") from None
    if array.ndim != 1:
        raise ValueError(f"{what} must be a 1-D float array, got shape {array.shape}")
    return array


class ActuatorMap:
    """Rotor-level actuation: a compiled ``function`` (:func:`actuator_map`) with its ``params``, mapping a
    command of layout ``command`` (e.g. ``Layout(("u_w", (4,)), ("alpha", (4,)))``) to ``[f_b; tau_b]``.

    A controller whose ``output_layout`` is a rotor-level layout carries one as ``controller.actuator``.
    """

    def __init__(self, function, params, command, *, name=None):
        self.function = function
        self.params = _float_vector(np.atleast_1d(params), "ActuatorMap params") if np.size(params) else np.zeros(1)
        self.command = as_layout(command, "ActuatorMap command")
        self.name = name or _function_name(function)
        declared = getattr(function, "params_size", None)
        if declared is not None and np.size(params) != declared:
            raise ValueError(f"ActuatorMap params has {np.size(params)} values, but {self.name} declares {declared}")


def _frozen_array(value):
    """A read-only C-contiguous float64 copy of an array already checked (what a frozen object holds)."""
    array = np.array(value, dtype=float, order="C")
    array.flags.writeable = False
    return array


@dataclass(frozen=True, eq=False)
class RotorHook:
    """Rotor-level actuation of ``[u_T, tau]`` commands: ``simulate(..., rotor_hook=RotorHook(...))``.

    Each sample the command is allocated to rotor thrusts by the pseudo-inverse of ``allocation``
    (4, n) [rotor thrusts -> ``[u_T, tau]``], each thrust multiplied by ``rotor_gain(rotor_world_positions
    (n, 3) [m], rotor_gain_params) -> (n,)`` at its rotor's world position, and the ``[u_T, tau]`` they
    make is applied.  ``rotor_positions`` (n, 3) [m, body frame]; ``rotor_gain`` compiled with
    :func:`rotor_gain_function`; ``rotor_gain_params`` its 1-D parameters (None: none).  Checked here;
    ``simulate`` checks the rest against the flight (the gain compiled, the parameters it reads, one
    gain per rotor at the start).  For an airframe near a surface:
    :func:`multirotor_lib.physics.aero.rotor_hook`.
    """
    rotor_positions: Any = None
    allocation: Any = None
    rotor_gain: Any = None
    rotor_gain_params: Any = None

    def __post_init__(self):
        if not all(part is not None for part in (self.rotor_positions, self.allocation, self.rotor_gain)):
            raise ValueError("the rotor hook needs rotor_positions, allocation and rotor_gain together")
        positions = real_array(self.rotor_positions, "rotor_positions", unit="m")
        if positions.ndim != 2 or positions.shape[1] != 3:
            raise ValueError(f"rotor_positions must have shape (n, 3) [m, body frame], got {positions.shape}")
        A = real_array(self.allocation, "allocation")
        if A.shape != (4, positions.shape[0]):
            raise ValueError(f"allocation must have shape (4, n) = (4, {positions.shape[0]}) mapping rotor "
                             f"thrusts to [u_T, tau], got {A.shape}")
        if np.linalg.matrix_rank(A) < 4:
            raise ValueError("allocation must have rank 4 to realise any [u_T, tau]")
        params = self.rotor_gain_params
        if params is not None:
            params = _frozen_array(_float_vector(np.atleast_1d(params), "rotor_gain_params"))
        declared = getattr(self.rotor_gain, "params_size", None)
        given = 0 if params is None else params.size
        if declared is not None and given != declared:
            raise ValueError(f"rotor_gain_params has {given} values, but rotor_gain "
                             f"{_function_name(self.rotor_gain)} declares {declared}")
        for name, value in (("rotor_positions", _frozen_array(positions)), ("allocation", _frozen_array(A)),
                            ("rotor_gain_params", params)):
            object.__setattr__(self, name, value)

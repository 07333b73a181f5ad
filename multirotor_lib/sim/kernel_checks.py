"""What the simulator checks of a controller before it flies: that its kernel is compiled with the
calling convention (:mod:`multirotor_lib.protocol`), that its arrays have the sizes the kernel
declares or visibly reads, and what its command is (``[u_T, tau]``, the body wrench, or rotor level
through an actuator map). :func:`check_controller` gives the arrays the loop takes.
"""
import ast
import inspect
import textwrap
from types import FunctionType as _PyFunction
from typing import Any, NamedTuple

import numpy as np
from numba.core.dispatcher import Dispatcher
from numba.core.errors import NumbaError

from multirotor_lib.layout import as_layout
from multirotor_lib.physics.planning import REFERENCE_LAYOUT
from multirotor_lib.protocol import (ACTUATOR_SIGNATURE, BODY_WRENCH, KERNEL_SIGNATURE, OUTPUT_ACTUATOR,
                                     OUTPUT_BODY_WRENCH, OUTPUT_THRUST_TORQUE, ROTOR_GAIN_SIGNATURE,
                                     THRUST_TORQUE, ActuatorMap, KernelLayouts, _float_vector, _function_name,
                                     _layout_width, layout_size)


def _loop_array(value, dtype=float):
    """A private, writable, C-contiguous copy for the compiled loop (numba refuses read-only arrays)."""
    return np.array(value, dtype=dtype, order="C")


_KERNEL_ARGUMENTS = {"params": 9, "memory": 10, "log": 12}
_SOURCE_NEEDS = {}


def _index_need(index):
    """Smallest 1-D size that a constant subscript (``a[3]``, ``a[4:13]``) needs, else 0."""
    def constant(node):
        if isinstance(node, ast.Constant) and isinstance(node.value, int) and not isinstance(node.value, bool):
            return node.value
        return None
    if isinstance(index, ast.Slice):
        upper, lower = constant(index.upper) if index.upper else None, constant(index.lower) if index.lower else 0
        if upper is not None and upper > 0 and (lower is None or 0 <= lower < upper):
            return upper
        return 0
    value = constant(index)
    return value + 1 if value is not None and value >= 0 else 0


def source_index_needs(function):
    """``{argument name: size}``: the smallest size each argument of ``function`` must have for the
    constant subscripts written in its source (``params[2]`` needs 3, ``out_log[0:5]`` needs 5).

    A lower bound (subscripts computed at run time, or made in called functions, are not seen);
    ``{}`` when the source is not available.  Arguments re-bound inside the function are skipped.

    >>> def gain(rotor_world_positions, params):
    ...     return params[0] + params[2:4].sum() + rotor_world_positions[:, 2]
    >>> source_index_needs(gain)
    {'params': 4}
    """
    py = getattr(function, "py_func", function)
    code = getattr(py, "__code__", None)
    if code is None:
        return {}
    if code not in _SOURCE_NEEDS:
        needs = {}
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(py)))
        except (OSError, TypeError, SyntaxError):
            tree = None
        if tree is not None:
            arguments = set(code.co_varnames[:code.co_argcount])
            rebound = {node.id for node in ast.walk(tree)
                       if isinstance(node, ast.Name) and not isinstance(node.ctx, ast.Load)}
            for node in ast.walk(tree):
                if (isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name)
                        and node.value.id in arguments and node.value.id not in rebound):
                    need = _index_need(node.slice)
                    if need:
                        needs[node.value.id] = max(needs.get(node.value.id, 0), need)
        _SOURCE_NEEDS[code] = needs
    return dict(_SOURCE_NEEDS[code])


_KERNEL_CALL = "kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log)"
_GAIN_CALL = "rotor_gain(rotor_world_positions, params)"
_ACTUATOR_CALL = "actuator(command, params, out_wrench)"


def _check_compiled(function, signature, what, decorator, jit):
    """A TypeError unless ``function`` can be called by the compiled loop (jit) or by Python (not jit)."""
    py = getattr(function, "py_func", function)
    label, call = next((f"protocol.{name}", call) for sig, name, call in (
        (KERNEL_SIGNATURE, "KERNEL_SIGNATURE", _KERNEL_CALL), (ROTOR_GAIN_SIGNATURE, "ROTOR_GAIN_SIGNATURE", _GAIN_CALL),
        (ACTUATOR_SIGNATURE, "ACTUATOR_SIGNATURE", _ACTUATOR_CALL)) if sig is signature)
    code, n = getattr(py, "__code__", None), len(signature.args)
    if code is not None:    # a Python function (or numba's): it must accept n positional arguments
        required = code.co_argcount - len(getattr(py, "__defaults__", None) or ())
        if not (required <= n and (code.co_argcount >= n or code.co_flags & inspect.CO_VARARGS)):
            raise TypeError(f"{what} ({_function_name(function)}) must take the {n} arguments of the "
                            f"calling convention, {call}")
    if isinstance(function, Dispatcher):
        if signature.args in function.signatures:
            return
        if not function._can_compile:
            raise TypeError(f"{what} ({_function_name(function)}) was compiled for other argument types "
                            f"{[tuple(str(a) for a in s) for s in function.signatures]}; compile it with "
                            f"{decorator} (signature {label})")
        if jit:   # a lazy @njit function: compile it for the loop's types now, outside the loop
            try:
                function.compile(signature.args)
            except NumbaError as error:
                lines = [line.strip() for line in str(error).strip().splitlines() if line.strip()]
                raise TypeError(f"{what} ({_function_name(function)}) does not compile for the simulator's "
                                f"loop (signature {label}): {' '.join(lines[:2])}") from error
        return
    if not jit and callable(function):
        return
    kind = "a plain Python function" if isinstance(function, _PyFunction) else type(function).__name__
    raise TypeError(f"{what} must be a numba function: decorate it with {decorator} (signature {label}), "
                    f"or run simulate(..., jit=False) to interpret plain Python; got {kind} "
                    f"{_function_name(function)!r}")


class CheckedController(NamedTuple):
    """What :func:`check_controller` hands to the loop: the kernel, fresh checked arrays, the command's
    layout and how the loop turns it into the body wrench (``output_kind``, ``actuator``), and the width
    of the reference row the kernel reads."""
    kernel: Any
    params: np.ndarray
    memory: np.ndarray
    log_layout: tuple
    log_width: int
    output_layout: tuple = THRUST_TORQUE
    output_kind: int = 0
    actuator: Any = None
    reference_width: int = REFERENCE_LAYOUT.size


def _output(controller, declared, jit):
    """``(layout, kind, actuator)`` of the controller's command (see the module docstring)."""
    layout = getattr(controller, "output_layout", None)
    if layout is None:
        layout = declared.output if declared.output is not None else THRUST_TORQUE
    layout = as_layout(layout, "controller.output_layout")
    if declared.output is not None and tuple(as_layout(declared.output, "the kernel's output")) != tuple(layout):
        raise ValueError(f"controller.output_layout {tuple(layout)} disagrees with the output its kernel declares "
                         f"{tuple(declared.output)}")
    actuator = getattr(controller, "actuator", None)
    if tuple(layout) in (tuple(THRUST_TORQUE), tuple(BODY_WRENCH)):
        if actuator is not None:
            raise ValueError(f"controller.actuator is only for rotor-level commands: this controller commands "
                             f"{', '.join(layout.names)} (simulation.{'THRUST_TORQUE' if layout.size == 4 else 'BODY_WRENCH'})")
        kind = OUTPUT_THRUST_TORQUE if tuple(layout) == tuple(THRUST_TORQUE) else OUTPUT_BODY_WRENCH
        return layout, kind, None
    if not isinstance(actuator, ActuatorMap):
        raise TypeError(f"controller.output_layout {tuple(layout)} is neither protocol.THRUST_TORQUE nor "
                        "protocol.BODY_WRENCH: a rotor-level command needs controller.actuator, a "
                        "kernel_checks.ActuatorMap from the command to [f_b; tau_b]")
    if tuple(actuator.command) != tuple(layout):
        raise ValueError(f"controller.actuator maps commands {tuple(actuator.command)}, but the controller "
                         f"issues {tuple(layout)}")
    _check_compiled(actuator.function, ACTUATOR_SIGNATURE, "controller.actuator.function",
                    "@protocol.actuator_map", jit)
    return layout, OUTPUT_ACTUATOR, actuator


def check_controller(controller, *, jit=True):
    """Check ``controller`` against the calling convention before the compiled loop runs it.

    The kernel must be a numba function of :data:`KERNEL_SIGNATURE` (any callable when
    ``jit=False``); ``params``, ``initial_memory()`` and the width of ``log_layout`` must equal
    the sizes the kernel declares (:class:`KernelLayouts`) or, undeclared, reach the constant
    subscripts of its source (:func:`source_index_needs`).  Raises TypeError (wrong kind of
    object) or ValueError (wrong size) naming what disagrees; returns a :class:`CheckedController`.

    >>> from multirotor_lib.controllers.geometric import GeometricController
    >>> check_controller(GeometricController.course_template()).log_width
    29
    """
    for attribute in ("kernel", "params", "initial_memory", "log_layout"):
        if not hasattr(controller, attribute):
            raise TypeError(f"controller must have a {attribute!r} attribute (see the calling "
                            f"convention in multirotor_lib.sim.simulation), got {type(controller).__name__}")
    kernel = getattr(controller.kernel, "__func__", controller.kernel)  # a class attribute binds
    _check_compiled(kernel, KERNEL_SIGNATURE, "controller.kernel", "@protocol.controller_kernel", jit)
    if not callable(controller.initial_memory):
        raise TypeError("controller.initial_memory must be a method returning a fresh 1-D float array, "
                        f"got {type(controller.initial_memory).__name__}")
    params = _float_vector(controller.params, "controller.params")
    memory = _float_vector(controller.initial_memory(), "controller.initial_memory()").copy()
    layout = tuple(controller.log_layout)
    log_width = _layout_width(layout, "controller.log_layout")

    name = _function_name(kernel)
    declared = getattr(kernel, "layouts", None) or KernelLayouts()
    needs = source_index_needs(kernel)
    arguments = getattr(getattr(kernel, "py_func", kernel), "__code__", None)
    for slot, what, size in (("params", "controller.params", params.size),
                             ("memory", "controller.initial_memory()", memory.size),
                             ("log", "controller.log_layout", log_width)):
        argument = (arguments.co_varnames[_KERNEL_ARGUMENTS[slot]]
                    if arguments is not None and arguments.co_argcount == 13 else slot)
        need = needs.get(argument, 0)
        declaration = getattr(declared, slot)
        unit = "values per log row" if slot == "log" else "values"
        if declaration is not None:
            try:
                expected = layout_size(declaration, params)
            except Exception as error:   # a size rule that cannot read these params
                raise ValueError(f"{what}: the {slot} size that kernel {name} declares cannot be worked out "
                                 f"from controller.params ({type(error).__name__}: {error})") from None
            if need > expected:
                raise ValueError(f"kernel {name} declares {expected} {slot} slots but its source indexes "
                                 f"{argument}[{need - 1}]: its declaration (controller_kernel({slot}=...)) is wrong")
            if size != expected:
                raise ValueError(f"{what} has {size} {unit}, but its kernel {name} declares {expected}: "
                                 f"they must agree (the compiled loop checks no bounds)")
        elif size < need:
            raise ValueError(f"{what} has {size} {unit}, but its kernel {name} indexes {argument}[{need - 1}] "
                             f"(at least {need} needed; the compiled loop checks no bounds)")
    output_layout, output_kind, actuator = _output(controller, declared, jit)
    reference_layout = declared.reference if declared.reference is not None else \
        getattr(controller, "reference_layout", None)
    reference_width = REFERENCE_LAYOUT.size if reference_layout is None else layout_size(reference_layout)
    return CheckedController(kernel, params, memory, layout, log_width, output_layout, output_kind, actuator,
                             reference_width)

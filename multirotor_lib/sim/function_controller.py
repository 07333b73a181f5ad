"""A controller written as a plain Python function, flown by :func:`multirotor_lib.sim.simulation.simulate`.

The function receives the time, the measured state and the reference sample, and returns the command::

    command = controller(t, state, reference)
    command = controller(t, state, reference, params, memory)

``t`` [s]; ``state`` a named tuple ``(p, v, R, w)`` (NED world position and velocity, body-to-world
rotation, body angular velocity; copies); ``reference`` a named tuple of the reference row's entries
(:data:`multirotor_lib.physics.planning.REFERENCE_LAYOUT`: ``p_d, v_d, a_d, j_d, s_d, psi_d, psi_d_dot,
psi_d_ddot``); ``params`` whatever was given (read only by convention); ``memory`` a fresh copy of
the given memory for each flight, which the function may change in place (delays, filters).
``command`` is a sequence of the output layout's size: ``[u_T, tau_x, tau_y, tau_z]`` by default
(:data:`~multirotor_lib.protocol.THRUST_TORQUE`), ``[f_b, tau_b]`` for
:data:`~multirotor_lib.protocol.BODY_WRENCH`, or rotor-level commands with an
:class:`~multirotor_lib.protocol.ActuatorMap`.

Interpreted by default: the compiled loop calls back into Python at every sample (numba's object
mode) and the function runs as Python (a 30 s flight at 1 kHz takes a few seconds).  ``compile=True`` compiles the function
with numba (bounds checked) inside a generated kernel, and the whole flight runs compiled; ``params``
and ``memory`` must then be 1-D float arrays.  Either way an exception inside the function, a command
of the wrong shape or a non-finite command stops the flight with a
:class:`~multirotor_lib.sim.result.ControllerError` naming the function, the sample and the time.

>>> import numpy as np
>>> from multirotor_lib.physics import planning
>>> from multirotor_lib.sim import simulation
>>> def hover(t, state, reference):           # thrust against gravity, a PD on the height only
...     u_T = 1.2 * 9.81 + 5.0 * (state.p[2] - reference.p_d[2]) + 3.0 * state.v[2]
...     return [u_T, 0.0, 0.0, 0.0]
>>> result = simulation.simulate(hover, planning.hover((0.0, 0.0, -1.0)), t_final=1.0, p0=(0.0, 0.0, -0.9),
...                              plant=simulation.Plant(mass=1.2, inertia=(1.0, 1.0, 2.0)))
>>> result.controller_name, bool(abs(result.e_p[-1, 2]) < 0.25 * abs(result.e_p[0, 2]))
('hover', True)
"""
import collections
import copy
import inspect
import itertools
import math
import re
import threading

import numpy as np
from numba import njit, objmode
from numba.core.dispatcher import Dispatcher
from numba.core.errors import NumbaError

from multirotor_lib.checks import real_array
from multirotor_lib.layout import as_layout
from multirotor_lib.physics.planning import REFERENCE_LAYOUT
from multirotor_lib.protocol import KERNEL_SIGNATURE, THRUST_TORQUE, KernelLayouts, controller_kernel
from multirotor_lib.sim.kernel_checks import CheckedController, _float_vector, _output
from multirotor_lib.compile_notice import announce

announce(__file__)   # numba compiles this module's functions now, or loads them from its cache

#: The measured state handed to a controller function (copies of the plant's state).
State = collections.namedtuple("State", "p v R w")

#: Status of a function controller's kernel when the function failed (raised, or returned a bad command).
_STATUS_FAILED = 1
_KERNELS = {}
#: The interpreted flights in progress, by key: each flight's kernel parameter ``params[0]`` is its key,
#: so the compiled loop calls back the flight it is flying, whichever thread runs it and however nested.
_FLIGHTS = {}
_FLIGHT_KEYS = itertools.count(1)
_FLIGHTS_LOCK = threading.Lock()


def _call_back(key, k, t, p, v, R, w, out_cmd):
    """One sample of the interpreted flight ``key``, from the compiled loop (object mode): 0, or
    :data:`_STATUS_FAILED` with the error kept for :func:`simulate` to raise."""
    return _FLIGHTS[key].sample(k, t, p, v, R, w, out_cmd)


@controller_kernel(params=1, memory=0, log=())
def _python_kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log):
    """Hand the sample to the Python function of the flight whose key is ``params[0]`` (numba's object mode)."""
    key = int(params[0])
    with objmode(status="int64"):
        status = _call_back(key, k, t, p, v, R, w, out_cmd)
    return status


class _Flight:
    """An interpreted flight of a :class:`FunctionController`: the reference by entry, the memory, the error.

    Each flight has its own ``key``, written into the kernel parameters it is flown with: flights in
    several threads at once (a grader's pool) and flights nested in a controller each get their own.
    """

    def __init__(self, controller, ref_table, params):
        self.controller, self.error = controller, None
        layout = controller.reference_layout
        self.columns = [column for column in layout.unpack(np.array(ref_table)).values()]
        self.Reference = _reference_type(layout)
        self.memory = controller.initial_memory()
        with _FLIGHTS_LOCK:
            self.key = next(_FLIGHT_KEYS)
        self.params = params
        self.params[0] = float(self.key)             # exact up to 2**53 flights

    def __enter__(self):
        with _FLIGHTS_LOCK:
            _FLIGHTS[self.key] = self
        return self

    def __exit__(self, *exc):
        with _FLIGHTS_LOCK:
            del _FLIGHTS[self.key]
        return False

    def sample(self, k, t, p, v, R, w, out_cmd):
        controller = self.controller
        state = State(p.copy(), v.copy(), R.copy(), w.copy())
        reference = self.Reference._make([column[k] for column in self.columns])
        args = (t, state, reference) if controller.n_args == 3 else (t, state, reference, controller.params, self.memory)
        try:
            command = controller.function(*args)
        except Exception as error:
            self.error = (f"raised {type(error).__name__} at sample k = {k} (t = {t:.4f} s): "
                          f"{_nested_failure(error)}", error)
            return _STATUS_FAILED
        array, problem = controller.checked_command(command)
        if problem:
            self.error = (f"returned {problem} at sample k = {k} (t = {t:.4f} s); expected {controller.expected()}",
                          None)
            return _STATUS_FAILED
        out_cmd[:] = array
        return 0


def _nested_failure(error):
    """The text of ``error``, raised inside a controller function: a failed flight that the function
    started itself is told by its innermost cause once, not as one message nested in another per level."""
    from multirotor_lib.sim.simulation import ControllerError
    inner, depth = error, 0
    while isinstance(inner, ControllerError) and inner.__cause__ is not None:
        inner, depth = inner.__cause__, depth + 1
    if depth == 0:
        return str(error)
    if isinstance(inner, RecursionError):
        return (f"the flights it starts start flights in turn, {depth} deep until Python's recursion limit "
                f"stopped them (does it call simulate() with itself as the controller?); a controller "
                f"function must return the command, not fly a simulation of itself")
    return f"a flight it started ({depth} level{'s' if depth > 1 else ''} down) failed: " \
           f"{type(inner).__name__}: {str(inner):.300}"


def _arity(function, name):
    """3 or 5: how many positional arguments ``function`` takes; TypeError otherwise."""
    py = getattr(function, "py_func", function)
    try:
        signature = inspect.signature(py)
    except (TypeError, ValueError):
        raise TypeError(f"controller function {name}: its signature cannot be read") from None
    positional = [p for p in signature.parameters.values()
                  if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    required = [p for p in positional if p.default is p.empty]
    for n in (3, 5):
        if len(required) <= n <= len(positional):
            return n
    raise TypeError(f"controller function {name} must take (t, state, reference) or "
                    f"(t, state, reference, params, memory); it takes ({', '.join(p.name for p in positional)})")


def _reference_type(layout):
    return collections.namedtuple("ReferenceSample", layout.names)


def _compiled_kernel(function, n_args, n_cmd, reference):
    """A kernel of :data:`~multirotor_lib.protocol.KERNEL_SIGNATURE` calling the numba-compiled ``function``."""
    key = (function, n_args, n_cmd, tuple(reference))
    if key in _KERNELS:
        return _KERNELS[key]
    user = function if isinstance(function, Dispatcher) else njit(boundscheck=True)(function)
    entries = []
    for (name, shape), offset in zip(reference, reference.offsets):
        size = math.prod(shape)
        if shape == ():
            entries.append(f"ref_row[{offset}]")
        elif len(shape) == 1:
            entries.append(f"ref_row[{offset}:{offset + size}]")
        else:
            entries.append(f"ref_row[{offset}:{offset + size}].reshape({shape})")
    extra = ", params, memory" if n_args == 5 else ""
    source = (
        "def kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log):\n"
        f"    command = user(t, State(p, v, R, w), Reference({', '.join(entries)}){extra})\n"
        f"    if len(command) != {n_cmd}:\n"
        f"        return {_STATUS_FAILED}\n"
        f"    for i in range({n_cmd}):\n"
        "        out_cmd[i] = command[i]\n"
        "    return 0\n")
    namespace = {"user": user, "State": State, "Reference": _reference_type(reference)}
    exec(compile(source, f"<kernel of controller function {_name(function)}>", "exec"), namespace)
    try:
        kernel = njit(KERNEL_SIGNATURE)(namespace["kernel"])
    except NumbaError as error:
        lines = [line.strip() for line in str(error).strip().splitlines() if line.strip()]
        if re.search(r"len\(none\)", str(error)):
            raise TypeError(f"controller function {_name(function)} never returns a command (compile=True): "
                            f"numba finds no path through it that returns one (every path raises or returns "
                            f"None); it must return {n_cmd} real numbers") from error
        if re.search(r"setitem\(array\(float64.*complex", str(error)):
            raise TypeError(f"controller function {_name(function)} returns complex numbers (compile=True): its "
                            f"command must be {n_cmd} real numbers, and the imaginary part would be dropped"
                            ) from error
        raise TypeError(f"controller function {_name(function)} does not compile with numba (compile=True): "
                        f"{' '.join(lines[:3])}; run it interpreted (compile=False) to find the line") from error
    except Exception as error:     # numba's own failures inside its compiler (AssertionError, TypeError ...)
        raise TypeError(f"controller function {_name(function)} does not compile with numba (compile=True): numba "
                        f"failed inside its compiler ({type(error).__name__}{': ' + str(error) if str(error) else ''}), "
                        f"as it does for a command built from nested or ragged lists (e.g. "
                        f"np.array([[u_T], [0], [0], [0]]) or [u_T, [0, 0], 0]); its command must be a flat "
                        f"sequence or 1-D array of {n_cmd} real numbers; run it interpreted (compile=False) to "
                        f"see what it returns") from error
    kernel.layouts = KernelLayouts(log=())
    _KERNELS[key] = kernel
    return kernel


def _name(function):
    return getattr(getattr(function, "py_func", function), "__name__", type(function).__name__)


class FunctionController:
    """A Python function as a controller (module docstring); :func:`simulate` makes one from a bare function.

    Parameters: ``function``; ``params``, ``memory`` (for the 5-argument form); ``output`` the
    command's layout (:data:`~multirotor_lib.protocol.THRUST_TORQUE`,
    :data:`~multirotor_lib.protocol.BODY_WRENCH` or a rotor-level layout with ``actuator``, an
    :class:`~multirotor_lib.protocol.ActuatorMap`); ``reference`` the reference row's layout;
    ``mass`` [kg], ``inertia`` [kg m^2] the default plant; ``name``; ``compile`` (numba).
    Calling the object calls the function.
    """

    def __init__(self, function, *, params=None, memory=None, output=THRUST_TORQUE, actuator=None,
                 reference=REFERENCE_LAYOUT, mass=None, inertia=None, name=None, compile=False):
        if not callable(function):
            raise TypeError(f"function must be callable, got {type(function).__name__}")
        if not isinstance(compile, (bool, np.bool_)):
            raise TypeError(f"compile must be True or False, got {compile!r}")
        self.function, self.params, self.memory = function, params, memory
        self.name = str(name) if name is not None else _name(function)
        self.label = f"controller function {self.name}"
        self.n_args = _arity(function, self.name)
        self.output_layout = as_layout(output, "output")
        self.actuator = actuator
        self.reference_layout = as_layout(reference, "reference")
        self.mass, self.inertia = mass, inertia
        self.compiled = bool(compile)
        self.log_layout = ()
        _output(self, KernelLayouts(), jit=True)        # checks the output layout and the actuator map
        if self.n_args == 3 and (params is not None or memory is not None):
            raise TypeError(f"{self.label} takes (t, state, reference): params and memory are for the form "
                            "(t, state, reference, params, memory)")
        if self.compiled:
            if self.n_args == 5:
                self.params = _float_vector(np.zeros(0) if params is None else params, "params (compile=True)")
                self.memory = _float_vector(np.zeros(0) if memory is None else memory, "memory (compile=True)")
            else:
                self.params, self.memory = np.zeros(0), np.zeros(0)
            self.kernel = _compiled_kernel(function, self.n_args, self.output_layout.size, self.reference_layout)

    def __call__(self, *args, **kwargs):
        return self.function(*args, **kwargs)

    def __repr__(self):
        return f"FunctionController({self.name}, output={self.output_layout.names}, compiled={self.compiled})"

    def with_options(self, *, params=None, memory=None, compile=None):
        """The same controller with ``params``, ``memory`` or ``compile`` replaced (None keeps them)."""
        return FunctionController(
            self.function, params=self.params if params is None else params,
            memory=self.memory if memory is None else memory, output=self.output_layout, actuator=self.actuator,
            reference=self.reference_layout, mass=self.mass, inertia=self.inertia, name=self.name,
            compile=self.compiled if compile is None else compile)

    def initial_memory(self):
        """A fresh copy of the memory (compiled form: a 1-D float array)."""
        return np.array(self.memory, dtype=float) if self.compiled else copy.deepcopy(self.memory)

    # ----------------------------------------------------------------------------- flights
    def checked(self):
        """What simulate hands to the loop for the interpreted form: the call-back kernel."""
        layout, kind, actuator = _output(self, KernelLayouts(), jit=True)
        return CheckedController(_python_kernel, np.zeros(1), np.zeros(0), (), 0, layout, kind, actuator,
                                 self.reference_layout.size)

    def flight(self, ref_table, params):
        """The context of one interpreted flight (``with controller.flight(table, params) as flight: ...``):
        ``params``, the call-back kernel's from :meth:`checked`, receive the flight's key."""
        return _Flight(self, ref_table, params)

    def expected(self):
        """What a command must be, in words."""
        names = ", ".join(f"{name}{'' if shape == () else ' ' + str(shape)}" for name, shape in self.output_layout)
        return f"{self.output_layout.size} finite numbers [{names}]"

    def checked_command(self, command):
        """``(array, None)``, or ``(None, what is wrong with command)`` in words."""
        try:
            array = np.asarray(command)
            if array.dtype.kind == "c":
                return None, f"a complex command {array.tolist()!r:.100} (the imaginary part would be dropped)"
            array = real_array(array, "command")
        except (TypeError, ValueError):
            return None, f"{type(command).__name__} {command!r:.60}"
        if array.shape != (self.output_layout.size,):
            return None, f"a command of shape {array.shape}"
        if not np.isfinite(array).all():
            return None, f"a non-finite command {array.tolist()}"
        return array, None

    def failure(self, status, command, k, Ts, flight=None):
        """``(message, cause)`` of a flight the function stopped (status of its kernel or the loop's -5), else None."""
        if flight is not None and flight.error is not None:
            return flight.error
        if status == -5:
            return (f"returned a non-finite command {np.asarray(command).tolist()} at sample k = {k} "
                    f"(t = {k * Ts:.4f} s); expected {self.expected()}", None)
        if self.compiled and status == _STATUS_FAILED:
            return (f"returned a command of the wrong length at sample k = {k} (t = {k * Ts:.4f} s); "
                    f"expected {self.expected()}", None)
        return None


def as_controller(controller, *, params=None, memory=None, compile=None):
    """``controller`` itself, or a :class:`FunctionController` when it is a plain function."""
    options = {"params": params, "memory": memory, "compile": compile}
    given = [name for name, value in options.items() if value is not None]
    if isinstance(controller, FunctionController):
        return controller.with_options(**options) if given else controller
    if hasattr(controller, "kernel") or not callable(controller):
        if given:
            raise TypeError(f"{', '.join(given)} are for a controller function; this controller "
                            f"({type(controller).__name__}) carries its own")
        return controller
    return FunctionController(controller, params=params, memory=memory, compile=bool(compile))


def controller_function(function=None, **options):
    """Decorator: ``@controller_function(output=protocol.BODY_WRENCH, compile=True, mass=..., ...)``
    makes a :class:`FunctionController` (still callable as the function)."""
    def wrap(f):
        return FunctionController(f, **options)
    return wrap if function is None else wrap(function)

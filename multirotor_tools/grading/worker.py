"""The student's side of grading: a small server that runs one student's code and calls its functions.

This file runs inside the confined process :mod:`.sandbox` starts (``python worker.py``), and is
bound there on its own: the rest of ``multirotor_lib.workbook`` (the checks, the ``reference_*``
helpers) is not visible to the student's process. It imports only the standard library and numpy,
runs the student's cells one by one in one namespace (IPython's magic lines are skipped:
:func:`without_magics`), then answers requests to call the student's functions, one at a time.

The wire format is also what the grader uses (:func:`encode`, :func:`decode`, :func:`send`,
:func:`receive`): a message is a 4-byte length and a JSON document; numpy arrays travel as
``{"__nd__": [dtype, shape, base64]}``. Only plain data crosses: numbers, strings, None, lists,
tuples and named tuples, dicts with string keys, simple namespaces and numeric arrays. Anything else becomes an
``{"__opaque__": type name}``, which the grader turns into an :class:`Opaque` its checks refuse.
Nothing is ever unpickled, so a message forged by the student's code can only be a wrong answer.
"""
import base64
import json
import os
import struct
import sys
import time
from types import SimpleNamespace

import numpy as np

#: The largest message either side accepts [bytes]; a longer one is refused, not read.
MAX_MESSAGE = 64 * 2 ** 20
#: The deepest nesting of lists, dicts and namespaces that crosses.
MAX_DEPTH = 12
_INF = float("inf")
_DTYPES = {"float64", "float32", "int64", "int32", "int16", "int8", "uint8", "uint16", "uint32", "uint64", "bool",
           "complex128", "complex64"}


#: Byte-order-qualified dtype codes ('<f8') to the names that cross; read per array, so a dict.
_DTYPE_CODES = {np.dtype(name).str: name for name in _DTYPES}


class Opaque:
    """Stands in for an object of the student's that is not plain data (its type name only).

    Every numeric use of it fails with a TypeError, so a check says what the student returned:

    >>> np.asarray(Opaque("generator"), dtype=float)
    Traceback (most recent call last):
    TypeError: float() argument must be a string or a real number, not 'Opaque'
    """

    def __init__(self, type_name):
        self.type_name = type_name

    def __repr__(self):
        return f"<{self.type_name} object>"


class WireError(ValueError):
    """A message that is not in the wire format (too long, too deep, an unknown type)."""


def encode(value, depth=0):
    """``value`` as JSON-ready plain data (arrays as ``__nd__``; other objects as ``__opaque__``)."""
    kind = type(value)
    if kind is float:                                # the common cases first: a flight sends thousands
        return value if value == value and abs(value) != _INF else {"__float__": repr(value)}
    if kind is np.ndarray:
        name = _DTYPE_CODES.get(value.dtype.str)
        if name is None:
            if value.dtype == object:
                return {"__objarray__": [list(value.shape), [encode(v, depth + 1) for v in value.ravel().tolist()]]}
            return {"__opaque__": f"numpy array of dtype {value.dtype}"}
        if value.nbytes > MAX_MESSAGE // 2:
            return {"__opaque__": f"numpy array of {value.nbytes} bytes (too large to be an answer)"}
        return {"__nd__": [name, list(value.shape), base64.b64encode(value.tobytes()).decode("ascii")]}
    if depth > MAX_DEPTH:
        return {"__opaque__": "structure nested too deeply"}
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return encode(float(value))
    if isinstance(value, (complex, np.complexfloating)):
        return {"__complex__": [repr(float(value.real)), repr(float(value.imag))]}
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.ndarray):                 # a subclass (a matrix, a masked array): as a plain array
        return encode(np.asarray(value).view(np.ndarray), depth)
    if isinstance(value, tuple) and hasattr(value, "_fields"):   # a named tuple (the flight's state, its reference)
        return {"__namedtuple__": [type(value).__name__, list(value._fields), [encode(v, depth + 1) for v in value]]}
    if isinstance(value, tuple):
        return {"__tuple__": [encode(v, depth + 1) for v in value]}
    if isinstance(value, list):
        return [encode(v, depth + 1) for v in value]
    if isinstance(value, dict):
        if all(isinstance(k, str) for k in value):
            return {"__dict__": {k: encode(v, depth + 1) for k, v in value.items()}}
        return {"__opaque__": "dict with keys that are not strings"}
    if isinstance(value, SimpleNamespace):
        return {"__ns__": {k: encode(v, depth + 1) for k, v in vars(value).items()}}
    return {"__opaque__": type(value).__name__[:60]}


def decode(value, depth=0):
    """The inverse of :func:`encode`, for data that may have been forged: checked, never executed."""
    if depth > MAX_DEPTH:
        raise WireError("message nested too deeply")
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, list):
        return [decode(v, depth + 1) for v in value]
    if not isinstance(value, dict) or len(value) != 1:
        raise WireError("not a wire value")
    (tag, body), = value.items()
    if tag == "__nd__":
        dtype, shape, data = body
        if dtype not in _DTYPES or not all(isinstance(n, int) and n >= 0 for n in shape):
            raise WireError(f"array of dtype {dtype!r}, shape {shape!r}")
        raw = base64.b64decode(data, validate=True)
        array = np.frombuffer(raw, dtype=dtype)
        if array.size != int(np.prod(shape, dtype=np.int64)):
            raise WireError("array data does not fill its shape")
        return array.reshape(shape).copy()
    if tag == "__float__":
        return float(body)
    if tag == "__complex__":
        return complex(float(body[0]), float(body[1]))
    if tag == "__tuple__":
        return tuple(decode(v, depth + 1) for v in body)
    if tag == "__namedtuple__":
        name, fields, items = body
        if not (isinstance(name, str) and name.isidentifier() and isinstance(fields, list) and len(fields) == len(items)
                and all(isinstance(f, str) and f.isidentifier() and not f.startswith("_") for f in fields)):
            raise WireError("a named tuple that is not one")
        return _named_tuple(name, tuple(fields))(*(decode(v, depth + 1) for v in items))
    if tag == "__dict__":
        return {str(k): decode(v, depth + 1) for k, v in body.items()}
    if tag == "__ns__":
        return SimpleNamespace(**{str(k): decode(v, depth + 1) for k, v in body.items() if str(k).isidentifier()})
    if tag == "__objarray__":
        shape, items = body
        out = np.empty(len(items), dtype=object)
        out[:] = [decode(v, depth + 1) for v in items]
        return out.reshape(shape)
    if tag == "__opaque__":
        return Opaque(str(body)[:60])
    raise WireError(f"unknown wire tag {tag!r}")


_NAMED = {}


def _named_tuple(name, fields):
    """The named-tuple class ``name(fields)``, made once (the grader's State, ReferenceSample, ...)."""
    if (name, fields) not in _NAMED:
        import collections
        _NAMED[name, fields] = collections.namedtuple(name, fields)
    return _NAMED[name, fields]


def send(fd, message):
    """Write one message (a JSON-ready dict) to the file descriptor ``fd``."""
    data = json.dumps(message, allow_nan=False).encode("utf-8")
    if len(data) > MAX_MESSAGE:
        data = json.dumps({"ok": False, "refused": f"answer of {len(data)} bytes, over {MAX_MESSAGE}"}).encode()
    view = memoryview(struct.pack(">I", len(data)) + data)
    while view:
        view = view[os.write(fd, view):]


def _read_exactly(fd, n, deadline=None):
    """``n`` bytes from ``fd``; TimeoutError when they are not all there by ``deadline`` (time.monotonic)."""
    import select
    chunks, left = [], n
    while left:
        if deadline is not None:
            ready, _, _ = select.select([fd], [], [], max(deadline - time.monotonic(), 0.0))
            if not ready:
                raise TimeoutError("no whole answer in time")
        chunk = os.read(fd, min(left, 2 ** 20))
        if not chunk:
            raise EOFError("the other side closed the connection")
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


def receive(fd, deadline=None):
    """Read one message from ``fd`` (blocking, or until ``deadline``: TimeoutError); :class:`WireError` for one
    that is too long or not a JSON object."""
    (length,) = struct.unpack(">I", _read_exactly(fd, 4, deadline))
    if length > MAX_MESSAGE:
        raise WireError(f"message of {length} bytes, over {MAX_MESSAGE}")
    try:
        message = json.loads(_read_exactly(fd, length, deadline).decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise WireError(f"not JSON ({error})") from None
    if not isinstance(message, dict):
        raise WireError("not a JSON object")
    return message


# ------------------------------------------------------------------------------------- the server

class _Bounded:
    """``sys.stdout``/``sys.stderr`` of the student's code: kept up to 64 kB, the rest dropped."""

    def __init__(self, limit=64 * 1024):
        self.parts, self.size, self.limit = [], 0, limit

    def write(self, text):
        if self.size < self.limit:
            self.parts.append(str(text)[: self.limit - self.size])
            self.size += len(self.parts[-1])
        return len(text)

    def flush(self):
        pass

    def isatty(self):
        return False


class _LibraryCalls:
    """Wraps the companion's functions an exercise asks the student to write, to report a call into one.

    ``forbidden`` holds ``"module:function"`` names; each is wrapped as soon as its module is imported
    (an import hook), so ``from multirotor_lib.physics.airframe import degrees_of_freedom`` gets the wrapper too.
    This is a report for honest work, not a barrier: the student's process could undo it.
    """

    def __init__(self, forbidden):
        self.by_module = {}
        for name in forbidden:
            module, _, function = name.partition(":")
            self.by_module.setdefault(module, []).append(function)
        self.seen = []
        sys.meta_path.insert(0, self)
        for module in list(self.by_module):
            if module in sys.modules:
                self._wrap(sys.modules[module])

    def find_spec(self, fullname, path=None, target=None):
        if fullname not in self.by_module:
            return None
        sys.meta_path.remove(self)
        try:
            import importlib.util
            spec = importlib.util.find_spec(fullname)
        finally:
            sys.meta_path.insert(0, self)
        if spec is None or spec.loader is None:
            return spec
        loader, hook = spec.loader, self
        original_exec = loader.exec_module

        def exec_module(module):
            original_exec(module)
            hook._wrap(module)

        loader.exec_module = exec_module
        return spec

    def _wrap(self, module):
        for function in self.by_module.get(module.__name__, ()):
            original = getattr(module, function, None)
            if original is None or getattr(original, "_reported", False):
                continue
            label = f"{module.__name__.removeprefix('multirotor_lib.')}.{function}"
            setattr(module, function, self._reporting(original, label, function))

    def _reporting(self, original, label, name):
        def wrapper(*args, **kwargs):
            if label not in self.seen:
                self.seen.append(label)
            return original(*args, **kwargs)
        wrapper._reported = True
        wrapper.__name__, wrapper.__doc__ = name, getattr(original, "__doc__", None)
        return wrapper


def _refuse_workbook():
    """Outside a sandbox (no mount namespace), at least refuse to import the checks' modules."""
    class Refuse:
        def find_spec(self, fullname, path=None, target=None):
            if fullname == "multirotor_lib.workbook" or fullname.startswith("multirotor_lib.workbook."):
                raise ImportError("multirotor_lib.workbook (the checks) cannot be imported while grading")
            return None
    sys.meta_path.insert(0, Refuse())


def without_magics(source):
    """The cell's Python: IPython's line magics and shell lines (``%timeit``, ``!pip``) become ``pass``, and a
    cell magic (``%%time``) leaves its body; nothing of IPython is imported (it costs seconds per start).

    >>> print(without_magics("%matplotlib inline\\nx = 1\\nfor i in range(2):\\n    %time f(i)"))
    pass
    x = 1
    for i in range(2):
        pass
    """
    lines = source.splitlines()
    if lines and lines[0].lstrip().startswith("%%"):
        lines = lines[1:]
    out = []
    for line in lines:
        stripped = line.lstrip()
        out.append(line[: len(line) - len(stripped)] + "pass" if stripped[:1] in ("%", "!") else line)
    return "\n".join(out)


def _describe_error(error):
    name = type(error).__name__
    return {"type": name if name.isidentifier() else "Exception", "message": str(error)[:2000],
            "not_implemented": isinstance(error, NotImplementedError)}


def _signature(function):
    import inspect
    try:
        parameters = inspect.signature(function).parameters.values()
    except (TypeError, ValueError):
        return None
    return [[p.name, p.kind.name, p.default is not p.empty] for p in parameters]


def _snapshot(value):
    """What a mutable argument looks like before the call, to tell afterwards whether the student changed it
    (arrays by their bytes, containers by what they hold); None for an immutable one. A container holding
    another container never compares equal: it is always sent back."""
    if isinstance(value, np.ndarray):
        return value.dtype.str, value.shape, value.tobytes()
    if isinstance(value, SimpleNamespace):
        value = vars(value)
    if isinstance(value, (dict, list)):
        items = value.items() if isinstance(value, dict) else enumerate(value)
        return [(k, id(v), _snapshot(v) if isinstance(v, np.ndarray) else
                 (object() if isinstance(v, (dict, list, SimpleNamespace)) else None)) for k, v in items]
    return None


def _copy_back(value, before):
    """The state after a call of an argument the student changed in place, or None (unchanged, or immutable)."""
    if before is None or _snapshot(value) == before:
        return None
    return encode(value)


def serve(fd_in, fd_out):
    """Answer the grader's requests until it closes the connection."""
    output = _Bounded()
    sys.stdout = sys.stderr = output
    namespace, reporter = None, None
    while True:
        try:
            request = receive(fd_in)
        except EOFError:
            return
        op = request.get("op")
        if op == "setup":
            reporter = _LibraryCalls(request.get("forbidden", []))
            if not request.get("confined"):
                _refuse_workbook()
            namespace = {"__name__": "__main__", "__builtins__": __builtins__}
            send(fd_out, {"ok": True})
        elif op == "cell":
            started = time.perf_counter()
            error = None
            try:
                exec(compile(without_magics(request["source"]), f"<your cell {request.get('index', '')}>", "exec"),
                     namespace)
            except BaseException as failure:   # SystemExit, KeyboardInterrupt too: this cell's failure only
                error = _describe_error(failure)
            send(fd_out, {"ok": True, "error": error, "seconds": time.perf_counter() - started})
        elif op == "functions":
            found = {}
            for name in request["names"]:
                value = namespace.get(name)
                found[name] = {"defined": name in namespace, "callable": callable(value),
                               "signature": _signature(value) if callable(value) else None}
            send(fd_out, {"ok": True, "functions": found})
        elif op == "call":
            function = namespace.get(request["name"])
            try:
                args = [decode(a) for a in request["args"]]
                kwargs = {k: decode(v) for k, v in request["kwargs"].items()}
            except (WireError, ValueError, TypeError) as error:
                send(fd_out, {"ok": False, "refused": f"arguments not readable: {error}"})
                continue
            before = len(reporter.seen)
            snapshots = [_snapshot(a) for a in args]
            kw_snapshots = {k: _snapshot(v) for k, v in kwargs.items()}
            started = time.perf_counter()
            try:
                result, error = function(*args, **kwargs), None
            except BaseException as failure:   # SystemExit included: it ends this call, not the process
                result, error = None, _describe_error(failure)
            seconds = time.perf_counter() - started
            try:
                answer = {"ok": True, "result": encode(result), "error": error, "seconds": seconds,
                          "args_after": [_copy_back(a, b) for a, b in zip(args, snapshots)],
                          "kwargs_after": {k: _copy_back(v, kw_snapshots[k]) for k, v in kwargs.items()},
                          "library_calls": reporter.seen[before:]}
                send(fd_out, answer)
            except (TypeError, ValueError, OverflowError) as failure:
                send(fd_out, {"ok": True, "result": None, "error": _describe_error(failure), "seconds": seconds,
                              "args_after": [None] * len(args), "kwargs_after": {}, "library_calls": []})
        elif op == "output":
            send(fd_out, {"ok": True, "text": "".join(output.parts)[-4000:]})
        else:
            send(fd_out, {"ok": False, "refused": f"unknown request {op!r}"})


def main():
    # the connection lives on two descriptors of our own; 0, 1 and 2 go to /dev/null, so that
    # what the student's code prints (or writes to fd 1) never mixes with an answer
    fd_in, fd_out = os.dup(0), os.dup(1)
    null = os.open(os.devnull, os.O_RDWR)
    for fd in (0, 1, 2):
        os.dup2(null, fd)
    serve(fd_in, fd_out)


if __name__ == "__main__":
    main()

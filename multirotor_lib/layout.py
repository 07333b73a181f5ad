"""Named slots of a flat float64 array: the layouts of a controller kernel's params, memory and log.

A compiled kernel reads its parameters, keeps its memory and writes its log row in flat
float64 arrays, and numba checks no bounds.  A :class:`Layout` declares such an array once,
as ``(name, shape)`` pairs in order; from it come

* ``layout.offsets``: the integer offset of every entry, a named tuple that a kernel reads
  as a module-level global (``params[P.mass]``), which numba freezes as a constant;
* ``layout.pack(**values)``: the array, every value checked against its shape (the error
  names the entry);
* ``layout.unpack(array)``: the entries as named views (a row, or a table of rows);
* ``layout.size``, ``layout.columns`` (a slice, or an int for a scalar), ``layout.shapes``.

A layout is a tuple of its pairs, so it is accepted wherever a tuple of ``(name, shape)``
pairs is (``simulation.controller_kernel(params=...)``, ``log_layout``), and ``+``
concatenates two layouts.  A kernel keeps its layouts in its own file: numba's cache notices
changes to the kernel's file only.

>>> P = Layout(("mass", ()), ("I_b", (3, 3)), ("K_p", (3,)))
>>> P.size, P.offsets.I_b, P.offsets.K_p, P.columns["I_b"]
(13, 1, 10, slice(1, 10, None))
>>> P.pack(mass=1.2, I_b=np.eye(3), K_p=[1.0, 2.0, 3.0])[[0, 1, 10, 12]]
array([1.2, 1. , 1. , 3. ])
>>> P.pack(mass=1.2, I_b=np.eye(3), K_p=[1.0, 2.0])
Traceback (most recent call last):
    ...
ValueError: K_p must have shape (3,) (entry of the layout mass, I_b, K_p), got shape (2,)
"""
import collections
import keyword
import math

import numpy as np


def _entry(entry):
    """A checked ``(name, shape)`` pair with the shape as a tuple of ints."""
    if (not isinstance(entry, tuple) or len(entry) != 2 or not isinstance(entry[0], str)
            or not isinstance(entry[1], tuple)
            or not all(isinstance(n, (int, np.integer)) and not isinstance(n, bool) and n >= 0
                       for n in entry[1])):
        raise TypeError("a layout is made of (name, shape) pairs with shape a tuple of non-negative ints, "
                        f"e.g. (\"e_R\", (3,)), (\"Psi\", ()); got the entry {entry!r}")
    name = entry[0]
    if not name.isidentifier() or keyword.iskeyword(name) or name.startswith("_"):
        raise ValueError(f"a layout entry's name must be a Python identifier not starting with '_', got {name!r}")
    return name, tuple(int(n) for n in entry[1])


class Layout(tuple):
    """Ordered ``(name, shape)`` pairs describing a flat float64 array (module docstring)."""

    def __new__(cls, *entries):
        entries = tuple(_entry(entry) for entry in entries)
        names = [name for name, _ in entries]
        repeated = sorted({name for name in names if names.count(name) > 1})
        if repeated:
            raise ValueError(f"a layout's names must be distinct, got {', '.join(repeated)} more than once")
        return super().__new__(cls, entries)

    def __init__(self, *entries):
        super().__init__()
        starts, offset = [], 0
        for _, shape in self:
            starts.append(offset)
            offset += math.prod(shape)
        self.size = offset
        self.names = tuple(name for name, _ in self)
        self.shapes = dict(self)
        #: Offsets of the entries (a named tuple: a compiled kernel reads it as constants).
        self.offsets = collections.namedtuple("Offsets", self.names)(*starts)
        self.columns = {name: (start if shape == () else slice(start, start + math.prod(shape)))
                        for (name, shape), start in zip(self, starts)}

    def __reduce__(self):   # rebuilt from its pairs (the offsets' named-tuple class is made per layout)
        return Layout, tuple(self)

    def __add__(self, other):
        return Layout(*self, *tuple(other))

    def __radd__(self, other):
        return Layout(*tuple(other), *self)

    def __repr__(self):
        return f"Layout{tuple(self)!r}"

    def _label(self):
        return f"entry of the layout {', '.join(self.names)}"

    def slice(self, name):
        """The slots of entry ``name`` as a slice."""
        start = self.offsets[self.names.index(name)]
        return slice(start, start + math.prod(self.shapes[name]))

    def pack(self, **values):
        """The flat float64 array holding ``values`` (every entry, each of its declared shape)."""
        missing = [name for name in self.names if name not in values]
        if missing:
            raise TypeError(f"pack() needs every entry of the layout: missing {', '.join(missing)}")
        unknown = [name for name in values if name not in self.shapes]
        if unknown:
            raise TypeError(f"pack() got {', '.join(unknown)}, not in the layout {', '.join(self.names)}")
        array = np.empty(self.size)
        for name, shape in self:
            try:
                value = np.asarray(values[name], dtype=float)
            except (TypeError, ValueError):
                raise TypeError(f"{name} must be a float array of shape {shape} ({self._label()}), "
                                f"got {type(values[name]).__name__}") from None
            if value.shape != shape:
                raise ValueError(f"{name} must have shape {shape} ({self._label()}), got shape {value.shape}")
            array[self.slice(name)] = value.ravel()
        return array

    def unpack(self, array):
        """``{name: view}`` of a row (size,) or of a table (n, size) of this layout (views, not copies)."""
        array = np.asarray(array)
        if array.shape[-1:] != (self.size,):
            raise ValueError(f"the array must end in {self.size} values (the layout {', '.join(self.names)}), "
                             f"got shape {array.shape}")
        lead = array.shape[:-1]
        return {name: array[..., self.slice(name)].reshape(lead + shape) for name, shape in self}


def as_layout(pairs, what="layout"):
    """``pairs`` (a Layout or a tuple of ``(name, shape)`` pairs) as a :class:`Layout`; TypeError naming ``what``."""
    if isinstance(pairs, Layout):
        return pairs
    try:
        entries = tuple(pairs)
    except TypeError:
        raise TypeError(f"{what} must be a tuple of (name, shape) pairs, got {pairs!r}") from None
    try:
        return Layout(*entries)
    except (TypeError, ValueError) as error:
        raise type(error)(f"{what}: {error}") from None

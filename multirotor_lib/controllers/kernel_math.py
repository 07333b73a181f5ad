"""Small numba helpers shared by the controller kernels: named slots of flat arrays.

A kernel reads a 3-vector or a row-major 3x3 matrix stored at an offset of a
:class:`~multirotor_lib.layout.Layout` (``matrix_at(params, P.K_p)``); the offsets are
module-level constants of the kernel's own file.
"""
from numba import njit


@njit(cache=True)
def vector_at(a, offset):
    """The 3-vector ``a[offset:offset + 3]`` (a view)."""
    return a[offset:offset + 3]


@njit(cache=True)
def matrix_at(a, offset):
    """The row-major 3x3 matrix ``a[offset:offset + 9]`` (a view)."""
    return a[offset:offset + 9].reshape((3, 3))


@njit(cache=True)
def store_at(a, offset, values):
    """Write ``values`` (a 1-D array or a tuple) into ``a`` from ``offset`` on."""
    for i in range(len(values)):
        a[offset + i] = values[i]

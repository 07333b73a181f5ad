"""Small numba helpers shared by the controller kernels: 3-vector algebra on tuples, named slots.

One style throughout: vectors are tuples of three floats (a (3,) array is accepted as input
wherever a vector is read), 3x3 matrices are a (3, 3) array (``mat_vec``) or a tuple of rows
(``rows_times``, ``rows_transpose_times``) or of columns (``transpose_times``).  numba keeps
tuples on the stack, so a kernel written with these allocates nothing (a numpy temporary per
operation would cost more than the arithmetic).  A kernel reads its parameters as tuples too
(:func:`vec_at`, :func:`rows_at`): an array view (:func:`vector_at`, :func:`matrix_at`) is counted
by numba's reference counting at every use, which costs more than the arithmetic it feeds.

A kernel reads a 3-vector or a row-major 3x3 matrix stored at an offset of a
:class:`~multirotor_lib.layout.Layout` (``rows_at(params, P.K_p)``); the offsets are
module-level constants of the kernel's own file.
"""
import numpy as np
from numba import njit
from multirotor_lib.compile_notice import announce

announce(__file__)   # numba compiles this module's functions now, or loads them from its cache


@njit(cache=True)
def vec(a):
    """(3,) array -> tuple."""
    return (a[0], a[1], a[2])


@njit(cache=True)
def vec_at(a, offset):
    """``a[offset:offset + 3]`` as a tuple."""
    return (a[offset], a[offset + 1], a[offset + 2])


@njit(cache=True)
def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True)
def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True)
def scale(c, a):
    return (c * a[0], c * a[1], c * a[2])


@njit(cache=True)
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def norm(a):
    return np.sqrt(dot(a, a))


@njit(cache=True)
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True)
def mat_vec(M, a):
    """M a for a (3, 3) array M."""
    return (M[0, 0] * a[0] + M[0, 1] * a[1] + M[0, 2] * a[2],
            M[1, 0] * a[0] + M[1, 1] * a[1] + M[1, 2] * a[2],
            M[2, 0] * a[0] + M[2, 1] * a[1] + M[2, 2] * a[2])


@njit(cache=True)
def columns_of(M):
    """The columns of a (3, 3) array, as tuples."""
    return ((M[0, 0], M[1, 0], M[2, 0]), (M[0, 1], M[1, 1], M[2, 1]), (M[0, 2], M[1, 2], M[2, 2]))


@njit(cache=True)
def transpose_times(A, B):
    """``A^T B`` for matrices given by their columns: entry (i, j) is ``a_i . b_j``; rows as tuples."""
    return ((dot(A[0], B[0]), dot(A[0], B[1]), dot(A[0], B[2])),
            (dot(A[1], B[0]), dot(A[1], B[1]), dot(A[1], B[2])),
            (dot(A[2], B[0]), dot(A[2], B[1]), dot(A[2], B[2])))


@njit(cache=True)
def rows_times(M, a):
    """M a for M given by its rows."""
    return (dot(M[0], a), dot(M[1], a), dot(M[2], a))


@njit(cache=True)
def vee_of_skew_part(M):
    """``(1/2 (M - M^T))^v`` for M given by its rows (exactly ``M^v`` when M is skew)."""
    return (0.5 * (M[2][1] - M[1][2]), 0.5 * (M[0][2] - M[2][0]), 0.5 * (M[1][0] - M[0][1]))


@njit(cache=True)
def div(a, c):
    """``a / c`` for a scalar ``c`` (division, not a multiplication by ``1/c``)."""
    return (a[0] / c, a[1] / c, a[2] / c)


@njit(cache=True)
def rows_transpose_times(M, a):
    """``M^T a`` for M given by its rows."""
    return (M[0][0] * a[0] + M[1][0] * a[1] + M[2][0] * a[2],
            M[0][1] * a[0] + M[1][1] * a[1] + M[2][1] * a[2],
            M[0][2] * a[0] + M[1][2] * a[1] + M[2][2] * a[2])


@njit(cache=True)
def rows_of_columns(c0, c1, c2):
    """The rows of the matrix whose columns are ``c0, c1, c2``."""
    return ((c0[0], c1[0], c2[0]), (c0[1], c1[1], c2[1]), (c0[2], c1[2], c2[2]))


@njit(cache=True)
def vector_at(a, offset):
    """The 3-vector ``a[offset:offset + 3]`` (a view; a kernel reads :func:`vec_at`)."""
    return a[offset:offset + 3]


@njit(cache=True)
def matrix_at(a, offset):
    """The row-major 3x3 matrix ``a[offset:offset + 9]`` (a view; a kernel reads :func:`rows_at`)."""
    return a[offset:offset + 9].reshape((3, 3))


@njit(cache=True)
def rows_at(a, offset):
    """The row-major 3x3 matrix ``a[offset:offset + 9]`` by rows (tuples: no view, nothing to count)."""
    return ((a[offset], a[offset + 1], a[offset + 2]), (a[offset + 3], a[offset + 4], a[offset + 5]),
            (a[offset + 6], a[offset + 7], a[offset + 8]))


@njit(cache=True)
def columns_at(a, offset):
    """The row-major 3x3 matrix ``a[offset:offset + 9]`` by columns (tuples)."""
    return ((a[offset], a[offset + 3], a[offset + 6]), (a[offset + 1], a[offset + 4], a[offset + 7]),
            (a[offset + 2], a[offset + 5], a[offset + 8]))


@njit(cache=True)
def store_at(a, offset, values):
    """Write ``values`` (a 1-D array or a tuple) into ``a`` from ``offset`` on."""
    for i in range(len(values)):
        a[offset + i] = values[i]


@njit(cache=True)
def store_rows_at(a, offset, M):
    """Write the 3x3 matrix ``M`` (given by its rows) row-major into ``a`` from ``offset`` on."""
    for i in range(3):
        for j in range(3):
            a[offset + 3 * i + j] = M[i][j]

"""What the controllers' numpy twins share (plain Python, no numba): the unit vector ``e3``, the
unit-vector rounding of the kernels and the exception a twin raises where its kernel returns a status.

The twins (``geometric_numpy``, ``rpy_cascade_numpy``, ``hierarchical_numpy``, ``passivity_numpy``)
are the compiled kernels' laws written in numpy for reading; ``tests/controllers/test_twins.py`` checks each
against its kernel on flights.
"""
import numpy as np

E3 = np.array([0.0, 0.0, 1.0])


class ControllerSingularity(ValueError):
    """The law is undefined at this sample; ``status`` is the compiled kernel's status code (its
    controller's ``status_messages[status]`` is the message)."""

    def __init__(self, status, messages):
        super().__init__(messages[status])
        self.status = status


def unit(n):
    """``n / |n|``, rounded as the kernels round it (``|n|`` summed left to right, times ``1/|n|``):
    the geometric template's second differences of ``R_d`` would turn a last-bit difference into
    1e-10 of the torque."""
    return 1.0 / np.sqrt(np.sum(n * n)) * n

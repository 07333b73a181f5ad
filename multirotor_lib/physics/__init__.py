"""The lecture's equations in numpy and sympy, one concept per module: rotations, the rigid body
(dynamics), the airframe and its allocation (exercise 1), the surface effects (aero, exercise 3),
the momentum-based estimator (estimator_filters, estimation, estimator_discretization,
estimator_noise, metrics, exercise 4), planning and Lee's bounds
(exercise 5), the tilting quadrotor (tilting, voliro, attitude_planning, the 2024/25 task).

Nothing here flies: the closed loop is :mod:`multirotor_lib.sim`.
"""
from multirotor_lib import lazy_submodules

__getattr__, __dir__ = lazy_submodules(globals())

"""The closed loop: the plant (a rigid body driven by the body wrench), one compiled RK4 loop
that flies any controller kernel, its result, and plain Python controllers flown by the same loop.

:mod:`.plant_numpy` is the plant and its RK4 step in numpy, the readable twin of the compiled step.
"""
from multirotor_lib import lazy_submodules

__getattr__, __dir__ = lazy_submodules(globals())

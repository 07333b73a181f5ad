"""The report's figures, one call each: a flight's (:mod:`.flight`), the surface effects'
(:mod:`.surface`), the estimated wrench's (:mod:`.wrench_plots`), the airframe seen from above (:mod:`.drawing`), the tilting quadrotor's (:mod:`.tilting_plots`).
"""
from multirotor_lib import lazy_submodules

__getattr__, __dir__ = lazy_submodules(globals())

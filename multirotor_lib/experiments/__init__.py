"""Flights that answer the homework: exercise 2's comparison and its scenarios, exercise 4's flight
logs, exercise 5's tuning flights. They fly :mod:`multirotor_lib.controllers` on :mod:`multirotor_lib.sim`.
"""
from multirotor_lib import lazy_submodules

__getattr__, __dir__ = lazy_submodules(globals())

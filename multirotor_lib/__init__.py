"""multirotor_lib — the library behind the multirotor course companion.

One module per concept of the lecture; import what you need, e.g.
``from multirotor_lib import rotations, airframe, allocation``.
Sub-modules are imported lazily so that ``import multirotor_lib`` is instant.
"""
import importlib

__version__ = "0.1.0"

_SUBMODULES = {
    "config", "rotations", "airframe", "allocation", "drawing", "dynamics",
    "planning", "simulation", "controllers", "estimation", "flightlog", "tuning", "checks",
    "metrics", "aero", "plotting", "widgets", "scenarios",
}


def __getattr__(name):
    if name in _SUBMODULES:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(_SUBMODULES))

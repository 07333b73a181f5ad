"""multirotor_lib — the library behind the multirotor course companion.

One module per concept of the lecture; import what you need, e.g.
``from multirotor_lib.physics import rotations, airframe, allocation``. The notebooks' interactive
panels are in the sub-package :mod:`multirotor_lib.panels`
(``from multirotor_lib.panels import surface_panel``).

Every sub-module and sub-package is also an attribute, imported when first used
(``multirotor_lib.panels.surface_panel``), so that ``import multirotor_lib`` stays instant.
"""
import importlib
import pkgutil

__version__ = "0.1.0"


def lazy_submodules(namespace):
    """``(__getattr__, __dir__)`` for the package whose module globals are ``namespace``: its
    sub-modules (those on its ``__path__``) are imported on first attribute access."""
    package, names = namespace["__name__"], frozenset(info.name for info in pkgutil.iter_modules(namespace["__path__"]))

    def __getattr__(name):
        if name in names:
            return importlib.import_module(f"{package}.{name}")
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__():
        return sorted(set(namespace) | names)

    return __getattr__, __dir__


__getattr__, __dir__ = lazy_submodules(globals())


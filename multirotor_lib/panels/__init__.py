"""The notebooks' interactive panels, one module per exercise, on the shared
:class:`~multirotor_lib.panels.widgets.LivePanel` (controls, text lines, a quickly redrawn figure).

A panel imports the physics, controllers and simulation; nothing in the library imports a panel.
Sub-modules are imported on first use: ``multirotor_lib.panels.surface_panel`` works after
``import multirotor_lib``.
"""
from multirotor_lib import lazy_submodules

__getattr__, __dir__ = lazy_submodules(globals())

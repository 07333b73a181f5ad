"""What the flight panels share (:mod:`~multirotor_lib.panels.tuning_panel`,
:mod:`~multirotor_lib.panels.tilting_panel`): a live panel that flies once per slider release.

:class:`FlightPanel` is a :class:`~multirotor_lib.panels.widgets.LivePanel` whose ``fly(settings)``
returns ``(flight, status text)`` from the library; each redraw keeps the flight (``panel.flight``),
draws it (``_draw(flight, settings)``) and shows the status in bold. Its figure is a grid of time
axes in two columns (:meth:`FlightPanel._time_axes`), x, y, z in :data:`AXIS_COLORS`, errors on log
axes with fixed decades (:func:`log_axis`).

>>> from matplotlib.figure import Figure
>>> ax = Figure().subplots()
>>> log_axis(ax, 1e-10, 1.0, every=2)
>>> [f"{tick:.0e}" for tick in ax.get_yticks()]
['1e-10', '1e-08', '1e-06', '1e-04', '1e-02', '1e+00']
"""
import html

import numpy as np
from matplotlib import ticker

from multirotor_lib.panels.widgets import LivePanel, point_budget

#: The colours of x, y, z (and of roll, pitch, yaw) in every flight panel.
AXIS_COLORS = ("tab:red", "tab:green", "tab:blue")


def log_axis(ax, low, high, *, every=1, label="{:.0e}"):
    """A log y axis on [low, high] with a tick every ``every`` decades, labelled ``label.format(value)``
    (plain text: mathtext tick labels are slow to draw) and no minor ticks."""
    ax.set_yscale("log")
    ax.set_ylim(low, high)
    ax.yaxis.set_major_locator(ticker.FixedLocator(10.0 ** np.arange(np.log10(low), np.log10(high) + 0.5, every)))
    ax.yaxis.set_major_formatter(ticker.FuncFormatter(lambda value, _: label.format(value)))
    ax.yaxis.set_minor_locator(ticker.NullLocator())


class FlightPanel(LivePanel):
    """A :class:`~multirotor_lib.panels.widgets.LivePanel` that flies: a subclass implements
    ``fly(settings) -> (flight, status text)``, ``_build_figure()`` and ``_draw(flight, settings)``.

    ``max_points`` is each line's point budget; the other arguments go to ``LivePanel``.
    """

    def __init__(self, controls, *, max_points, figsize, dpi=80, columns=None, texts=("status",)):
        self.max_points = point_budget(max_points)
        self.flight = None
        super().__init__(controls, figsize=figsize, dpi=dpi, columns=columns, texts=texts)

    def _time_axes(self, rows):
        """``rows`` x 2 axes on the live figure sharing their time axis (``self.axes``); no lines yet."""
        self.axes = self.live.figure.subplots(rows, 2, sharex=True)
        self.lines = {}
        return self.axes

    def fly(self, settings):
        """``(flight, status text)`` for ``settings`` (the controls' values by name)."""
        raise NotImplementedError

    def _draw(self, flight, settings):
        """Put ``flight`` on the lines and show the picture."""
        raise NotImplementedError

    def redraw(self, settings):
        """Fly ``settings``, keep and draw the flight, show its status; returns the flight."""
        flight, status = self.fly(settings)
        self.flight = flight
        self._draw(flight, settings)
        self.status.value = f"<b>{html.escape(status)}</b>"   # "|p| < 1000 m" is text, not a tag
        return flight

"""Slider helpers, a quickly redrawn figure and the live panel the notebooks' interactive sections share.

Every slider is created with ``continuous_update=False``: a simulation re-runs
when the slider is released, not on every pixel. Labels use the course's
notation with the unit, e.g. ``slider(50, 1, 200, 1, "K_p,xy", "1/s²")``.
:class:`LiveFigure` is the figure of the panels that must answer a slider quickly.

>>> s = slider(1.0, 0.1, 5.0, 0.1, "ω_c", "rad/s")
>>> s.continuous_update, s.value
(False, 1.0)
"""
import html
import io
import math
import numbers

import ipywidgets as widgets
import numpy as np
import PIL.Image
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

_STYLE = {"description_width": "initial"}
#: JPEG quality of a live figure's picture (with full-resolution colour, no chroma subsampling).
PICTURE_QUALITY = 92
_LAYOUT = {"width": "420px"}


def _label(description, unit):
    return f"{description} [{unit}]" if unit else description


def _check_range(value, min, max, step, description):
    if not min < max:
        raise ValueError(f"slider {description!r}: min ({min}) must be below max ({max})")
    if not min <= value <= max:
        raise ValueError(f"slider {description!r}: value {value} outside [{min}, {max}]")
    if step <= 0:
        raise ValueError(f"slider {description!r}: step must be positive, got {step}")


def slider(value, min, max, step, description, unit="", *, readout_format=".3g"):
    """A float slider that fires on release; ``description`` in course notation, ``unit`` shown in brackets."""
    _check_range(value, min, max, step, description)
    return widgets.FloatSlider(value=value, min=min, max=max, step=step,
                               description=_label(description, unit), continuous_update=False,
                               readout_format=readout_format, style=_STYLE, layout=_LAYOUT)


def log_slider(value, min, max, description, unit="", *, base=10, step=0.05):
    """A logarithmic float slider (``min``/``max`` are values, not exponents) that fires on release."""
    import math
    if not 0 < min < max:
        raise ValueError(f"slider {description!r}: need 0 < min < max for a log slider, got {min}, {max}")
    _check_range(value, min, max, step, description)
    return widgets.FloatLogSlider(value=value, base=base, min=math.log(min, base), max=math.log(max, base),
                                  step=step, description=_label(description, unit),
                                  continuous_update=False, readout_format=".3g",
                                  style=_STYLE, layout=_LAYOUT)


def int_slider(value, min, max, description, unit="", *, step=1):
    """An integer slider that fires on release."""
    _check_range(value, min, max, step, description)
    return widgets.IntSlider(value=value, min=min, max=max, step=step,
                             description=_label(description, unit), continuous_update=False,
                             style=_STYLE, layout=_LAYOUT)


def choice_slider(value, options, description, unit=""):
    """A slider over a few chosen values (e.g. orders 1-8, then 10, 12, ..., 100) that fires on
    release: each step is one option, so a person can hit each one."""
    options = list(options)
    if value not in options:
        raise ValueError(f"slider {description!r}: value {value!r} is not one of the options {options}")
    return widgets.SelectionSlider(options=[(f"{o:g}" if isinstance(o, float) else str(o), o) for o in options],
                                   value=value, description=_label(description, unit), continuous_update=False,
                                   style=_STYLE, layout=_LAYOUT)


def dropdown(options, value, description):
    """A drop-down menu; ``options`` a list of labels or of (label, value) pairs."""
    return widgets.Dropdown(options=options, value=value, description=description,
                            style=_STYLE, layout=_LAYOUT)


def set_controls(controls, settings, callback, *, what="settings"):
    """Set several controls (name -> widget) to ``settings`` (name -> value) without firing
    ``callback`` once per control: a panel then recomputes once, after all have moved."""
    unknown = set(settings) - set(controls)
    if unknown:
        raise TypeError(f"unknown {what} {sorted(unknown)}; expected some of {list(controls)}")
    for control in controls.values():
        control.unobserve(callback, names="value")
    try:
        for name, value in settings.items():
            controls[name].value = value
    finally:
        for control in controls.values():
            control.observe(callback, names="value")


class LiveFigure:
    """A figure drawn once and then only its changing lines again, shown as an ``ipywidgets.Image``.

    Make the axes on ``live.figure``; plot the lines that change with ``live.plot(ax, ...)`` and
    mark other changing artists with :meth:`track` (the rest, e.g. a reference drawn dashed, is
    static); after setting new data, widen or narrow the axes
    with :meth:`fit_limits` and call :meth:`show`. When no limits moved, the saved background
    (axes, ticks, labels, legends: the slow part of a redraw) is pasted and only the live lines are
    drawn over it; otherwise the whole figure is drawn once more. ``live.picture`` is the picture
    shown: a JPEG (encoded in a few milliseconds, where a PNG of the same figure takes 15-30 ms on a
    2-core laptop) at a quality that keeps thin lines and small text clean (:data:`PICTURE_QUALITY`).
    :meth:`fit_time_axis` keeps a time axis through most changes of a flight's length.
    """

    def __init__(self, *, figsize, dpi=80):
        self.figure = Figure(figsize=figsize, dpi=dpi, layout="constrained")
        self.canvas = FigureCanvasAgg(self.figure)
        # shown at its own pixel size (a VBox would stretch it to the cell's width), shrunk on a
        # narrow screen
        self.image = widgets.Image(format="jpeg", layout=widgets.Layout(
            width=f"{round(figsize[0] * dpi)}px", max_width="100%", height="auto"))
        self.picture = None
        self.live_artists = []
        self._background = None
        self._legends = []
        self._limits_moved = False
        self._y_limits_moved = False

    def plot(self, ax, *args, **kwargs):
        """``ax.plot(...)`` for a line whose data will change; returns the line."""
        lines = ax.plot(*args, **kwargs)
        self.live_artists.extend(lines)
        return lines[0] if len(lines) == 1 else lines

    def track(self, *artists):
        """Mark other artists (bars, a marker line) as changing: they are redrawn like the live lines."""
        self.live_artists.extend(artists)
        return artists

    def fit_limits(self, ax, which, low, high, *, exact=False, margin=0.08, min_span=0.0):
        """Fit an axis to data in [low, high]: keep its limits while the data fit inside and fill
        over a third of it, else set [low, high] plus ``margin`` (a fraction of the span) each side.

        ``min_span`` keeps a nearly constant signal (e.g. a zero torque's noise) from zooming in
        on every update; ``exact`` sets exactly [low, high] when they differ from the current
        limits. Keeping the limits is what lets :meth:`show` reuse the background.
        """
        current = ax.get_xlim() if which == "x" else ax.get_ylim()
        if exact:
            keep, want = np.allclose(current, (low, high)), (low, high)
        else:
            span = max(high - low, min_span, 1e-9 * max(1.0, abs(high)), 1e-12)
            width = current[1] - current[0]
            keep = current[0] <= low and high <= current[1] and width / 3 < span and width >= min_span
            middle = 0.5 * (low + high)
            want = (middle - (0.5 + margin) * span, middle + (0.5 + margin) * span)
        if not keep:
            (ax.set_xlim if which == "x" else ax.set_ylim)(*want)
            self._limits_moved = True
            self._y_limits_moved |= which != "x"

    def show(self, *, full=False):
        """Render (quickly when nothing but the live lines changed) and put the PNG in ``self.image``."""
        canvas = self.canvas
        if full or self._limits_moved or self._background is None:
            for artist in self.live_artists:
                artist.set_visible(False)
            # the layout is solved again only on a full draw where y limits moved (they may bring
            # wider tick labels or an offset text; new x limits leave the margins as they are)
            relayout = full or self._y_limits_moved or self._background is None
            self.figure.set_layout_engine("constrained" if relayout else "none")
            canvas.draw()
            self.figure.set_layout_engine("none")
            self._background = canvas.copy_from_bbox(self.figure.bbox)
            # legends do not change either: their pixels are pasted back over the new lines
            self._legends = [canvas.copy_from_bbox(legend.get_window_extent())
                             for legend in (*(ax.get_legend() for ax in self.figure.axes), *self.figure.legends)
                             if legend is not None]
            for artist in self.live_artists:
                artist.set_visible(True)
            self._limits_moved = self._y_limits_moved = False
        canvas.restore_region(self._background)
        for artist in self.live_artists:
            artist.axes.draw_artist(artist)
        for legend in self._legends:
            canvas.restore_region(legend)
        buffer = io.BytesIO()
        rgba = PIL.Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
        rgba.convert("RGB").save(buffer, format="jpeg", quality=PICTURE_QUALITY, subsampling=0)
        self.picture = buffer.getvalue()
        self.image.value = self.picture
        return self.picture

    @property
    def png(self):
        """The picture shown (:attr:`picture`; the name from when it was a PNG)."""
        return self.picture

    def fit_time_axis(self, ax, t_end, *, fill=0.7):
        """Set the x axis to [0, T] for data ending at ``t_end`` [s]: the current axis is kept while it
        starts at 0, reaches ``t_end`` and ``t_end`` fills at least ``fill`` of it; otherwise T is the
        first of 1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 (times a power of ten) at or above ``t_end``. A flight a
        little longer or shorter then keeps the axis, and its redraw is a quick one (a new length used
        to redraw the whole figure at every step)."""
        if not t_end > 0:
            raise ValueError(f"t_end must be positive, got {t_end!r}")
        low, high = ax.get_xlim()
        if low == 0.0 and fill * high <= t_end <= high:
            return
        decade = 10.0 ** np.floor(np.log10(t_end))
        top = next(m * decade for m in (1, 1.5, 2, 2.5, 3, 4, 5, 6, 8, 10) if m * decade >= t_end * (1 - 1e-12))
        self.fit_limits(ax, "x", 0.0, top, exact=True)


def _same(a, b):
    """Equal, NaN included (a NaN control is not at its last good NaN-free value)."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    try:
        return bool(a == b)
    except Exception:
        return a is b


class LivePanel:
    """What the notebooks' live panels share: named ``controls`` that call :meth:`update` when
    released, text lines, and a :class:`LiveFigure` ``live`` that :meth:`redraw` fills.

    A subclass sets what its :meth:`redraw` needs, then calls ``super().__init__(controls, ...)``,
    which makes the text widgets named in ``texts`` (an ``ipywidgets.HTML`` each, unless the
    subclass made that attribute already), the :class:`LiveFigure`, the figure
    (``_build_figure()``), connects the controls (``_connect()``), lays out ``self.widget``
    (``_layout()``: the controls in ``columns`` of names, the texts, the picture) and draws the
    first picture with :meth:`update`. The subclass implements ``redraw(settings)``, which
    recomputes from the controls' values, draws and returns what it computed.

    A value the panel cannot draw (a NaN or an inf set from code, which ipywidgets' clamping lets
    through; a duration off the sample grid; anything ``redraw`` raises) never sticks: the status
    line says which value was refused and why, every control goes back to the last values that
    drew, and the next valid move draws again. From a slider the error is shown only there; from
    :meth:`update` it is also raised.
    """

    #: How an unknown name passed to :meth:`update` is described in the error.
    setting_kind = "settings"

    def __init__(self, controls, *, figsize, dpi=80, columns=None, texts=("status",)):
        self.controls = controls
        self.texts = tuple(texts)
        for name in self.texts:
            if not hasattr(self, name):
                setattr(self, name, widgets.HTML())
        self.columns = [list(controls)] if columns is None else [list(column) for column in columns]
        placed = [name for column in self.columns for name in column]
        if sorted(placed) != sorted(controls):
            raise ValueError(f"columns must place each control once: got {placed} for {list(controls)}")
        self.live = LiveFigure(figsize=figsize, dpi=dpi)
        self._build_figure()
        self._connect()
        self.widget = self._layout()
        self.update()

    def _build_figure(self):
        """Make the axes and the live artists on ``self.live.figure`` (a subclass's figure)."""

    def _layout(self):
        boxes = [widgets.VBox([self.controls[name] for name in column]) for column in self.columns]
        controls = boxes[0] if len(boxes) == 1 else widgets.HBox(boxes)
        return widgets.VBox([controls, *(getattr(self, name) for name in self.texts), self.live.image])

    def _connect(self):
        for control in self.controls.values():
            control.observe(self._on_change, names="value")

    def _on_change(self, change):
        if self._reverting:
            return
        try:
            self.update()
        except Exception:       # shown in the status line by _recompute; a slider has no caller to raise to
            pass

    @property
    def picture(self):
        """The picture currently shown (JPEG bytes, :attr:`LiveFigure.picture`)."""
        return self.live.picture

    png = picture        #: the name from when the picture was a PNG

    def settings(self):
        """The controls' current values, by name."""
        return {name: control.value for name, control in self.controls.items()}

    _reverting = False         #: True while the controls go back to the last values that drew
    _drawn_settings = None     #: the controls' values of the last picture drawn

    def update(self, **settings):
        """Move the controls to ``settings`` (if given), recompute and redraw; returns what was computed."""
        set_controls(self.controls, settings, self._on_change, what=self.setting_kind)
        return self._recompute()

    def _recompute(self):
        """:meth:`redraw` with the controls' values; on an error, the status says so, the controls go back to
        the last values that drew, and the error is raised."""
        settings = self.settings()
        try:
            for name, value in settings.items():
                if isinstance(value, float) and not math.isfinite(value):
                    raise ValueError(f"{name} must be a finite number, got {value}")
            result = self.redraw(dict(settings))
        except Exception as error:
            good = self._drawn_settings
            if good is not None:
                self._revert(good)
            self._show_problem(error, settings, good)
            raise
        self._drawn_settings = self.settings()
        return result

    def _revert(self, good):
        self._reverting = True
        try:
            for name, value in good.items():
                if not _same(self.controls[name].value, value):
                    self.controls[name].value = value
        finally:
            self._reverting = False

    def _show_problem(self, error, settings, good):
        moved = [name for name, value in settings.items() if good is None or not _same(value, good[name])]
        what = ", ".join(f"{name} = {settings[name]!r}" for name in moved) or "these settings"
        back = "; the controls are back at the last values that drew" if good is not None else ""
        self.status.value = (f"<b style='color:#b00020'>{html.escape(what)} refused: "
                             f"{html.escape(str(error))}{back}.</b>")

    def redraw(self, settings):
        raise NotImplementedError


def point_budget(value, name="max_points"):
    """``value`` checked as a whole number of plotted points per line, at least 2."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a whole number of points per line (>= 2), got {value!r}")
    if not (np.isfinite(value) and value == int(value) and value >= 2):
        raise ValueError(f"{name} must be a whole number of points per line (>= 2), got {value!r}")
    return int(value)

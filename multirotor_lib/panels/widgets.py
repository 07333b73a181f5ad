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
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.text import Text
from matplotlib.transforms import Bbox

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
    drawn over it; otherwise the whole figure is drawn once more, with the axes where the constrained
    layout put them as long as the labels still fit (:meth:`_draw_background`). ``live.picture`` is the picture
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
        self._moved_axes = set()     # the axes whose limits fit_limits moved since the last show
        self._solved = None     # (geometry, axes -> room [px]) of the last solved layout
        self._margins = {}      # axes -> the widest (left, bottom, right, top) [px] its decorations reached
        #: Full draws that solved the constrained layout, and those that kept the solved one; draws
        #: of only the axes whose limits moved (:meth:`_redraw_moved_axes`).
        self.layout_solves = self.layout_solves_skipped = self.axes_redraws = 0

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
            shared = ax.get_shared_x_axes() if which == "x" else ax.get_shared_y_axes()
            self._moved_axes.update(shared.get_siblings(ax))

    @property
    def _limits_moved(self):
        """True when some axes must be drawn again (:meth:`fit_limits` moved its limits, or :meth:`mark_changed`)."""
        return bool(self._moved_axes)

    def mark_changed(self, *axes):
        """Say that ``axes`` changed beyond their live artists (cleared and drawn anew, new limits set
        by hand): :meth:`show` draws them again (only them, while the layout fits)."""
        self._moved_axes.update(axes)

    def show(self, *, full=False, relayout=False):
        """Render (quickly when nothing but the live lines changed) and put the picture in ``self.image``.

        ``full`` draws the whole figure again (a panel that rebuilt its axes' content); ``relayout``
        also solves the constrained layout again, which a full draw does only when it must (see
        :meth:`_draw_background`).
        """
        canvas = self.canvas
        if full or relayout or self._limits_moved or self._background is None:
            for artist in self.live_artists:
                artist.set_visible(False)
            if full or relayout or self._background is None or not self._redraw_moved_axes():
                self._draw_background(relayout=relayout)
            self._background = canvas.copy_from_bbox(self.figure.bbox)
            # legends do not change either: their pixels are pasted back over the new lines
            self._legends = [canvas.copy_from_bbox(legend.get_window_extent())
                             for legend in self._all_legends()]
            for artist in self.live_artists:
                artist.set_visible(True)
            self._moved_axes = set()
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

    #: How far [px] an axes' decorations may reach past where they reached when the layout was solved.
    LAYOUT_TOLERANCE = 1.0

    def _all_legends(self):
        return [legend for legend in (*(ax.get_legend() for ax in self.figure.axes), *self.figure.legends)
                if legend is not None]

    def _geometry(self):
        """What a solved layout is valid for: the figure's size and resolution and its axes."""
        return (tuple(self.figure.get_size_inches()), self.figure.dpi, tuple(map(id, self.figure.axes)))

    def _draw_background(self, *, relayout=False):
        """Draw the whole figure, solving the constrained layout only when the solved one may not do.

        The constrained layout is solved once per figure geometry (size, resolution, axes), and the
        room it left each axes is remembered: the axes with its decorations (tick labels, axis
        labels, offset texts, titles, legends, texts: :meth:`_decorations`). A later full draw (new
        limits, a rebuilt axes) keeps the axes where they are and checks what it drew: while each
        axes' decorations lie inside its room (give or take :data:`LAYOUT_TOLERANCE`), nothing can
        be cut at the figure's edge or run into a neighbour, since the layout kept the rooms apart.
        Otherwise (wider tick labels, a new offset text) the layout is solved again, making room for
        the widest decorations each axes has had on each side since the first solve (an invisible
        :class:`_Room` artist stands for them), and the figure drawn once more: after a few menu
        switches every setting fits and no switch solves again. Solving is about 60 % of a
        whole-figure draw. Narrower labels keep the wider margins: the picture then has some more
        white space than a panel built at those settings.
        """
        canvas, figure = self.canvas, self.figure
        for ax in figure.axes:
            for axis in ax._axis_map.values():
                _record_tick_labels(axis)
        geometry = self._geometry()
        if relayout or self._solved is None or self._solved[0] != geometry:
            self._margins = {}
        else:
            figure.set_layout_engine("none")
            canvas.draw()
            boxes, rooms = self._decorations(), self._solved[1]
            if all(key in rooms and _inside(box, rooms[key], self.LAYOUT_TOLERANCE) for key, box in boxes.items()):
                self.layout_solves_skipped += 1
                return
            self._widen_margins(boxes, spare=self.LAYOUT_SPARE)
        # one solve seldom settles an axes of fixed aspect (01's top view: its title and x label were
        # cut in the first picture): solve again, with room for what the last solve drew, until it fits
        for _ in range(self.LAYOUT_SOLVES):
            keepers = [_Room(ax, margins) for ax, margins in self._margins.items()]
            figure.set_layout_engine("constrained")
            try:
                canvas.draw()
            finally:
                figure.set_layout_engine("none")
                for keeper in keepers:
                    keeper.remove()
            self.layout_solves += 1
            boxes = self._decorations()
            self._widen_margins(boxes)
            rooms = {key: self._room(key, box) for key, box in boxes.items()}
            if _apart(rooms, self.figure.bbox, 0.0):
                break
        self._solved = (geometry, rooms)

    #: Room [pt] added on a side whose labels outgrew it (about a digit of 10 pt text), so that the
    #: next slightly wider label fits without solving again.
    LAYOUT_SPARE = 6.0

    #: At most this many solves of the constrained layout in one draw.
    LAYOUT_SOLVES = 3

    def _room(self, key, box):
        """The room the layout leaves ``key`` (an axes: its frame widened by its margins; a figure's
        legend or title: its box)."""
        if key not in self._margins:
            return box
        frame = key.get_window_extent(self.canvas.get_renderer())
        left, bottom, right, top = self._margins[key]
        return Bbox([[frame.x0 - left, frame.y0 - bottom], [frame.x1 + right, frame.y1 + top]])

    def _redraw_moved_axes(self):
        """Draw again only the axes whose limits :meth:`fit_limits` moved, over the saved background;
        False (nothing done that counts) when the figure must be drawn whole.

        With the layout kept, each axes keeps its room, and no other axes draws there: the room is
        cleared to the figure's colour and the axes drawn into it. 02's controller menu moves two or
        three of its four axes, most often. Axes sharing pixels with a moved one (a twin, an inset)
        are drawn again with it, in the figure's order (the instructor view's u_T axis and its twin
        |τ|). Not when the new labels outgrow the room (then the layout is solved again in a whole
        draw), nor when every axes would be drawn.
        """
        solved = self._solved
        if not self._moved_axes or solved is None or solved[0] != self._geometry():
            return False
        rooms, everything = solved[1], self.figure.axes
        group, grew = set(self._moved_axes), True
        while grew:             # with every axes that shares pixels with one in the group
            more = {other for other in everything for ax in group
                    if other not in group and _overlap(ax.bbox, other.bbox) > 0}
            group |= more
            grew = bool(more)
        if len(group) == len(everything) or any(ax not in rooms for ax in group):
            return False
        moved = sorted(group, key=lambda a: (a.get_zorder(), everything.index(a)))   # as the figure draws
        canvas = self.canvas
        canvas.restore_region(self._background)
        pixels = np.asarray(canvas.buffer_rgba())
        height, width = pixels.shape[:2]
        face = np.round(255 * np.array(to_rgba(self.figure.get_facecolor()))).astype(np.uint8)
        for ax in moved:
            room = rooms[ax]
            x0, x1 = max(0, math.floor(room.x0)), min(width, math.ceil(room.x1))
            r0, r1 = max(0, height - math.ceil(room.y1)), min(height, height - math.floor(room.y0))
            pixels[r0:r1, x0:x1] = face
        renderer = canvas.get_renderer()
        for ax in moved:
            for axis in ax._axis_map.values():
                _record_tick_labels(axis)
            ax.draw(renderer)
        boxes = self._decorations(moved)
        if not all(_inside(boxes[ax], rooms[ax], self.LAYOUT_TOLERANCE) for ax in moved if ax in boxes):
            return False
        self.axes_redraws += 1
        return True

    def _widen_margins(self, boxes, *, spare=0.0):
        """Widen each axes' remembered margins (left, bottom, right, top) [px] to ``boxes``' reach;
        a side that outgrew its margin gets ``spare`` [pt] more (room for a digit more next time)."""
        renderer = self.canvas.get_renderer()
        spare = spare * self.figure.dpi / 72.0
        for ax, box in boxes.items():
            if not isinstance(ax, Axes):
                continue
            frame = ax.get_window_extent(renderer)
            reach = (frame.x0 - box.x0, frame.y0 - box.y0, box.x1 - frame.x1, box.y1 - frame.y1)
            old = self._margins.get(ax, (0.0, 0.0, 0.0, 0.0))
            self._margins[ax] = tuple(max(0.0, a, b + spare if b > a + self.LAYOUT_TOLERANCE else b)
                                      for a, b in zip(old, reach))

    def _decorations(self, axes=None):
        """Each visible axes' box in pixels (of ``axes``, default all, and the figure's legends and
        titles): the axes with what the layout makes room for around it, as in the last draw (its
        tick labels as drawn, recorded by :func:`_record_tick_labels`)."""
        renderer = self.canvas.get_renderer()
        boxes = {}
        for ax in (self.figure.axes if axes is None else axes):
            if not ax.get_visible():
                continue
            parts = [ax.get_window_extent(renderer)]
            if ax.axison:
                for axis in ax._axis_map.values():
                    if not axis.get_visible():
                        continue
                    drawn = getattr(axis, "_live_tick_boxes", None)
                    if drawn is None:       # not recorded (another matplotlib): ask the axis
                        box = axis.get_tightbbox(renderer, for_layout_only=True)
                        parts += [box] if box is not None else []
                        continue
                    parts += [*drawn[0], *drawn[1]]
                    if axis.offsetText.get_visible() and axis.offsetText.get_text():
                        parts.append(axis.offsetText.get_window_extent(renderer))
                    if axis.label.get_visible() and axis.label.get_text():
                        # as constrained layout does: a label's length is not its to make room for
                        parts.append(_collapsed(axis.label.get_window_extent(renderer),
                                                "x" if axis.axis_name == "x" else "y"))
            for title in (ax.title, ax._left_title, ax._right_title):
                if title.get_visible() and title.get_text():
                    parts.append(_collapsed(title.get_window_extent(renderer), "x"))
            titles = (ax.title, ax._left_title, ax._right_title)
            for child in ax.get_children():     # texts placed by the panel, the legend
                if not isinstance(child, (Text, Legend)) or any(child is title for title in titles):
                    continue
                if child.get_visible() and child.get_in_layout() and not (isinstance(child, Text)
                                                                          and not child.get_text()):
                    parts.append(child.get_window_extent(renderer))
            parts = [b for b in parts if np.isfinite(b.bounds).all() and (b.width > 0 or b.height > 0)]
            boxes[ax] = Bbox.union(parts)
        figure = self.figure
        for artist in () if axes is not None else (*figure.legends, *(getattr(figure, name, None) for name in ("_suptitle", "_supxlabel", "_supylabel"))):
            if artist is not None and artist.get_visible() and not (isinstance(artist, Text) and not artist.get_text()):
                boxes[artist] = artist.get_window_extent(renderer)
        return boxes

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


def _record_tick_labels(axis):
    """Make ``axis`` keep the boxes of the tick labels it draws (``axis._live_tick_boxes``): the draw
    measures them anyway, and measuring them again after it costs as much as half a draw."""
    original = getattr(type(axis), "_get_ticklabel_bboxes", None)
    if original is None:            # another matplotlib: LiveFigure asks the axis instead
        return
    if "_get_ticklabel_bboxes" not in vars(axis):
        def recording(ticks, renderer=None):
            boxes = original(axis, ticks, renderer)
            axis._live_tick_boxes = boxes
            return boxes
        axis._get_ticklabel_bboxes = recording
    axis._live_tick_boxes = ([], [])     # an axis not drawn this time has none


class _Room(Artist):
    """An artist that draws nothing and stands for ``margins`` [px] (left, bottom, right, top) around
    its axes: the constrained layout leaves that much room, as for the widest labels seen there."""

    def __init__(self, ax, margins):
        super().__init__()
        self.margins = margins
        ax.add_artist(self)
        self.set_clip_on(False)      # not clipped to the axes, so the layout counts it

    def get_window_extent(self, renderer=None):
        box = self.axes.bbox
        left, bottom, right, top = self.margins
        return Bbox([[box.x0 - left, box.y0 - bottom], [box.x1 + right, box.y1 + top]])

    def get_tightbbox(self, renderer=None):
        return self.get_window_extent(renderer)

    def draw(self, renderer):
        pass


def _collapsed(box, along):
    """``box`` one pixel wide (``along="x"``) or high (``"y"``) about its middle."""
    x0, y0, x1, y1 = box.extents
    if along == "x":
        x0 = x1 = 0.5 * (x0 + x1)
        return Bbox([[x0 - 0.5, y0], [x1 + 0.5, y1]])
    y0 = y1 = 0.5 * (y0 + y1)
    return Bbox([[x0, y0 - 0.5], [x1, y1 + 0.5]])


def _inside(box, room, tolerance):
    """True when ``box`` lies inside ``room`` widened by ``tolerance`` [px] each side."""
    return (box.x0 >= room.x0 - tolerance and box.y0 >= room.y0 - tolerance
            and box.x1 <= room.x1 + tolerance and box.y1 <= room.y1 + tolerance)


def _apart(rooms, frame, tolerance):
    """True when every room lies in ``frame`` (the figure) and no two rooms of axes that do not
    share their frame (a twin, an inset) overlap, give or take ``tolerance`` [px]."""
    if not all(_inside(room, frame, tolerance) for room in rooms.values()):
        return False
    axes = [(ax, room) for ax, room in rooms.items() if isinstance(ax, Axes)]
    for k, (a, room_a) in enumerate(axes):
        for b, room_b in axes[k + 1:]:
            if _overlap(a.bbox, b.bbox) > 0:
                continue
            if _overlap(room_a, room_b) > tolerance:
                return False
    return True


def _overlap(a, b):
    """How far [px] boxes ``a`` and ``b`` overlap (the smaller of the two directions; <= 0: apart)."""
    return min(min(a.x1, b.x1) - max(a.x0, b.x0), min(a.y1, b.y1) - max(a.y0, b.y0))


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

    def make_room_for(self, name):
        """Draw the panel once at each option of the menu ``name``, then at its value again, so that
        the figure's layout has room for the labels of every option (:meth:`LiveFigure._draw_background`):
        a student's first visit of an option then does not solve the layout again. Costs one update
        per option, while the panel is built. An option that cannot be drawn is passed over here (its
        visit will say why, in the status line); the menu's own value must draw."""
        control = self.controls[name]
        start = control.value
        for option in control.options:
            value = option[1] if isinstance(option, tuple) else option
            if not _same(value, start):
                try:
                    self.update(**{name: value})
                except Exception:
                    pass
        return self.update(**{name: start})

    def redraw(self, settings):
        raise NotImplementedError


def point_budget(value, name="max_points"):
    """``value`` checked as a whole number of plotted points per line, at least 2."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a whole number of points per line (>= 2), got {value!r}")
    if not (np.isfinite(value) and value == int(value) and value >= 2):
        raise ValueError(f"{name} must be a whole number of points per line (>= 2), got {value!r}")
    return int(value)

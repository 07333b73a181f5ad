"""An animation as one self-contained HTML block: frames drawn quickly, a player that needs no network.

:func:`animation_html` turns a matplotlib ``FuncAnimation`` (e.g. :func:`multirotor_lib.plotting.flight.animate`)
into HTML for a notebook output or the book. Unlike ``FuncAnimation.to_jshtml()``:

* the frames are drawn by blitting: the static part (axes, ticks, labels, the path) is drawn once
  and only the artists the animation's function returns are drawn again per frame, so 120 frames
  cost about what 15 full redraws did;
* the player's buttons are inline SVG (no icon font from a CDN): they show offline, in the book,
  JupyterLab and Voila alike.

:func:`offline_jshtml` gives a page holding matplotlib's own ``to_jshtml()`` player the same
offline icons (the book build applies it to every page).

>>> import matplotlib
>>> matplotlib.use("Agg")
>>> import matplotlib.pyplot as plt
>>> from matplotlib.animation import FuncAnimation
>>> fig, ax = plt.subplots()
>>> line, = ax.plot([], [])
>>> anim = FuncAnimation(fig, lambda k: [line.set_data([0, k], [0, k]) or line], frames=4)
>>> page = animation_html(anim, interval_ms=50)
>>> frame_count(page), "http" in page
(4, False)
>>> jshtml = offline_jshtml(anim.to_jshtml())
>>> "maxcdn" in jshtml, ".fa-play" in jshtml
(False, True)
>>> plt.close(fig)
"""
import base64
import html
import io
import itertools
import re
import uuid

import PIL.Image

#: The player's buttons: (action, title, SVG path in a 16 x 16 box).
BUTTONS = (
    ("first", "First frame", "M3 2h2v12H3zM14 2v12L6 8z"),
    ("previous", "Previous frame", "M3 2h2v12H3zM13 2v12L6 8z"),
    ("play", "Play / pause", "M4 2v12l10-6z"),
    ("next", "Next frame", "M11 2h2v12h-2zM3 2v12l7-6z"),
    ("last", "Last frame", "M11 2h2v12h-2zM2 2v12l8-6z"),
)
#: The pause icon the play button shows while playing.
PAUSE_PATH = "M4 2h3v12H4zM9 2h3v12H9z"


#: Frames are JPEG: encoded in milliseconds (a PNG of the same frame takes 50-100 times longer) and
#: about half a PNG's size; at this quality the lines stay crisp enough for a moving picture.
JPEG_QUALITY = 82


def _jpeg(canvas):
    buffer = io.BytesIO()
    rgba = PIL.Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
    rgba.convert("RGB").save(buffer, format="jpeg", quality=JPEG_QUALITY)
    return "data:image/jpeg;base64," + base64.b64encode(buffer.getvalue()).decode("ascii")


def frames_by_blitting(animation):
    """The frames of ``animation`` (a ``FuncAnimation`` whose function returns the artists it changed)
    as JPEG data URLs, and their size (width, height) in pixels: the figure is drawn once without those artists, then each frame pastes that
    background and draws only them."""
    figure, function = getattr(animation, "_fig", None), getattr(animation, "_func", None)
    if figure is None or function is None:
        raise TypeError(f"animation must be a matplotlib FuncAnimation, got {type(animation).__name__}")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    canvas = FigureCanvasAgg(figure)
    args = getattr(animation, "_args", ()) or ()
    sequence = list(animation.new_frame_seq())
    artists = list(function(sequence[0], *args) or [])
    if not artists:
        raise ValueError("the animation's function must return the artists it changes (as for blit=True)")
    for artist in artists:
        artist.set_visible(False)
    canvas.draw()                              # the layout is solved here, once
    figure.set_layout_engine("none")
    background = canvas.copy_from_bbox(figure.bbox)
    for artist in artists:
        artist.set_visible(True)
    frames = []
    for frame in sequence:
        changed = list(function(frame, *args) or [])
        canvas.restore_region(background)
        for artist in itertools.chain(artists, (a for a in changed if a not in artists)):
            artist.axes.draw_artist(artist)
        frames.append(_jpeg(canvas))
    return frames, canvas.get_width_height()


def _icon(path, *, extra=""):
    return (f"<svg viewBox='0 0 16 16' width='16' height='16' aria-hidden='true' {extra}>"
            f"<path d='{path}' fill='currentColor'/></svg>")


def animation_html(animation, *, interval_ms=None):
    """A ``FuncAnimation`` as HTML: its frames (:func:`frames_by_blitting`) in an ``<img>``, a frame slider
    and first / previous / play-pause / next / last buttons drawn as inline SVG; looping playback at
    ``interval_ms`` per frame (default: the animation's own interval). Needs no network."""
    frames, (width, height) = frames_by_blitting(animation)
    interval = float(interval_ms if interval_ms is not None else getattr(animation, "_interval", 50))
    if not interval > 0:
        raise ValueError(f"interval_ms must be positive, got {interval_ms!r}")
    key = "mr" + uuid.uuid4().hex[:12]
    buttons = "".join(
        f"<button type='button' title='{title}' aria-label='{title}' data-action='{action}' "
        f"style='width:34px;height:28px;margin:0 2px;display:inline-flex;align-items:center;justify-content:center'>"
        f"{_icon(path, extra=f'data-icon={action}')}</button>" for action, title, path in BUTTONS)
    frames_js = ",".join(f'"{f}"' for f in frames)
    return f"""<div class="mr-player" id="{key}" style="display:inline-block;text-align:center">
<img alt="animation frame" src="{frames[0]}" width="{width}" height="{height}" style="max-width:100%;height:auto">
<div><input type="range" min="0" max="{len(frames) - 1}" value="0" aria-label="frame" style="width:{min(width, 420)}px"></div>
<div class="mr-player-buttons">{buttons}<span class="mr-player-time" style="margin-left:8px;font:12px monospace">1/{len(frames)}</span></div>
<script>
(function() {{
  const root = document.getElementById("{key}");
  if (!root || root.dataset.ready) return;
  root.dataset.ready = "1";
  const frames = [{frames_js}];
  const img = root.querySelector("img"), slider = root.querySelector("input"),
        label = root.querySelector(".mr-player-time"), play = root.querySelector("[data-action=play] path");
  let k = 0, timer = null;
  const show = (i) => {{ k = (i + frames.length) % frames.length; img.src = frames[k]; slider.value = k;
                         label.textContent = (k + 1) + "/" + frames.length; }};
  const stop = () => {{ if (timer) clearInterval(timer); timer = null; play.setAttribute("d", "{BUTTONS[2][2]}"); }};
  const actions = {{
    first: () => {{ stop(); show(0); }}, last: () => {{ stop(); show(frames.length - 1); }},
    previous: () => {{ stop(); show(k - 1); }}, next: () => {{ stop(); show(k + 1); }},
    play: () => {{ if (timer) {{ stop(); return; }}
                  play.setAttribute("d", "{PAUSE_PATH}"); timer = setInterval(() => show(k + 1), {interval:g}); }},
  }};
  root.querySelectorAll("button").forEach(b => b.addEventListener("click", () => actions[b.dataset.action]()));
  slider.addEventListener("input", () => {{ stop(); show(Number(slider.value)); }});
}})();
</script>
</div>"""


def frame_count(page):
    """How many frames the :func:`animation_html` blocks in ``page`` hold (for checks)."""
    return sum(block.split("];", 1)[0].count('"data:image/') for block in page.split("const frames = [")[1:])


#: matplotlib's ``to_jshtml()`` player loads its button icons (Font Awesome 4) from this CDN.
MATPLOTLIB_ICON_FONT = re.compile(r'<link rel="stylesheet"\s+href="https://maxcdn\.bootstrapcdn\.com/font-awesome/[^"]*">')
#: The icons that player uses, as SVG paths in a 16 x 16 box (drawn here, not taken from the font).
_JSHTML_ICONS = {
    "play": "M4 2v12l10-6z", "pause": PAUSE_PATH, "step-forward": "M11 2h2v12h-2zM3 2v12l7-6z",
    "step-backward": "M3 2h2v12H3zM13 2v12L6 8z", "fast-forward": "M1 2v12l7-6zM8 2v12l7-6z",
    "fast-backward": "M15 2v12L8 8zM8 2v12L1 8z", "plus": "M7 2h2v5h5v2H9v5H7V9H2V7h5z",
    "minus": "M2 7h12v2H2z",
}


def offline_jshtml(page):
    """``page`` (HTML) with matplotlib's ``to_jshtml()`` icon font from a CDN replaced by inline CSS
    icons (SVG masks): its player's buttons then show with no network."""
    def mask(path):
        svg = f"<svg xmlns='http://www.w3.org/2000/svg' viewBox='0 0 16 16'><path d='{path}'/></svg>"
        return 'url("data:image/svg+xml,' + svg.replace("<", "%3C").replace(">", "%3E").replace("#", "%23") + '")'
    rules = "".join(f".anim-buttons .fa-{name}{{-webkit-mask-image:{mask(path)};mask-image:{mask(path)}}}"
                    for name, path in _JSHTML_ICONS.items())
    style = ("<style>.anim-buttons .fa{display:inline-block;width:14px;height:14px;vertical-align:middle;"
             "background-color:currentColor;-webkit-mask-repeat:no-repeat;mask-repeat:no-repeat;"
             "-webkit-mask-position:center;mask-position:center}"
             ".anim-buttons .fa-flip-horizontal{transform:scaleX(-1)}" + rules + "</style>")
    return MATPLOTLIB_ICON_FONT.sub(lambda _: style, page)

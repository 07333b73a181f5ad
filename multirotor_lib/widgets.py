"""Slider helpers for the notebooks' interactive sections.

Every slider is created with ``continuous_update=False``: a simulation re-runs
when the slider is released, not on every pixel. Labels use the course's
notation with the unit, e.g. ``slider(50, 1, 200, 1, "K_p,xy", "1/s²")``.

>>> s = slider(1.0, 0.1, 5.0, 0.1, "ω_c", "rad/s")
>>> s.continuous_update, s.value
(False, 1.0)
"""
import ipywidgets as widgets

_STYLE = {"description_width": "initial"}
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


def dropdown(options, value, description):
    """A drop-down menu; ``options`` a list of labels or of (label, value) pairs."""
    return widgets.Dropdown(options=options, value=value, description=description,
                            style=_STYLE, layout=_LAYOUT)

"""Step-response metrics of an estimate: overshoot [%] and settling time [s] in a relative band.

The definitions are those of python-control's :func:`control.step_info` and of
MATLAB's ``stepinfo`` for a response that starts from 0 (``y_init = 0``):

* overshoot = ``100 (max(sign(y_f) y) - |y_f|) / |y_f|`` (0 if the response never passes y_f);
* settling time = the first time after which ``|y(t) - y_f| < band |y_f|`` for good
  (band 0.01 for "1 %", 0.02 for "2 %").

Both are relative to the final value ``y_f``: a channel whose final value is 0
(no disturbance on it) has no step, and :func:`step_metrics` says so with a
ValueError instead of dividing by zero (python-control itself treats
``yfinal=0`` as "not given", falls back to the last sample and divides by it); :func:`step_metrics_table` marks such a
channel ``None``. A response that has not settled by the end of the record gets
``settling_time = inf`` (python-control would return NaN). A channel that is not finite or
exploded (past :data:`DIVERGENCE_FACTOR` times the wrench it should reach) has no step
metrics either: the table marks it :class:`Diverged`, with where it left the bound.

>>> import numpy as np
>>> t = np.linspace(0.0, 10.0, 10001)
>>> m = step_metrics(t, 1.0 - np.exp(-t), settling_threshold=0.02)
>>> round(m.settling_time, 2), m.overshoot            # ln(50) = 3.91 s
(3.91, 0.0)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from multirotor_lib.checks import real_array

#: A final value smaller than this fraction of the response's peak |y| counts as zero (no step).
ZERO_FINAL_RTOL = 1e-6
#: A channel of :func:`step_metrics_table` whose |y| passes this multiple of the largest final value has
#: diverged (a stable estimator's output stays within a few times its input: the Butterworth filters'
#: l1 norms stay below 10 up to order 150).
DIVERGENCE_FACTOR = 1e3


@dataclass(frozen=True)
class StepMetrics:
    """Metrics of one step response: ``overshoot`` [%], ``settling_time`` [s] (inf: not settled)."""

    final_value: float
    overshoot: float
    settling_time: float
    rise_time: float
    peak: float
    peak_time: float
    settling_threshold: float

    @property
    def settled(self) -> bool:
        """True when the response stays within the band before the record ends."""
        return bool(np.isfinite(self.settling_time))


@dataclass(frozen=True)
class Diverged:
    """A channel with no step metrics because it blew up: first at ``time`` [s], where it was ``value``
    (NaN, inf, or past ``limit``)."""

    channel: int
    time: float
    value: float
    limit: float

    def __str__(self):
        what = "not finite" if not np.isfinite(self.value) else f"|y| = {abs(self.value):.3g} > {self.limit:.3g}"
        return f"channel {self.channel} diverged at t = {self.time:.3f} s ({what})"


def _threshold(value):
    value = float(value)
    if not 0.0 < value < 1.0:
        raise ValueError(f"settling_threshold must be a fraction in (0, 1), e.g. 0.01 for 1 %, got {value}")
    return value


def has_step(y, final_value=None):
    """True when the response's final value is not (numerically) zero, so relative metrics exist."""
    y = real_array(y, "y")
    y_f = float(y[-1]) if final_value is None else float(final_value)
    return abs(y_f) > ZERO_FINAL_RTOL * max(float(np.max(np.abs(y))), abs(y_f))


def _times(t):
    """``t`` as a float array, checked 1-D and strictly increasing (sample times [s])."""
    t = real_array(t, "t")
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"t must be a 1-D array of >= 2 sample times [s], got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError("t must be finite (sample times [s])")
    steps = np.diff(t)
    if not np.all(steps > 0):
        k = int(np.flatnonzero(~(steps > 0))[0])
        raise ValueError(f"t must be strictly increasing (sample times [s]), got t[{k}] = {t[k]:g} "
                         f"followed by t[{k + 1}] = {t[k + 1]:g}")
    return t


def step_metrics(t, y, *, final_value=None, settling_threshold=0.01):
    """Overshoot and settling time of the response ``y`` (N,) at times ``t`` (N,) [s].

    ``final_value`` defaults to the last sample (as stepinfo/step_info do); pass
    the known value (e.g. the applied disturbance) when the response may not
    have settled. ``settling_threshold`` is the band as a fraction (0.01 = 1 %).
    Uses :func:`control.step_info`. Raises ValueError when the final value is 0.
    """
    import control

    t = real_array(t, "t")
    y = real_array(y, "y")
    if t.ndim != 1 or y.shape != t.shape or t.size < 2:
        raise ValueError(f"t and y must be 1-D arrays of the same length >= 2, got {t.shape} and {y.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise ValueError("t and y must be finite (a diverged estimate has no step metrics)")
    t = _times(t)
    threshold = _threshold(settling_threshold)
    y_f = float(y[-1]) if final_value is None else float(final_value)
    if not np.isfinite(y_f):
        raise ValueError(f"final_value must be finite, got {y_f}")
    if not has_step(y, y_f):
        raise ValueError(f"the final value is {y_f:.3g} (zero): overshoot and settling time are defined "
                         "relative to the step, and this channel has none")
    sign = np.sign(y_f)
    if not np.any(sign * y >= 0.9 * abs(y_f)):
        # step_info needs the 90 % rise point; a response this slow has not risen, let alone settled.
        peak_index = int(np.argmax(np.abs(y)))
        return StepMetrics(y_f, 0.0, np.inf, np.inf, float(abs(y[peak_index])), float(t[peak_index]), threshold)
    info = control.step_info(y, t, yfinal=y_f, SettlingTimeThreshold=threshold)
    settling = info["SettlingTime"]
    return StepMetrics(final_value=y_f, overshoot=float(info["Overshoot"]),
                       settling_time=float(settling) if np.isfinite(settling) else np.inf,
                       rise_time=float(info["RiseTime"]), peak=float(info["Peak"]),
                       peak_time=float(info["PeakTime"]), settling_threshold=threshold)


def _diverged(t, Y, limit):
    """:class:`Diverged` per column that has a non-finite sample or one past ``limit``, else None."""
    out = []
    for j in range(Y.shape[1]):
        bad = ~(np.abs(Y[:, j]) <= limit)                # NaN compares False: counted as bad
        k = int(np.argmax(bad))
        out.append(Diverged(j, float(t[k]), float(Y[k, j]), float(limit)) if bad[k] else None)
    return out


def step_metrics_table(t, Y, *, final_values=None, settling_threshold=0.01):
    """:func:`step_metrics` of each column of ``Y`` (N, n): a :class:`StepMetrics`, ``None`` for a channel
    with no step, or :class:`Diverged` for one that is not finite or passes :data:`DIVERGENCE_FACTOR`
    times the largest |final value| (the median |Y| when ``final_values`` is not given).

    ``final_values`` (n,) defaults to the last row of ``Y``. Returns a list of n entries.

    >>> t = np.arange(0.0, 3.0, 1e-3)
    >>> blown = np.where(t < 2.0, 1 - np.exp(-5 * t), np.nan)
    >>> print(step_metrics_table(t, np.column_stack([1 - np.exp(-5 * t), blown]), final_values=[1, 1])[1])
    channel 1 diverged at t = 2.000 s (not finite)
    """
    t = _times(t)
    Y = real_array(Y, "Y")
    if Y.ndim != 2 or Y.shape[0] != t.size:
        raise ValueError(f"Y must have shape (N, channels) with N = {t.size} samples like t, got {Y.shape}")
    if final_values is None:
        finite = np.abs(Y[np.isfinite(Y)])
        scale = float(np.median(finite)) if finite.size else 0.0
        finals = Y[-1]
    else:
        finals = real_array(final_values, "final_values")
        if finals.shape != (Y.shape[1],):
            raise ValueError(f"final_values must have one value per column ({Y.shape[1]}), got shape {finals.shape}")
        if not np.all(np.isfinite(finals)):
            raise ValueError(f"final_values must be finite, got {finals}")
        scale = float(np.max(np.abs(finals)))
    diverged = _diverged(t, Y, DIVERGENCE_FACTOR * scale if scale > 0 else np.inf)
    return [diverged[j] if diverged[j] is not None
            else step_metrics(t, Y[:, j], final_value=finals[j], settling_threshold=settling_threshold)
            if has_step(Y[:, j], finals[j]) else None
            for j in range(Y.shape[1])]


def format_step_table(rows, channels, *, digits=1):
    """Plain-text table of overshoot [%] / settling time [s] per row and channel.

    ``rows``: list of ``(label, [StepMetrics | Diverged | None, ...])``; ``None`` prints as
    "no step", an unsettled response as "> end", a diverged one as "diverged at <t> s".
    """
    def cell(m):
        if m is None:
            return "no step"
        if isinstance(m, Diverged):
            return f"diverged at {m.time:.{max(digits, 3)}f} s"
        settle = f"{m.settling_time:.{digits}f} s" if m.settled else "> end"
        return f"{m.overshoot:.{digits}f} % / {settle}"

    labels = [str(label) for label, _ in rows]
    cells = [[cell(m) for m in metrics] for _, metrics in rows]
    first = max([len("")] + [len(s) for s in labels])
    widths = [max([len(c)] + [len(r[j]) for r in cells]) for j, c in enumerate(channels)]
    lines = [" " * first + " | " + " | ".join(c.rjust(w) for c, w in zip(channels, widths))]
    lines.append("-" * len(lines[0]))
    for label, r in zip(labels, cells):
        lines.append(label.ljust(first) + " | " + " | ".join(c.rjust(w) for c, w in zip(r, widths)))
    return "\n".join(lines)


class StepTable:
    """Overshoot [%] and settling time [s] per row and channel, shown as an HTML table in a notebook
    (``_repr_html_``: the two quantities as column groups with their units in the header, numbers
    right-aligned, no cell wrapped) and as :func:`format_step_table`'s text by ``str``.

    ``rows``: list of ``(label, [StepMetrics | Diverged | None, ...])`` as for :func:`format_step_table`;
    ``channels``: one name per column (a trailing unit in brackets, e.g. ``"f_x [N]"``, is dropped
    from the header: overshoot and settling time have their own units); ``settling`` names the
    settling band in the header (``"1 %"``).

    >>> t = np.arange(0.0, 10.0, 1e-3)                 # a first-order step settles to 1 % at ln(100) s
    >>> rows = step_metrics_table(t, np.column_stack([1 - np.exp(-t), 0 * t]), final_values=[1.0, 0.0])
    >>> html = StepTable([("r = 1", rows)], ["f_x [N]", "f_y [N]"])._repr_html_()
    >>> "<th colspan='2'" in html and "1 % settling time [s]" in html and ">4.6</td>" in html
    True
    >>> print(StepTable([("r = 1", rows)], ["f_x [N]", "f_y [N]"]))
          |       f_x [N] | f_y [N]
    -------------------------------
    r = 1 | 0.0 % / 4.6 s | no step
    """

    def __init__(self, rows, channels, *, digits=1, settling="1 %", title=None):
        self.rows = [(str(label), list(metrics)) for label, metrics in rows]
        self.channels = list(channels)
        for label, metrics in self.rows:
            if len(metrics) != len(self.channels):
                raise ValueError(f"row {label!r} has {len(metrics)} entries for {len(self.channels)} channels")
        self.digits, self.settling, self.title = int(digits), settling, title

    def __str__(self):
        return format_step_table(self.rows, self.channels, digits=self.digits)

    def _cells(self, m):
        """(overshoot cell, settling cell) as text."""
        if m is None:
            return "no step", "—"
        if isinstance(m, Diverged):
            return "diverged", f"at {m.time:.{max(self.digits, 3)}f} s"
        return f"{m.overshoot:.{self.digits}f}", f"{m.settling_time:.{self.digits}f}" if m.settled else "> end"

    def _repr_html_(self):
        import html
        import re
        names = [html.escape(re.sub(r"\s*\[[^\]]*\]\s*$", "", c)) for c in self.channels]
        n = len(names)
        cell = "padding:2px 7px;white-space:nowrap;text-align:right;font-variant-numeric:tabular-nums;"
        split = "border-left:1px solid #bbb;"
        head1 = (f"<th style='{cell}'></th>"
                 f"<th colspan='{n}' style='{cell}text-align:center;{split}'>overshoot [%]</th>"
                 f"<th colspan='{n}' style='{cell}text-align:center;{split}'>{html.escape(self.settling)} "
                 f"settling time [s]</th>")
        head2 = f"<th style='{cell}'></th>" + "".join(
            f"<th style='{cell}{split if j == 0 else ''}'>{name}</th>" for _ in range(2) for j, name in enumerate(names))
        body = ""
        for label, metrics in self.rows:
            pairs = [self._cells(m) for m in metrics]
            body += (f"<tr><th style='{cell}text-align:left'>{html.escape(label)}</th>"
                     + "".join(f"<td style='{cell}{split if j == 0 else ''}'>{html.escape(pairs[j][k])}</td>"
                               for k in range(2) for j in range(n)) + "</tr>")
        caption = (f"<caption style='text-align:left;padding:2px 7px;font-weight:bold'>{html.escape(self.title)}"
                   f"</caption>" if self.title else "")
        return (f"<div style='overflow-x:auto;max-width:100%'><table class='mr-step-table' "
                f"style='border-collapse:collapse'>{caption}<thead><tr>{head1}</tr>"
                f"<tr style='border-bottom:1px solid #bbb'>{head2}</tr></thead><tbody>{body}</tbody></table></div>")

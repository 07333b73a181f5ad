"""The exercise 4 explorer: the wrench estimate of one flight for a chosen order, filter and realisation.

:class:`EstimatorPanel` shows the six estimated channels against the wrench to estimate
(:func:`~multirotor_lib.physics.estimation.reference_wrench`, dashed) and the table of overshoot and
1 % settling time per channel. A realisation that is unstable at the flight's Ts shows the
library's message and no curves; a barely stable one is drawn with its warning above it. The figure is a :class:`~multirotor_lib.panels.widgets.LiveFigure`: a
change of the order costs one estimate (milliseconds), the metrics, and a redraw of six lines.

>>> from multirotor_lib.experiments import flightlog
>>> panel = EstimatorPanel(flightlog.synthetic_flight(t_final=8.0), r=1)
>>> panel.status.value.startswith("<b>Butterworth")
True
>>> panel.update(r=3, family="binomial").filt.label.startswith("binomial")
True
"""
import html
import warnings

import numpy as np

from matplotlib import ticker

from multirotor_lib.physics import estimation, estimator_discretization, estimator_filters, metrics
from multirotor_lib.plotting.flight import envelope
from multirotor_lib.panels.widgets import LivePanel, choice_slider, dropdown, log_slider, point_budget

#: The gain families of the course, by the names the panel's menu shows.
FAMILIES = {"Butterworth": estimator_filters.butterworth, "binomial": estimator_filters.binomial}
#: The two realisations: the robust second-order sections and the class's Euler cascade.
FORM_CHOICES = (("robust sections", "robust"), ("class cascade", "course"))
#: The robust sections' discretizations (the class's cascade is forward Euler only).
DISCRETIZATION_CHOICES = (("forward Euler", "euler"), ("Tustin", "tustin"))
#: The order slider's stops: every order up to 8, then fewer up to 100 (each stop one step).
ORDER_CHOICES = (1, 2, 3, 4, 5, 6, 7, 8, 10, 12, 15, 20, 30, 50, 100)
#: A diverged cascade is drawn clipped to this band, so that the picture still shows the flight.
DIVERGED_CLIP = 10.0
#: The difference axis (log): |w_hat - w_hat of the class's Euler cascade| [N, N m] from round-off up.
DIFFERENCE_RANGE = (1e-14, 1e2)


def estimator_filter(r, family, cutoff):
    """The :class:`~multirotor_lib.physics.estimator_filters.EstimatorFilter` of order ``r`` of ``family`` at ``cutoff`` [rad/s]."""
    if family not in FAMILIES:
        raise ValueError(f"family must be one of {list(FAMILIES)}, got {family!r}")
    return FAMILIES[family](r, cutoff)


class EstimatorPanel(LivePanel):
    """Order, family, cut-off and realisation controls; a status line, the metrics table, the six
    channels (2x3) and, under them, how far the estimate is from the class's Euler cascade (log axis).

    ``panel.widget`` is what the notebook displays; ``panel.update(**settings)`` (names ``r``,
    ``family``, ``cutoff``, ``form``, ``discretization``) moves the controls, re-estimates, redraws and returns the
    :class:`~multirotor_lib.physics.estimation.WrenchEstimate` (``None`` when the cascade diverged or the
    realisation is unstable); the controls call it when released.
    """

    def __init__(self, log, target=None, *, r=2, family="Butterworth", cutoff=1.0, form="robust",
                 discretization="euler", max_points=3000, figsize=(12.0, 6.6), dpi=80):
        self.log = log
        self.target = estimation.reference_wrench(log) if target is None else np.asarray(target, dtype=float)
        if self.target.shape != (log.n_samples, 6):
            raise ValueError(f"target must have shape ({log.n_samples}, 6) like the flight, got {self.target.shape}")
        self.terms = estimation.momentum_terms(log)
        self._step = max(1, log.n_samples // point_budget(max_points))
        scale = np.abs(self.target).max(axis=0)       # per channel; an axis spans a fifth of its group's
        self._min_spans = 0.2 * np.repeat([scale[:3].max(), scale[3:].max()], 3)
        self.estimate = None
        self._max_points = point_budget(max_points)
        self._class_estimates = {}       # (r, family, cutoff) -> the class's Euler cascade's wrench, or None
        super().__init__({
            "r": choice_slider(r, ORDER_CHOICES, "order r"),
            "family": dropdown(list(FAMILIES), family, "family"),
            "cutoff": log_slider(cutoff, 0.1, 20.0, "ωc or c0", "rad/s"),
            "form": dropdown(list(FORM_CHOICES), form, "form"),
            "discretization": dropdown(list(DISCRETIZATION_CHOICES), discretization, "discretization"),
        }, figsize=figsize, dpi=dpi, texts=("status", "table"),
            columns=(("r", "cutoff"), ("family", "form", "discretization")))

    def _build_figure(self):
        live, t, step = self.live, self.log.t, self._step
        grid = live.figure.add_gridspec(3, 3, height_ratios=(1.0, 1.0, 0.75))
        first = live.figure.add_subplot(grid[0, 0])
        self.axes = np.array([first] + [live.figure.add_subplot(grid[j // 3, j % 3], sharex=first)
                                        for j in range(1, 6)])
        for ax in self.axes[:3]:
            ax.tick_params(labelbottom=False)
        # what the realisation and the discretization change: small at r = 2 and Ts = 1 ms, so on a log axis
        self.difference_axis = ax = live.figure.add_subplot(grid[2, :], sharex=first)
        self.difference_lines = [live.plot(ax, [], [], lw=1.0, color=color, label=label)
                                 for color, label in (("tab:red", "forces [N]"), ("tab:purple", "torques [N m]"))]
        self.difference_note = live.track(ax.text(0.5, 0.5, "", transform=ax.transAxes, ha="center",
                                                  va="center", color="0.3"))[0]
        ax.set_yscale("log")
        ax.set_ylim(*DIFFERENCE_RANGE)
        ax.yaxis.set_major_locator(ticker.FixedLocator(10.0 ** np.arange(-14, 3, 4)))
        ax.yaxis.set_major_formatter(ticker.FuncFormatter(lambda value, _: f"{value:.0e}"))
        ax.yaxis.set_minor_locator(ticker.NullLocator())
        ax.set_title("largest |ŵ − ŵ of the class's cascade (forward Euler)| per group: "
                     "what form and discretization change", fontsize="medium")
        ax.set_xlabel("t [s]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small", loc="upper right", ncol=2)
        self.lines = []
        for j, ax in enumerate(self.axes):
            self.lines.append(live.plot(ax, [], [], lw=1.2, color="tab:blue", label="estimate"))
            ax.plot(t[::step], self.target[::step, j], "k--", lw=1.0, label="to estimate")
            ax.set_title(estimation.CHANNELS[j])
            ax.grid(True, alpha=0.3)
        self.axes[0].set_xlim(t[0], t[-1])
        self.axes[0].legend(fontsize="small", loc="lower right")
        live.figure.suptitle(self.log.source, fontsize="medium")

    def redraw(self, s):
        """Estimate with the filter and realisation in ``s`` (``r``, ``family``, ``cutoff``, ``form``,
        ``discretization``; the class's cascade is always forward Euler) and draw it."""
        filt = estimator_filter(s["r"], s["family"], s["cutoff"])
        discretization = s.get("discretization", "euler") if s["form"] == "robust" else "euler"
        how = f"{s['form']} form" + (", Tustin" if discretization == "tustin" else "")
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", estimator_discretization.MarginalStabilityWarning)
                self.estimate = estimation.estimate_wrench(self.log, filt, form=s["form"],
                                                           discretization=discretization, terms=self.terms)
            wrench = self.estimate.wrench
            self.status.value = f"<b>{html.escape(filt.label)}, {how}</b>" + "".join(
                f"<br>⚠ {html.escape(str(w.message))}" for w in caught
                if issubclass(w.category, estimator_discretization.MarginalStabilityWarning))
            rows = metrics.step_metrics_table(self.log.t, wrench, final_values=self.target[-1],
                                              settling_threshold=0.01)
            self.table.value = metrics.StepTable([(f"r = {s['r']}", rows)], estimation.CHANNELS)._repr_html_()
        except estimation.EstimatorDivergedError as error:
            self.estimate = None
            wrench = np.clip(error.partial, -DIVERGED_CLIP, DIVERGED_CLIP)
            self.status.value = (f"<b>{html.escape(filt.label)}, {how}: {html.escape(str(error))}</b> "
                                 f"(drawn clipped to ±{DIVERGED_CLIP:g})")
            self.table.value = "<pre>no metrics: the estimate diverged</pre>"
        except estimator_discretization.UnstableEstimatorError as error:
            self.estimate = None
            wrench = np.full((self.log.n_samples, 6), np.nan)        # nothing to draw: no garbage
            self.status.value = (f"<b>{html.escape(filt.label)}, {how}: not run.</b> "
                                 f"{html.escape(str(error))}")
            self.table.value = "<pre>no estimate: this realisation is unstable at the flight's Ts</pre>"
        self._draw(wrench)
        self._draw_difference(wrench if self.estimate is not None else None, filt, s, discretization)
        return self.estimate

    def _class_estimate(self, filt, s):
        """The class's Euler cascade's wrench for this filter (cached: form moves reuse it), None if it fails."""
        key = (s["r"], s["family"], s["cutoff"])
        if key not in self._class_estimates:
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", estimator_discretization.MarginalStabilityWarning)
                    wrench = estimation.estimate_wrench(self.log, filt, form="course", terms=self.terms).wrench
            except (estimation.EstimatorDivergedError, estimator_discretization.UnstableEstimatorError):
                wrench = None
            self._class_estimates = {key: wrench}
        return self._class_estimates[key]

    def _draw_difference(self, wrench, filt, s, discretization):
        """The difference axis: |ŵ - ŵ of the class's Euler cascade|, largest over forces and over torques."""
        reference = self._class_estimate(filt, s)
        note = ""
        if wrench is None:
            note = "no estimate with this realisation"
        elif reference is None:
            note = "no reference: the class's cascade diverges at this order"
        elif s["form"] == "course":
            note = "this is the reference (the class's cascade, forward Euler)"
        for line in self.difference_lines:
            line.set_data([], [])
        if not note:
            difference = np.abs(wrench - reference)
            groups = np.column_stack([difference[:, :3].max(axis=1), difference[:, 3:].max(axis=1)])
            t_env, peaks = envelope(self.log.t, groups, self._max_points // 3)
            for k, line in enumerate(self.difference_lines):
                line.set_data(t_env, np.maximum(peaks[:, k], DIFFERENCE_RANGE[0]))
        self.difference_note.set_text(note)
        self.live.show()

    def _draw(self, wrench):
        t, step = self.log.t, self._step
        # each axis spans at least a fifth of its group's largest wrench to estimate (forces,
        # torques), and a wide margin leaves room for a higher order's overshoot: most moves
        # then redraw only the lines
        for j, (ax, line) in enumerate(zip(self.axes, self.lines)):
            values = wrench[::step, j]
            line.set_data(t[::step], values)
            shown = np.concatenate([values[np.isfinite(values)], self.target[::step, j]])
            self.live.fit_limits(ax, "y", shown.min(), shown.max(), margin=0.3, min_span=self._min_spans[j])

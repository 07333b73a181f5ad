"""The workbook's feedback: run a student's function safely, compare it with the reference, say what is wrong.

A check collects :class:`Finding` objects in a :class:`Report`; ``report.conclude()`` prints every
finding and raises :class:`CheckFailed` (an AssertionError, so nbgrader scores the cell 0) with the
first failure's message.  Messages name the student's function, the input that shows the problem and
what to look at; they never print the reference's code.  Matrix entries are named as in the lecture,
1-based ``(row, column)``, with the Python index beside them (``A[2, 1]``).
"""
import os
from dataclasses import dataclass, field

import numpy as np

#: Environment variable: ``0`` switches the checks' figures off (the grader's kernels: nothing shows them, and
#: not importing matplotlib saves seconds per submission); any other value, or unset, draws them.
FIGURES = "MULTIROTOR_WORKBOOK_FIGURES"


def figures_on():
    """Whether the checks draw their figures (not in the grader's kernels, :data:`FIGURES`)."""
    return os.environ.get(FIGURES, "1").strip() != "0"


class CheckFailed(AssertionError):
    """A workbook check failed; the message says what is wrong and where to look."""


@dataclass
class Finding:
    """One line of feedback: ``ok`` True for a check passed, False for a mistake found."""
    ok: bool
    message: str


@dataclass
class Report:
    """The findings of one check of one exercise, printed as a short list (✓ passed, ✗ wrong)."""
    exercise: str
    findings: list = field(default_factory=list)

    def passed(self, message):
        self.findings.append(Finding(True, message))

    def failed(self, message):
        self.findings.append(Finding(False, message))

    @property
    def ok(self):
        return all(f.ok for f in self.findings)

    def __str__(self):
        lines = [f"{self.exercise}:"]
        lines += [("  ✓ " if f.ok else "  ✗ ") + f.message for f in self.findings]
        return "\n".join(lines)

    def conclude(self, *, show=True):
        """Print the findings; raise :class:`CheckFailed` with the first mistake's message, if any."""
        if show:
            print(self)
        for finding in self.findings:
            if not finding.ok:
                raise CheckFailed(f"{self.exercise}: {finding.message}")
        return self


def function_name(function):
    return getattr(function, "__name__", type(function).__name__)


def _describe(value):
    if isinstance(value, np.ndarray):
        if value.size <= 6:
            return np.array2string(value, precision=4, separator=", ")
        return f"array of shape {value.shape}"
    if isinstance(value, float):
        return f"{value:.6g}"
    return repr(value)


def call(function, *args, exercise, **kwargs):
    """``function(*args, **kwargs)``, turning the student's exception into a :class:`CheckFailed` that names
    their function and the arguments it was called with (an unwritten stub says so)."""
    if not callable(function):
        raise CheckFailed(f"{exercise}: expected a function, got {type(function).__name__} {function!r}")
    try:
        return function(*args, **kwargs)
    except NotImplementedError:
        raise CheckFailed(f"{exercise}: {function_name(function)} is not written yet (it raises "
                          "NotImplementedError): replace the stub's `raise NotImplementedError()` by your code") from None
    except CheckFailed:
        raise
    except Exception as error:
        shown = ", ".join([_describe(a) for a in args] + [f"{k}={_describe(v)}" for k, v in kwargs.items()])
        raise CheckFailed(f"{exercise}: your {function_name(function)} raised {type(error).__name__}: {error} "
                          f"when called with ({shown})") from error


def as_array(value, shape, *, what, exercise, hint=""):
    """``value`` as a float array of ``shape``, or a :class:`CheckFailed` that says how its shape is off
    (a MATLAB column (3, 1) where numpy's (3,) is meant, a transposed matrix, a list of lists...)."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise CheckFailed(f"{exercise}: {what} must be numbers (a numpy array of shape {shape}), got "
                          f"{type(value).__name__} ({error})") from None
    if array.shape != tuple(shape):
        if array.size == int(np.prod(shape)) and array.squeeze().shape == tuple(s for s in shape if s != 1):
            advice = (f"it has the right numbers but shape {array.shape}: numpy vectors are 1-D, shape {shape} "
                      "(a MATLAB column vector (n, 1) is a 2-D array here); return v.ravel() or build it with "
                      "np.array([a, b, c])")
        elif len(shape) == 2 and array.shape == tuple(shape[::-1]):
            advice = f"it is the transpose: expected shape {shape}"
        else:
            advice = f"got shape {array.shape}, expected {shape}"
        raise CheckFailed(f"{exercise}: {what}: {advice}" + (f" ({hint})" if hint else ""))
    if not np.all(np.isfinite(array)):
        bad = np.argwhere(~np.isfinite(array))[0]
        raise CheckFailed(f"{exercise}: {what} has a non-finite value ({array[tuple(bad)]}) at index "
                          f"{tuple(int(i) for i in bad)}" + (f" ({hint})" if hint else ""))
    return array


def student_flight(fly, *, subject, not_written=None):
    """Run ``fly()``, a flight with the student's function inside; returns ``(result, problem)``.

    A divergence or an error raised in the student's code becomes ``problem``, one sentence for the
    report (``subject`` begins it: "your controller diverges at t = ..."), and ``result`` is the
    flight up to that moment. A failed check raised inside propagates; so does a stub still raising
    ``NotImplementedError`` when ``not_written`` gives the message for it.
    """
    from .. import simulation
    try:
        return fly(), None
    except simulation.SimulationDiverged as error:
        bounds = str(error).split("(bounds ")[-1].rstrip(")")
        return error.result, (f"{subject} diverges at t = {error.t:.2f} s: {error.quantity} grew past its bound "
                              f"({bounds})")
    except simulation.ControllerError as error:
        cause = error.__cause__
        if isinstance(cause, CheckFailed):
            raise cause from None
        if not_written is not None and isinstance(cause, NotImplementedError):
            raise CheckFailed(not_written) from None
        return error.result, f"{error}"


def close(a, b, *, rtol=1e-6, atol=1e-9):
    return bool(np.allclose(a, b, rtol=rtol, atol=atol))


def relative_error(student, reference):
    student, reference = np.asarray(student, float), np.asarray(reference, float)
    return float(np.max(np.abs(student - reference)) / max(np.max(np.abs(reference)), 1e-300))


def compare_plot(x, curves, *, xlabel, ylabels, title, labels=("yours", "reference"), axes=None):
    """Student's and reference's curves on the same axes: ``curves`` a list of (student, reference) pairs,
    one subplot per pair (``ylabels``). Returns the figure (matplotlib, drawn by the notebook), or None when
    figures are off (:func:`figures_on`)."""
    if not figures_on():
        return None
    import matplotlib.pyplot as plt
    if axes is None:
        fig, axes = plt.subplots(len(curves), 1, figsize=(7, 1.9 + 1.6 * len(curves)), sharex=True, squeeze=False)
        axes = axes[:, 0]
    else:
        fig = axes[0].figure
    for ax, (mine, theirs), ylabel in zip(axes, curves, ylabels):
        ax.plot(x, theirs, color="0.6", lw=3.0, label=labels[1])
        ax.plot(x, mine, color="C3", lw=1.2, ls="--", label=labels[0])
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[0].set_title(title)
    axes[0].legend(loc="best", fontsize="small")
    axes[-1].set_xlabel(xlabel)
    fig.tight_layout()
    return fig


def show(fig, plot):
    """Show ``fig`` in the notebook when ``plot`` (the checks' default), else close it (None: nothing drawn)."""
    if fig is None:
        return
    import matplotlib
    import matplotlib.pyplot as plt
    if plot:
        plt.show()
    if not plot or matplotlib.get_backend().lower() == "agg":   # nothing shows it (the grader's kernels): free it
        plt.close(fig)

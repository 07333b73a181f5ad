"""The workbook's feedback: run a student's function safely, compare it with the reference, say what is wrong.

A check collects :class:`Finding` objects in a :class:`Report`; ``report.conclude()`` prints every
finding and raises :class:`CheckFailed` (an AssertionError) with the first failure's message.  Every
public ``check_*`` function is wrapped by :func:`check`, which decides what a failure does:

* in a notebook (the default) the outermost check prints its ✓/✗ lines, swallows the failure and
  returns its :class:`Report`, falsy when the check failed: no traceback, and Run All goes on;
* under grading (:data:`STRICT` ``= "1"`` in the process's environment) it raises
  :class:`CheckFailed` with the first mistake's message, so the grader scores the check 0;
* a check called inside another check (``allocation.check_scaling``) always raises: only the
  outermost one swallows.

Messages name the student's function, the input that shows the problem and what to look at; they
never print the reference's code.  Matrix entries are named as in the lecture, 1-based ``(row,
column)``, with the Python index beside them (``A[2, 1]``).  The student's function may be a proxy
of a function running in another process (the grader's): the checks only call it and read its
``__name__``; an answer the proxy cannot bring back arrives as an object with a ``type_name``.
"""
import functools
import inspect
import os
from dataclasses import dataclass, field

import numpy as np

#: Environment variable: ``0`` switches the checks' figures off (the grader's kernels: nothing shows them, and
#: not importing matplotlib saves seconds per submission); any other value, or unset, draws them.
FIGURES = "MULTIROTOR_WORKBOOK_FIGURES"
#: Environment variable: ``1`` makes every failed check raise :class:`CheckFailed` (the grader's process);
#: unset or any other value, a failed check prints its ✗ lines and returns a falsy :class:`Report`.
STRICT = "MULTIROTOR_WORKBOOK_STRICT"


def figures_on():
    """Whether the checks draw their figures (not in the grader's kernels, :data:`FIGURES`)."""
    return os.environ.get(FIGURES, "1").strip() != "0"


def strict():
    """Whether a failed check raises (:data:`STRICT` is ``"1"``), read at each check."""
    return os.environ.get(STRICT, "").strip() == "1"


class CheckFailed(AssertionError):
    """A workbook check failed; the message says what is wrong and where to look.

    ``report``: the :class:`Report` that concluded with this failure (already printed), if any;
    ``exercise``: the exercise the message begins with, if it was raised by :func:`fail`.
    """

    def __init__(self, message="", *, report=None, exercise=None):
        super().__init__(message)
        self.report, self.exercise = report, exercise


def fail(exercise, text):
    """Raise :class:`CheckFailed` ``"exercise: text"`` (a failure found before the report concludes)."""
    raise CheckFailed(f"{exercise}: {text}", exercise=exercise)


@dataclass
class Finding:
    """One line of feedback: ``ok`` True for a check passed, False for a mistake found."""
    ok: bool
    message: str


#: The reports of the checks in progress, innermost check last (see :func:`check`).
_RUNNING = []


@dataclass
class Report:
    """The findings of one check of one exercise, printed as a short list (✓ passed, ✗ wrong).

    Truthy when every finding passed (and there is at least none failed): ``if check_...(f):``.
    """
    exercise: str
    findings: list = field(default_factory=list)

    def __post_init__(self):
        self.concluded = False
        if _RUNNING:
            _RUNNING[-1].append(self)

    def passed(self, message):
        self.findings.append(Finding(True, message))

    def failed(self, message):
        self.findings.append(Finding(False, message))

    @property
    def ok(self):
        return all(f.ok for f in self.findings)

    def __bool__(self):
        return self.ok

    @property
    def message(self):
        """The first mistake's message (``"exercise: ..."``), or None when the check passed."""
        failure = next((f for f in self.findings if not f.ok), None)
        return None if failure is None else f"{self.exercise}: {failure.message}"

    def __str__(self):
        lines = [f"{self.exercise}:"]
        lines += [("  ✓ " if f.ok else "  ✗ ") + f.message for f in self.findings]
        return "\n".join(lines)

    def __repr__(self):
        return f"<{self.exercise}: {'passed' if self.ok else 'failed'}>"

    def conclude(self, *, show=True):
        """Print the findings; raise :class:`CheckFailed` with the first mistake's message, if any
        (:func:`check` decides whether it reaches the notebook)."""
        self.concluded = True
        if show:
            print(self)
        if not self.ok:
            raise CheckFailed(self.message, report=self)
        return self


def check(function):
    """Decorator of every public ``check_*``: a failure raises under grading or inside another check, and is
    printed and returned (a falsy :class:`Report`) by the outermost check in a notebook (module docstring).

    A failure found before the report concludes (a stub, a wrong shape, an exception, a result the
    check cannot read) is added as a ✗ line to the check's report, which is then printed.
    """
    signature = inspect.signature(function)

    @functools.wraps(function)
    def checked(*args, **kwargs):
        signature.bind(*args, **kwargs)    # a check called with wrong arguments raises TypeError, as any function
        _RUNNING.append([])
        try:
            return function(*args, **kwargs)
        except CheckFailed as error:
            if len(_RUNNING) > 1 or strict():
                raise
            return _printed(error, _RUNNING[-1])
        except Exception as error:   # the student's answer broke the check itself: say so, never a traceback
            name = getattr(function, "__name__", "check")
            failure = CheckFailed(f"{name}: the check could not read your function's answer "
                                  f"({type(error).__name__}: {error})")
            if len(_RUNNING) > 1 or strict():
                raise failure from error
            return _printed(failure, _RUNNING[-1])
        finally:
            _RUNNING.pop()
    return checked


def _printed(error, reports):
    """The report a failure ``error`` ends, printed (``error.report`` already was)."""
    if error.report is not None:
        return error.report
    text = str(error)
    report = next((r for r in reversed(reports) if not r.concluded), None)
    if report is None:
        report = Report(error.exercise or text.partition(": ")[0])
    if error.exercise is not None and text.startswith(f"{error.exercise}: "):
        text = text[len(error.exercise) + 2:]
    elif report.exercise and text.startswith(f"{report.exercise}: "):
        text = text[len(report.exercise) + 2:]
    report.failed(text)
    print(report)
    return report


def function_name(function):
    return getattr(function, "__name__", type(function).__name__)


def type_name(value):
    """The type of ``value`` in words: the student's type for an answer a proxy could not bring back
    (an object with a ``type_name``), else its class's name."""
    name = getattr(value, "type_name", None)
    return str(name) if isinstance(name, str) else type(value).__name__


def _describe(value):
    if isinstance(value, np.ndarray):
        if value.size <= 6:
            return np.array2string(value, precision=4, separator=", ")
        return f"array of shape {value.shape}"
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k!r}: ..." for k in value) + "}"
    text = repr(value)
    return text if len(text) <= 60 else f"{type(value).__name__}(...)"


def _own_copy(value):
    """A copy of an array argument (the student may change it in place: the check's data stays the check's)."""
    if isinstance(value, np.ndarray):
        return value.copy()
    if type(value) in (list, tuple) and any(isinstance(v, np.ndarray) for v in value):
        return type(value)(_own_copy(v) for v in value)
    return value


def call(function, *args, exercise, **kwargs):
    """``function(*args, **kwargs)`` on copies of the array arguments (dicts, such as a controller's memory, are
    passed as they are), turning the student's exception into a :class:`CheckFailed` that names their function
    and the arguments it was called with (an unwritten stub, and a function returning None, say so)."""
    if not callable(function):
        fail(exercise, f"expected a function, got {type_name(function)} {_describe(function)}")
    name = function_name(function)
    try:
        result = function(*[_own_copy(a) for a in args], **{k: _own_copy(v) for k, v in kwargs.items()})
    except NotImplementedError:
        raise CheckFailed(f"{exercise}: {name} is not written yet (it raises NotImplementedError): replace the "
                          "stub's `raise NotImplementedError()` by your code", exercise=exercise) from None
    except CheckFailed:
        raise
    except Exception as error:
        shown = ", ".join([_describe(a) for a in args] + [f"{k}={_describe(v)}" for k, v in kwargs.items()])
        raise CheckFailed(f"{exercise}: your {name} raised {type(error).__name__}: {error} "
                          f"when called with ({shown})", exercise=exercise) from error
    if result is None:
        fail(exercise, f"your {name} returned None: did you forget a `return`? (a function that ends without "
                       "`return value`, or in `pass`, returns None)")
    return result


def _refuse_complex(raw, what, exercise, hint):
    if np.iscomplexobj(raw):
        bad = raw[np.nonzero(np.imag(raw))] if raw.ndim else (raw if np.imag(raw) else np.zeros(0))
        detail = (f"complex numbers (e.g. {complex(np.ravel(bad)[0]):.4g}): the answer is real; a complex value "
                  "usually comes from the square root, power or arcsin of a negative number (np.emath, ** 0.5 of a "
                  "complex, or 1j)" if np.size(bad) else
                  "complex numbers with zero imaginary parts: return real numbers (np.real, or build it from floats)")
        fail(exercise, f"{what} has {detail}" + (f" ({hint})" if hint else ""))


def as_number(value, *, what, exercise):
    """``value`` as one real number (a float), or a :class:`CheckFailed` saying what it is instead."""
    try:
        raw = np.asarray(value)
    except Exception:
        raw = None
    if raw is not None and raw.dtype != object:
        _refuse_complex(raw, what, exercise, "")
        if raw.size == 1 and raw.dtype.kind in "biuf":
            number = float(raw.reshape(()))
            if not np.isfinite(number):
                fail(exercise, f"{what} is not a finite number ({number})")
            return number
        if raw.dtype.kind in "biuf":
            fail(exercise, f"{what} must be one number, got an array of shape {raw.shape}")
    fail(exercise, f"{what} must be a number, but your function returned a {type_name(value)}")


def as_array(value, shape, *, what, exercise, hint=""):
    """``value`` as a float array of ``shape``, or a :class:`CheckFailed` that says how it is off
    (a MATLAB column (3, 1) where numpy's (3,) is meant, a transposed matrix, complex numbers, a list of lists...)."""
    try:
        raw = np.asarray(value)
        if raw.dtype == object:
            raise TypeError(f"it holds {', '.join(sorted({type_name(v) for v in np.ravel(raw)}))}")
        _refuse_complex(raw, what, exercise, hint)
        array = np.asarray(raw, dtype=float)
    except (TypeError, ValueError) as error:
        if isinstance(value, (list, tuple)) and any(np.ndim(v) > 0 for v in value if not hasattr(v, "type_name")):
            fail(exercise, f"{what} must be numbers (a numpy array of shape {shape}), but your function returned a "
                           f"{type_name(value)} that holds arrays: build one flat array, e.g. [u_T, *tau] or "
                           "np.concatenate([[u_T], tau])" if shape == (4,) else
                           f"{what} must be numbers (a numpy array of shape {shape}), but your function returned a "
                           f"{type_name(value)} that holds arrays of different lengths ({error})")
        fail(exercise, f"{what} must be numbers (a numpy array of shape {shape}), but your function returned a "
                       f"{type_name(value)} ({error})")
    if array.shape != tuple(shape):
        if array.size == int(np.prod(shape)) and array.squeeze().shape == tuple(s for s in shape if s != 1):
            advice = (f"it has the right numbers but shape {array.shape}: numpy vectors are 1-D, shape {shape} "
                      "(a MATLAB column vector (n, 1) is a 2-D array here); return v.ravel() or build it with "
                      "np.array([a, b, c])")
        elif len(shape) == 2 and array.shape == tuple(shape[::-1]):
            advice = f"it is the transpose: expected shape {shape}"
        else:
            advice = f"got shape {array.shape}, expected {shape}"
        fail(exercise, f"{what}: {advice}" + (f" ({hint})" if hint else ""))
    if not np.all(np.isfinite(array)):
        bad = np.argwhere(~np.isfinite(array))[0]
        fail(exercise, f"{what} has a non-finite value ({array[tuple(bad)]}) at index "
                       f"{tuple(int(i) for i in bad)}" + (f" ({hint})" if hint else ""))
    return array


def same_answers(first, second):
    """Whether two answers of a student's function are the same numbers (NaN equal to NaN)."""
    try:
        a, b = np.asarray(first, dtype=complex), np.asarray(second, dtype=complex)
    except (TypeError, ValueError):
        try:
            return len(first) == len(second) and all(same_answers(x, y) for x, y in zip(first, second))
        except TypeError:
            return first == second
    return a.shape == b.shape and bool(np.all((a == b) | (np.isnan(a) & np.isnan(b))))


#: What :func:`state_note` says: a function whose answer changes between identical calls keeps state.
STATE_NOTE = ("your {name} gives different answers to the same inputs (called twice in a row): it keeps state "
              "between calls (a global variable, a default argument it changes, an array of the check it writes "
              "into); state carried between calls and flights is the likely cause of what follows: keep what must "
              "persist in the arguments (the memory) and return a fresh result")


def state_note(function, args, *, exercise):
    """:data:`STATE_NOTE` for ``function`` when two identical calls ``function(*args())`` answer differently,
    else None (``args`` makes fresh arguments each time)."""
    try:
        first = call(function, *args(), exercise=exercise)
        second = call(function, *args(), exercise=exercise)
    except CheckFailed:
        return None
    return None if same_answers(first, second) else STATE_NOTE.format(name=function_name(function))


def student_flight(fly, *, subject, not_written=None):
    """Run ``fly()``, a flight with the student's function inside; returns ``(result, problem)``.

    A divergence or an error raised in the student's code becomes ``problem``, one sentence for the
    report (``subject`` begins it: "your controller diverges at t = ..."), and ``result`` is the
    flight up to that moment. A failed check raised inside propagates; so does a stub still raising
    ``NotImplementedError`` when ``not_written`` gives the message for it.
    """
    from multirotor_lib.sim import simulation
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

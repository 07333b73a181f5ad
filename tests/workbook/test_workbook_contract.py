"""The checks' contract with the notebook and the grader (issue 25 items 1-2, relied on by the grader of issue 24).

In a notebook (``MULTIROTOR_WORKBOOK_STRICT`` unset) every public ``check_*`` prints its ✓/✗ lines and returns
its report, falsy when the check failed, without raising (no traceback; Run All goes on), whatever the
student's function does. With ``MULTIROTOR_WORKBOOK_STRICT=1`` a failed check raises ``CheckFailed`` with the
first mistake's message. A check inside another check raises in both modes; only the outermost swallows.
"""
import inspect

import numpy as np
import pytest

from multirotor_lib.workbook import (CheckFailed, allocation, coriolis, dof, estimator, geometric, ground_effect,
                                     outer_loop, voliro)
from multirotor_lib.workbook.feedback import STRICT, Report, check

MODULES = (dof, allocation, coriolis, outer_loop, ground_effect, estimator, geometric, voliro)
#: Every public check, with the keywords that keep it short here.
CHECKS = [(module, name) for module in MODULES for name in sorted(vars(module))
          if name.startswith("check_") and callable(getattr(module, name))]
SHORT = {"plot": False, "t_final": 0.3}


@pytest.fixture
def notebook(monkeypatch):
    monkeypatch.delenv(STRICT, raising=False)


@pytest.fixture
def grading(monkeypatch):
    monkeypatch.setenv(STRICT, "1")


def _short(check_function):
    accepted = inspect.signature(check_function).parameters
    options = {k: v for k, v in SHORT.items() if k in accepted}
    if "flight" in accepted:
        options["flight"] = estimator.course_flight(0.3)
    return options


def _stub(*args):
    raise NotImplementedError()


def _returns_none(*args):
    pass


def test_every_public_check_is_listed():
    names = {name for _, name in CHECKS}
    assert names == {"check_degrees_of_freedom", "check_allocation_matrix", "check_scaling", "check_coriolis_matrix",
                     "check_outer_loop_inversion", "check_ground_effect_ratio", "check_butterworth_gains",
                     "check_estimator_step", "check_estimate", "check_geometric_controller", "check_voliro_allocation",
                     "check_voliro_flight"}, names


@pytest.mark.parametrize("module, name", CHECKS, ids=[f"{m.__name__.split('.')[-1]}.{n}" for m, n in CHECKS])
def test_in_a_notebook_a_stub_and_a_missing_return_print_and_return_falsy(notebook, capsys, module, name):
    check_function = getattr(module, name)
    for answer, words in ((_stub, "is not written yet (it raises NotImplementedError)"),
                          (_returns_none, "returned None: did you forget a `return`?")):
        result = check_function(answer, **_short(check_function))
        printed = capsys.readouterr().out
        assert isinstance(result, Report) and not result, (name, result)
        assert "✗" in printed and words in printed, (name, printed)
        assert "Traceback" not in printed


@pytest.mark.parametrize("module, name", CHECKS, ids=[f"{m.__name__.split('.')[-1]}.{n}" for m, n in CHECKS])
def test_under_grading_the_same_failures_raise_check_failed(grading, capsys, module, name):
    check_function = getattr(module, name)
    with pytest.raises(CheckFailed, match="not written yet"):
        check_function(_stub, **_short(check_function))
    with pytest.raises(CheckFailed, match="returned None: did you forget a `return`"):
        check_function(_returns_none, **_short(check_function))


def test_a_right_answer_returns_a_truthy_report(notebook, capsys):
    result = dof.check_degrees_of_freedom(lambda n, held: n if held else n + 6)
    assert result and isinstance(result, Report) and result.message is None
    assert "✗" not in capsys.readouterr().out


def test_an_early_failure_keeps_the_lines_before_it(notebook, capsys):
    """A failure found before the report concludes joins the check's own report, after its ✓ lines."""
    result = dof.check_degrees_of_freedom(lambda n, held: n if held else "fourteen")
    printed = capsys.readouterr().out
    assert not result and printed.startswith("degrees of freedom:\n  ✓ 8 rotors, held fixed: 8 DoF\n  ✗ "), printed
    assert "must be a number, but your function returned a str" in printed, printed
    assert printed.count("degrees of freedom:") == 1


def test_a_failed_report_carries_the_first_mistake(notebook, capsys):
    result = allocation.check_allocation_matrix(lambda l, c_T, c_Q: allocation.reference_matrix(l, c_T, c_Q, "clockwise").T,
                                                plot=False)
    assert not result and result.message.startswith("allocation matrix (l = 0.3 m") and "transpose" in result.message


@pytest.mark.parametrize("mode", ["notebook", "grading"])
def test_nested_checks_raise_inside_and_only_the_outermost_decides(mode, monkeypatch, capsys):
    if mode == "grading":
        monkeypatch.setenv(STRICT, "1")
    else:
        monkeypatch.delenv(STRICT, raising=False)
    frozen = lambda l, c_T, c_Q: allocation.reference_matrix(0.3, 1.2e-5, 2.0e-7, "clockwise")   # noqa: E731
    if mode == "grading":
        with pytest.raises(CheckFailed, match="must be built from its arguments l, c_T, c_Q"):
            allocation.check_scaling(frozen)
    else:
        result = allocation.check_scaling(frozen)
        assert not result and "must be built from its arguments" in result.message
    printed = capsys.readouterr().out
    assert printed.count("✗") == 1 and "allocation matrix built from its arguments:" in printed, printed
    right = lambda l, c_T, c_Q: allocation.reference_matrix(l, c_T, c_Q, "clockwise")   # noqa: E731
    assert allocation.check_scaling(right)


def test_a_check_inside_a_check_raises_in_a_notebook(notebook):
    @check
    def outer():
        try:
            dof.check_degrees_of_freedom(lambda n, held: 0)
        except CheckFailed as error:
            return f"caught: {error}"
        return "not raised"
    assert outer().startswith("caught: degrees of freedom: 8 rotors, held fixed: you count 0 DoF")


def test_a_check_called_wrongly_raises_type_error(notebook):
    with pytest.raises(TypeError):
        dof.check_degrees_of_freedom(lambda n, held: 8, rotor=(4,))


def test_an_answer_that_breaks_the_check_is_a_failure_not_a_traceback(notebook, capsys):
    class Weird:
        def __float__(self):
            raise RuntimeError("no float for you")
    result = outer_loop.check_outer_loop_inversion(lambda mu, psi_d, m, g: (1.0, 0.0, np.array([Weird()])), plot=False)
    printed = capsys.readouterr().out
    assert not result and "✗" in printed and "Traceback" not in printed, printed


def test_no_figure_when_figures_are_off(notebook, monkeypatch, capsys):
    """MULTIROTOR_WORKBOOK_FIGURES=0 (the grader): the same lines, no figure, whether the check passes or fails."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from multirotor_lib.workbook.feedback import FIGURES
    monkeypatch.setenv(FIGURES, "0")
    plt.close("all")
    shown = []
    monkeypatch.setattr(plt, "show", lambda: shown.append(plt.gcf()))
    right = lambda l, c_T, c_Q: allocation.reference_matrix(l, c_T, c_Q, "clockwise")   # noqa: E731
    assert allocation.check_allocation_matrix(right)
    assert not allocation.check_allocation_matrix(lambda l, c_T, c_Q: -right(l, c_T, c_Q))
    assert not estimator.check_butterworth_gains(lambda r, wc: 2 * estimator.reference_gains(r, wc))
    assert not coriolis.check_coriolis_matrix(lambda eta, eta_dot, I_b: np.zeros((3, 3)))
    assert not shown and not plt.get_fignums()
    assert capsys.readouterr().out.count("✗") >= 3

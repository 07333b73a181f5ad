"""The checks with the student's function behind a proxy, as the grader calls it across a process boundary.

:class:`Proxy` behaves like the grader's stand-in (issue 24): a plain callable object with the student's
``__name__`` and ``__signature__`` (no ``__code__``, no ``__globals__``); arguments cross as copies and the
student's in-place changes to ndarray, dict, list and SimpleNamespace arguments are copied back after each
call; answers come back as numbers, lists, tuples, dicts, arrays or None, anything else as an
:class:`Opaque`; the student's exceptions come back as NotImplementedError or as an exception of the
student's class name. Every planted mistake of the workbook's tests must get the same message through it.
"""
import copy
import inspect
from types import SimpleNamespace

import numpy as np
import pytest

from multirotor_lib.workbook import allocation, coriolis, estimator, geometric, ground_effect, outer_loop, voliro
from multirotor_lib.workbook.feedback import STRICT, CheckFailed

from test_workbook import (allocation_wrong_tau_y_sign, coriolis_course_form, geometric_numpy, ground_effect_with_diameter,
                           inversion_roll_sign, step_gauss_seidel, step_right, voliro_numpy)


class Opaque:
    """An answer the boundary cannot carry: only its type's name comes back."""

    def __init__(self, type_name):
        self.type_name = type_name

    def __repr__(self):
        return f"<{self.type_name} object>"


def _across(value):
    """What crosses the boundary: numbers, strings, None, containers of them, arrays; else an Opaque."""
    if value is None or isinstance(value, (bool, int, float, complex, str)):
        return value
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, (list, tuple)):
        return type(value)(_across(v) for v in value) if type(value) in (list, tuple) else tuple(_across(v) for v in value)
    if isinstance(value, dict):
        return {k: _across(v) for k, v in value.items()}
    return Opaque(type(value).__name__)


def _copy_back(target, source):
    """The student's in-place changes to an argument, into the caller's object."""
    if isinstance(target, np.ndarray) and isinstance(source, np.ndarray) and target.shape == source.shape:
        target[...] = source
    elif isinstance(target, dict) and isinstance(source, dict):
        target.clear()
        target.update(copy.deepcopy(source))
    elif isinstance(target, list) and isinstance(source, list):
        target[:] = copy.deepcopy(source)
    elif isinstance(target, SimpleNamespace) and isinstance(source, SimpleNamespace):
        target.__dict__.clear()
        target.__dict__.update(copy.deepcopy(vars(source)))


class Proxy:
    """A student's function seen from the grader's process (module docstring)."""

    def __init__(self, function):
        self._function = function
        self.__name__ = function.__name__
        self.__signature__ = inspect.signature(function)

    def __call__(self, *args, **kwargs):
        their_args, their_kwargs = copy.deepcopy(args), copy.deepcopy(kwargs)
        try:
            answer = self._function(*their_args, **their_kwargs)
        except NotImplementedError:
            raise NotImplementedError() from None
        except Exception as error:
            raise type(type(error).__name__, (Exception,), {})(str(error)) from None
        for mine, theirs in zip(args, their_args):
            _copy_back(mine, theirs)
        for name, value in kwargs.items():
            _copy_back(value, their_kwargs[name])
        return _across(answer)


@pytest.fixture(autouse=True)
def strict(monkeypatch):
    monkeypatch.setenv(STRICT, "1")


def _message(check, function, **kwargs):
    with pytest.raises(CheckFailed) as caught:
        check(function, **kwargs)
    return str(caught.value)


def test_the_proxy_is_what_the_grader_hands_over():
    proxy = Proxy(step_right)
    assert not inspect.isfunction(proxy) and not hasattr(proxy, "__code__") and not hasattr(proxy, "__globals__")
    assert list(inspect.signature(proxy).parameters)[:2] == ["gamma", "w_hat"]
    memory = {"x": np.zeros(2)}
    Proxy(lambda m: m.update(x=np.ones(2)) or 1.0)(memory)
    assert memory["x"].tolist() == [1.0, 1.0], "the student's in-place change comes back"


@pytest.mark.parametrize("check, answer, kwargs, words", [
    (allocation.check_allocation_matrix, allocation_wrong_tau_y_sign, {"plot": False},
     ["entry (3, 1)", "tau_y for rotor 1 is -l c_T"]),
    (coriolis.check_coriolis_matrix, coriolis_course_form, {"plot": False}, ["makes Mdot - 2C non-skew"]),
    (outer_loop.check_outer_loop_inversion, inversion_roll_sign, {"plot": False}, ["phi_d: sign"]),
    (ground_effect.check_ground_effect_ratio, ground_effect_with_diameter, {"plot": False}, ["diameter"]),
    (estimator.check_estimator_step, step_gauss_seidel, {"r": 3}, ["gamma_2 uses gamma_1(k+1), already updated"]),
    (voliro.check_voliro_allocation, voliro_numpy("arctan"), {"plot": False}, ["off by 180 deg where F_v,i < 0"]),
    (geometric.check_geometric_controller, geometric_numpy(feedforward=False), {"t_final": 0.5, "plot": False},
     ["lacks the omega_d feedforward"]),
])
def test_a_planted_mistake_gets_its_message_through_the_proxy(check, answer, kwargs, words):
    text = _message(check, Proxy(answer), **kwargs)
    for word in words:
        assert word in text, text


def test_right_answers_pass_through_the_proxy():
    assert allocation.check_scaling(Proxy(lambda l, c_T, c_Q: allocation.reference_matrix(l, c_T, c_Q, "clockwise")))
    assert estimator.check_estimate(Proxy(step_right), flight=estimator.course_flight(0.5), plot=False)
    assert geometric.check_geometric_controller(Proxy(geometric_numpy()), t_final=0.5, plot=False)
    assert voliro.check_voliro_flight(Proxy(voliro_numpy()), t_final=0.3, plot=False)


def test_a_stub_an_exception_and_an_opaque_answer_through_the_proxy():
    def allocation_matrix(l, c_T, c_Q):
        raise NotImplementedError()
    assert "allocation_matrix is not written yet" in _message(allocation.check_allocation_matrix,
                                                              Proxy(allocation_matrix), plot=False)

    class MyError(Exception):
        pass

    def coriolis_matrix(eta, eta_dot, I_b):
        raise MyError("no Q_dot yet")
    text = _message(coriolis.check_coriolis_matrix, Proxy(coriolis_matrix), plot=False)
    assert "your coriolis_matrix raised MyError: no Q_dot yet" in text, text

    def ground_effect_ratio(z, rho):
        return (x for x in z)
    text = _message(ground_effect.check_ground_effect_ratio, Proxy(ground_effect_ratio), plot=False)
    assert "your function returned a generator" in text, text

    def geometric_controller(t, state, reference, params, memory):
        return {"u_T": 12.0}
    text = _message(geometric.check_geometric_controller, Proxy(geometric_controller), t_final=0.5, plot=False)
    assert "geometric_controller's command" in text and "returned a dict" in text, text

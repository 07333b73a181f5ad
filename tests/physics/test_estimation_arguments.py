"""Issue 26, defect 1: the estimator's compiled step checks its arguments before the compiled code.

Before, ``observer_step`` and ``observer_update`` were numba functions called directly: a gamma
wider than delta_q read past the arrays' ends (garbage such as 5.4e297, or a segmentation fault
with 10**7 columns), a MATLAB-transposed gamma read K past its end, an integer gamma truncated the
estimate, and a read-only gamma gave numba's raw TypingError.
"""
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from numba import njit

from multirotor_lib.physics import estimation, estimator_filters

K2 = np.array([1.0, 2.0])
ENTRY_POINTS = {"observer_step": estimation.observer_step, "observer_update": estimation.observer_update}


def test_a_gamma_ten_million_channels_wide_is_an_error_not_a_segfault():
    code = textwrap.dedent("""
        import numpy as np
        from multirotor_lib.physics import estimation
        for step in (estimation.observer_step, estimation.observer_update):
            try:
                step(np.zeros((2, 10**7)), np.array([1., 2.]), 1e-3, np.ones(6), np.zeros(6))
            except ValueError as error:
                assert "gamma" in str(error) and "(2, 6)" in str(error), error
            else:
                raise SystemExit("no error")
        print("refused")
    """)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, f"rc {run.returncode} (a negative rc is a signal): {run.stderr[-2000:]}"
    assert run.stdout.strip().endswith("refused")


@pytest.mark.parametrize("name", ENTRY_POINTS)
def test_a_gamma_wider_than_delta_q_is_refused_naming_the_shape(name):
    with pytest.raises(ValueError, match=r"gamma must have shape \(r, n\) = \(2, 6\).*got \(2, 1000\)"):
        ENTRY_POINTS[name](np.zeros((2, 1000)), K2, 1e-3, np.ones(6), np.zeros(6))


@pytest.mark.parametrize("name", ENTRY_POINTS)
def test_a_matlab_transposed_gamma_is_refused_as_such(name):
    with pytest.raises(ValueError, match=r"gamma has shape \(6, 2\).*MATLAB.*expected \(r, n\) = \(2, 6\).*gamma\.T"):
        ENTRY_POINTS[name](np.zeros((6, 2)), K2, 1e-3, np.ones(6), np.zeros(6))


def test_an_integer_gamma_is_converted_by_observer_step_not_truncated():
    new = estimation.observer_step(np.zeros((2, 6), int), K2, 1e-3, np.full(6, 0.5), np.zeros(6))
    assert new.dtype == np.float64 and np.allclose(new[0], 0.5)
    # integer gains, momentum and model terms too
    assert np.allclose(estimation.observer_step(np.zeros((1, 3)), [2], 1e-3, [1, 1, 1], [0, 0, 0])[0], 2.0)


def test_an_integer_gamma_is_refused_by_observer_update_which_writes_in_place():
    gamma = np.zeros((2, 6), int)
    with pytest.raises(TypeError, match="gamma must be a float64 array.*int64.*truncate"):
        estimation.observer_update(gamma, K2, 1e-3, np.full(6, 0.5), np.zeros(6))


def test_read_only_arrays_work_or_are_refused_clearly_never_a_numba_typing_error():
    gamma = np.zeros((2, 6))
    gamma.flags.writeable = False
    K, dq, L = K2.copy(), np.ones(6), np.zeros(6)
    for a in (K, dq, L):
        a.flags.writeable = False
    assert np.allclose(estimation.observer_step(gamma, K, 1e-3, dq, L)[0], 1.0)
    with pytest.raises(ValueError, match="gamma is read-only"):
        estimation.observer_update(gamma, K, 1e-3, dq, L)
    with pytest.raises(ValueError, match="gamma must be C-contiguous"):
        estimation.observer_update(np.zeros((6, 2)).T, K, 1e-3, dq, L)
    writable = np.zeros((2, 6))
    estimation.observer_update(writable, K, 1e-3, dq, L)         # read-only inputs are read, not written
    assert np.allclose(writable[0], 1.0)


@pytest.mark.parametrize("name", ENTRY_POINTS)
@pytest.mark.parametrize("argument, bad, message", [
    ("K", np.array([1.0, 2.0 + 1j]), "K .*complex"),
    ("delta_q", np.ones(6) + 1j, "delta_q .*complex"),
    ("L_k", np.zeros(5), r"L_k .*shape of delta_q \(6,\), got \(5,\)"),
    ("K", np.array([]), "K .*at least one gain"),
    ("K", np.array([1.0, np.nan]), "K .*finite"),
    ("delta_q", np.array([np.inf] + [0.0] * 5), "delta_q .*finite"),
    ("gamma", np.full((2, 6), np.nan), "gamma must be finite"),
    ("Ts", 0.0, "Ts must be a positive"),
    ("Ts", 1e-3 + 1j, "Ts must be a positive"),
    ("delta_q", "abc", "delta_q .*real numbers"),
    ("gamma", np.zeros(6), "gamma must"),
])
def test_each_wrong_argument_is_named(name, argument, bad, message):
    args = {"gamma": np.zeros((2, 6)), "K": K2, "Ts": 1e-3, "delta_q": np.ones(6), "L_k": np.zeros(6)}
    args[argument] = bad
    before = args["gamma"].copy()
    with pytest.raises((ValueError, TypeError), match=message):
        ENTRY_POINTS[name](**args)
    assert np.array_equal(args["gamma"], before, equal_nan=True), "nothing is written when an argument is wrong"


def test_tuples_still_work_from_python_and_the_step_still_compiles_inside_numba():
    gamma = np.zeros((2, 6))
    estimation.observer_update(gamma, K2, 1e-3, tuple(np.ones(6)), tuple(np.zeros(6)))
    assert np.allclose(gamma[0], 1.0)

    @njit
    def two_steps(gamma, K, dq, L):
        estimation.observer_update(gamma, K, 1e-3, dq, L)
        return estimation.observer_step(gamma, K, 1e-3, dq, L)

    assert np.array_equal(two_steps(np.zeros((2, 6)), K2, np.ones(6), np.zeros(6)),
                          estimation.observer_step(gamma, K2, 1e-3, np.ones(6), np.zeros(6)))


def test_the_offline_estimators_refuse_complex_momentum():
    q = np.zeros((10, 6)) + 1j
    with pytest.raises(TypeError, match="q must be real"):
        estimation.cascade_estimate(q, np.zeros((10, 6)), 1e-3, K2)
    with pytest.raises(TypeError, match="L must be real"):
        estimation.sos_estimate(np.zeros((10, 6)), np.zeros((10, 6)) + 1j, 1e-3, estimator_filters.butterworth(2, 1.0))
    with pytest.raises(TypeError, match="K must be real"):
        estimation.cascade_estimate(np.zeros((10, 6)), np.zeros((10, 6)), 1e-3, K2 + 1j)

"""Argument checks shared by the library: each error names the argument, its unit and what was expected.

>>> positive_number(2, "mass", "kg")
2.0
>>> positive_number(-1.0, "mass", "kg")
Traceback (most recent call last):
    ...
ValueError: mass must be a positive finite number [kg], got -1.0
"""
import numbers

import numpy as np


def _real(value, name, unit, expected):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.ndarray)) \
            or np.ndim(value) != 0:
        raise TypeError(f"{name} must be {expected} [{unit}], got {value!r}")
    return float(value)


def positive_number(value, name, unit=""):
    """``value`` as a float, checked finite and > 0."""
    number = _real(value, name, unit, "a positive finite number")
    if not (np.isfinite(number) and number > 0.0):
        raise ValueError(f"{name} must be a positive finite number [{unit}], got {value!r}")
    return number


def non_negative_number(value, name, unit=""):
    """``value`` as a float, checked finite and >= 0."""
    number = _real(value, name, unit, "a non-negative finite number")
    if not (np.isfinite(number) and number >= 0.0):
        raise ValueError(f"{name} must be a non-negative finite number [{unit}], got {value!r}")
    return number


def finite_vector(value, name, size=3):
    """``value`` as a float array of shape (size,), checked finite."""
    vector = np.asarray(value, dtype=float)
    if vector.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {vector.shape}")
    if not np.all(np.isfinite(vector)):
        raise ValueError(f"{name} must be finite, got {vector}")
    return vector


def check_flag(value, name):
    """``value`` if it is a bool (numpy bools accepted), else a TypeError naming ``name``."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def gain_matrix(K, name):
    """A gain as a 3x3 symmetric positive-definite matrix from a scalar, 3 diagonal entries or 3x3."""
    K = np.asarray(K, dtype=float)
    if K.ndim == 0:
        K = K * np.eye(3)
    elif K.shape == (3,):
        K = np.diag(K)
    elif K.shape != (3, 3):
        raise ValueError(f"{name} must be a scalar, 3 diagonal entries or a 3x3 matrix, got shape {K.shape}")
    if not np.all(np.isfinite(K)):
        raise ValueError(f"{name} must be finite, got {K.tolist()}")
    if not np.allclose(K, K.T) or np.linalg.eigvalsh(K).min() <= 0.0:
        raise ValueError(f"{name} must be positive (definite), got {K.tolist()}")
    return K

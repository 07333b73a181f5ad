"""Rest-to-rest trajectory planning: polynomial time laws of order 3, 5 and 7.

A rest-to-rest motion from ``p_start`` to ``p_end`` in ``duration`` seconds is
``p(t) = p_start + (p_end - p_start) s(tau)`` with ``tau = (t - t_start) / duration``
and a polynomial time law ``s(tau)`` (Siciliano et al., *Robotics*, sec. 4.2.1):

* order 3: ``s(0) = 0``, ``s(1) = 1``, zero velocity at both ends;
* order 5: also zero acceleration at both ends;
* order 7: also zero jerk at both ends (the course's planner).

Before ``t_start`` the reference rests at the start, after ``t_start + duration``
it holds the end point (all derivatives zero).  Yaw ``psi`` follows the same law.

>>> import numpy as np
>>> law = polynomial_time_law(np.array([0.0, 0.5, 1.0, 2.0]), duration=1.0, order=7)
>>> np.round(law[:, 0], 6)      # s: 0 at the start, 1/2 half-way, 1 at the end and after
array([0. , 0.5, 1. , 1. ])
>>> ref = course_trajectory().sample(np.array([0.0, 20.0, 30.0]))
>>> ref.p[-1], round(float(np.degrees(ref.psi[-1])), 6)
(array([ 1.,  1., -4.]), 20.0)
"""
from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.polynomial import Polynomial

from multirotor_lib import course
from multirotor_lib.layout import Layout
from multirotor_lib.checks import real_array

#: Polynomial orders with rest-to-rest boundary conditions (velocity / +acceleration / +jerk).
ORDERS = (3, 5, 7)

#: One row of :meth:`Reference.table`, handed to a controller kernel at each sample (a kernel reads
#: ``ref_row[REFERENCE_LAYOUT.offsets.psi_d]``).
REFERENCE_LAYOUT = Layout(("p_d", (3,)), ("v_d", (3,)), ("a_d", (3,)), ("j_d", (3,)), ("s_d", (3,)),
                          ("psi_d", ()), ("psi_d_dot", ()), ("psi_d_ddot", ()))
#: Columns of :meth:`Reference.table` (a slice per vector, an int per scalar).
REFERENCE_COLUMNS = REFERENCE_LAYOUT.columns
#: Width of one reference row.
REFERENCE_WIDTH = REFERENCE_LAYOUT.size


def _check_order(order):
    if order not in ORDERS:
        raise ValueError(f"order must be one of {ORDERS} (rest-to-rest polynomial), got {order!r}")


def _check_duration(duration):
    duration = float(duration)
    if not np.isfinite(duration) or duration <= 0.0:
        raise ValueError(f"duration must be a positive number of seconds, got {duration}")
    return duration


def time_law_coefficients(order):
    """Coefficients ``c_0..c_n`` of the rest-to-rest law ``s(tau) = sum c_i tau^i`` (ascending).

    They solve the boundary conditions ``s(0) = 0``, ``s(1) = 1`` and
    ``s^(k)(0) = s^(k)(1) = 0`` for ``k = 1 .. (order - 1) / 2``.

    >>> time_law_coefficients(5)
    array([  0.,   0.,   0.,  10., -15.,   6.])
    """
    _check_order(order)
    n_derivatives = (order - 1) // 2
    rows, rhs = [], []
    for at, value in ((0.0, 0.0), (1.0, 1.0)):
        for k in range(n_derivatives + 1):
            # k-th derivative of tau^i at `at`: i!/(i-k)! at^(i-k)
            row = [0.0 if i < k else float(np.prod(np.arange(i - k + 1, i + 1))) * at ** (i - k)
                   for i in range(order + 1)]
            rows.append(row)
            rhs.append(value if k == 0 else 0.0)
    coefficients = np.linalg.solve(np.array(rows), np.array(rhs))
    return np.round(coefficients, 9) + 0.0  # exact integers; "+ 0.0" turns -0. into 0.


def polynomial_time_law(t, *, duration, order=7, t_start=0.0):
    """The time law and its derivatives on a time grid.

    Parameters
    ----------
    t : array_like, shape (N,)
        Times [s].
    duration : float
        Motion time [s], > 0.
    order : {3, 5, 7}
    t_start : float
        Start of the motion [s].

    Returns
    -------
    ndarray, shape (N, 5)
        ``s, s_dot [1/s], s_ddot [1/s^2], s_dddot [1/s^3], s_ddddot [1/s^4]``.
        Outside ``[t_start, t_start + duration]`` s is 0 or 1 and its derivatives 0.
        The order-3 law's acceleration (order 5: jerk) jumps at the ends; the
        impulses of the next derivative are not represented.
    """
    _check_order(order)
    duration = _check_duration(duration)
    t = real_array(t, "t")
    if t.ndim != 1 or not np.all(np.isfinite(t)):
        raise ValueError(f"t must be a finite 1-D array of times, got shape {t.shape}")
    tau = (t - float(t_start)) / duration
    inside = (tau >= 0.0) & (tau <= 1.0)
    tau_clipped = np.clip(tau, 0.0, 1.0)
    law = Polynomial(time_law_coefficients(order))
    out = np.empty((t.size, 5))
    for k in range(5):
        values = law.deriv(k)(tau_clipped) / duration ** k if k else law(tau_clipped)
        out[:, k] = values if k == 0 else np.where(inside, values, 0.0)
    return out


def peak_time_law_acceleration(order=7):
    """Largest ``|s''(tau)|`` of the rest-to-rest law of ``order`` over ``tau`` in [0, 1] (7.513 for order 7)."""
    law = Polynomial(time_law_coefficients(order))
    jerk_roots = law.deriv(3).roots()
    candidates = [0.0, 1.0] + [float(r.real) for r in jerk_roots if abs(r.imag) < 1e-12 and 0 <= r.real <= 1]
    return max(abs(float(law.deriv(2)(tau))) for tau in candidates)


def minimum_duration(distance, a_max, *, order=7):
    """Shortest rest-to-rest duration [s] over ``distance`` [m] whose peak acceleration stays at
    ``a_max`` [m/s^2]: ``T = sqrt(distance s''_max / a_max)`` -- the planner limit behind ``mu_z < g``
    when ``a_max`` is a fraction of g for a descent."""
    distance = abs(float(distance))
    a_max = float(a_max)
    if not np.isfinite(a_max) or a_max <= 0.0:
        raise ValueError(f"a_max must be a positive acceleration [m/s^2], got {a_max}")
    if not np.isfinite(distance) or distance == 0.0:
        raise ValueError(f"distance must be a non-zero finite length [m], got {distance}")
    return float(np.sqrt(distance * peak_time_law_acceleration(order) / a_max))


@dataclass(frozen=True)
class Reference:
    """A reference sampled on a time grid (NED, SI units).

    ``p`` [m], ``v`` [m/s], ``a`` [m/s^2], ``j`` (jerk) [m/s^3], ``s`` (snap) [m/s^4],
    all (N, 3); yaw ``psi`` [rad], ``psi_dot`` [rad/s], ``psi_ddot`` [rad/s^2], (N,).
    """
    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    j: np.ndarray
    s: np.ndarray
    psi: np.ndarray
    psi_dot: np.ndarray
    psi_ddot: np.ndarray

    def table(self):
        """(N, 18) rows ``[p_d, v_d, a_d, j_d, s_d, psi_d, psi_d_dot, psi_d_ddot]`` (see REFERENCE_COLUMNS)."""
        return self._table

    @cached_property
    def _table(self):
        table = np.ascontiguousarray(np.column_stack([
            self.p, self.v, self.a, self.j, self.s, self.psi, self.psi_dot, self.psi_ddot]))
        table.flags.writeable = False
        return table

    def sample(self, t):
        """This reference itself when ``t`` is its own grid (lets a sampled reference be simulated)."""
        t = real_array(t, "t")
        if t.shape != self.t.shape or not np.allclose(t, self.t, rtol=0.0, atol=1e-12):
            raise ValueError("this Reference was sampled on another time grid; sample the plan again on t")
        return self


def _point(p, name):
    p = real_array(p, "p")
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{name} must be a finite 3-vector [m], got {p!r}")
    return p


@dataclass(frozen=True)
class RestToRest(course.RestToRestFacts):
    """Plan of a rest-to-rest motion ``p_start -> p_end``, ``psi_start -> psi_end``: the course's
    facts (:class:`~multirotor_lib.course.RestToRestFacts`, whose fields it has) and a start time.

    Each axis and the yaw follow :func:`polynomial_time_law` of ``order`` over
    ``duration`` seconds starting at ``t_start``; the end point is held afterwards.
    Call :meth:`sample` on a time grid to get a :class:`Reference`.
    """
    t_start: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "p_start", tuple(_point(self.p_start, "p_start")))
        object.__setattr__(self, "p_end", tuple(_point(self.p_end, "p_end")))
        object.__setattr__(self, "duration", _check_duration(self.duration))
        _check_order(self.order)
        for name in ("psi_start", "psi_end", "t_start"):
            value = float(getattr(self, name))
            if not np.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value}")
            object.__setattr__(self, name, value)

    def sample(self, t):
        """The :class:`Reference` at times ``t`` (1-D array) [s] (read-only arrays; the last few
        samplings, up to :data:`SAMPLE_CACHE_BYTES`, are cached, so re-simulating the same flight
        does not re-plan it)."""
        t = real_array(t, "t")
        return _cached_sample(self, t.tobytes(), t.shape)

    def _sample(self, t):
        law = polynomial_time_law(t, duration=self.duration, order=self.order, t_start=self.t_start)
        start, delta = np.array(self.p_start), np.array(self.p_end) - np.array(self.p_start)
        d_psi = self.psi_end - self.psi_start
        p, v, a, j, s = (start * (k == 0) + np.outer(law[:, k], delta) for k in range(5))
        return Reference(t=real_array(t, "t"), p=p, v=v, a=a, j=j, s=s,
                         psi=self.psi_start + d_psi * law[:, 0], psi_dot=d_psi * law[:, 1],
                         psi_ddot=d_psi * law[:, 2])


#: Bytes the cache of :meth:`RestToRest.sample` may hold (its samplings, their reference tables and
#: keys); the least recently used samplings are dropped first, and a larger one is not kept.
SAMPLE_CACHE_BYTES = 128 * 2 ** 20
#: At most this many samplings are kept, whatever their size.
SAMPLE_CACHE_ENTRIES = 8
_SAMPLE_CACHE = OrderedDict()     # (plan, t bytes, shape) -> (Reference, bytes held)


def sampling_bytes(n_samples):
    """Bytes one cached sampling of ``n_samples`` holds: 19 arrays' worth of floats per sample (t, p, v,
    a, j, s, yaw and its rates), its (N, 18) table (:meth:`Reference.table`) and the key's times.

    >>> sampling_bytes(1_000_001) / 1e6    # a 1000 s flight at 1 kHz   # doctest: +ELLIPSIS
    304.0...
    """
    return int(n_samples) * 8 * (19 + REFERENCE_WIDTH + 1)


def sample_cache_bytes():
    """Bytes the samplings cached by :meth:`RestToRest.sample` hold now."""
    return sum(size for _, size in _SAMPLE_CACHE.values())


def clear_sample_cache():
    """Forget every cached sampling."""
    _SAMPLE_CACHE.clear()


def _cached_sample(plan, t_bytes, shape):
    key = (plan, t_bytes, shape)
    if key in _SAMPLE_CACHE:
        _SAMPLE_CACHE.move_to_end(key)
        return _SAMPLE_CACHE[key][0]
    t = np.frombuffer(t_bytes, dtype=float).reshape(shape)
    reference = plan._sample(t.copy())
    for name in Reference.__dataclass_fields__:
        getattr(reference, name).flags.writeable = False
    size = sampling_bytes(t.size)
    if size <= SAMPLE_CACHE_BYTES:
        _SAMPLE_CACHE[key] = (reference, size)
        while len(_SAMPLE_CACHE) > SAMPLE_CACHE_ENTRIES or sample_cache_bytes() > SAMPLE_CACHE_BYTES:
            _SAMPLE_CACHE.popitem(last=False)
    return reference


def rest_to_rest(t, p_start, p_end, *, duration, order=7, psi_start=0.0, psi_end=0.0, t_start=0.0):
    """Sampled rest-to-rest reference (shortcut for ``RestToRest(...).sample(t)``)."""
    return RestToRest(p_start, p_end, duration, order, psi_start, psi_end, t_start).sample(t)


def hover(p=(0.0, 0.0, -1.0), *, psi=0.0):
    """Plan that holds the point ``p`` [m] and yaw ``psi`` [rad] (a zero-length rest-to-rest)."""
    return RestToRest(p, p, 1.0, 7, psi, psi)


def course_trajectory(facts=None, *, order=None, duration=None, p_start=None, p_end=None, psi_start=None,
                      psi_end=None):
    """The plan of a course trajectory: ``facts`` (a :class:`~multirotor_lib.course.RestToRestFacts`;
    None: the template's, exercise 5 of 2024 / 4 of 2025: order 7, (0, 0, -1) -> (1, 1, -4) m in 20 s,
    yaw 0 -> 20 deg), with any of its fields replaced by the keyword of the same name.

    Simulated to 30 s it holds the end point for the last 10 s.
    """
    facts = course.TEMPLATE_TRAJECTORY if facts is None else facts
    if not isinstance(facts, course.RestToRestFacts):
        raise TypeError(f"facts must be None or a course.RestToRestFacts, got {type(facts).__name__}")
    given = dict(order=order, duration=duration, p_start=p_start, p_end=p_end, psi_start=psi_start, psi_end=psi_end)
    f = {name: getattr(facts, name) if value is None else value for name, value in given.items()}
    return RestToRest(f["p_start"], f["p_end"], f["duration"], f["order"], f["psi_start"], f["psi_end"])

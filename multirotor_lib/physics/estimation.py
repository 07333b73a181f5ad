"""Momentum-based estimator of the external wrench, of order r (exercise 4).

Generalised momentum of the RPY model (COURSE.md, exercise 4)::

    q = [m I_3, 0; 0, M(eta)] [p_dot; eta_dot]
    L = [m g e3 - u_T R_b e3 ;  C^T(eta, eta_dot) eta_dot + Q^T tau_b]

so that ``q_dot = L + w`` with ``w = [f_e ; tau_e]`` (world force [N], eta-space
torque [N m], ``tau_e = Q^T tau_e,body``). The estimator of order r,

    gamma_1 = K_1 (q - int(w_hat + L) dt),   gamma_i = K_i int(-w_hat + gamma_{i-1}) dt,   w_hat = gamma_r,

filters the true wrench through ``G(s) = c_0 / (s^r + c_{r-1} s^{r-1} + ... + c_0)``
with ``prod_{i=j+1..r} K_i = c_j`` (the filter and its gains:
:mod:`~multirotor_lib.physics.estimator_filters`). Two realisations are offered:

* ``form="course"`` — the class's discrete cascade (forward Euler at Ts, zero
  start), step for step; students can compare their MATLAB numbers with it.
  At high order it fails: the gains carry the coefficients c_j, which span
  many decades (1e24 for a Butterworth filter of order 100) and determine the
  poles only to a precision far worse than double.
* ``form="robust"`` — the same filter acting on the momentum residual,
  ``w_hat = G(s)[s q] - G(s)[L]``, realised as a chain of second-order
  (and first-order) sections built from the poles themselves, each of unit DC
  gain; ``s G(s)`` is proper for r >= 1, so q is never differentiated
  numerically. With ``discretization="euler"`` each section is discretised by
  the same substitution ``s -> (z - 1)/Ts`` the course's cascade amounts to,
  so both forms agree to rounding where the cascade works.

Before either form runs, the discrete poles are checked
(:func:`~multirotor_lib.physics.estimator_discretization.check_discretization`): an unstable
realisation raises ``UnstableEstimatorError``, a barely stable one warns
``MarginalStabilityWarning``. How the order trades tracking speed against noise:
:mod:`~multirotor_lib.physics.estimator_noise`; the figure: :mod:`multirotor_lib.plotting.wrench`.

>>> from multirotor_lib.physics.estimator_filters import butterworth
>>> q = np.outer(np.arange(3000) * 1e-3, np.ones(6))      # q grows at 1 per second: w = 1 - L = 1
>>> w_hat = sos_estimate(q, np.zeros_like(q), 1e-3, butterworth(2, 20.0))
>>> np.round(w_hat[-1], 6)
array([1., 1., 1., 1., 1., 1.])
"""
from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
from numba import njit
from numba.extending import overload

from multirotor_lib.physics.dynamics import GRAVITY, C_matrix, generalized_momentum
from multirotor_lib.physics.estimator_discretization import DISCRETIZATIONS, check_discretization, discrete_sections
from multirotor_lib.physics.estimator_filters import EstimatorFilter, denominator_from_gains
from multirotor_lib.physics.rotations import Q_matrix
from multirotor_lib.checks import positive_number, real_array
from multirotor_lib.compile_notice import announce

announce(__file__)   # numba compiles this module's functions now, or loads them from its cache

FORMS = ("course", "robust")

#: The course cascade is declared diverged when |w_hat| exceeds this multiple of the largest momentum
#: residual. A stable filter's output is bounded by ||g||_1 times its input's bound; ||g||_1 is 1 for the
#: binomial family and below 10 for Butterworth filters up to order 150, so 1e3 flags only a blow-up.
DIVERGENCE_FACTOR = 1e3


class EstimatorDivergedError(ValueError):
    """The course's cascade realisation blew up; ``partial`` holds the estimate up to ``index`` (NaN after)."""

    def __init__(self, message, *, index, time, partial):
        super().__init__(message)
        self.index, self.time, self.partial = index, time, partial


# --------------------------------------------------------------------------------------------
# Momentum and model terms from a flight log
# --------------------------------------------------------------------------------------------

def thrust_axis(eta):
    """``R_b e3`` for ``R_b = Rz(psi) Ry(theta) Rx(phi)``; eta (3,) or (N, 3) [rad]."""
    eta = real_array(eta, "eta", unit="rad")
    sphi, cphi = np.sin(eta[..., 0]), np.cos(eta[..., 0])
    sth, cth = np.sin(eta[..., 1]), np.cos(eta[..., 1])
    spsi, cpsi = np.sin(eta[..., 2]), np.cos(eta[..., 2])
    return np.stack([cpsi * sth * cphi + spsi * sphi, spsi * sth * cphi - cpsi * sphi, cth * cphi], axis=-1)


_TERMS_CACHE = weakref.WeakKeyDictionary()  # FlightLog -> (q, L); logs are immutable, so this is safe


def momentum_terms(log):
    """Momentum ``q`` and model term ``L`` (both (N, 6), read-only) of a :class:`~multirotor_lib.experiments.flightlog.FlightLog`.

    ``q = [m p_dot ; M(eta) eta_dot]``, ``L = [m g e3 - u_T R_b e3 ; C^T eta_dot + Q^T tau_b]``
    with the log's model mass and inertia, so that ``q_dot = L + w`` (``C`` the
    factorisation with ``M_dot = C + C^T``). Computed once per log and remembered.
    """
    try:
        return _TERMS_CACHE[log]
    except (KeyError, TypeError):
        pass
    m, I_b = log.mass, log.inertia
    q = generalized_momentum(m, I_b, log.eta, log.p_dot, log.eta_dot)
    L_force = m * GRAVITY * np.array([0.0, 0.0, 1.0]) - log.u_T[:, None] * thrust_axis(log.eta)
    C = C_matrix(log.eta, log.eta_dot, I_b)
    Q = Q_matrix(log.eta)
    L_torque = np.einsum("nji,nj->ni", C, log.eta_dot) + np.einsum("nji,nj->ni", Q, log.tau_b)
    L = np.concatenate([L_force, L_torque], axis=1)
    q.flags.writeable = False
    L.flags.writeable = False
    try:
        _TERMS_CACHE[log] = (q, L)
    except TypeError:  # not weak-referenceable: just do not remember
        pass
    return q, L


def momentum_residual(q, L, Ts):
    """Unfiltered wrench ``(q(k+1) - q(k)) / Ts - L(k)`` (N-1, 6): the input the estimator low-passes."""
    q, L = _check_momentum(q, L, Ts)
    return np.diff(q, axis=0) / Ts - L[:-1]


def disturbance_wrench(log):
    """The wrench the estimator should reconstruct, from the log's known truths (N, 6).

    Subtracting the true dynamics from the model the estimator uses gives
    ``f = f_e + (m - m_true)(p_ddot - g e3)`` (world [N]) and ``tau = Q^T tau_e``
    (eta-space [N m]; the log's inertia is taken as the true one). At rest on
    the course's flight this is ``[0.5, 0.5, -2.4525]`` N. ``p_ddot`` is the log's
    own when recorded, else ``np.gradient`` of ``p_dot``. Raises ValueError when
    the truths are not recorded.
    """
    if not log.disturbances_known:
        raise ValueError(f"{log.source or 'this log'} does not record the applied disturbances "
                         "(f_e, tau_e, true_mass); load the workspace with edition=...")
    p_ddot = log.p_ddot if log.p_ddot is not None else np.gradient(log.p_dot, log.t, axis=0)
    force = log.f_e + (log.mass - log.true_mass) * (p_ddot - GRAVITY * np.array([0.0, 0.0, 1.0]))
    torque = np.einsum("nji,nj->ni", Q_matrix(log.eta), log.tau_e)
    return np.concatenate([force, torque], axis=1)


def reference_wrench(log):
    """What an estimate is compared with (N, 6): :func:`disturbance_wrench` when the log records the truths,
    else the unfiltered residual ``(q(k+1) - q(k))/Ts - L(k)`` (its last row repeated) — the wrench the
    estimator low-passes, exact for a noise-free simulated log.
    """
    if log.disturbances_known:
        return disturbance_wrench(log)
    q, L = momentum_terms(log)
    residual = momentum_residual(q, L, log.Ts)
    return np.concatenate([residual, residual[-1:]], axis=0)


def _check_momentum(q, L, Ts):
    q, L = real_array(q, "q"), real_array(L, "L")
    if q.ndim != 2 or q.shape[0] < 2:
        raise ValueError(f"q must have shape (N, channels) with N >= 2, got {q.shape}")
    if L.shape != q.shape:
        raise ValueError(f"L must have the shape of q {q.shape}, got {L.shape}")
    for name, a in (("q", q), ("L", L)):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} has non-finite samples (first at row {np.flatnonzero(~np.isfinite(a).all(1))[0]})")
    positive_number(Ts, "Ts", "s")
    return q, L


# --------------------------------------------------------------------------------------------
# The course's discrete cascade (numba)
# --------------------------------------------------------------------------------------------

def observer_step(gamma, K, Ts, delta_q, L_k):
    """One step of the course's discrete estimator: ``gamma(k+1)`` (a new array), compiled (numba).

    ``gamma`` (r, n) holds gamma_1..gamma_r at step k, one row per stage (n channels, 6 for the
    wrench), ``K`` (r,) the gains, ``Ts`` [s], ``delta_q = q(k+1) - q(k)`` (n,)
    and ``L_k = L(k)`` (n,)::

        gamma_1(k+1) = gamma_1(k) + K_1 [delta_q - Ts (w_hat(k) + L(k))]
        gamma_i(k+1) = gamma_i(k) + K_i Ts (-w_hat(k) + gamma_{i-1}(k))      i = 2..r

    and ``w_hat(k+1) = gamma(k+1)[r - 1]``. Start from ``np.zeros((r, 6))``.
    In a control loop at step k+1: measure q(k+1), update with the q(k), L(k)
    kept from step k, use ``w_hat(k+1)`` in the control law, then form L(k+1)
    from the torque and thrust just commanded and keep it for the next step.
    (:func:`observer_update` is the same step in place, for a loop that allocates nothing;
    :func:`observer_step_numpy` is the same recursion in plain numpy, to read;
    :func:`cascade_estimate` runs it over a whole log.)

    Called from Python, the arguments are checked before the compiled step runs: shapes (a
    MATLAB-style ``gamma`` (n, r), stages in columns, is refused as such), real finite numbers
    (integers are converted, complex values refused); each error names the argument. Called from
    another numba function it is the compiled step itself (:func:`_observer_update_kernel`), unchecked.

    >>> observer_step(np.zeros((2, 6), dtype=int), [1.0, 2.0], 1e-3, np.full(6, 0.5), np.zeros(6))[0]
    array([0.5, 0.5, 0.5, 0.5, 0.5, 0.5])
    """
    gamma, K, Ts, delta_q, L_k = _observer_arguments(gamma, K, Ts, delta_q, L_k, in_place=False)
    _checked_update(gamma, K, Ts, delta_q, L_k)
    return gamma


def observer_step_numpy(gamma, K, Ts, delta_q, L_k):
    """:func:`observer_step` in plain numpy, to read: ``gamma(k+1)`` (a new (r, n) array).

    ``w_hat(k) = gamma_r(k)``, then, all stages from step k::

        gamma_1(k+1) = gamma_1(k) + K_1 [delta_q - Ts (w_hat(k) + L(k))]
        gamma_i(k+1) = gamma_i(k) + K_i Ts (-w_hat(k) + gamma_{i-1}(k))      i = 2..r

    No argument checks: the readable twin of the compiled step (:func:`observer_step`,
    :func:`observer_update`, :func:`_observer_update_kernel`), equal to it to the last bit
    (tests/controllers/test_twins.py).

    >>> observer_step_numpy(np.zeros((2, 6)), np.array([1.0, 2.0]), 1e-3, np.full(6, 0.5), np.zeros(6))[0]
    array([0.5, 0.5, 0.5, 0.5, 0.5, 0.5])
    """
    gamma, K = np.asarray(gamma, dtype=float), np.asarray(K, dtype=float)
    w_hat = gamma[-1]
    new = np.empty_like(gamma)
    new[0] = gamma[0] + K[0] * (delta_q - Ts * (w_hat + L_k))
    new[1:] = gamma[1:] + K[1:, None] * Ts * (gamma[:-1] - w_hat)
    return new


def observer_update(gamma, K, Ts, delta_q, L_k):
    """:func:`observer_step` in place: ``gamma`` (r, n) becomes ``gamma(k+1)``; allocates nothing.

    ``delta_q`` and ``L_k`` may be (n,) arrays or n-tuples. ``gamma`` must be a writable,
    C-contiguous float64 array (it is the state updated in place: an integer one would truncate,
    a read-only one cannot be written); the other arguments are checked as for
    :func:`observer_step`, and nothing is written when one is wrong. From another numba function:
    the compiled step, unchecked.
    """
    _checked_update(*_observer_arguments(gamma, K, Ts, delta_q, L_k, in_place=True))


def _checked_update(gamma, K, Ts, delta_q, L_k):
    """The compiled step after the compiled checks of sizes and finiteness; a ValueError naming the argument."""
    problem = _observer_checked_update(gamma, K, Ts, delta_q, L_k)
    if problem:
        r, n = K.size, delta_q.size
        if problem == _WRONG_GAMMA:
            if gamma.shape == (n, r):
                raise ValueError(f"gamma has shape {gamma.shape}, the stages in columns as MATLAB stores them; "
                                 f"expected (r, n) = ({r}, {n}), one row per stage gamma_1..gamma_r (r = len(K)): "
                                 "pass gamma.T")
            raise ValueError(f"gamma must have shape (r, n) = ({r}, {n}) (r = len(K) stages, n = len(delta_q) "
                             f"channels), got {gamma.shape}")
        if problem == _WRONG_L:
            raise ValueError(f"L_k (the model term L(k)) must have the shape of delta_q ({n},), got {L_k.shape}")
        if problem == _NO_GAINS:
            raise ValueError("K (the gains K_1..K_r) must hold at least one gain, got an empty array")
        name, value = (("gamma", gamma), ("K (the gains K_1..K_r)", K), ("delta_q (q(k+1) - q(k))", delta_q),
                       ("L_k (the model term L(k))", L_k))[problem - _NOT_FINITE]
        raise ValueError(f"{name} must be finite, got a non-finite entry at index "
                         f"{tuple(int(i) for i in np.argwhere(~np.isfinite(value))[0])}")


def _observer_arguments(gamma, K, Ts, delta_q, L_k, *, in_place):
    """The observer's arguments as the compiled step takes them (float64, C-contiguous, writable, 1-D or
    2-D), or a TypeError/ValueError naming the argument; the sizes and finiteness are checked by
    :func:`_observer_checked_update`. Nothing wrong reaches the compiled step, which would read past an
    array's end silently (garbage, or a segmentation fault). Arrays already right are not copied."""
    K = _compiled_input(K, "K (the gains K_1..K_r)", 1)
    delta_q = _compiled_input(delta_q, "delta_q (q(k+1) - q(k))", 1)
    L_k = _compiled_input(L_k, "L_k (the model term L(k))", 1)
    if type(Ts) is not float or not 0.0 < Ts < np.inf:
        Ts = positive_number(Ts, "Ts", "s")
    if not in_place:
        gamma = np.array(_compiled_input(gamma, "gamma", 2), order="C")        # the step's own copy
    elif not isinstance(gamma, np.ndarray):
        raise TypeError(f"gamma must be a numpy array ({K.size}, {delta_q.size}) of float64, updated in place; "
                        f"got {type(gamma).__name__} (use observer_step, which returns a new array)")
    elif gamma.dtype != np.float64:
        raise TypeError(f"gamma must be a float64 array, updated in place; got {gamma.dtype}, which would "
                        "truncate the estimate (pass gamma.astype(float) and keep it, or use observer_step)")
    elif not gamma.flags.writeable:
        raise ValueError("gamma is read-only, and observer_update writes gamma(k+1) into it: pass a copy "
                         "(gamma.copy()), or use observer_step, which returns a new array")
    elif not gamma.flags.c_contiguous:
        raise ValueError("gamma must be C-contiguous (a transposed or strided view is not): pass "
                         "np.ascontiguousarray(gamma) and keep it, or use observer_step")
    elif gamma.ndim != 2:
        raise ValueError(f"gamma must have shape (r, n) = ({K.size}, {delta_q.size}), got {gamma.shape}")
    return gamma, K, Ts, delta_q, L_k


def _compiled_input(value, name, ndim):
    """``value`` as a real float64 array of ``ndim`` dimensions that compiled code reads: C-contiguous
    and writable (a read-only array is another numba type: another compilation); copied only if needed."""
    if not (type(value) is np.ndarray and value.dtype == np.float64 and value.ndim == ndim
            and value.flags.c_contiguous and value.flags.writeable):
        value = np.array(real_array(value, name), order="C")
        if value.ndim != ndim:
            raise ValueError(f"{name} must be a {ndim}-D array, got shape {value.shape}")
    return value


#: What :func:`_observer_checked_update` found wrong (0: nothing; then gamma, K, delta_q, L_k not finite).
_WRONG_GAMMA, _WRONG_L, _NO_GAINS, _NOT_FINITE = 1, 2, 3, 4


@njit(cache=True)
def _observer_checked_update(gamma, K, Ts, delta_q, L_k):
    """Check the sizes and finiteness, then step ``gamma`` in place; 0, or what is wrong (nothing written)."""
    r, n = gamma.shape
    if K.shape[0] < 1:
        return _NO_GAINS
    if r != K.shape[0] or n != delta_q.shape[0]:
        return _WRONG_GAMMA
    if L_k.shape[0] != n:
        return _WRONG_L
    for i in range(r):
        for j in range(n):
            if not np.isfinite(gamma[i, j]):
                return _NOT_FINITE
    for i in range(r):
        if not np.isfinite(K[i]):
            return _NOT_FINITE + 1
    for j in range(n):
        if not np.isfinite(delta_q[j]):
            return _NOT_FINITE + 2
        if not np.isfinite(L_k[j]):
            return _NOT_FINITE + 3
    _observer_update_kernel(gamma, K, Ts, delta_q, L_k)
    return 0


@njit(cache=True)
def _observer_update_kernel(gamma, K, Ts, delta_q, L_k):
    """The compiled step of :func:`observer_update` (unchecked: the caller has checked the shapes): the one
    recursion of the course's cascade, which :func:`observer_step`, :func:`observer_update`,
    :func:`cascade_estimate` and the passivity controller's in-loop estimator all call
    (:func:`observer_step_numpy` is its numpy twin).

    Within each channel the last stage is updated first, so that ``gamma_{i-1}(k)`` is still in place
    when ``gamma_i`` reads it (the same arithmetic as :func:`observer_step`, to the last bit).
    """
    r, n = gamma.shape
    for j in range(n):
        w = gamma[r - 1, j]
        for i in range(r - 1, 0, -1):
            gamma[i, j] = gamma[i, j] + K[i] * Ts * (gamma[i - 1, j] - w)
        gamma[0, j] = gamma[0, j] + K[0] * (delta_q[j] - Ts * (w + L_k[j]))


@overload(observer_update, jit_options={"cache": True})
def _observer_update_in_numba(gamma, K, Ts, delta_q, L_k):
    """``observer_update`` called from a numba function (a controller's kernel): the compiled step."""
    def update(gamma, K, Ts, delta_q, L_k):
        _observer_update_kernel(gamma, K, Ts, delta_q, L_k)
    return update


@overload(observer_step, jit_options={"cache": True})
def _observer_step_in_numba(gamma, K, Ts, delta_q, L_k):
    """``observer_step`` called from a numba function: a copy of ``gamma`` stepped by the compiled step."""
    def step(gamma, K, Ts, delta_q, L_k):
        out = gamma.copy()
        _observer_update_kernel(out, K, Ts, delta_q, L_k)
        return out
    return step


@njit(cache=True)
def _cascade_run(q, L, K, Ts, limit):
    """Run the cascade over a whole log; returns (w_hat (N, n), index of divergence or -1).

    Each step is the one recursion of :func:`observer_update` (:func:`_observer_update_kernel`) on all
    n channels at once, zero start; the first step at which any ``|w_hat|`` passes ``limit`` stops it.
    """
    N, n = q.shape
    r = K.shape[0]
    w_hat = np.zeros((N, n))
    gamma = np.zeros((r, n))
    delta_q = np.empty(n)
    for k in range(N - 1):
        for j in range(n):
            delta_q[j] = q[k + 1, j] - q[k, j]
        _observer_update_kernel(gamma, K, Ts, delta_q, L[k])
        diverged = False
        for j in range(n):
            w_hat[k + 1, j] = gamma[r - 1, j]
            diverged = diverged or not abs(gamma[r - 1, j]) <= limit  # also catches NaN
        if diverged:
            return w_hat, k + 1
    return w_hat, -1


def _divergence_cause(K, Ts, poles):
    """Why the cascade with gains K blew up at Ts: forward Euler's instability, or the coefficients' conditioning.

    Euler is unstable when a pole has ``|1 + p Ts| >= 1``. The poles are the filter's when given; else
    ``np.roots`` of the denominator, which at high order finds right-half-plane poles: then the
    coefficients no longer determine the filter, and conditioning is the cause.
    """
    c = np.cumprod(K[::-1])                               # c_0 .. c_{r-1}
    decades = np.log10(max(c.max(), 1.0) / min(c.min(), 1.0))  # with the leading 1
    if poles is None:
        with np.errstate(all="ignore"):
            poles = np.roots(denominator_from_gains(K))
    poles = np.asarray(poles, dtype=complex)
    if np.all(poles.real < 0):
        z = np.abs(1.0 + poles * Ts)
        if np.max(z) >= 1.0:
            k = int(np.argmax(z))
            Ts_max = float(np.min(-2.0 * poles.real / np.abs(poles) ** 2))
            return (f"Forward Euler is unstable for these gains at Ts = {Ts:g} s: the pole p = {poles[k]:.4g} rad/s "
                    f"maps to |1 + p Ts| = {z[k]:.6g} >= 1 (stable for these poles scaled by less than "
                    f"{Ts_max / Ts:.4g}, or Ts < {Ts_max:.4g} s). The robust form's default (Euler) has the same "
                    "poles: use form='robust' with discretization='tustin', a lower cut-off, or a smaller Ts.")
        if decades < 8:
            return (f"Forward Euler is stable here (largest |1 + p Ts| = {np.max(z):.6g}) and the coefficients span "
                    f"only {decades:.0f} decades: the input itself must be extreme. Check q and L.")
    return (f"The gains carry coefficients c_j spanning {decades:.0f} decades, which rounding cannot hold: in double "
            "precision they no longer determine the poles, and the recursion's rounding errors grow. Use "
            "form='robust', built from the poles.")


def cascade_estimate(q, L, Ts, K, *, poles=None):
    """The course's discrete cascade over a whole log: ``w_hat`` (N, n) from ``q``, ``L`` (N, n) at ``Ts`` [s].

    The recursion of :func:`observer_step` (its compiled step, on all channels at once), zero start,
    ``w_hat(0) = 0``. Raises
    :class:`EstimatorDivergedError` (with the estimate up to that step) when
    ``|w_hat|`` exceeds :data:`DIVERGENCE_FACTOR` times the largest momentum residual; its message
    tells forward Euler's instability from the coefficients' conditioning (``poles``, the filter's,
    make that exact; without them ``np.roots`` of the gains' denominator is used).
    """
    q, L = _check_momentum(q, L, Ts)
    K = np.ascontiguousarray(real_array(K, "K"))
    if K.ndim != 1 or K.size < 1 or not np.all(np.isfinite(K)) or np.any(K <= 0):
        raise ValueError(f"K must be a 1-D array of positive finite gains K_1..K_r, got {K}")
    scale = float(np.max(np.abs(momentum_residual(q, L, Ts)))) + 1.0
    w_hat, index = _cascade_run(np.ascontiguousarray(q), np.ascontiguousarray(L), K, float(Ts),
                                DIVERGENCE_FACTOR * scale)
    if index >= 0:
        w_hat[index:] = np.nan
        raise EstimatorDivergedError(
            f"the course's cascade estimator (r = {K.size}) diverged at step {index} "
            f"(t = {index * Ts:.3f} s from the start): |w_hat| passed {DIVERGENCE_FACTOR:g} x the largest "
            f"momentum residual. {_divergence_cause(K, Ts, poles)}", index=index, time=index * Ts, partial=w_hat)
    return w_hat


# --------------------------------------------------------------------------------------------
# The robust realisation: second-order sections on the momentum residual
# --------------------------------------------------------------------------------------------

@njit(cache=True)
def _sos_run(q_rel, L, sos, first):
    """Chain of direct-form-II-transposed sections; the first has two inputs: H_1 on q, -G_1 on L."""
    N, n = q_rel.shape
    S = sos.shape[0]
    out = np.empty((N, n))
    z = np.zeros((S, 2))
    for j in range(n):
        z[:, :] = 0.0
        for k in range(N):
            xq, xl = q_rel[k, j], -L[k, j]
            y = first[0, 0] * xq + sos[0, 0] * xl + z[0, 0]
            z[0, 0] = first[0, 1] * xq + sos[0, 1] * xl - sos[0, 4] * y + z[0, 1]
            z[0, 1] = first[0, 2] * xq + sos[0, 2] * xl - sos[0, 5] * y
            x = y
            for s in range(1, S):
                y = sos[s, 0] * x + z[s, 0]
                z[s, 0] = sos[s, 1] * x - sos[s, 4] * y + z[s, 1]
                z[s, 1] = sos[s, 2] * x - sos[s, 5] * y
                x = y
            out[k, j] = x
    return out


def sos_estimate(q, L, Ts, filt, *, discretization="euler"):
    """The robust realisation ``w_hat = G(s)[s q] - G(s)[L]`` as second-order sections; (N, n).

    The first section carries the derivative: ``w_hat = G_r...G_2 [H_1 q - G_1 L]``
    with ``H_1 = s G_1`` (proper). ``q`` is taken relative to ``q(0)`` (the
    course's cascade only sees its increments). With
    ``discretization="euler"`` it equals the course cascade up to rounding;
    ``"tustin"`` maps every stable pole inside the unit circle for any Ts.
    Same result as ``scipy.signal.sosfilt`` on the rows of
    :func:`~multirotor_lib.physics.estimator_discretization.discrete_sections` (a test checks it), in one compiled pass.
    """
    q, L = _check_momentum(q, L, Ts)
    check_discretization(filt, Ts, discretization=discretization)
    sos, first = discrete_sections(filt, Ts, discretization=discretization)
    return _sos_run(np.ascontiguousarray(q - q[0]), np.ascontiguousarray(L), sos, first)


# --------------------------------------------------------------------------------------------
# The estimate of a flight
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class WrenchEstimate:
    """Estimated wrench over a flight: ``force`` (N, 3) world [N], ``tau_eta`` (N, 3) eta-space [N m].

    ``tau_body = Q^{-T} tau_eta`` is the torque in the body frame;
    ``mass_estimate = m + f_z / g`` the plant mass the vertical force implies [kg].
    """

    t: np.ndarray
    force: np.ndarray
    tau_eta: np.ndarray
    tau_body: np.ndarray
    mass_estimate: np.ndarray
    filt: EstimatorFilter
    form: str

    @property
    def wrench(self) -> np.ndarray:
        """(N, 6): ``[f_x, f_y, f_z, tau_phi, tau_theta, tau_psi]`` (world force, eta-space torque)."""
        return np.concatenate([self.force, self.tau_eta], axis=1)

    @property
    def final(self) -> np.ndarray:
        """(6,) the wrench at the last sample."""
        return self.wrench[-1]


def body_torque(eta, tau_eta):
    """Body-frame torque ``Q^{-T}(eta) tau_eta`` [N m]; shapes (3,) or (N, 3).

    With ``Q^{-1} = [[1, s_phi t_theta, c_phi t_theta], [0, c_phi, -s_phi], [0, s_phi/c_theta, c_phi/c_theta]]``;
    raises at the RPY singularity.

    >>> np.round(body_torque([-0.0407, 0.0407, 0.0], [0.0, 0.00814, 0.19967]), 4)
    array([0. , 0. , 0.2])
    """
    eta = real_array(eta, "eta", unit="rad")
    tau_eta = real_array(tau_eta, "tau_eta", unit="N m")
    if eta.shape[-1:] != (3,) or tau_eta.shape != eta.shape:
        raise ValueError(f"eta and tau_eta must both have shape (3,) or (N, 3), got {eta.shape} and {tau_eta.shape}")
    sphi, cphi, cth = np.sin(eta[..., 0]), np.cos(eta[..., 0]), np.cos(eta[..., 1])
    if np.any(np.abs(cth) < 1e-6):
        raise ValueError("eta reaches theta = +-pi/2: Q(eta) is singular, the body torque is not defined")
    tth = np.tan(eta[..., 1])
    t1, t2, t3 = tau_eta[..., 0], tau_eta[..., 1], tau_eta[..., 2]
    return np.stack([t1,
                     sphi * tth * t1 + cphi * t2 + sphi / cth * t3,
                     cphi * tth * t1 - sphi * t2 + cphi / cth * t3], axis=-1)


def estimate_wrench(log, filt, *, form="robust", discretization="euler", terms=None):
    """Estimate the external wrench over a flight log with filter ``filt``; returns a :class:`WrenchEstimate`.

    ``form="course"`` runs the class's Euler cascade (raises
    :class:`EstimatorDivergedError` if it blows up), ``"robust"`` the
    second-order-section realisation (``discretization`` "euler" or "tustin"). Both first check the
    discrete poles (:func:`~multirotor_lib.physics.estimator_discretization.check_discretization`): an
    unstable realisation raises :class:`~multirotor_lib.physics.estimator_discretization.UnstableEstimatorError`,
    a barely stable one warns :class:`~multirotor_lib.physics.estimator_discretization.MarginalStabilityWarning`.
    ``terms`` may pass ``(q, L)`` computed elsewhere; by default :func:`momentum_terms`
    (computed once per log).
    """
    if not isinstance(filt, EstimatorFilter):
        raise TypeError(f"filt must be an EstimatorFilter (butterworth(r, wc), binomial(r, c0)), got {type(filt).__name__}")
    if form not in FORMS:
        raise ValueError(f"form must be one of {FORMS}, got {form!r}")
    if discretization not in DISCRETIZATIONS:
        raise ValueError(f"discretization must be one of {DISCRETIZATIONS}, got {discretization!r}")
    if form == "course" and discretization != "euler":
        raise ValueError(f"discretization must be 'euler' with form='course' (the class's cascade is forward Euler), "
                         f"got {discretization!r}; use form='robust' for {discretization!r}")
    q, L = momentum_terms(log) if terms is None else terms
    if form == "course":
        K = filt.K
        check_discretization(filt, log.Ts, discretization="euler", form="course")
        w = cascade_estimate(q, L, log.Ts, K, poles=filt.poles)
    else:
        w = sos_estimate(q, L, log.Ts, filt, discretization=discretization)
    force, tau_eta = w[:, :3], w[:, 3:]
    return WrenchEstimate(t=log.t, force=force, tau_eta=tau_eta, tau_body=body_torque(log.eta, tau_eta),
                          mass_estimate=log.mass + force[:, 2] / GRAVITY, filt=filt, form=form)


#: Channel names of the estimated wrench (world force, eta-space torque), for tables and figures.
CHANNELS = ("f_x [N]", "f_y [N]", "f_z [N]", "τ_φ [N m]", "τ_θ [N m]", "τ_ψ [N m]")


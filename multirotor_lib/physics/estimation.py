"""Momentum-based estimator of the external wrench, of order r (exercise 4).

Generalised momentum of the RPY model (COURSE.md, exercise 4)::

    q = [m I_3, 0; 0, M(eta)] [p_dot; eta_dot]
    L = [m g e3 - u_T R_b e3 ;  C^T(eta, eta_dot) eta_dot + Q^T tau_b]

so that ``q_dot = L + w`` with ``w = [f_e ; tau_e]`` (world force [N], eta-space
torque [N m], ``tau_e = Q^T tau_e,body``). The estimator of order r,

    gamma_1 = K_1 (q - int(w_hat + L) dt),   gamma_i = K_i int(-w_hat + gamma_{i-1}) dt,   w_hat = gamma_r,

filters the true wrench through ``G(s) = c_0 / (s^r + c_{r-1} s^{r-1} + ... + c_0)``
with ``prod_{i=j+1..r} K_i = c_j``. Two realisations are offered:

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

Forward Euler maps a pole p to ``z = 1 + p Ts``: stable only while ``|1 + p Ts| < 1``, i.e.
``wc < 2 sin(pi/2r) / Ts`` for Butterworth and ``c0 < 2 / Ts`` for the binomial family
(:func:`euler_limits`). Before either form runs, :func:`check_discretization` checks every
section's discrete poles: an unstable realisation raises :class:`UnstableEstimatorError`
(naming the limit and the fixes, ``discretization="tustin"`` or a smaller Ts), a barely stable
one warns :class:`MarginalStabilityWarning`.

>>> filt = butterworth(2, 1.0)
>>> filt.K, filt.den
(array([0.70710678, 1.41421356]), array([1.        , 1.41421356, 1.        ]))
"""
from __future__ import annotations

import warnings
import weakref
from dataclasses import dataclass

import numpy as np
from numba import njit
from numba.extending import overload

from multirotor_lib.physics.dynamics import GRAVITY, C_matrix, generalized_momentum
from multirotor_lib.physics.rotations import Q_matrix
from multirotor_lib.checks import positive_number, real_array
from multirotor_lib.compile_notice import announce

announce(__file__)   # numba compiles this module's functions now, or loads them from its cache

FAMILIES = ("butterworth", "binomial", "custom")
_REAL_TOL = 1e-12  # a pole with |Im p| below this fraction of |p| is real
FORMS = ("course", "robust")
DISCRETIZATIONS = ("euler", "tustin")

#: The course cascade is declared diverged when |w_hat| exceeds this multiple of the largest momentum
#: residual. A stable filter's output is bounded by ||g||_1 times its input's bound; ||g||_1 is 1 for the
#: binomial family and below 10 for Butterworth filters up to order 150, so 1e3 flags only a blow-up.
DIVERGENCE_FACTOR = 1e3

#: A discrete pole closer than this to the unit circle (``1 - |z|``, i.e. decaying over more than 5000
#: samples) while the discretization has removed more than half of its damping (``-ln|z| < sigma Ts / 2``)
#: makes the estimate ring through the flight: on the course flight, Butterworth r >= 50 near the Euler
#: limit then errs by 0.1 to 0.3 N. :func:`check_discretization` warns there.
NEAR_UNIT_CIRCLE = 2e-4
#: Real forward-Euler poles left of z = 0 (c0 Ts > 1) alternate in sign each sample; a chain of them can
#: amplify a step by up to the product of their l1 gains (the filter's own is 1). Above this the estimate
#: is refused (above ``sqrt`` of it, a warning).
AMPLIFICATION_LIMIT = 1e3


class EstimatorDivergedError(ValueError):
    """The course's cascade realisation blew up; ``partial`` holds the estimate up to ``index`` (NaN after)."""

    def __init__(self, message, *, index, time, partial):
        super().__init__(message)
        self.index, self.time, self.partial = index, time, partial


class UnstableEstimatorError(ValueError):
    """The discrete realisation of a stable filter is unstable at this Ts (refused before running)."""


class MarginalStabilityWarning(UserWarning):
    """The discrete realisation is stable, but so close to the unit circle that accuracy is lost."""


# --------------------------------------------------------------------------------------------
# Gains <-> denominator, and the two families
# --------------------------------------------------------------------------------------------

#: Orders above this are refused: r = 10**9 would ask for tens of GB of poles, and r = 2000 already takes
#: about 2 s (scipy expands the Butterworth denominator in O(r^2)). The course looks at r <= 150.
MAX_ORDER = 2000


def _order(r):
    if isinstance(r, bool) or not isinstance(r, (int, np.integer)):
        raise TypeError(f"r (the estimator's order) must be an integer, got {type(r).__name__}")
    if not 1 <= r <= MAX_ORDER:
        raise ValueError(f"r (the estimator's order) must be between 1 and {MAX_ORDER}, got {r}")
    return int(r)


def gains_from_denominator(den):
    """Cascade gains ``K_1..K_r`` from a monic denominator ``[1, c_{r-1}, ..., c_0]``.

    ``prod_{i=j+1..r} K_i = c_j`` gives ``K_r = c_{r-1}`` and ``K_j = c_{j-1} / c_j``.
    All c_j must be positive (a necessary condition for a stable denominator).

    >>> gains_from_denominator([1.0, 3.0, 3.0, 1.0])      # (s + 1)^3
    array([0.33333333, 1.        , 3.        ])
    """
    den = real_array(den, "den")
    if den.ndim != 1 or den.size < 2:
        raise ValueError(f"den must be a 1-D coefficient array [1, c_(r-1), ..., c_0], got shape {den.shape}")
    if den[0] != 1.0:
        raise ValueError(f"den must be monic (leading coefficient 1), got {den[0]}")
    c = den[1:][::-1]  # c_0, c_1, ..., c_{r-1}
    if not np.all(np.isfinite(c)):
        raise ValueError(f"every coefficient c_j of den must be finite, got {c[::-1]} (inf or nan: an "
                         "overflow in forming it?)")
    if np.any(c <= 0):
        raise ValueError(f"every coefficient c_j of den must be positive (a Hurwitz polynomial's are), got {c[::-1]}")
    K = np.empty(c.size)
    K[-1] = c[-1]
    K[:-1] = c[:-1] / c[1:]
    return K


def denominator_from_gains(K):
    """Monic denominator ``[1, c_{r-1}, ..., c_0]`` with ``c_j = prod_{i=j+1..r} K_i`` (inverse of the above)."""
    K = real_array(K, "K")
    if K.ndim != 1 or K.size < 1 or not np.all(np.isfinite(K)) or np.any(K <= 0):
        raise ValueError(f"K must be a 1-D array of positive gains K_1..K_r, got {K}")
    c = np.cumprod(K[::-1])[::-1]  # c_j = K_{j+1} ... K_r  for j = 0..r-1
    return np.concatenate([[1.0], c[::-1]])


def butterworth_poles(r, wc):
    """Poles of the Butterworth filter of order r and cut-off ``wc`` [rad/s]: ``wc exp(j pi (2k + r - 1) / 2r)``."""
    r, wc = _order(r), positive_number(wc, "wc", "rad/s")
    k = np.arange(1, r + 1)
    return wc * np.exp(1j * np.pi * (2 * k + r - 1) / (2 * r))


@dataclass(frozen=True, eq=False)
class EstimatorFilter:
    """The estimator's filter ``G(s) = c_0 / den(s)`` of order r: family, poles, denominator, gains.

    Build it with :func:`butterworth`, :func:`binomial` or :func:`from_denominator`.
    ``poles`` (r,) complex [rad/s] are the source of truth for the robust
    realisation; ``den`` = ``[1, c_{r-1}, ..., c_0]`` and ``K`` (K_1..K_r) for the
    course's cascade. ``parameter`` is ``wc`` (Butterworth) or ``c0`` (binomial).
    """

    family: str
    order: int
    poles: np.ndarray
    den: np.ndarray
    parameter: float | None = None

    def __post_init__(self):
        if self.family not in FAMILIES:
            raise ValueError(f"family must be one of {FAMILIES}, got {self.family!r}")
        poles = np.asarray(self.poles, dtype=complex)
        if poles.shape != (_order(self.order),) or np.any(poles.real >= 0):
            raise ValueError(f"poles must be {self.order} poles with negative real parts, got {poles}")
        complex_ = np.abs(poles.imag) > _REAL_TOL * np.abs(poles)
        upper, lower = poles[complex_ & (poles.imag > 0)], poles[complex_ & (poles.imag < 0)]
        if upper.size != lower.size or not np.allclose(np.sort_complex(upper), np.sort_complex(lower.conj()),
                                                       rtol=1e-9, atol=0.0):
            raise ValueError("complex poles must come in conjugate pairs")
        if not np.all(np.isfinite(np.abs(poles[complex_]) ** 2)):
            raise ValueError(f"complex poles must have |p|^2 below {np.finfo(float).max:.3g} (their sections "
                             f"carry it), got |p| up to {np.max(np.abs(poles)):.3g} rad/s")
        object.__setattr__(self, "poles", poles)
        object.__setattr__(self, "den", np.asarray(self.den, dtype=float))

    @property
    def K(self) -> np.ndarray:
        """Cascade gains K_1..K_r (``prod_{i=j+1..r} K_i = c_j``).

        The poles of the two families are exact; their polynomial may not be representable: its
        coefficients overflow (``wc^r`` above 1.8e308) or, at orders of several hundred, the
        expansion's rounding makes some ``c_j <= 0``. Then the course cascade cannot be built,
        and the ValueError says so (the robust form, built from the poles, still works).
        """
        c = self.den[1:]
        if self.family != "custom" and not (np.all(np.isfinite(c)) and np.all(c > 0)):
            if not np.all(np.isfinite(c)):
                why = (f"its coefficients c_j overflow double precision (largest {np.finfo(float).max:.3g}): "
                       f"c_0 = {self.parameter:g}^{self.order} = 10^{self.order * np.log10(self.parameter):.0f}")
            elif np.any(c == 0):
                why = (f"its coefficients c_j underflow to 0 in double precision (smallest "
                       f"{np.finfo(float).smallest_subnormal:.3g}): c_0 = {self.parameter:g}^{self.order} = "
                       f"10^{self.order * np.log10(self.parameter):.0f}")
            else:
                why = (f"{np.count_nonzero(c <= 0)} of its coefficients c_j come out <= 0 from rounding in "
                       f"expanding {self.order} poles (spanning {np.log10(c.max() / c[c > 0].min()):.0f} "
                       "decades), though every coefficient of this stable filter is positive")
            raise ValueError(f"the course cascade needs the gains K from the denominator of {self.label}, and "
                             f"{why}. The filter itself is fine: use form='robust', built from its poles.")
        return gains_from_denominator(self.den)

    @property
    def label(self) -> str:
        if self.family == "butterworth":
            return f"Butterworth r={self.order}, ωc={self.parameter:g} rad/s"
        if self.family == "binomial":
            return f"binomial (s+{self.parameter:g})^{self.order}"
        return f"custom r={self.order}"

    def sections(self):
        """Continuous second-order sections: list of ``(a1, a0)`` for ``s^2 + a1 s + a0`` or ``(a0,)`` for ``s + a0``.

        Each section has unit DC gain (numerator a0), so their product is ``G(s)``.
        Complex poles pair with their conjugates; each real pole is its own
        first-order section (a repeated real pole stays exact).
        """
        out = []
        for p in self.poles:
            if abs(p.imag) <= _REAL_TOL * abs(p):
                out.append((-p.real,))
            elif p.imag > 0:
                out.append((-2.0 * p.real, abs(p) ** 2))
        if sum(len(sec) for sec in out) != self.order:
            raise ValueError(f"the poles of this {self.label} do not pair into sections of total order {self.order}")
        return out

    def step_response(self, t):
        """Continuous step response of ``G(s)`` at times ``t`` [s] (from ``t[0]``, zero initial state): exact samples.

        On the chain of sections' state space (block-bidiagonal, well conditioned at any order), a
        zero-order hold is exact for a step: ``x(k+1) = Phi x(k) + Gamma`` with ``Phi = e^{A Ts}`` and
        ``Gamma = int_0^Ts e^{A s} ds B``, one matrix exponential of ``[[A, B], [0, 0]] Ts``. The
        recursion is unrolled in blocks of ``m`` samples, ``x(k0 + j) = Phi^j x(k0) + sum_{i<j} Phi^i Gamma``,
        so numpy does it in a few products (``scipy.signal.lsim`` runs the same recursion one sample
        at a time: 30 times slower). A reference for the discrete realisations.
        """
        import scipy.linalg
        t = real_array(t, "t", unit="s")
        if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)):
            raise ValueError(f"t must be a 1-D array of at least 2 finite times [s], got shape {t.shape}")
        A, B, C = _sections_state_space(self.sections())
        dt = np.diff(t)
        Ts = float(t[-1] - t[0]) / (t.size - 1)
        if not (Ts > 0 and np.allclose(dt, Ts)):          # the tolerance lsim allows
            raise ValueError(f"t must be increasing in equal steps [s]; its steps range from {dt.min():.6g} to "
                             f"{dt.max():.6g} s")
        n = A.shape[0]
        augmented = np.zeros((n + 1, n + 1))
        augmented[:n, :n], augmented[:n, n] = A, B[:, 0]
        hold = scipy.linalg.expm(augmented * Ts)
        Phi, Gamma = hold[:n, :n], hold[:n, n]
        m = min(t.size, 512)
        powers, sums = np.empty((m + 1, n, n)), np.empty((m + 1, n))   # Phi^j and sum_{i<j} Phi^i Gamma
        powers[0], sums[0] = np.eye(n), 0.0
        for j in range(1, m + 1):
            powers[j], sums[j] = Phi @ powers[j - 1], Phi @ sums[j - 1] + Gamma
        C_powers, C_sums = C[0] @ powers[:m], sums[:m] @ C[0]            # y(k0 + j) = C Phi^j x(k0) + C sum_j
        y, x = np.empty(t.size), np.zeros(n)
        for k0 in range(0, t.size, m):
            size = min(m, t.size - k0)
            y[k0:k0 + size] = C_powers[:size] @ x + C_sums[:size]
            x = powers[m] @ x + sums[m]
        return y


def _sections_state_space(sections):
    """Continuous state space of the chain of unit-DC-gain sections (input to the first, output of the last)."""
    n = sum(len(s) for s in sections)
    A, B = np.zeros((n, n)), np.zeros((n, 1))
    C = np.zeros((1, n))
    i, prev_out = 0, None
    for sec in sections:
        if len(sec) == 1:
            (a0,) = sec
            A[i, i] = -a0
            out, size = i, 1
            if prev_out is None:
                B[i, 0] = a0
            else:
                A[i, prev_out] = a0
        else:
            a1, a0 = sec
            A[i, i + 1] = 1.0
            A[i + 1, i], A[i + 1, i + 1] = -a0, -a1
            out, size = i, 2
            if prev_out is None:
                B[i + 1, 0] = a0
            else:
                A[i + 1, prev_out] = a0
        prev_out, i = out, i + size
    C[0, prev_out] = 1.0
    return A, B, C


def butterworth(r, wc=1.0):
    """Butterworth estimator filter of order r and cut-off ``wc`` [rad/s] (the seed uses wc = 1).

    The denominator is ``scipy.signal.butter(r, wc, analog=True)``; the poles are
    the analytic ones (:func:`butterworth_poles`), not roots of that polynomial.
    """
    import scipy.signal
    r, wc = _order(r), positive_number(wc, "wc", "rad/s")
    if not np.finfo(float).tiny <= wc * wc < np.inf:
        raise ValueError(f"wc must be between {np.sqrt(np.finfo(float).tiny):.2g} and "
                         f"{np.sqrt(np.finfo(float).max):.3g} rad/s (the sections carry wc^2), got {wc:g}")
    poles = butterworth_poles(r, wc)
    try:
        _, den = scipy.signal.butter(r, wc, analog=True)
    except OverflowError:  # c_0 = wc^r passes 1.8e308: keep the poles, mark the polynomial unrepresentable
        den = np.concatenate([[1.0], np.full(r, np.inf)])
    return EstimatorFilter("butterworth", r, poles, np.asarray(den, dtype=float), wc)


def binomial(r, c0=1.0):
    """Binomial estimator filter ``(s + c0)^r`` (repeated real pole ``-c0`` [rad/s]); its DC gain is 1.

    >>> binomial(3, 2.0).den
    array([ 1.,  6., 12.,  8.])
    """
    from scipy.special import comb
    r, c0 = _order(r), positive_number(c0, "c0", "rad/s")
    with np.errstate(over="ignore"):  # an overflowing c_j stays inf: only the course cascade needs it
        den = comb(r, np.arange(r + 1)) * c0 ** np.arange(r + 1)
    return EstimatorFilter("binomial", r, np.full(r, -c0, dtype=complex), den, c0)


def from_denominator(den):
    """Estimator filter from any monic Hurwitz denominator ``[1, c_{r-1}, ..., c_0]``.

    The poles come from ``np.roots``, which is ill-conditioned at high order
    (for a Butterworth polynomial of order 100 it returns poles in the right
    half-plane): prefer :func:`butterworth` / :func:`binomial` there.
    """
    den = real_array(den, "den")
    gains_from_denominator(den)  # validates
    poles = np.roots(den).astype(complex)
    if np.any(poles.real >= 0):
        raise ValueError(f"den is not Hurwitz: np.roots finds poles with non-negative real part "
                         f"{poles[poles.real >= 0]} (at high order this may be np.roots' rounding: build the "
                         "filter from its poles instead)")
    # Repeated real roots come back from np.roots as near-real complex clusters: make those real,
    # and pair the rest as exact conjugates.
    nearly_real = np.abs(poles.imag) <= 1e-6 * np.abs(poles)
    upper = np.sort_complex(poles[~nearly_real & (poles.imag > 0)])
    if 2 * upper.size != np.count_nonzero(~nearly_real):
        raise ValueError(f"the roots of den do not form conjugate pairs: {poles}")
    poles = np.concatenate([poles[nearly_real].real, upper, upper.conj()]).astype(complex)
    return EstimatorFilter("custom", den.size - 1, poles, den, None)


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
    (tests/test_twins.py).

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

def _discrete_section(sec, Ts, method, derivative):
    """z^-1 coefficients (b (3,), a (3,)) of one unit-DC-gain section, or of ``s`` times it (``derivative``)."""
    if method == "euler":  # s -> (z - 1) / Ts, exactly what the course's cascade does
        if len(sec) == 1:
            (a0,) = sec
            a = [1.0, a0 * Ts - 1.0, 0.0]
            b = [a0, -a0, 0.0] if derivative else [0.0, a0 * Ts, 0.0]
        else:
            a1, a0 = sec
            a = [1.0, a1 * Ts - 2.0, 1.0 - a1 * Ts + a0 * Ts * Ts]
            b = [0.0, a0 * Ts, -a0 * Ts] if derivative else [0.0, 0.0, a0 * Ts * Ts]
        return np.array(b), np.array(a)
    import scipy.signal  # tustin: s -> (2/Ts)(z - 1)/(z + 1)
    a0 = sec[-1]
    num = [a0, 0.0] if derivative else [a0]
    den = [1.0, sec[0]] if len(sec) == 1 else [1.0, sec[0], sec[1]]
    b, a = scipy.signal.bilinear(num, den, fs=1.0 / Ts)
    b, a = np.pad(b, (0, 3 - b.size)), np.pad(a, (0, 3 - a.size))
    return b, a


def discrete_sections(filt, Ts, *, discretization="euler"):
    """``(sos_G, sos_H1)``: the SOS matrix of G(z) and the first section of ``s G(s)`` (the derivative on q).

    ``sos_G`` has one row ``[b0, b1, b2, 1, a1, a2]`` per section (as
    :func:`scipy.signal.sosfilt` wants); ``sos_H1`` replaces its first row when
    filtering the momentum: ``w_hat = rest[H_1 q - G_1 L]``.
    """
    if discretization not in DISCRETIZATIONS:
        raise ValueError(f"discretization must be one of {DISCRETIZATIONS}, got {discretization!r}")
    positive_number(Ts, "Ts", "s")
    secs = filt.sections()
    rows = [np.concatenate(_discrete_section(s, Ts, discretization, False)) for s in secs]
    first = np.concatenate(_discrete_section(secs[0], Ts, discretization, True))
    return np.array(rows), first[None, :]


def _setting(filt):
    """'Butterworth filter r = 4, ωc = 800 rad/s': the family, order and cut-off, for messages."""
    if filt.family == "butterworth":
        return f"the Butterworth filter r = {filt.order}, ωc = {filt.parameter:g} rad/s"
    if filt.family == "binomial":
        return f"the binomial filter r = {filt.order}, c0 = {filt.parameter:g} rad/s"
    return f"the custom filter r = {filt.order}"


def euler_limits(filt, Ts):
    """``(scale, Ts_max)``: forward Euler at ``Ts`` [s] is stable iff the poles are scaled by less than ``scale``,
    or sampled below ``Ts_max`` [s].

    ``|1 + p Ts|^2 = 1 - 2 sigma Ts + |p|^2 Ts^2 < 1`` (``sigma = -Re p``) iff ``Ts |p|^2 < 2 sigma``:
    Butterworth needs ``wc < 2 sin(pi / 2r) / Ts``, the binomial family ``c0 < 2 / Ts``.

    >>> scale, Ts_max = euler_limits(butterworth(4, 500.0), 1e-3)
    >>> round(500.0 * scale, 1), round(Ts_max, 6)          # 2 sin(pi/8) / 1 ms
    (765.4, 0.001531)
    """
    if filt.family == "butterworth":                      # |p| = wc, sigma_min = wc sin(pi / 2r)
        Ts_max = 2.0 * float(np.sin(np.pi / (2 * filt.order))) / filt.parameter
    elif filt.family == "binomial":                       # p = -c0
        Ts_max = 2.0 / filt.parameter
    else:
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            Ts_max = float(np.min(2.0 * -filt.poles.real / np.abs(filt.poles) ** 2))
    return Ts_max / Ts, Ts_max


def _limit_text(filt, Ts):
    scale, _ = euler_limits(filt, Ts)
    if filt.family == "butterworth":
        return (f"At Ts = {Ts:g} s forward Euler is stable for ωc < 2 sin(π/2r)/Ts = {filt.parameter * scale:.4g} "
                f"rad/s (r = {filt.order})")
    if filt.family == "binomial":
        return f"At Ts = {Ts:g} s forward Euler is stable for c0 < 2/Ts = {filt.parameter * scale:.4g} rad/s"
    return f"At Ts = {Ts:g} s forward Euler is stable for these poles scaled by less than {scale:.3g}"


def _fixes(filt, Ts, form, discretization, Ts_max=None):
    Ts_max = euler_limits(filt, Ts)[1] if Ts_max is None else Ts_max
    smaller = f"a smaller Ts (below {Ts_max:.3g} s: a flight sampled faster) or a lower cut-off"
    if discretization == "tustin":
        return "Fixes: a smaller Ts or a lower cut-off."
    if form == "course":
        return (f"Fixes: form='robust' with discretization='tustin' (stable at any cut-off; the class's "
                f"cascade is forward Euler), or {smaller}.")
    return f"Fixes: discretization='tustin' (stable at any cut-off), or {smaller}."


def _discrete_poles(filt, Ts, discretization):
    """Per discrete pole: the continuous pole p, z and |z| from its section's coefficients; and the l1 gain of
    the chain of first-order (real-pole) sections."""
    sos, _ = discrete_sections(filt, Ts, discretization=discretization)
    p, z, mod, gain = [], [], [], 1.0
    for sec, (b0, b1, _, _, a1, a2) in zip(filt.sections(), sos):
        if len(sec) == 1:                                  # z + a1: one real pole z0 = -a1
            z0 = -a1
            p.append(-sec[0])
            z.append(z0)
            mod.append(abs(z0))
            if abs(z0) < 1.0:                             # h(0) = b0, h(k) = (b1 + z0 b0) z0^(k-1)
                gain *= abs(b0) + abs(b1 + z0 * b0) / (1.0 - abs(z0))
        else:
            a1c, a0c = sec
            pole = complex(-a1c / 2.0, np.sqrt(max(a0c - a1c * a1c / 4.0, 0.0)))
            if a1 * a1 < 4.0 * a2:                        # complex pair: |z|^2 = a2
                mod.append(np.sqrt(a2))
                z.append(complex(-a1 / 2.0, np.sqrt(a2 - a1 * a1 / 4.0)))
                p.append(pole)
            else:
                root = np.sqrt(a1 * a1 - 4.0 * a2)
                z.extend([(-a1 + root) / 2.0, (-a1 - root) / 2.0])
                mod.extend([abs(z[-2]), abs(z[-1])])
                p.extend([pole, pole])
    return np.array(p), np.array(z), np.array(mod), gain


def check_discretization(filt, Ts, *, discretization="euler", form="robust"):
    """Check the discrete poles of every section of ``filt`` at ``Ts`` [s] before an estimate runs; returns max |z|.

    Forward Euler maps a pole p to ``z = 1 + p Ts`` (:func:`euler_limits`), Tustin every stable pole inside
    the unit circle. Raises :class:`UnstableEstimatorError` when a pole has ``|z| >= 1``, or when real poles
    left of ``z = 0`` can amplify the wrench by more than :data:`AMPLIFICATION_LIMIT`; warns
    :class:`MarginalStabilityWarning` when a pole lies within :data:`NEAR_UNIT_CIRCLE` of the circle
    with less than half its damping left. ``form="course"`` only changes the fixes the message names.

    >>> round(check_discretization(butterworth(1, 500.0), 1e-3), 3)    # z = 1 - 500 * 1e-3
    0.5
    >>> check_discretization(butterworth(1, 2500.0), 1e-3)
    Traceback (most recent call last):
        ...
    multirotor_lib.physics.estimation.UnstableEstimatorError: the Butterworth filter r = 1, ωc = 2500 rad/s is unstable in forward Euler at Ts = 0.001 s: its pole p = -2500 rad/s maps to |z| = 1.5 >= 1, so the estimate would blow up. At Ts = 0.001 s forward Euler is stable for ωc < 2 sin(π/2r)/Ts = 2000 rad/s (r = 1). Fixes: discretization='tustin' (stable at any cut-off), or a smaller Ts (below 0.0008 s: a flight sampled faster) or a lower cut-off.
    """
    if discretization not in DISCRETIZATIONS:
        raise ValueError(f"discretization must be one of {DISCRETIZATIONS}, got {discretization!r}")
    Ts = positive_number(Ts, "Ts", "s")
    with np.errstate(over="ignore", invalid="ignore"):   # an overflowing coefficient gives |z| = inf or nan: unstable
        p, z, mod, gain = _discrete_poles(filt, Ts, discretization)
    how = "forward Euler" if discretization == "euler" else "Tustin"
    what = f"{_setting(filt)} is {{}} in {how} at Ts = {Ts:g} s: its pole p = {{:.4g}} rad/s maps to |z| = {{}}"
    limit = _limit_text(filt, Ts) if discretization == "euler" else "Tustin keeps |z| < 1 only up to rounding"
    fixes = _fixes(filt, Ts, form, discretization)
    bad = ~np.isfinite(mod) | (mod >= 1.0)
    if np.any(bad) and discretization == "euler" and Ts < euler_limits(filt, Ts)[1]:
        k = int(np.argmin(np.abs(p)))                     # stable in exact arithmetic: lost to rounding
        raise UnstableEstimatorError(what.format("lost to rounding", p[k], f"{mod[k]:.17g}")
                                     + f": |p| Ts = {abs(p[k]) * Ts:.3g} is below what 1 + p Ts resolves in double "
                                     "precision, so the estimate would never converge. Raise the cut-off.")
    if np.any(bad):
        k = int(np.argmax(np.where(np.isfinite(mod), mod, np.inf)))
        raise UnstableEstimatorError(what.format("unstable", p[k], f"{mod[k]:.6g} >= 1")
                                     + f", so the estimate would blow up. {limit}. {fixes}")
    real = np.isclose(p.imag, 0.0)
    if gain > AMPLIFICATION_LIMIT ** 0.5:
        k = int(np.argmax(np.where(real, mod, -1.0)))
        right = 1 if discretization == "euler" else 2     # z = 1 - |p| Ts, or (2 - |p| Ts) / (2 + |p| Ts)
        text = (f"{_setting(filt)} is ill-behaved in {how} at Ts = {Ts:g} s: its pole p = {p[k].real:.4g} rad/s "
                f"maps to z = {z[k].real:.4g}, left of 0, so the estimate alternates in sign each sample, and "
                f"{np.count_nonzero(real)} such poles in series amplify the wrench by up to {gain:.3g} (the filter "
                f"itself: 1). {how[0].upper() + how[1:]} keeps a real pole p right of z = 0 for |p| < {right}/Ts = {right / Ts:g} rad/s. "
                + _fixes(filt, Ts, form, discretization, Ts_max=float(np.min(right / np.abs(p[real])))))
        if gain > AMPLIFICATION_LIMIT:
            raise UnstableEstimatorError(text)
        warnings.warn(text, MarginalStabilityWarning, stacklevel=2)
    sigma = -p.real
    with np.errstate(divide="ignore"):                   # z = 0 (deadbeat): infinitely fast
        kept = -np.log(mod) / (sigma * Ts)               # decay rate of z over that of the pole p
    near = (1.0 - mod < NEAR_UNIT_CIRCLE) & (kept < 0.5)
    if np.any(near):
        k = int(np.argmax(np.where(near, mod, -1.0)))
        warnings.warn(what.format("barely stable", p[k], f"{mod[k]:.6f}, {1 - mod[k]:.1e} from the unit circle")
                      + f": the discretization keeps {100 * kept[k]:.0f} % of its damping, so it decays in "
                      f"{Ts / -np.log(mod[k]):.3g} s instead of the filter's {1 / sigma[k]:.3g} s and the estimate "
                      f"rings that long (on the course flight: errors of 0.1 to 0.3 N). {limit}. "
                      # Euler keeps half the damping or more (1 - Ts/Ts_max of it) at half the stability limit
                      + _fixes(filt, Ts, form, discretization, Ts_max=euler_limits(filt, Ts)[1] / 2),
                      MarginalStabilityWarning, stacklevel=2)
    return float(np.max(mod))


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
    :func:`discrete_sections` (a test checks it), in one compiled pass.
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
    second-order-section realisation (``discretization`` "euler" or "tustin"). Both first
    check the discrete poles (:func:`check_discretization`): an unstable realisation raises
    :class:`UnstableEstimatorError`, a barely stable one warns :class:`MarginalStabilityWarning`.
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


def frequency_response(filt, omega):
    """``G(j omega)`` of the estimator's filter at angular frequencies ``omega`` [rad/s] (complex array).

    Evaluated as the product of the unit-DC-gain factors ``-p / (j omega - p)``
    over the poles, so it is accurate at any order. ``|1 - G(j omega)|`` is the
    relative steady-state error on a sinusoidal disturbance of that frequency.

    >>> bool(np.isclose(abs(frequency_response(butterworth(4, 2.0), [2.0])[0]), 1 / np.sqrt(2)))
    True
    """
    omega = real_array(omega, "omega", unit="rad/s")
    s = 1j * omega[..., None]
    return np.prod(-filt.poles / (s - filt.poles), axis=-1)


def plot_wrench(t, estimates, *, truth=None, truth_label="to estimate", title=None, axes=None):
    """The homework's figure: the six channels of each estimate over time, with the applied wrench dashed.

    ``estimates``: dict label -> (N, 6) array (or :class:`WrenchEstimate`); ``truth``
    (N, 6), e.g. :func:`reference_wrench`, drawn black dashed when given. Returns the figure.
    """
    import matplotlib.pyplot as plt

    if axes is None:
        fig, axes = plt.subplots(2, 3, figsize=(13, 6), sharex=True, constrained_layout=True)
    else:
        fig = np.ravel(axes)[0].figure
    axes = np.ravel(axes)
    for label, w in estimates.items():
        w = w.wrench if isinstance(w, WrenchEstimate) else np.asarray(w)
        for j, ax in enumerate(axes):
            ax.plot(t, w[:, j], lw=1.2, label=label)
    if truth is not None:
        for j, ax in enumerate(axes):
            ax.plot(t, truth[:, j], "k--", lw=1.0, label=truth_label)
    for j, ax in enumerate(axes):
        ax.set_title(CHANNELS[j])
        ax.grid(True, alpha=0.3)
        if j >= 3:
            ax.set_xlabel("t [s]")
    axes[0].legend(fontsize=8, loc="best")
    if title:
        fig.suptitle(title)
    return fig


# --------------------------------------------------------------------------------------------
# Order against bandwidth: equal rejection, settling of the filter, noise passed through
# --------------------------------------------------------------------------------------------

def cutoff_for_attenuation(r, *, omega=10.0, attenuation_db=40.0):
    """Cut-off ``wc`` [rad/s] of the Butterworth filter of order r whose gain at ``omega`` [rad/s] is
    ``-attenuation_db``: from ``|G(j omega)|^2 = 1 / (1 + (omega / wc)^(2r))``,
    ``wc = omega / (10^(attenuation_db / 10) - 1)^(1 / 2r)``.

    Equal high-frequency rejection for every order: the order buys a larger cut-off.

    >>> [round(cutoff_for_attenuation(r), 2) for r in (1, 2, 3, 4)]      # -40 dB at 10 rad/s
    [0.1, 1.0, 2.15, 3.16]
    """
    r = _order(r)
    omega = positive_number(omega, "omega", "rad/s")
    attenuation_db = positive_number(attenuation_db, "attenuation_db", "dB")
    return float(omega / (10.0 ** (attenuation_db / 10.0) - 1.0) ** (1.0 / (2 * r)))


def filter_step_metrics(filt, *, settling_threshold=0.01, samples=20000):
    """Overshoot and settling time of the filter's own step response (a :class:`~multirotor_lib.physics.metrics.StepMetrics`),
    over a record long enough for it to settle: ``(10 + 3 r) / sigma_min`` seconds (``sigma_min`` the
    slowest pole's decay rate) in ``samples`` steps, doubled until it has.

    >>> m = filter_step_metrics(butterworth(1, 0.1))      # ln(100) / 0.1 rad/s
    >>> round(m.settling_time, 1), m.overshoot
    (46.1, 0.0)
    """
    from multirotor_lib.physics.metrics import step_metrics

    t_final = (10.0 + 3.0 * filt.order) / float(np.min(-filt.poles.real))
    for _ in range(4):
        t = np.linspace(0.0, t_final, int(samples) + 1)
        m = step_metrics(t, filt.step_response(t), final_value=1.0, settling_threshold=settling_threshold)
        if m.settled and m.settling_time < 0.9 * t_final:
            return m
        t_final *= 2.0
    return m


def noise_gain(filt, Ts, *, discretization="euler"):
    """RMS of the estimate per unit RMS of white noise on the momentum ``q`` (per sample), at ``Ts`` [s].

    The estimate takes ``q`` through ``s G(s)`` (the robust form's first section carries the ``s``),
    discretised as the estimator runs it, so white noise of standard deviation ``sigma`` on ``q``
    leaves ``sigma sqrt(sum_k h_k^2)`` in ``w_hat``, with ``h`` that discrete filter's impulse response
    [1/s]. For r = 1, ``s G(s) = wc s / (s + wc)`` does not roll off: the gain is about ``wc``, the noise
    passes unfiltered. From r = 2 on, ``s G(s)`` falls like ``1/s^(r-1)`` and the gain is about
    ``sqrt(Ts wc^3 / (2 r sin(3 pi / 2r)))`` for Butterworth.

    >>> round(noise_gain(butterworth(1, 1.0), 1e-3), 3)
    1.0
    >>> round(noise_gain(butterworth(2, 1.0), 1e-3) / float(np.sqrt(1e-3 / (4 * np.sin(3 * np.pi / 4)))), 2)
    1.0
    """
    import scipy.signal

    Ts = positive_number(Ts, "Ts", "s")
    check_discretization(filt, Ts, discretization=discretization)
    sos, first = discrete_sections(filt, Ts, discretization=discretization)
    sos = np.array(sos)
    sos[0] = first[0]
    n = int(np.ceil((20.0 + 3.0 * filt.order) / float(np.min(-filt.poles.real)) / Ts))   # until h has died out
    impulse = np.zeros(max(n, 16))
    impulse[0] = 1.0
    h = scipy.signal.sosfilt(sos, impulse)
    return float(np.sqrt(np.sum(h * h)))


def predicted_noise_rms(log, filt, *, p_dot_std, eta_dot_std):
    """Noise the estimate passes at hover (6,) [N, N m], predicted from the filter alone (:func:`noise_gain`):
    white noise ``p_dot_std`` [m/s] on the velocity puts ``m p_dot_std`` on the force rows of ``q``, and
    ``eta_dot_std`` [rad/s] on the rates puts ``||row k of M(eta)|| eta_dot_std`` on torque row k (M at the
    last sample). The noise that reaches ``L`` through ``C^T eta_dot`` is second order and left out.
    """
    gain = noise_gain(filt, log.Ts)
    M = (Q_matrix(log.eta[-1]).T @ log.inertia @ Q_matrix(log.eta[-1]))
    sigma_q = np.concatenate([np.full(3, log.mass * p_dot_std), np.linalg.norm(M, axis=1) * eta_dot_std])
    return gain * sigma_q


def noise_passed(clean, noisy, filt, *, last=10.0, discretization="euler"):
    """RMS (6,) [N, N m] of the difference between the estimates on ``noisy`` and on ``clean`` (the same flight
    without the noise, e.g. :func:`~multirotor_lib.experiments.flightlog.with_measurement_noise`), over the ``last``
    seconds: the noise the estimator lets through, measured on the flight.
    """
    late = clean.t >= clean.t[-1] - positive_number(last, "last", "s")
    (q_clean, L_clean), (q_noisy, L_noisy) = momentum_terms(clean), momentum_terms(noisy)
    # the estimator is linear: the estimate's noise is the estimate of the terms' difference
    difference = sos_estimate(q_noisy - q_clean, L_noisy - L_clean, clean.Ts, filt, discretization=discretization)
    return np.sqrt(np.mean(difference[late] ** 2, axis=0))


def cutoff_for_noise_gain(r, gain, Ts):
    """Butterworth cut-off [rad/s] of order r whose :func:`noise_gain` at ``Ts`` [s] is ``gain`` [1/s]: equal
    broadband (white) noise passed through for every order. Solved by bisection on ``log wc`` (the gain
    grows with wc).

    >>> wc = cutoff_for_noise_gain(3, noise_gain(butterworth(2, 1.0), 1e-3), 1e-3)
    >>> round(wc, 2)                                    # (4 sin(3 pi/4) / (6 sin(pi/2)))^(1/3)
    1.28
    """
    from scipy.optimize import brentq

    r, gain, Ts = _order(r), positive_number(gain, "gain", "1/s"), positive_number(Ts, "Ts", "s")
    limit = 0.5 * euler_limits(butterworth(r, 1.0), Ts)[0]      # half the Euler limit
    lo, hi = np.log(5e-3), np.log(limit)
    f = lambda x: np.log(noise_gain(butterworth(r, float(np.exp(x))), Ts)) - np.log(gain)  # noqa: E731
    if not f(lo) < 0 < f(hi):
        raise ValueError(f"no Butterworth cut-off of order {r} between 0.005 and {limit:.3g} rad/s has noise gain {gain:g}")
    return float(np.exp(brentq(f, lo, hi, xtol=1e-6)))


@dataclass(frozen=True)
class TradeOffRow:
    """One filter of :func:`order_trade_off`: its ``settling_time`` [s] and ``overshoot`` [%] (the filter's step),
    the noise the estimate passes, ``noise`` (6,) measured on the flight and ``predicted`` (6,) [N, N m]."""

    filt: EstimatorFilter
    settling_time: float
    overshoot: float
    noise: np.ndarray
    predicted: np.ndarray


def order_trade_off(clean, noisy, filters, *, p_dot_std, eta_dot_std, last=20.0):
    """Tracking speed against noise passed through, per filter: a list of :class:`TradeOffRow`.

    ``clean`` and ``noisy`` are the same flight without and with measurement noise of the stated levels
    (:func:`~multirotor_lib.experiments.flightlog.with_measurement_noise`); the noise is measured over the ``last`` seconds
    (:func:`noise_passed`) and predicted from the filter alone (:func:`predicted_noise_rms`).
    """
    rows = []
    for filt in filters:
        step = filter_step_metrics(filt)
        rows.append(TradeOffRow(filt, step.settling_time, step.overshoot, noise_passed(clean, noisy, filt, last=last),
                                predicted_noise_rms(clean, filt, p_dot_std=p_dot_std, eta_dot_std=eta_dot_std)))
    return rows


def format_vector(v, digits=4):
    """``v`` as comma-separated numbers of ``digits`` significant digits, for text printed from the data;
    an entry below 1e-6 of the largest is rounding and shown as ``0``.

    >>> format_vector([0.5, 0.5, -2.4525, -1e-10], 5)
    '0.5, 0.5, -2.4525, 0'
    """
    values = np.asarray(v, dtype=float).ravel()
    scale = float(np.max(np.abs(values))) if values.size else 0.0
    return ", ".join(f"{0.0 if abs(x) <= 1e-6 * scale else x:.{digits}g}" for x in values)

"""The estimator's filter ``G(s) = c_0 / (s^r + c_{r-1} s^{r-1} + ... + c_0)`` of order r (exercise 4).

The momentum-based estimator (:mod:`~multirotor_lib.physics.estimation`) passes the true wrench
through ``G(s)``. Its cascade gains ``K_1..K_r`` carry the denominator's coefficients,
``prod_{i=j+1..r} K_i = c_j`` (:func:`gains_from_denominator`, :func:`denominator_from_gains`).
Two families are the course's: :func:`butterworth` (cut-off ``wc``) and :func:`binomial`
(``(s + c0)^r``); :func:`from_denominator` takes any Hurwitz polynomial. An
:class:`EstimatorFilter` keeps the poles (exact for the two families, the robust realisation's
source of truth), the denominator and the gains (the course's cascade), its second-order
sections, its step response and its frequency response (:func:`frequency_response`).

>>> filt = butterworth(2, 1.0)
>>> filt.K, filt.den
(array([0.70710678, 1.41421356]), array([1.        , 1.41421356, 1.        ]))
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from multirotor_lib.checks import positive_number, real_array

FAMILIES = ("butterworth", "binomial", "custom")
_REAL_TOL = 1e-12  # a pole with |Im p| below this fraction of |p| is real

#: Orders above this are refused: r = 10**9 would ask for tens of GB of poles, and r = 2000 already takes
#: about 2 s (scipy expands the Butterworth denominator in O(r^2)). The course looks at r <= 150.
MAX_ORDER = 2000


def check_order(r):
    """``r`` as an int after checking it is a whole number from 1 to :data:`MAX_ORDER` (the estimator's order)."""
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
    r, wc = check_order(r), positive_number(wc, "wc", "rad/s")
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
        if poles.shape != (check_order(self.order),) or np.any(poles.real >= 0):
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
    r, wc = check_order(r), positive_number(wc, "wc", "rad/s")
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
    from scipy.special import comb, gammaln
    r, c0 = check_order(r), positive_number(c0, "c0", "rad/s")
    k = np.arange(r + 1)
    binomials = comb(r, k)
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):    # np.where drops inf x 0
        powers = c0 ** k
        exact = np.isfinite(binomials) & (powers >= np.finfo(float).tiny)
        # where C(r, k) overflows or c0^k underflows (r in the hundreds), the product in logarithms:
        # C(2000, 1000) 0.5^1000 is about 1e299, not inf, and nothing is inf x 0 = NaN; a c_j that
        # itself overflows stays inf (only the course cascade needs it), one that underflows is 0
        logs = gammaln(r + 1) - gammaln(k + 1) - gammaln(r - k + 1) + k * np.log(c0)
        den = np.where(exact, binomials * powers, np.exp(logs))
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


"""The estimator's filter sampled at ``Ts``: its discrete sections and whether they are stable (exercise 4).

Both realisations of the estimator (:mod:`~multirotor_lib.physics.estimation`) run the filter
``G(s)`` discretised: forward Euler (``s -> (z - 1)/Ts``, what the course's cascade amounts to) or
Tustin (``s -> (2/Ts)(z - 1)/(z + 1)``). :func:`discrete_sections` gives the sections' z^-1
coefficients, as :func:`scipy.signal.sosfilt` takes them.

Forward Euler maps a pole p to ``z = 1 + p Ts``: stable only while ``|1 + p Ts| < 1``, i.e.
``wc < 2 sin(pi/2r) / Ts`` for Butterworth and ``c0 < 2 / Ts`` for the binomial family
(:func:`euler_limits`). Before either realisation runs, :func:`check_discretization` checks every
section's discrete poles: an unstable realisation raises :class:`UnstableEstimatorError`
(naming the limit and the fixes, ``discretization="tustin"`` or a smaller Ts), a barely stable
one warns :class:`MarginalStabilityWarning`.

>>> from multirotor_lib.physics.estimator_filters import butterworth
>>> scale, Ts_max = euler_limits(butterworth(4, 500.0), 1e-3)
>>> round(500.0 * scale, 1), round(Ts_max, 6)          # 2 sin(pi/8) / 1 ms
(765.4, 0.001531)
"""
from __future__ import annotations

import warnings

import numpy as np

from multirotor_lib.checks import positive_number

DISCRETIZATIONS = ("euler", "tustin")

#: A discrete pole closer than this to the unit circle (``1 - |z|``, i.e. decaying over more than 5000
#: samples) while the discretization has removed more than half of its damping (``-ln|z| < sigma Ts / 2``)
#: makes the estimate ring through the flight: on the course flight, Butterworth r >= 50 near the Euler
#: limit then errs by 0.1 to 0.3 N. :func:`check_discretization` warns there.
NEAR_UNIT_CIRCLE = 2e-4
#: Real forward-Euler poles left of z = 0 (c0 Ts > 1) alternate in sign each sample; a chain of them can
#: amplify a step by up to the product of their l1 gains (the filter's own is 1). Above this the estimate
#: is refused (above ``sqrt`` of it, a warning).
AMPLIFICATION_LIMIT = 1e3


class UnstableEstimatorError(ValueError):
    """The discrete realisation of a stable filter is unstable at this Ts (refused before running)."""


class MarginalStabilityWarning(UserWarning):
    """The discrete realisation is stable, but so close to the unit circle that accuracy is lost."""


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

    >>> from multirotor_lib.physics.estimator_filters import butterworth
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

    >>> from multirotor_lib.physics.estimator_filters import butterworth
    >>> round(check_discretization(butterworth(1, 500.0), 1e-3), 3)    # z = 1 - 500 * 1e-3
    0.5
    >>> check_discretization(butterworth(1, 2500.0), 1e-3)
    Traceback (most recent call last):
        ...
    multirotor_lib.physics.estimator_discretization.UnstableEstimatorError: the Butterworth filter r = 1, ωc = 2500 rad/s is unstable in forward Euler at Ts = 0.001 s: its pole p = -2500 rad/s maps to |z| = 1.5 >= 1, so the estimate would blow up. At Ts = 0.001 s forward Euler is stable for ωc < 2 sin(π/2r)/Ts = 2000 rad/s (r = 1). Fixes: discretization='tustin' (stable at any cut-off), or a smaller Ts (below 0.0008 s: a flight sampled faster) or a lower cut-off.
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


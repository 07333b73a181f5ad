"""Order against bandwidth (exercise 4): equal rejection, the filter's settling, the noise passed through.

A higher order rejects high frequencies more steeply: at equal rejection it buys a larger cut-off
(:func:`cutoff_for_attenuation`), at the cost of the filter's own overshoot and settling
(:func:`filter_step_metrics`). The estimate takes the momentum through ``s G(s)``, so white noise
on the measured velocities and rates passes in proportion to :func:`noise_gain`: predicted from
the filter alone (:func:`predicted_noise_rms`), measured on a flight (:func:`noise_passed`), made
equal across orders (:func:`cutoff_for_noise_gain`). :func:`order_trade_off` puts it together,
one :class:`TradeOffRow` per filter.

>>> [round(cutoff_for_attenuation(r), 2) for r in (1, 2, 3, 4)]      # -40 dB at 10 rad/s
[0.1, 1.0, 2.15, 3.16]
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from multirotor_lib.checks import positive_number
from multirotor_lib.physics.estimation import momentum_terms, sos_estimate
from multirotor_lib.physics.estimator_discretization import check_discretization, discrete_sections, euler_limits
from multirotor_lib.physics.estimator_filters import EstimatorFilter, butterworth, check_order
from multirotor_lib.physics.rotations import Q_matrix

def cutoff_for_attenuation(r, *, omega=10.0, attenuation_db=40.0):
    """Cut-off ``wc`` [rad/s] of the Butterworth filter of order r whose gain at ``omega`` [rad/s] is
    ``-attenuation_db``: from ``|G(j omega)|^2 = 1 / (1 + (omega / wc)^(2r))``,
    ``wc = omega / (10^(attenuation_db / 10) - 1)^(1 / 2r)``.

    Equal high-frequency rejection for every order: the order buys a larger cut-off.

    >>> [round(cutoff_for_attenuation(r), 2) for r in (1, 2, 3, 4)]      # -40 dB at 10 rad/s
    [0.1, 1.0, 2.15, 3.16]
    """
    r = check_order(r)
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

    r, gain, Ts = check_order(r), positive_number(gain, "gain", "1/s"), positive_number(Ts, "Ts", "s")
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


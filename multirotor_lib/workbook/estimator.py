"""Workbook exercise 4: the momentum-based estimator of order r, written by the student.

Two plug-in points:

* ``butterworth_gains(r, wc) -> K`` (r,): the cascade gains with ``prod_{i=j+1..r} K_i = c_j`` for the
  Butterworth denominator ``s^r + c_{r-1} s^{r-1} + ... + c_0`` of cut-off ``wc`` [rad/s];
  :func:`check_butterworth_gains` compares with ``estimator_filters.butterworth(r, wc).K``, names a gain off
  by a factor, reversed gains or the denominator returned instead, and plots both filters' step
  responses on the same axes;
* ``estimator_step(gamma, w_hat, q_k, q_k1, L_k, K, Ts) -> (gamma, w_hat)``: one step of the course's
  discrete (Euler) cascade, ``gamma`` (r, 6), ``w_hat`` (6,);
  :func:`check_estimator_step` probes it with inputs that isolate each term of the recursion, then
  :func:`check_estimate` runs it over the flight notebook 04 analyses (``flightlog.exercise_flight``:
  the workspace ``MULTIROTOR_WORKSPACE`` names, else the project's synthetic flight; the title says
  which) and plots the student's estimate and the library's (``estimation.cascade_estimate``) together.

The terms of the step and the probe that catches each (:func:`_probes`; ``r = 3`` and random gains,
the hidden checks ``r = 1`` with ``Ts = 2 ms`` and ``r = 5``):

* ``K_1 (q(k+1) - q(k))``: a momentum change alone (the gain missing, the change multiplied by Ts: named);
* ``- K_1 Ts L(k)``: the model term alone (its sign, its ``Ts``: named);
* ``- K_1 Ts w_hat(k)`` and the stages ``K_i Ts (gamma_(i-1)(k) - w_hat(k))``: a previous estimate alone
  (``w_hat(k)`` missing from stage 1, ``Ts`` missing from a stage, a stage using the already updated
  ``gamma_(i-1)(k+1)``: named);
* ``w_hat(k+1) = gamma_r(k+1)``: every probe (named);
* everything at once, random: what the isolating probes cannot separate.
Butterworth gains: ``r = 2, 3`` (and 1, 4, 7 hidden): a gain off by a factor, reversed, the
denominator returned (named).
"""
import numpy as np

from multirotor_lib.physics import estimation as _estimation
from multirotor_lib.physics import estimator_filters as _estimator_filters
from multirotor_lib.workbook.feedback import (Report, as_array, call, check, compare_plot, fail,
                                              figures_on, function_name, show, state_note, type_name)

GAINS = "Butterworth gains"
STEP = "estimator step"
ESTIMATE = "wrench estimate"
CHANNELS = ("f_x [N]", "f_y [N]", "f_z [N]", "tau_phi [N m]", "tau_theta [N m]", "tau_psi [N m]")


def reference_gains(r, wc):
    """The library's cascade gains K_1..K_r of the Butterworth filter of order r and cut-off wc."""
    return _estimator_filters.butterworth(r, wc).K


def _gain_message(K, ref, r, wc):
    ratio = K / ref
    off = np.flatnonzero(~np.isclose(ratio, 1.0, rtol=1e-6))
    den = _estimator_filters.butterworth(r, wc).den
    if np.allclose(K[::-1], ref, rtol=1e-6):
        return "your gains are in reverse order: K_1 multiplies the momentum residual, K_r gives the estimate"
    if np.allclose(np.sort(K), np.sort(den[1:]), rtol=1e-6) or np.allclose(K, den[1:], rtol=1e-6) \
            or np.allclose(K, den[1:][::-1], rtol=1e-6):
        return ("these are the denominator's coefficients c_j, not the gains: the gains satisfy "
                "prod_{i=j+1..r} K_i = c_j, so K_r = c_{r-1} and K_j = c_{j-1} / c_j")
    if off.size == 1:
        i = int(off[0])
        return (f"K_{i + 1} (K[{i}] in Python) is off by a factor {ratio[i]:.4g}: the others are right; check the "
                f"quotient that gives it from the denominator's coefficients")
    if np.allclose(ratio, ratio[0], rtol=1e-6):
        return f"every gain is off by the same factor {ratio[0]:.4g}: check wc and the denominator's scaling"
    return (f"{off.size} of the {r} gains differ (first: K_{off[0] + 1}); check prod_{{i=j+1..r}} K_i = c_j with "
            f"the Butterworth denominator (scipy.signal.butter(r, wc, analog=True))")


@check
def check_butterworth_gains(butterworth_gains, *, cases=((2, 1.0), (3, 1.0)), plot=True):
    """Check ``butterworth_gains(r, wc)`` for each (r, wc) of ``cases``; plot both filters' step responses."""
    report = Report(GAINS)
    for r, wc in cases:
        K = as_array(call(butterworth_gains, r, wc, exercise=GAINS), (r,), what=f"your gains for r = {r}",
                     exercise=GAINS, hint="one gain per stage, K_1..K_r")
        ref = reference_gains(r, wc)
        if np.allclose(K, ref, rtol=1e-6):
            report.passed(f"r = {r}, wc = {wc:g} rad/s: the Butterworth cascade")
            continue
        note = state_note(butterworth_gains, lambda: (r, wc), exercise=GAINS)
        if note:
            report.failed(note)
        report.failed(f"r = {r}, wc = {wc:g} rad/s: " + _gain_message(K, ref, r, wc))
        if plot and figures_on() and np.all(K > 0) and np.all(np.isfinite(K)):
            from scipy import signal
            t = np.linspace(0.0, 15.0 / wc, 400)
            mine = signal.step((np.prod(K), _estimator_filters.denominator_from_gains(K)), T=t)[1]
            theirs = signal.step((np.prod(ref), _estimator_filters.denominator_from_gains(ref)), T=t)[1]
            fig = compare_plot(t, [(mine, theirs)], xlabel="t [s]", ylabels=["step response of G(s)"],
                               title=f"the estimator's filter with your gains, r = {r}")
            show(fig, plot)
        break
    return report.conclude()


def reference_step(gamma, K, Ts, q_k, q_k1, L_k):
    """The library's step: ``gamma(k+1)`` (r, 6) and ``w_hat(k+1)``."""
    out = _estimation.observer_step(np.ascontiguousarray(gamma, dtype=float), np.asarray(K, dtype=float), float(Ts),
                                    np.asarray(q_k1, float) - np.asarray(q_k, float), np.asarray(L_k, dtype=float))
    return out, out[-1].copy()


def _student_step(estimator_step, gamma, w_hat, q_k, q_k1, L_k, K, Ts, exercise=STEP):
    r = gamma.shape[0]
    out = call(estimator_step, gamma, w_hat, q_k, q_k1, L_k, K, Ts, exercise=exercise)   # call passes copies
    try:
        new_gamma, new_w = out
    except (TypeError, ValueError):
        fail(exercise, f"return the pair (gamma, w_hat); your {function_name(estimator_step)} returned a "
                       f"{type_name(out)}")
    new_gamma = as_array(new_gamma, (r, 6), what="your gamma", exercise=exercise,
                         hint="one row per stage gamma_1..gamma_r, one column per wrench channel")
    new_w = as_array(new_w, (6,), what="your w_hat", exercise=exercise)
    return new_gamma, new_w


def _probes(r, rng):
    """(what the probe isolates, gamma, q_k, q_k1, L_k) with w_hat(k) = gamma_r(k)."""
    zero, unit = np.zeros((r, 6)), np.eye(6)[0]
    full = rng.normal(size=(r, 6))
    return [
        ("a momentum change alone (delta_q = e_1, everything else 0)", zero, np.zeros(6), unit, np.zeros(6)),
        ("the model term alone (L(k) = e_1, everything else 0)", zero, np.zeros(6), np.zeros(6), unit),
        ("a previous estimate alone (gamma(k) random, q and L zero)", full, np.zeros(6), np.zeros(6), np.zeros(6)),
        ("everything at once", full, rng.normal(size=6), rng.normal(size=6), rng.normal(size=6)),
    ]


def _step_message(mine, ref, gamma, K, Ts, q_k, q_k1, L_k):
    r = gamma.shape[0]
    rows = [i for i in range(r) if not np.allclose(mine[i], ref[i], rtol=1e-7, atol=1e-12)]
    i = rows[0]
    if i == 0:
        delta, L = q_k1 - q_k, L_k
        base = gamma[0] + K[0] * delta
        if np.allclose(mine[0], gamma[0] + K[0] * (delta + Ts * (gamma[-1] + L)), atol=1e-12):
            return "gamma_1: the model term enters with a minus: K_1 [(q(k+1) - q(k)) - Ts (w_hat(k) + L(k))]"
        if np.allclose(mine[0], gamma[0] + K[0] * (Ts * delta - Ts * (gamma[-1] + L)), atol=1e-12):
            return ("gamma_1: the momentum change is not multiplied by Ts: the Euler step integrates "
                    "q_dot - w_hat - L, and q_dot Ts is q(k+1) - q(k)")
        if np.allclose(mine[0], base - K[0] * (gamma[-1] + L), atol=1e-12):
            return ("gamma_1: the Euler step Ts is missing from the model term: "
                    f"K_1 [(q(k+1) - q(k)) - Ts (w_hat(k) + L(k))]; without Ts the step integrates L {1 / Ts:.0f} "
                    f"times too fast at Ts = {Ts:g} s")
        if np.allclose(mine[0], base - K[0] * Ts * L, atol=1e-12):
            return "gamma_1: the previous estimate w_hat(k) is missing from K_1 [... - Ts (w_hat(k) + L(k))]"
        if np.allclose(mine[0], gamma[0] + delta - Ts * (gamma[-1] + L), atol=1e-12):
            return "gamma_1: the gain K_1 is missing"
        return "gamma_1 differs: gamma_1(k+1) = gamma_1(k) + K_1 [(q(k+1) - q(k)) - Ts (w_hat(k) + L(k))]"
    updated = ref[i - 1]
    if np.allclose(mine[i], gamma[i] + K[i] * Ts * (updated - gamma[-1]), atol=1e-12):
        return (f"gamma_{i + 1} uses gamma_{i}(k+1), already updated; the course's discrete form uses gamma_{i}(k), "
                f"the value from the previous step (update every stage from the old gammas)")
    if np.allclose(mine[i], gamma[i] + K[i] * (gamma[i - 1] - gamma[-1]), atol=1e-12):
        return f"gamma_{i + 1}: the Euler step Ts is missing from K_{i + 1} Ts (gamma_{i}(k) - w_hat(k))"
    return f"gamma_{i + 1} differs: gamma_i(k+1) = gamma_i(k) + K_i Ts (gamma_(i-1)(k) - w_hat(k)), i = 2..r"


def first_step_mistake(estimator_step, K, Ts, seed=0, *, exercise=STEP):
    """Run the probes (:func:`_probes`) with gains ``K`` and step ``Ts``: ``(passed, (what, message))``, the probes
    passed and the first mistake (None when every probe passes)."""
    r = len(K)
    rng = np.random.default_rng(seed)
    passed = []
    for what, gamma, q_k, q_k1, L_k in _probes(r, rng):
        mine, w_mine = _student_step(estimator_step, gamma, gamma[-1].copy(), q_k, q_k1, L_k, K, Ts, exercise=exercise)
        ref, w_ref = reference_step(gamma, K, Ts, q_k, q_k1, L_k)
        if not np.allclose(mine, ref, rtol=1e-7, atol=1e-12):
            message = _step_message(mine, ref, gamma, K, Ts, q_k, q_k1, L_k)
        elif not np.allclose(w_mine, w_ref, rtol=1e-7, atol=1e-12):
            message = "your gammas are right but w_hat(k+1) is not gamma_r(k+1), the last stage"
        else:
            passed.append(what)
            continue
        note = state_note(estimator_step, lambda: (gamma.copy(), gamma[-1].copy(), q_k, q_k1, L_k, K, Ts),
                          exercise=exercise)
        return passed, (what, message if note is None else f"{note}; {message}")
    return passed, None


@check
def check_estimator_step(estimator_step, *, r=3, Ts=1e-3, seed=0):
    """Probe ``estimator_step`` with inputs that isolate each term of the recursion."""
    report = Report(f"{STEP} (r = {r}, Ts = {Ts:g} s)")
    K = np.linspace(2.0, 1.0, r) * (1.0 + 0.1 * np.arange(r))
    passed, mistake = first_step_mistake(estimator_step, K, Ts, seed)
    for what in passed:
        report.passed(what)
    if mistake is not None:
        report.failed(f"{mistake[0]}: {mistake[1]}")
    return report.conclude()


def course_flight(t_final=None, *, workspace=None):
    """The estimator's test flight, notebook 04's: ``flightlog.exercise_flight(workspace)`` (the workspace
    ``MULTIROTOR_WORKSPACE`` names, else ``workspace``, else the synthetic flight), its first ``t_final`` seconds
    (None: 8 s in fast mode, else all of it), with its momentum ``q`` and model term ``L``: ``(log, q, L)``."""
    from multirotor_lib import config
    log = _exercise_flight(workspace)
    t_final = (8.0 if config.FAST_MODE else log.t[-1]) if t_final is None else t_final
    n = int(np.searchsorted(log.t, log.t[0] + t_final + 0.5 * log.Ts))
    q, L = _estimation.momentum_terms(log)
    return log, np.array(q[:n]), np.array(L[:n])


def _exercise_flight(workspace):
    from multirotor_lib import config
    from multirotor_lib.experiments import flightlog
    key = (str(config.named_workspace()), str(workspace))
    if _FLIGHTS.get("key") != key:
        _FLIGHTS.update(key=key, log=flightlog.exercise_flight(workspace))
    return _FLIGHTS["log"]


#: The last flight :func:`course_flight` read, and which (re-reading a workspace costs 0.1 s, flying one 2 s).
_FLIGHTS = {}


def run_student_estimate(estimator_step, q, L, K, Ts):
    """The student's step run over a whole log from a zero start: ``(w_hat (N, 6), k)``, ``k`` the first step whose
    estimate diverged (``|w_hat| >= 1e6``), else None (``w_hat`` then holds the estimate up to it)."""
    r = len(K)
    gamma, w_hat = np.zeros((r, 6)), np.zeros(6)
    out = np.zeros((q.shape[0], 6))
    for k in range(q.shape[0] - 1):
        gamma, w_hat = _student_step(estimator_step, gamma, w_hat, q[k], q[k + 1], L[k], K, Ts, exercise=ESTIMATE)
        out[k + 1] = w_hat
        if not np.all(np.abs(w_hat) < 1e6):
            return out[:k + 2], k + 1
    return out, None


@check
def check_estimate(estimator_step, *, r=2, wc=1.0, flight=None, workspace=None, plot=True):
    """Run ``estimator_step`` over notebook 04's flight with Butterworth gains; compare and plot the estimate.

    ``flight``: ``(log, q, L)`` (:func:`course_flight`), None for notebook 04's flight: the workspace
    ``MULTIROTOR_WORKSPACE`` names, else ``workspace`` (the notebook's ``WORKSPACE``), else the synthetic flight.
    """
    if flight is None:
        try:
            flight = course_flight(workspace=workspace)
        except (OSError, ValueError, TypeError) as error:   # the workspace named cannot be read: say so, no traceback
            fail(ESTIMATE, f"the flight to check on could not be read: {error}")
    log, q, L = flight
    t = log.t[:q.shape[0]]
    K = reference_gains(r, wc)
    report = Report(f"{ESTIMATE} on {log.source or 'the flight given'} (Butterworth r = {r}, wc = {wc:g} rad/s, "
                    f"{t[-1] - t[0]:.0f} s of it)")
    mine, diverged = run_student_estimate(estimator_step, q, L, K, log.Ts)
    theirs = _estimation.cascade_estimate(q, L, log.Ts, K)[:mine.shape[0]]
    error = np.abs(mine - theirs).max(axis=0)
    scale = np.abs(theirs).max(axis=0) + 1e-3
    bad = np.flatnonzero(error > 1e-6 * scale)
    if diverged is not None or bad.size:
        _, mistake = first_step_mistake(estimator_step, K, log.Ts, exercise=ESTIMATE)
        cause = (f"{mistake[1]} (the probe: {mistake[0]})" if mistake else
                 "yet your step passes the isolated probes with these gains: run check_estimator_step, and check "
                 "that it does not keep state between calls")
        if diverged is not None:
            report.failed(f"your estimate diverges at step {diverged} (t = {t[diverged]:.3f} s, |w_hat| = "
                          f"{np.abs(mine[-1]).max():.3g}): {cause}")
        else:
            i = int(bad[0])
            k = int(np.argmax(np.abs(mine[:, i] - theirs[:, i]) > 1e-6 * scale[i]))
            worst = int(np.argmax(np.abs(mine[:, i] - theirs[:, i])))
            report.failed(f"your estimate of {CHANNELS[i]} departs from the course's cascade at t = {t[k]:.3f} s and "
                          f"is {mine[worst, i]:+.4g} where the cascade's is {theirs[worst, i]:+.4g} "
                          f"(t = {t[worst]:.2f} s): {cause}")
    else:
        report.passed(f"the whole estimate matches; at t = {t[-1]:.0f} s f_hat = "
                      f"{np.round(mine[-1, :3], 3).tolist()} N, tau_hat_psi = {mine[-1, 5]:.4f} N m")
    if plot:
        shown = (0, 1, 2, 5)
        n = mine.shape[0]
        fig = compare_plot(t[:n], [(mine[:, i], theirs[:, i]) for i in shown], xlabel="t [s]",
                           ylabels=[CHANNELS[i] for i in shown],
                           title=f"estimated wrench, r = {r}: {log.source or 'the flight given'}")
        show(fig, plot)
    return report.conclude()

"""Momentum-based wrench estimator: gains, filters, the course cascade, the robust sections, course data."""

import numpy as np
import pytest
import scipy.signal
from numba import njit

from multirotor_lib.physics import estimation as est
from multirotor_lib.physics import estimator_discretization, estimator_filters, estimator_noise
from multirotor_lib.plotting import wrench_plots
from multirotor_lib.experiments import flightlog
from multirotor_lib.physics import metrics
from multirotor_lib.physics.rotations import Q_matrix, rpy_to_R

from course_data import WS, needs_workspace

TS = 1e-3
RNG = np.random.default_rng(4)


@pytest.fixture(scope="module")
def course_2024():
    if not WS[2024].is_file():
        pytest.skip(f"course file {WS[2024].name} not present")
    log = flightlog.load_workspace(WS[2024], edition=2024)
    return log, est.momentum_terms(log)


def _constant_wrench_input(T, value=1.0, channels=1):
    """q = 0 and L = -w: the residual q_dot - L is the constant wrench w from t = 0."""
    n = int(round(T / TS)) + 1
    return np.arange(n) * TS, np.zeros((n, channels)), np.full((n, channels), -value)


def _same_poles(a, b, atol):
    """Same multiset of poles: every pole of a has one of b within atol, and the counts agree."""
    a, b = np.asarray(a), np.asarray(b)
    distance = np.abs(a[:, None] - b[None, :])
    return a.size == b.size and np.all(distance.min(axis=1) < atol) and np.all(distance.min(axis=0) < atol)


# ---------------------------------------------------------------- gains and families

def test_gains_reproduce_the_denominator_products():
    den = np.concatenate([[1.0], RNG.uniform(0.5, 3.0, 6)])
    K = estimator_filters.gains_from_denominator(den)
    r = K.size
    c = den[1:][::-1]  # c_0 .. c_{r-1}
    for j in range(r):
        assert np.prod(K[j:]) == pytest.approx(c[j], rel=1e-12), f"prod K_{j + 1}..K_r must equal c_{j}"
    assert np.allclose(estimator_filters.denominator_from_gains(K), den, rtol=1e-12)


@pytest.mark.parametrize("den, message", [
    ([2.0, 3.0, 1.0], "monic"),
    ([1.0, -1.0, 1.0], "positive"),
    ([1.0], "1-D coefficient array"),
])
def test_gains_reject_a_bad_denominator(den, message):
    with pytest.raises(ValueError, match=message):
        estimator_filters.gains_from_denominator(den)


@pytest.mark.parametrize("r", [1, 2, 3, 7, 10])
def test_butterworth_family_is_scipys(r):
    filt = estimator_filters.butterworth(r, 2.5)
    _, den = scipy.signal.butter(r, 2.5, analog=True)
    assert np.allclose(filt.den, den, rtol=1e-12)
    assert _same_poles(filt.poles, np.roots(den), atol=1e-6)  # np.roots is already ~1e-8 off at r = 10


@pytest.mark.parametrize("r", [3, 50, 100, 151])
def test_butterworth_poles_are_scipys_analytic_prototype(r):
    _, p, _ = scipy.signal.buttap(r)
    assert _same_poles(estimator_filters.butterworth_poles(r, 3.0), 3.0 * p, atol=1e-12)
    assert np.all(estimator_filters.butterworth(r, 3.0).poles.real < 0)


def test_binomial_family_is_the_expanded_power():
    filt = estimator_filters.binomial(5, 1.7)
    assert np.allclose(filt.den, np.poly(np.full(5, -1.7)), rtol=1e-12)
    assert filt.K[-1] == pytest.approx(5 * 1.7)  # K_r = c_{r-1} = r c0


def test_from_denominator_finds_the_poles_at_low_order_and_rejects_unstable_ones():
    filt = estimator_filters.from_denominator([1.0, 3.0, 2.0])  # (s + 1)(s + 2)
    assert np.allclose(np.sort(filt.poles.real), [-2.0, -1.0])
    with pytest.raises(ValueError, match="not Hurwitz"):
        estimator_filters.from_denominator([1.0, 0.1, 1.0, 5.0])  # positive coefficients, yet unstable


@pytest.mark.parametrize("bad, error", [(0, ValueError), (2.0, TypeError), (True, TypeError),
                                        (10**9, ValueError), (np.int64(-3), ValueError)])
def test_order_must_be_a_positive_integer(bad, error):
    with pytest.raises(error, match="order"):
        estimator_filters.butterworth(bad, 1.0)


def test_cut_off_must_be_positive():
    with pytest.raises(ValueError, match="wc must be a positive"):
        estimator_filters.butterworth(2, 0.0)
    with pytest.raises(ValueError, match="c0 must be a positive"):
        estimator_filters.binomial(2, -1.0)


@pytest.mark.parametrize("r, c0", [(2000, 0.5), (2000, 1e-30), (1500, 3.0), (7, 2.0)])
def test_binomial_coefficients_at_high_order_are_exact_not_nan(r, c0):
    """c_j = C(r, j) c0^j against exact integer arithmetic: where C(r, j) overflows or c0^j
    underflows the library's product was inf or inf x 0 = NaN (C(2000, 1000) 0.5^1000 ~ 1e299)."""
    import math
    from fractions import Fraction
    den = estimator_filters.binomial(r, c0).den
    assert not np.isnan(den).any(), f"{np.isnan(den).sum()} NaN coefficients"
    c0 = Fraction(c0)
    for j in sorted({0, 1, r // 3, r // 2, r - 1, r}):
        exact = math.comb(r, j) * c0 ** j
        expected = float(exact) if exact < Fraction(np.finfo(float).max) else np.inf
        assert den[j] == pytest.approx(expected, rel=1e-9, abs=1e-300), f"c_{j}"


@pytest.mark.parametrize("make", [lambda r: estimator_filters.butterworth(r, 1.3), lambda r: estimator_filters.binomial(r, 0.8)])
@pytest.mark.parametrize("r", [1, 2, 3, 6, 10])
def test_sections_step_response_is_scipys(make, r):
    filt = make(r)
    t = np.linspace(0, 40, 4001)
    _, reference = scipy.signal.step((filt.den[-1:], filt.den), T=t)
    assert np.allclose(filt.step_response(t), reference, atol=1e-9)


@pytest.mark.parametrize("make", [lambda r: estimator_filters.butterworth(r, 1.0), lambda r: estimator_filters.binomial(r, 0.8)])
@pytest.mark.parametrize("r", [1, 4, 12])
def test_step_response_by_blocks_is_lsims_on_long_and_offset_records(make, r):
    """The unrolled zero-order-hold recursion against scipy's lsim on the same state space: a 30 s record at
    1 kHz (many blocks) and one that starts at t = 2 s."""
    filt = make(r)
    A, B, C = estimator_filters._sections_state_space(filt.sections())
    system = scipy.signal.StateSpace(A, B, C, np.zeros((1, 1)))
    for t in (np.arange(30001) * 1e-3, np.linspace(2.0, 42.0, 2001)):
        reference = scipy.signal.lsim(system, np.ones_like(t), t)[1]
        assert np.abs(filt.step_response(t) - reference).max() < 1e-11


def test_step_response_rejects_a_bad_time_vector():
    with pytest.raises(ValueError, match="t must be a 1-D array"):
        estimator_filters.butterworth(2, 1.0).step_response([0.0])
    with pytest.raises(ValueError, match="t must be a 1-D array"):
        estimator_filters.butterworth(2, 1.0).step_response([0.0, np.nan, 2.0])
    with pytest.raises(ValueError, match="equal steps"):
        estimator_filters.butterworth(2, 1.0).step_response([0.0, 0.1, 0.3])


# ---------------------------------------------------------------- the course cascade against the filter

def test_second_order_butterworth_overshoot_is_the_textbook_value():
    # zeta = 1/sqrt(2): overshoot = exp(-pi zeta / sqrt(1 - zeta^2)) = exp(-pi) = 4.32 %.
    t, q, L = _constant_wrench_input(30.0)
    w_hat = est.cascade_estimate(q, L, TS, estimator_filters.butterworth(2, 1.0).K)[:, 0]
    assert metrics.step_metrics(t, w_hat, final_value=1.0).overshoot == pytest.approx(100 * np.exp(-np.pi), abs=0.02)


@pytest.mark.parametrize("r", [1, 2, 3, 7, 10])
def test_cascade_on_a_constant_wrench_is_the_filters_step_response(r):
    filt = estimator_filters.butterworth(r, 1.0)
    t, q, L = _constant_wrench_input(40.0)
    w_hat = est.cascade_estimate(q, L, TS, filt.K)[:, 0]
    _, reference = scipy.signal.step(scipy.signal.butter(r, 1.0, analog=True), T=t)
    assert np.max(np.abs(w_hat - reference)) < 2e-3 * r  # forward Euler at 1 ms: O(Ts) per pole
    ours = metrics.step_metrics(t, w_hat, final_value=1.0)
    exact = metrics.step_metrics(t, reference, final_value=1.0)
    # forward Euler maps p to 1 + p Ts, slightly less damped than exp(p Ts): +0.08 % overshoot at r = 10
    assert ours.overshoot == pytest.approx(exact.overshoot, abs=0.05 + 0.01 * r)
    assert ours.settling_time == pytest.approx(exact.settling_time, abs=0.05)


def test_binomial_cascade_never_overshoots():
    t, q, L = _constant_wrench_input(30.0, value=-2.0)
    for r in (1, 3, 7):
        w_hat = est.cascade_estimate(q, L, TS, estimator_filters.binomial(r, 1.0).K)[:, 0]
        assert np.min(w_hat) >= -2.0 - 1e-9, f"(s + c0)^{r} has real poles: no overshoot"


def test_observer_step_is_the_cascade_one_step_at_a_time():
    filt = estimator_filters.butterworth(4, 2.0)
    q = np.cumsum(RNG.normal(size=(300, 6)), axis=0) * 1e-2
    L = RNG.normal(size=(300, 6))
    gamma = np.zeros((4, 6))
    stepped = [gamma[-1]]
    for k in range(299):
        gamma = est.observer_step(gamma, filt.K, TS, q[k + 1] - q[k], L[k])
        stepped.append(gamma[-1])
    assert np.allclose(np.array(stepped), est.cascade_estimate(q, L, TS, filt.K), rtol=1e-12, atol=1e-14)


def test_observer_step_compiles_inside_another_numba_kernel():
    @njit
    def loop(q, L, K, Ts):
        gamma = np.zeros((K.shape[0], q.shape[1]))
        for k in range(q.shape[0] - 1):
            gamma = est.observer_step(gamma, K, Ts, q[k + 1] - q[k], L[k])
        return gamma[-1]

    t, q, L = _constant_wrench_input(12.0, value=0.7, channels=6)
    assert np.allclose(loop(q, L, estimator_filters.binomial(2, 2.0).K, TS), 0.7, atol=1e-6)


# ---------------------------------------------------------------- the robust realisation

def test_numba_sections_equal_scipys_sosfilt():
    filt = estimator_filters.butterworth(7, 3.0)
    q = np.cumsum(RNG.normal(size=(2000, 6)), axis=0) * 1e-3
    L = RNG.normal(size=(2000, 6))
    sos, first = estimator_discretization.discrete_sections(filt, TS)
    x = scipy.signal.sosfilt(first, q - q[0], axis=0) - scipy.signal.sosfilt(sos[:1], L, axis=0)
    reference = scipy.signal.sosfilt(sos[1:], x, axis=0)
    assert np.allclose(est.sos_estimate(q, L, TS, filt), reference, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("family", ["butterworth", "binomial"])
@pytest.mark.parametrize("r", [1, 2, 3, 5, 10])
def test_cascade_and_robust_forms_agree_at_low_order(family, r):
    filt = estimator_filters.butterworth(r, 1.5) if family == "butterworth" else estimator_filters.binomial(r, 1.5)
    q = np.cumsum(RNG.normal(size=(5000, 6)), axis=0) * 1e-3 + 3.0  # q(0) != 0: only increments matter
    L = RNG.normal(size=(5000, 6))
    cascade = est.cascade_estimate(q, L, TS, filt.K)
    robust = est.sos_estimate(q, L, TS, filt)
    assert np.max(np.abs(cascade - robust)) < 1e-9 * max(1.0, np.max(np.abs(cascade)))


@pytest.mark.parametrize("make", [lambda: estimator_filters.butterworth(100, 5.0), lambda: estimator_filters.binomial(100, 30.0)],
                         ids=["butterworth", "binomial"])
def test_robust_form_is_stable_and_correct_at_order_100(make):
    filt = make()
    t, q, L = _constant_wrench_input(30.0)
    w_hat = est.sos_estimate(q, L, TS, filt)[:, 0]
    exact = filt.step_response(t)  # continuous, matrix exponential of the sections: independent of Euler
    assert np.all(np.isfinite(w_hat))
    assert np.max(np.abs(w_hat - exact)) < 0.02, "Euler at 1 ms vs the exact response"
    assert np.max(np.abs(est.sos_estimate(q, L, TS, filt, discretization="tustin")[:, 0] - exact)) < 0.02
    assert abs(exact[-1] - 1.0) < 0.05 and abs(w_hat[-1] - 1.0) < 0.05, "it has (nearly) converged to the wrench"


def test_course_cascade_diverges_at_order_100_with_a_message():
    filt = estimator_filters.butterworth(100, 5.0)
    t, q, L = _constant_wrench_input(30.0)
    with pytest.raises(est.EstimatorDivergedError, match=r"diverged at step \d+ \(t = .* s.*form='robust'") as err:
        est.cascade_estimate(q, L, TS, filt.K)
    assert 0 < err.value.time < 30.0 and np.all(np.isnan(err.value.partial[err.value.index:]))
    # Why: the coefficients do not determine the poles in double precision.
    assert np.max(np.roots(filt.den).real) > 0, "np.roots of the order-100 Butterworth polynomial finds RHP poles"


def test_momentum_inputs_are_checked():
    q = np.zeros((10, 6))
    with pytest.raises(ValueError, match="L must have the shape of q"):
        est.sos_estimate(q, np.zeros((9, 6)), TS, estimator_filters.butterworth(2))
    with pytest.raises(ValueError, match="Ts must be a positive"):
        est.cascade_estimate(q, q, 0.0, [1.0])
    bad = q.copy()
    bad[4, 2] = np.nan
    with pytest.raises(ValueError, match="L has non-finite samples.*row 4"):
        est.sos_estimate(q, bad, TS, estimator_filters.butterworth(2))


# ---------------------------------------------------------------- model terms

def test_thrust_axis_is_the_third_column_of_R_b():
    eta = RNG.uniform(-1.2, 1.2, (20, 3))
    assert np.allclose(est.thrust_axis(eta), np.array([rpy_to_R(e)[:, 2] for e in eta]), atol=1e-14)


def test_body_torque_inverts_Q_transpose():
    eta = RNG.uniform(-1.2, 1.2, (20, 3))
    tau_b = RNG.normal(size=(20, 3))
    tau_eta = np.einsum("nji,nj->ni", Q_matrix(eta), tau_b)
    assert np.allclose(est.body_torque(eta, tau_eta), tau_b, atol=1e-12)


def test_estimate_wrench_rejects_a_bad_form_and_filter(synthetic_2024):
    log, terms = synthetic_2024, None
    with pytest.raises(ValueError, match="form must be one of"):
        est.estimate_wrench(log, estimator_filters.butterworth(2), form="matlab", terms=terms)
    with pytest.raises(TypeError, match="EstimatorFilter"):
        est.estimate_wrench(log, [1.0, 1.0], terms=terms)


# ---------------------------------------------------------------- the course data

@needs_workspace(2024)
def test_residual_on_course_data_is_the_known_disturbance(course_2024):
    # After the start-up transient the unfiltered residual q_dot - L equals
    # f_e + (m - m_true)(p_ddot - g e3) and Q^T tau_e: checks q, L, C^T eta_dot and the frames.
    log, (q, L) = course_2024
    residual = est.momentum_residual(q, L, log.Ts)
    expected = est.disturbance_wrench(log)[:-1]
    after = log.t[:-1] >= 5.0
    assert np.max(np.abs(residual[after] - expected[after])) < 5e-5


@needs_workspace(2024)
@pytest.mark.parametrize("form", est.FORMS)
@pytest.mark.parametrize("make", [lambda r: estimator_filters.butterworth(r, 1.0), lambda r: estimator_filters.binomial(r, 1.0)],
                         ids=["butterworth", "binomial"])
@pytest.mark.parametrize("r", [1, 2, 3])
def test_course_2024_final_estimates(course_2024, form, make, r):
    # COURSE.md, exercise 4: f_hat -> [0.5, 0.5, -2.4525] N, tau_hat -> [0, 0.0081, 0.1997] (eta-space),
    # the body torque Q^{-T} tau_hat -> [0, 0, 0.2] N m, and the true mass m + f_z / g -> 1.25 kg.
    log, terms = course_2024
    w = est.estimate_wrench(log, make(r), form=form, terms=terms)
    assert np.allclose(w.force[-1], [0.5, 0.5, -2.4525], atol=5e-5)
    assert np.allclose(w.tau_eta[-1], [0.0, 0.0081, 0.1997], atol=1e-4)
    assert np.allclose(w.tau_eta[-1], Q_matrix(log.eta[-1]).T @ [0, 0, 0.2], atol=1e-6)
    assert np.allclose(w.tau_body[-1], [0.0, 0.0, 0.2], atol=1e-6)
    assert w.mass_estimate[-1] == pytest.approx(1.25, abs=1e-5)


@needs_workspace(2025)
def test_course_2025_final_estimates():
    # 2025 edition: 1 N on world x and y, -0.4 N m about body yaw, the same mass error.
    log = flightlog.load_workspace(WS[2025], edition=2025)
    w = est.estimate_wrench(log, estimator_filters.butterworth(2, 1.0), form="course")
    assert np.allclose(w.force[-1], [1.0, 1.0, -2.4525], atol=5e-5)
    assert np.allclose(w.tau_body[-1], [0.0, 0.0, -0.4], atol=1e-6)
    assert w.tau_eta[-1, 1] == pytest.approx(-0.0324, abs=1e-4)  # Q^T [0, 0, -0.4] at the final tilt
    assert w.mass_estimate[-1] == pytest.approx(1.25, abs=1e-5)


@needs_workspace(2024)
def test_course_2024_overshoot_follows_the_filter(course_2024):
    # The seed's table: Butterworth wc = 1 overshoots ~5 %, 8.7 %, 16 %, 18 % for r = 2, 3, 7, 10 — the
    # filter's own step overshoot (4.3 %, 8.2 %, 15.4 %, 17.8 %) plus the start-up transient of the flight.
    log, terms = course_2024
    for r in (2, 3, 7, 10):
        w = est.estimate_wrench(log, estimator_filters.butterworth(r, 1.0), terms=terms)
        on_flight = metrics.step_metrics(log.t, w.tau_eta[:, 2], final_value=w.tau_eta[-1, 2]).overshoot
        _, step = scipy.signal.step(scipy.signal.butter(r, 1.0, analog=True), T=log.t)
        of_filter = metrics.step_metrics(log.t, step, final_value=1.0).overshoot
        assert on_flight == pytest.approx(of_filter, abs=1.0)


# ---------------------------------------------------------------- the synthetic flight

@pytest.fixture(scope="module")
def synthetic_2024():
    return flightlog.synthetic_flight()


def test_synthetic_residual_is_the_applied_wrench_throughout(synthetic_2024):
    # The simulator applies f_e in the world frame and tau_e in the body frame; the estimator's
    # residual must see f_e + (m - m_true)(p_ddot - g e3) and Q^T tau_e at every sample, not only at the end.
    log = synthetic_2024
    q, L = est.momentum_terms(log)
    error = np.abs(est.momentum_residual(q, L, log.Ts) - est.disturbance_wrench(log)[:-1])
    assert np.max(error[:, :3]) < 2e-3 and np.max(error[:, 3:]) < 1e-4  # O(Ts) of a 1 ms zero-order hold
    assert np.max(error[log.t[:-1] > 5.0]) < 1e-4


@pytest.mark.parametrize("form", est.FORMS)
def test_synthetic_flight_reproduces_the_workspace_results(synthetic_2024, form):
    # Same targets as the course file (COURSE.md): f -> [0.5, 0.5, -2.4525] N, body torque -> [0, 0, 0.2],
    # eta-space torque Q^T [0, 0, 0.2] ~ [0, 0.0081, 0.1997], mass 1.25 kg.
    w = est.estimate_wrench(synthetic_2024, estimator_filters.butterworth(2, 1.0), form=form)
    assert np.allclose(w.force[-1], [0.5, 0.5, -2.4525], atol=5e-5)
    assert np.allclose(w.tau_body[-1], [0.0, 0.0, 0.2], atol=1e-5)
    assert np.allclose(w.tau_eta[-1], [0.0, 0.0081, 0.1997], atol=2e-4)
    assert w.mass_estimate[-1] == pytest.approx(1.25, abs=1e-5)


def test_synthetic_2025_edition():
    w = est.estimate_wrench(flightlog.synthetic_flight(edition=2025), estimator_filters.binomial(3, 1.0))
    assert np.allclose(w.force[-1], [1.0, 1.0, -2.4525], atol=1e-4)
    assert np.allclose(w.tau_body[-1], [0.0, 0.0, -0.4], atol=1e-5)


def test_sinusoidal_disturbance_error_is_the_filters_1_minus_G():
    # Steady state on w = A sin(omega t): the error is A |1 - G(j omega)| sin(...), RMS A |1 - G| / sqrt(2).
    f_hz, amplitude = 0.05, 0.3
    gust = flightlog.sinusoidal_wrench(mean=[0.5, 0.5, 0, 0, 0, 0.2], amplitude=[amplitude, 0, 0, 0, 0, 0],
                                       frequency=f_hz)
    log = flightlog.synthetic_flight(wrench=gust, t_final=60.0)
    truth = est.disturbance_wrench(log)
    late = log.t >= 30.0
    for filt in (estimator_filters.butterworth(1, 1.0), estimator_filters.butterworth(3, 1.0), estimator_filters.binomial(2, 1.0)):
        error = est.estimate_wrench(log, filt).force[late, 0] - truth[late, 0]
        predicted = amplitude * abs(1 - estimator_filters.frequency_response(filt, [2 * np.pi * f_hz])[0]) / np.sqrt(2)
        assert np.sqrt(np.mean(error**2)) == pytest.approx(predicted, rel=0.05)


def test_frequency_response_is_scipys_at_low_order():
    filt = estimator_filters.butterworth(6, 2.0)
    omega = np.logspace(-1, 2, 50)
    _, h = scipy.signal.freqs(filt.den[-1:], filt.den, worN=omega)
    assert np.allclose(estimator_filters.frequency_response(filt, omega), h, rtol=1e-9, atol=1e-14)


def test_reference_wrench_without_truths_is_the_residual(tmp_path):
    log = flightlog.synthetic_flight(t_final=5.0)
    blind = flightlog.FlightLog(t=log.t, eta=log.eta, eta_dot=log.eta_dot, p_dot=log.p_dot, tau_b=log.tau_b,
                                u_T=log.u_T, mass=log.mass, inertia=log.inertia)
    with pytest.raises(ValueError, match="does not record the applied disturbances"):
        est.disturbance_wrench(blind)
    reference = est.reference_wrench(blind)
    assert reference.shape == (log.n_samples, 6)
    assert np.allclose(reference[1000:], est.reference_wrench(log)[1000:], atol=1e-3)


def test_from_denominator_handles_a_repeated_real_root():
    filt = estimator_filters.from_denominator(np.poly([-2.0, -2.0, -2.0, -0.5]))  # np.roots returns a cluster ~1e-5 wide
    assert _same_poles(filt.poles, [-2, -2, -2, -0.5], atol=1e-4)
    assert sum(len(sec) for sec in filt.sections()) == 4
    t, q, L = _constant_wrench_input(20.0)
    assert np.allclose(est.sos_estimate(q, L, TS, filt), est.cascade_estimate(q, L, TS, filt.K), atol=1e-6)


def test_a_filter_must_have_stable_paired_poles():
    with pytest.raises(ValueError, match="negative real parts"):
        estimator_filters.EstimatorFilter("custom", 1, np.array([1.0 + 0j]), np.array([1.0, -1.0]))
    with pytest.raises(ValueError, match="conjugate pairs"):
        estimator_filters.EstimatorFilter("custom", 1, np.array([-1.0 + 1j]), np.array([1.0, 1.0]))
    with pytest.raises(TypeError, match="wc must be a positive finite number"):
        estimator_filters.butterworth(2, "fast")


def test_figure_and_table_helpers():
    import matplotlib
    matplotlib.use("Agg")
    t, q, L = _constant_wrench_input(10.0, channels=6)
    w = est.sos_estimate(q, L, TS, estimator_filters.butterworth(2, 2.0))
    fig = wrench_plots.plot_wrench(t, {"r = 2": w}, truth=-L)
    assert len(fig.axes) == 6 and all(len(ax.lines) == 2 for ax in fig.axes)
    rows = [("slow", metrics.step_metrics_table(t, np.column_stack([1 - np.exp(-0.1 * t), 0 * t]),
                                                final_values=[1.0, 0.0]))]
    text = metrics.format_step_table(rows, ["a", "b"])
    assert "> end" in text and "no step" in text


# ---------------------------------------------------------------- issue 12: unstable and barely stable realisations

# Issue 12's table: forward Euler at 1 ms is stable for a Butterworth filter below wc = 2 sin(pi/2r)/Ts.
EULER_LIMITS = {1: 2000.0, 2: 1414.2, 3: 1000.0, 4: 765.4, 10: 312.9, 20: 156.9, 50: 62.82, 100: 31.41}


@pytest.mark.parametrize("r, limit", EULER_LIMITS.items())
def test_euler_limit_is_the_issues_table(r, limit):
    filt = estimator_filters.butterworth(r, 1.0)
    assert estimator_discretization.euler_limits(filt, TS)[0] == pytest.approx(limit, abs=0.05)
    estimator_discretization.check_discretization(estimator_filters.butterworth(r, 0.45 * limit), TS)            # well inside: silent
    with pytest.raises(estimator_discretization.UnstableEstimatorError, match=rf"r = {r}, ωc = {1.001 * limit:g} rad/s.*>= 1"):
        estimator_discretization.check_discretization(estimator_filters.butterworth(r, 1.001 * limit), TS)
    assert estimator_discretization.check_discretization(estimator_filters.butterworth(r, 1.001 * limit), TS, discretization="tustin") < 1


def test_binomial_euler_limit_is_2_over_Ts():
    assert estimator_discretization.euler_limits(estimator_filters.binomial(3, 1.0), TS)[0] == pytest.approx(2.0 / TS)
    with pytest.raises(estimator_discretization.UnstableEstimatorError, match=r"c0 < 2/Ts = 2000 rad/s"):
        estimator_discretization.check_discretization(estimator_filters.binomial(1, 2000.0), TS)       # z = -1 exactly: not stable


@needs_workspace(2024)
@pytest.mark.parametrize("r, wc, before", [(4, 800.0, "~1e177"), (4, 3000.0, "NaN"),
                                           (100, 40.0, "[16.9, 16.9, -69.1, 1.6, -1.6, 5.6]")])
def test_an_euler_unstable_setting_is_refused_with_its_facts(course_2024, r, wc, before):
    # Issue 12 reproducers on the 2024 workspace: these returned `before` in silence.
    log, terms = course_2024
    filt = estimator_filters.butterworth(r, wc)
    with pytest.raises(estimator_discretization.UnstableEstimatorError) as error:
        est.estimate_wrench(log, filt, terms=terms)
    message = str(error.value)
    for fact in (f"r = {r}", f"ωc = {wc:g} rad/s", "Ts = 0.001 s", f"ωc < 2 sin(π/2r)/Ts = {EULER_LIMITS[r]:.4g} rad/s",
                 "discretization='tustin'", "a smaller Ts (below"):
        assert fact in message, f"{fact!r} missing from: {message}"
    assert isinstance(error.value, ValueError)
    # the fix it names works: Tustin maps the same filter's poles inside the unit circle
    tustin = est.estimate_wrench(log, filt, discretization="tustin", terms=terms)
    assert np.allclose(tustin.force[-1], [0.5, 0.5, -2.4525], atol=1e-3 if r == 100 else 5e-5)


@needs_workspace(2024)
@pytest.mark.parametrize("r, wc", [(100, 30.0), (50, 60.0)])
def test_a_barely_stable_setting_warns_with_its_facts(course_2024, r, wc):
    # Below the limit but within 2e-4 of the unit circle, with most of the damping gone: the estimate rings
    # through the flight (0.46 instead of 0.5 N at the end for r = 100, wc = 30).
    log, terms = course_2024
    with pytest.warns(estimator_discretization.MarginalStabilityWarning, match=rf"r = {r}, ωc = {wc:g} rad/s is barely stable.*"
                      rf"Ts = 0.001 s.*{EULER_LIMITS[r]:.4g} rad/s.*discretization='tustin'"):
        euler = est.estimate_wrench(log, estimator_filters.butterworth(r, wc), terms=terms)
    assert np.max(np.abs(euler.final - est.reference_wrench(log)[-1])) > 0.01, "Euler is visibly off there"
    tustin = est.estimate_wrench(log, estimator_filters.butterworth(r, wc), discretization="tustin", terms=terms)
    assert np.allclose(tustin.final, est.reference_wrench(log)[-1], atol=2e-3)


@pytest.mark.filterwarnings("error::multirotor_lib.physics.estimator_discretization.MarginalStabilityWarning")
@pytest.mark.parametrize("r, wc", [(1, 1.0), (2, 1.0), (10, 1.0), (50, 1.0), (100, 1.0), (100, 5.0), (50, 50.0)])
def test_the_course_settings_do_not_warn(r, wc):
    # r = 100, wc = 1 has |z| within 2e-5 of 1 too, but that is the filter's own slowness (Euler keeps
    # 97 % of its damping): no warning, and the notebook's settings stay silent.
    assert estimator_discretization.check_discretization(estimator_filters.butterworth(r, wc), TS) < 1


def test_real_euler_poles_left_of_zero_that_amplify_are_refused_or_flagged():
    # binomial (s + 1500)^r at 1 ms: z = 1 - c0 Ts = -0.5, r times in series; all inside the unit circle,
    # yet r = 10 turned a 2.5 N wrench into a 6800 N transient, r = 100 into 1e46.
    t, q, L = _constant_wrench_input(1.0)
    with pytest.raises(estimator_discretization.UnstableEstimatorError, match=r"z = -0.5, left of 0.*amplify the wrench by up to 5.9e\+04"):
        est.sos_estimate(q, L, TS, estimator_filters.binomial(10, 1500.0))
    with pytest.warns(estimator_discretization.MarginalStabilityWarning, match="amplify the wrench by up to 81"):
        est.sos_estimate(q, L, TS, estimator_filters.binomial(4, 1500.0))
    tustin = est.sos_estimate(q, L, TS, estimator_filters.binomial(10, 1500.0), discretization="tustin")
    assert np.max(tustin) <= 1.0 + 1e-9 and tustin[-1, 0] == pytest.approx(1.0)


# ---------------------------------------------------------------- issue 12: the cascade's divergence, the filters' range

@needs_workspace(2024)
def test_course_cascade_names_euler_instability_and_the_fix_that_works(course_2024):
    # Issue 12: butterworth(1, 2001) blamed coefficients "spanning 0 decades" and recommended form='robust',
    # whose Euler default blows up just the same.
    log, terms = course_2024
    filt = estimator_filters.butterworth(1, 2001.0)
    with pytest.raises(estimator_discretization.UnstableEstimatorError, match="form='robust' with discretization='tustin'"):
        est.estimate_wrench(log, filt, form="course", terms=terms)
    for poles in (filt.poles, None):                      # the cascade alone, with or without the filter's poles
        with pytest.raises(est.EstimatorDivergedError) as error:
            est.cascade_estimate(*terms, log.Ts, filt.K, poles=poles)
        assert "Forward Euler is unstable" in str(error.value) and "decades" not in str(error.value)
        assert "discretization='tustin'" in str(error.value)
    with pytest.raises(estimator_discretization.UnstableEstimatorError):
        est.estimate_wrench(log, filt, terms=terms)       # robust + Euler: not a fix
    fixed = est.estimate_wrench(log, filt, form="robust", discretization="tustin", terms=terms)
    assert np.allclose(fixed.force[-1], [0.5, 0.5, -2.4525], atol=5e-5)


def test_course_cascade_still_names_conditioning_at_order_100():
    t, q, L = _constant_wrench_input(30.0)
    filt = estimator_filters.butterworth(100, 5.0)                     # Euler-stable (5 < 31.4 rad/s): the coefficients fail
    with pytest.raises(est.EstimatorDivergedError, match=r"spanning \d+ decades.*form='robust'") as error:
        est.cascade_estimate(q, L, TS, filt.K, poles=filt.poles)
    assert "Forward Euler is unstable" not in str(error.value)


def test_cascade_refuses_non_finite_gains():
    # Issue 12: NaN gains ran, diverged at once and blamed coefficients spanning "nan decades".
    t, q, L = _constant_wrench_input(1.0)
    for K in ([np.nan, 1.0], [1.0, np.inf]):
        with pytest.raises(ValueError, match="K must be a 1-D array of positive finite gains"):
            est.cascade_estimate(q, L, TS, K)


def test_discretization_is_validated_with_the_course_form(synthetic_2024):
    with pytest.raises(ValueError, match="discretization must be one of"):
        est.estimate_wrench(synthetic_2024, estimator_filters.butterworth(2), form="course", discretization="zoh")
    with pytest.raises(ValueError, match="discretization must be 'euler' with form='course'.*form='robust'"):
        est.estimate_wrench(synthetic_2024, estimator_filters.butterworth(2), form="course", discretization="tustin")
    with pytest.raises(ValueError, match="discretization must be one of"):
        est.estimate_wrench(synthetic_2024, estimator_filters.butterworth(2), discretization="Euler")


def test_a_cut_off_beyond_double_precision_is_a_clear_value_error():
    # Issue 12: butterworth(4, 1e300) raised a raw OverflowError from scipy.
    with pytest.raises(ValueError, match=r"wc must be between 1.5e-154 and 1.34e\+154 rad/s.*got 1e\+300"):
        estimator_filters.butterworth(4, 1e300)
    with pytest.raises(ValueError, match=r"wc must be between.*got 4.94066e-324"):   # the poles would underflow to 0
        estimator_filters.butterworth(3, 5e-324)
    filt = estimator_filters.butterworth(4, 1e80)                       # poles fine, c_0 = wc^4 = 1e320 is not
    with pytest.raises(ValueError, match=r"overflow double precision.*10\^320.*form='robust'"):
        filt.K
    with pytest.raises(ValueError, match=r"underflow to 0.*10\^-600"):
        estimator_filters.binomial(2, 1e-300).K
    for filt in (estimator_filters.butterworth(2, 1.3e154), estimator_filters.binomial(3, 1.7e308)):     # no overflow warning on the way
        with pytest.raises(estimator_discretization.UnstableEstimatorError, match=r">= 1.*stable for (ωc|c0) < 2.*/Ts = (1414|2000) rad/s"):
            estimator_discretization.check_discretization(filt, TS)
    with pytest.raises(estimator_discretization.UnstableEstimatorError, match=r"lost to rounding.*\|p\| Ts = 1e-303.*Raise the cut-off"):
        estimator_discretization.check_discretization(estimator_filters.binomial(2, 1e-300), TS)


def test_an_unrepresentable_high_order_polynomial_is_not_called_unstable():
    # Issue 12: butterworth(1000, 1).K said "(Hurwitz)"; the filter is stable, its expanded polynomial is
    # what double precision cannot hold (rounding makes hundreds of its coefficients <= 0).
    filt = estimator_filters.butterworth(1000, 1.0)
    with pytest.raises(ValueError, match=r"come out <= 0 from rounding.*use form='robust'") as error:
        filt.K
    assert "Hurwitz" not in str(error.value)
    with pytest.raises(ValueError, match=r"overflow double precision.*10\^591"):
        estimator_filters.binomial(400, 30.0).K
    t, q, L = _constant_wrench_input(2.0)
    assert np.all(np.isfinite(est.sos_estimate(q, L, TS, filt)))  # the poles are exact: the robust form runs


# --- order against bandwidth (issue 14, item 1) --------------------------------------------

def test_equal_rejection_table_of_issue_14():
    """Butterworth at -40 dB at 10 rad/s: (wc, 1 % settling) = (0.1, 46.1), (1.0, 6.6), (2.15, 4.4), (3.16, 3.3)."""
    for r, (wc, settling) in {1: (0.1, 46.1), 2: (1.0, 6.6), 3: (2.15, 4.4), 4: (3.16, 3.3)}.items():
        filt = estimator_filters.butterworth(r, estimator_noise.cutoff_for_attenuation(r))
        assert abs(20 * np.log10(abs(estimator_filters.frequency_response(filt, [10.0])[0])) + 40.0) < 1e-9
        assert abs(filt.parameter - wc) < 0.005
        assert abs(estimator_noise.filter_step_metrics(filt).settling_time - settling) < 0.05


def test_butterworth_wc_1_settles_within_30_s_up_to_r_11_only():
    assert estimator_noise.filter_step_metrics(estimator_filters.butterworth(11, 1.0)).settling_time < 30.0
    assert abs(estimator_noise.filter_step_metrics(estimator_filters.butterworth(12, 1.0)).settling_time - 31.0) < 0.1


def test_noise_gain_matches_the_continuous_integral():
    """Var = sigma^2 Ts (1/2pi) int |j w G|^2 dw = sigma^2 Ts wc^3 / (2 r sin(3 pi / 2r)) for r >= 2; about wc for r = 1."""
    Ts = 1e-3
    assert abs(estimator_noise.noise_gain(estimator_filters.butterworth(1, 2.0), Ts) - 2.0) < 0.01
    for r, wc in ((2, 1.0), (3, 2.0), (4, 1.5)):
        continuous = np.sqrt(Ts * wc**3 / (2 * r * np.sin(3 * np.pi / (2 * r))))
        assert abs(estimator_noise.noise_gain(estimator_filters.butterworth(r, wc), Ts) / continuous - 1) < 0.02


def test_cutoff_for_noise_gain_inverts_noise_gain():
    g = estimator_noise.noise_gain(estimator_filters.butterworth(2, 1.0), 1e-3)
    for r in (1, 3):
        wc = estimator_noise.cutoff_for_noise_gain(r, g, 1e-3)
        assert abs(estimator_noise.noise_gain(estimator_filters.butterworth(r, wc), 1e-3) / g - 1) < 1e-4


def test_noise_passed_matches_the_prediction_on_a_hover_log():
    n = 40001
    t = np.arange(n) * 1e-3
    zeros = np.zeros((n, 3))
    hover = flightlog.FlightLog(t=t, eta=zeros, eta_dot=zeros, p_dot=zeros, tau_b=zeros, u_T=np.full(n, 1.5 * 9.81),
                                mass=1.5, inertia=flightlog.COURSE_INERTIA)
    noisy = flightlog.with_measurement_noise(hover, p_dot_std=0.02, eta_dot_std=0.005, seed=3)
    for filt in (estimator_filters.butterworth(1, 1.0), estimator_filters.butterworth(2, 5.0)):
        measured = estimator_noise.noise_passed(hover, noisy, filt, last=30.0)
        predicted = estimator_noise.predicted_noise_rms(hover, filt, p_dot_std=0.02, eta_dot_std=0.005)
        assert np.all(np.abs(measured / predicted - 1) < 0.2), (filt.label, measured, predicted)

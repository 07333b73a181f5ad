"""The workbook's checks, in process: the library's own answers pass, each planted mistake gets its own message.

The planted answers are written the way a student would write them (plain numpy), each with one mistake
(issue 16): a wrong sign in the allocation, the course's non-skew C, a Butterworth gain off by 2, ...
"""
import numpy as np
import pytest
from scipy import signal

from multirotor_lib.physics import dynamics
from multirotor_lib.workbook import (CheckFailed, allocation, coriolis, dof, estimator, geometric, ground_effect,
                                     outer_loop, selftest, voliro)
from multirotor_lib.workbook.feedback import STRICT, as_array, call


@pytest.fixture(autouse=True)
def strict(monkeypatch):
    """These tests read the grader's side: a failed check raises CheckFailed (tests/workbook/test_workbook_contract.py
    checks the notebook's side, where it prints and returns)."""
    monkeypatch.setenv(STRICT, "1")


def message(check, function, **kwargs):
    with pytest.raises(CheckFailed) as caught:
        check(function, **kwargs)
    return str(caught.value)


# ------------------------------------------------------------------ planted student answers (numpy)

def allocation_wrong_tau_y_sign(l, c_T, c_Q):
    a = np.radians(45.0) * np.arange(8)
    spins = np.array([1, -1] * 4)
    return np.vstack([c_T * np.ones(8), -l * c_T * np.sin(a), -l * c_T * np.cos(a), -c_Q * spins])


def allocation_right(l, c_T, c_Q):
    a = np.radians(45.0) * np.arange(8)
    spins = np.array([1, -1] * 4)
    return np.vstack([c_T * np.ones(8), -l * c_T * np.sin(a), l * c_T * np.cos(a), -c_Q * spins])


def _Q(eta, eta_dot):
    phi, theta, _ = eta
    dphi, dtheta, _ = eta_dot
    sp, cp, st, ct = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
    Q = np.array([[1, 0, -st], [0, cp, ct * sp], [0, -sp, ct * cp]])
    Q_dot = np.array([[0, 0, -ct * dtheta],
                      [0, -sp * dphi, -st * dtheta * sp + ct * cp * dphi],
                      [0, -cp * dphi, -st * dtheta * cp - ct * sp * dphi]])
    return Q, Q_dot


def _S(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def coriolis_course_form(eta, eta_dot, I_b):
    Q, Q_dot = _Q(eta, eta_dot)
    return Q.T @ _S(Q @ eta_dot) @ I_b @ Q + Q.T @ I_b @ Q_dot


def coriolis_skew_form(eta, eta_dot, I_b):
    Q, Q_dot = _Q(eta, eta_dot)
    return Q.T @ I_b @ Q_dot - Q.T @ _S(I_b @ Q @ eta_dot) @ Q


def butterworth_gains_first_doubled(r, wc):
    _, a = signal.butter(r, wc, analog=True)
    c = a[1:][::-1]
    K = np.empty(r)
    K[-1] = c[-1]
    K[:-1] = c[:-1] / c[1:]
    K[0] *= 2.0
    return K


def inversion_roll_sign(mu, psi_d, m, g):
    c, s = np.cos(psi_d), np.sin(psi_d)
    u_T = m * np.sqrt(mu[0] ** 2 + mu[1] ** 2 + (mu[2] - g) ** 2)
    return u_T, np.arcsin(m * (mu[0] * s - mu[1] * c) / u_T), np.arctan((mu[0] * c + mu[1] * s) / (mu[2] - g))


def ground_effect_with_diameter(z, rho):
    return 1.0 / (1.0 - (2 * rho / (4.0 * z)) ** 2)


def step_gauss_seidel(gamma, w_hat, q_k, q_k1, L_k, K, Ts):
    gamma[0] = gamma[0] + K[0] * ((q_k1 - q_k) - Ts * (w_hat + L_k))
    for i in range(1, len(K)):
        gamma[i] = gamma[i] + K[i] * Ts * (gamma[i - 1] - w_hat)
    return gamma, gamma[-1]


def step_right(gamma, w_hat, q_k, q_k1, L_k, K, Ts):
    new = gamma.copy()
    new[0] = gamma[0] + K[0] * ((q_k1 - q_k) - Ts * (w_hat + L_k))
    for i in range(1, len(K)):
        new[i] = gamma[i] + K[i] * Ts * (gamma[i - 1] - w_hat)
    return new, new[-1]


# ------------------------------------------------------------------ tests

def test_the_library_answers_every_exercise():
    selftest.run_reference_checks(plot=False, flight=False)


def test_a_numpy_answer_in_the_other_labelling_passes_and_is_recognised(capsys):
    allocation.check_allocation_matrix(allocation_right, plot=False)
    assert "clockwise labelling" in capsys.readouterr().out


def test_allocation_wrong_sign_names_entry_row_and_rotor():
    text = message(allocation.check_allocation_matrix, allocation_wrong_tau_y_sign, plot=False)
    assert "entry (3, 1)" in text and "sign" in text and "tau_y for rotor 1 is -l c_T" in text, text
    assert "check the rotor's position" in text and "A[2, 0]" in text, text


def test_allocation_single_entry_sign_is_the_issue_example():
    def one_wrong(l, c_T, c_Q):
        A = allocation_right(l, c_T, c_Q)
        A[2, 1] *= -1
        return A
    text = message(allocation.check_allocation_matrix, one_wrong, plot=False)
    assert "entry (3, 2)" in text and "sign: your tau_y for rotor 2 is -0.707 l c_T" in text, text
    assert "more entr" not in text, "one wrong entry, no others reported"


def test_allocation_transposed_and_notebook_constants():
    assert "transpose" in message(allocation.check_allocation_matrix,
                                  lambda l, c_T, c_Q: allocation_right(l, c_T, c_Q).T, plot=False)
    frozen = lambda l, c_T, c_Q: allocation_right(0.3, 1.2e-5, 2.0e-7)   # ignores its arguments
    allocation.check_allocation_matrix(frozen, plot=False)                # right at the notebook's values...
    assert "built from its arguments" in message(allocation.check_scaling, frozen)   # ...not elsewhere


def test_coriolis_course_form_is_reported_non_skew_and_right_vector():
    text = message(coriolis.check_coriolis_matrix, coriolis_course_form, plot=False)
    assert "makes Mdot - 2C non-skew" in text and "C eta_dot is right" in text, text
    coriolis.check_coriolis_matrix(coriolis_skew_form, plot=False)
    # the library agrees that the course's form is the one the check refuses
    eta, eta_dot = np.array([0.2, -0.3, 0.1]), np.array([0.5, 1.0, -0.7])
    assert np.allclose(coriolis_course_form(eta, eta_dot, coriolis.INERTIA),
                       dynamics.C_matrix(eta, eta_dot, coriolis.INERTIA, form="course"))


def test_coriolis_wrong_vector_is_caught_first():
    wrong = lambda eta, eta_dot, I_b: coriolis_skew_form(eta, eta_dot, I_b) * 1.1
    assert "Lagrange" in message(coriolis.check_coriolis_matrix, wrong, plot=False)


def test_butterworth_gain_off_by_two():
    text = message(estimator.check_butterworth_gains, butterworth_gains_first_doubled, plot=False)
    assert "K_1 (K[0] in Python) is off by a factor 2" in text, text


def test_butterworth_gains_reversed_or_denominator():
    right = lambda r, wc: estimator.reference_gains(r, wc)
    estimator.check_butterworth_gains(right, plot=False)
    assert "reverse order" in message(estimator.check_butterworth_gains, lambda r, wc: right(r, wc)[::-1],
                                      cases=((3, 1.0),), plot=False)
    denominator = lambda r, wc: signal.butter(r, wc, analog=True)[1][1:]
    assert "denominator's coefficients" in message(estimator.check_butterworth_gains, denominator, plot=False)


def test_estimator_step_stages_from_the_old_gammas():
    text = message(estimator.check_estimator_step, step_gauss_seidel)
    assert "gamma_2 uses gamma_1(k+1), already updated" in text, text
    estimator.check_estimator_step(step_right)


def test_estimator_step_model_term_sign():
    def plus_L(gamma, w_hat, q_k, q_k1, L_k, K, Ts):
        return step_right(gamma, w_hat, q_k, q_k1, -L_k - 2 * w_hat, K, Ts)
    assert "model term enters with a minus" in message(estimator.check_estimator_step, plus_L)


def test_whole_estimate_runs_the_students_step_and_agrees():
    flight = estimator.course_flight(1.0)
    estimator.check_estimate(step_right, flight=flight, plot=False)
    def drifting(gamma, w_hat, q_k, q_k1, L_k, K, Ts):
        new, w = step_right(gamma, w_hat, q_k, q_k1, L_k, K, Ts)
        return new, w * 1.001
    text = message(estimator.check_estimate, drifting, flight=flight, plot=False)
    assert "departs from the course's cascade" in text and "w_hat(k+1) is not gamma_r(k+1)" in text, text


def test_outer_loop_roll_sign_and_the_acceleration_it_would_give():
    text = message(outer_loop.check_outer_loop_inversion, inversion_roll_sign, plot=False)
    assert "rightward acceleration" in text and "phi_d: sign" in text and "[0.0, -2.0, 0.0]" in text, text


def test_outer_loop_degrees():
    def degrees(mu, psi_d, m, g):
        u, phi, theta = outer_loop.reference_inversion(mu, psi_d, m, g)
        return u, np.degrees(phi), np.degrees(theta)
    assert "degrees" in message(outer_loop.check_outer_loop_inversion, degrees, plot=False)


def test_ground_effect_diameter_and_scalar_only():
    assert "diameter" in message(ground_effect.check_ground_effect_ratio, ground_effect_with_diameter, plot=False)
    import math
    scalar_only = lambda z, rho: 1.0 / (1.0 - (rho / (4.0 * z)) ** 2) if math.isfinite(z) else 0.0
    text = message(ground_effect.check_ground_effect_ratio, scalar_only, plot=False)
    assert "your ratio for 41 heights" in text or "raised" in text, text


def test_dof_held_count_when_flying():
    assert "that is the held count" in message(dof.check_degrees_of_freedom, lambda n, held: n)
    assert "planar formula" in message(dof.check_degrees_of_freedom, lambda n, held: n if held else n + 3)


def voliro_numpy(mistake=None):
    """A student's Voliro allocation in plain numpy, with one of the usual slips (``mistake``), or none."""
    def voliro_allocation(wrench, l, c_f, c_m):
        k = c_m / c_f
        A_v = np.array([[0, 0, 0, 0], [0, 0, 0, 0], [-1, -1, -1, -1],
                        [0, -l, 0, l], [l, 0, -l, 0], [-k, k, -k, k]], dtype=float)     # per newton of F_v,i
        A_l = np.array([[0, -1, 0, 1], [1, 0, -1, 0], [0, 0, 0, 0],
                        [0, k, 0, -k], [k, 0, -k, 0], [l, l, l, l]], dtype=float)       # per newton of F_l,i
        if mistake == "lateral sign":
            A_l = -A_l
        if mistake == "y-arm tangent":
            A_l[:, [1, 3]] *= -1
        if mistake == "template matrix":
            A_l[3:, [1, 3]] *= -1
        if mistake == "counter-clockwise rotors":
            A_v, A_l = A_v[:, [0, 3, 2, 1]], A_l[:, [0, 3, 2, 1]]
        A = np.hstack([A_v, A_l])
        if mistake == "interleaved columns":
            A = np.column_stack([A[:, j] for i in range(4) for j in (i, 4 + i)])
        if mistake == "c_f twice":
            A = c_f * A                  # G(0), G(pi/2) per rad^2/s^2, then u_w = |F| / c_f still divides
        x = np.linalg.pinv(A) @ wrench
        F_v, F_l = (x[4:], x[:4]) if mistake == "swapped components" else (x[:4], x[4:])
        u_w = np.sqrt(F_v ** 2 + F_l ** 2) / c_f
        alpha = np.arctan2(F_l, F_v)
        if mistake == "no c_f":
            u_w = np.sqrt(F_v ** 2 + F_l ** 2)
        if mistake == "no square root":
            u_w = (F_v ** 2 + F_l ** 2) / c_f
        if mistake == "speeds":
            u_w = np.sqrt(u_w)
        if mistake == "degrees":
            alpha = np.degrees(alpha)
        if mistake == "atan2 arguments":
            alpha = np.arctan2(F_v, F_l)
        if mistake == "arctan":
            alpha = np.arctan(F_l / F_v)
        return u_w, alpha
    return voliro_allocation


def test_voliro_reference_allocation_is_the_librarys():
    """The solution notebook's fast answer (pseudo-inverse cached per vehicle) against voliro.allocate."""
    from multirotor_lib.physics import voliro as library
    rng = np.random.default_rng(16)
    for l, c_f, c_m in ((0.45, 1.65776e-05, 2.1792e-07), (0.2, 3.0e-6, 8.0e-8)):
        for wrench in rng.normal(scale=[2, 2, 10, 0.2, 0.2, 0.1], size=(20, 6)):
            mine = voliro.reference_allocation(wrench, l, c_f, c_m)
            theirs = library.allocate(wrench, voliro.vehicle_for(l, c_f, c_m))
            assert np.allclose(mine[0], theirs.u_w, rtol=1e-10) and np.allclose(mine[1], theirs.alpha, atol=1e-12)


def test_voliro_numpy_answer_is_the_pseudo_inverse_one(capsys):
    voliro.check_voliro_allocation(voliro_numpy(), plot=False)
    assert capsys.readouterr().out.count("minimum-norm components") == 5
    voliro.check_scaling(voliro_numpy())
    for mistake in ("lateral sign", "arctan"):   # each wrench but the one that shows it passes
        with pytest.raises(CheckFailed):
            voliro.check_voliro_allocation(voliro_numpy(mistake), plot=False)


@pytest.mark.parametrize("mistake, words", [
    ("speeds", ["SQUARED speeds"]),
    ("degrees", ["degrees", "radians"]),
    ("no c_f", ["rotor forces |F_i| in newtons", "divide by c_f"]),
    ("c_f twice", ["divided out twice"]),
    ("no square root", ["square root is missing"]),
    ("swapped components", ["90 deg - alpha", "F_v and F_l are swapped"]),
    ("atan2 arguments", ["90 deg - alpha", "atan2(F_l,i, F_v,i)"]),
    ("arctan", ["hover upside down", "rotors 1, 2, 3 and 4", "off by 180 deg", "np.arctan2(F_l, F_v)"]),
    ("lateral sign", ["hover plus 2 N to the right", "rotors 1, 2, 3 and 4: the tilt has the wrong sign", "t_i = e3 x r_i"]),
    ("y-arm tangent", ["hover plus a yaw torque", "rotors 2 and 4: the tilt has the wrong sign"]),
    ("interleaved columns", ["right numbers in the wrong places", "not interleaved"]),
    ("counter-clockwise rotors", ["rotor 4's at rotor 2", "check A's column order"]),
    ("template matrix", ["TEMPLATE's plant matrix"]),
])
def test_voliro_slip_gets_its_message(mistake, words):
    text = message(voliro.check_voliro_allocation, voliro_numpy(mistake), plot=False)
    for word in words:
        assert word in text, f"{mistake}: expected {word!r} in {text!r}"


def test_voliro_allocation_flies_like_the_library_and_a_slip_leaves_the_flight():
    voliro.check_voliro_flight(voliro_numpy(), t_final=1.0, plot=False)
    text = message(voliro.check_voliro_flight, voliro_numpy("y-arm tangent"), t_final=1.0, plot=False)
    assert "your flight leaves the companion's from t = " in text or "diverges at t = " in text, text

    def fragile(wrench, l, c_f, c_m):
        if wrench[0] > 0.05:
            raise ValueError("my bug")
        return voliro_numpy()(wrench, l, c_f, c_m)
    text = message(voliro.check_voliro_flight, fragile, t_final=3.0, plot=False)
    assert "fragile raised ValueError: my bug" in text, text


def test_stub_exception_and_shapes_are_explained():
    def stub(l, c_T, c_Q):
        raise NotImplementedError()
    assert "not written yet" in message(allocation.check_allocation_matrix, stub, plot=False)

    def broken(l, c_T, c_Q):
        return np.zeros(4) @ np.zeros(8)
    text = message(allocation.check_allocation_matrix, broken, plot=False)
    assert "your broken raised ValueError" in text and "0.3" in text, text
    with pytest.raises(CheckFailed, match=r"numpy vectors are 1-D, shape \(3,\)"):
        as_array(np.zeros((3, 1)), (3,), what="v", exercise="x")
    with pytest.raises(CheckFailed, match="expected a function"):
        call(42, exercise="x")


def test_checks_draw_both_curves_on_the_same_axes(monkeypatch):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    figures = []
    monkeypatch.setattr(plt, "show", lambda: figures.append(plt.gcf()))
    ground_effect.check_ground_effect_ratio(selftest.reference_answers()["ground_effect_ratio"])
    (fig,) = figures
    ax = fig.axes[0]
    assert [line.get_label() for line in ax.get_lines()] == ["reference", "yours"]
    plt.close("all")


def _vee(S):
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def geometric_numpy(*, feedforward=True):
    """The template's block in a student's numpy; ``feedforward=False`` drops the omega_d feedforward term."""
    def geometric_controller(t, state, reference, params, memory):
        e3 = np.array([0.0, 0.0, 1.0])
        R, w = state.R, state.w
        A = (-params.K_p @ (state.p - reference.p_d) - params.K_v @ (state.v - reference.v_d)
             - params.m * params.g * e3 + params.m * reference.a_d)
        z_d = -A / np.linalg.norm(A)
        y_d = np.cross(z_d, [np.cos(reference.psi_d), np.sin(reference.psi_d), 0.0])
        y_d = y_d / np.linalg.norm(y_d)
        R_d = np.column_stack([np.cross(y_d, z_d), y_d, z_d])
        w_d = _vee(R_d.T @ (R_d - memory["R_d_prev"]) / params.Ts)
        w_d_dot = (w_d - memory["w_d_prev"]) / params.Ts
        memory["R_d_prev"], memory["w_d_prev"] = R_d, w_d
        e_R = 0.5 * _vee(R_d.T @ R - R.T @ R_d)
        w_d_body = R.T @ R_d @ w_d
        tau = -params.K_R @ e_R - params.K_w @ (w - w_d_body) + np.cross(w, params.I_b @ w)
        if feedforward:
            tau = tau - params.I_b @ (np.cross(w, w_d_body) - R.T @ R_d @ w_d_dot)
        return [-A @ R @ e3, *tau]
    return geometric_controller


def test_geometric_controller_flies_and_missing_feedforward_is_named():
    geometric.check_geometric_controller(geometric_numpy(), t_final=2.0, plot=False)
    text = message(geometric.check_geometric_controller, geometric_numpy(feedforward=False), t_final=2.0, plot=False)
    assert "lacks the omega_d feedforward" in text, text


def test_geometric_controller_divergence_and_exception_are_reported(capsys):
    def unstable(t, state, reference, params, memory):
        command = geometric_numpy()(t, state, reference, params, memory)
        return [command[0], *(-5.0 * np.asarray(command[1:]))]   # torque the wrong way: the attitude runs off
    text = message(geometric.check_geometric_controller, unstable, t_final=2.0, plot=False)
    assert "on the probe a position and velocity error" in text and "your tau is" in text, text
    printed = capsys.readouterr().out
    assert "✗ your controller diverges at t = " in printed and "rad/s" in printed, printed

    def fragile(t, state, reference, params, memory):
        if t > 0.1:
            raise ZeroDivisionError("my bug")
        return geometric_numpy()(t, state, reference, params, memory)
    text = message(geometric.check_geometric_controller, fragile, t_final=1.0, plot=False)
    assert "fragile raised ZeroDivisionError" in text and "the probe: along the plan at t = 5 s" in text, text

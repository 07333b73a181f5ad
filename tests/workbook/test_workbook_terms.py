"""One planted mistake per term of each exercise's law, and the check must name that term (issue 25 items 3-5, 7).

Each exercise's module docstring lists its terms and the probe that catches each; the answers here are
written as a student would (plain numpy), each with exactly one slip. Also: the checks' data stay theirs
(copies), complex answers are refused, state kept between calls is named, round-off is not plotted.
"""
import numpy as np
import pytest

from multirotor_lib.workbook import allocation, coriolis, estimator, geometric, ground_effect, voliro
from multirotor_lib.workbook.feedback import STRICT, CheckFailed

from test_workbook import allocation_right, coriolis_course_form, coriolis_skew_form, step_right, voliro_numpy


@pytest.fixture(autouse=True)
def strict(monkeypatch):
    monkeypatch.setenv(STRICT, "1")


def message(check, function, **kwargs):
    with pytest.raises(CheckFailed) as caught:
        check(function, **kwargs)
    return str(caught.value)


# ------------------------------------------------------------------ exercise 5: the template's block

def _vee(S):
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def geometric_planted(slip=None):
    """The template's block in a student's numpy with one slip (a key of geometric.SLIPS), or none."""
    def geometric_controller(t, state, reference, params, memory):
        e3 = np.array([0.0, 0.0, 1.0])
        R, w, I = state.R, state.w, params.I_b
        e_p, e_v = state.p - reference.p_d, state.v - reference.v_d
        if slip == "e_p sign":
            e_p = -e_p
        if slip == "e_v sign":
            e_v = -e_v
        A = -params.m * params.g * e3 * (-1 if slip == "gravity" else 1)
        if slip != "K_p e_p":
            A = A - params.K_p @ e_p
        if slip != "K_v e_v":
            A = A - params.K_v @ e_v
        if slip != "m p_ddot_d":
            A = A + params.m * reference.a_d
        u_T = np.linalg.norm(A) if slip == "u_T = |A|" else -A @ R @ e3
        if slip == "u_T sign":
            u_T = -u_T
        z_d = -A / np.linalg.norm(A)
        y_d = np.cross(z_d, [np.cos(reference.psi_d), np.sin(reference.psi_d), 0.0])
        y_d = y_d / np.linalg.norm(y_d)
        R_d = np.column_stack([np.cross(y_d, z_d), y_d, z_d])
        w_d = _vee(R_d.T @ (R_d - memory["R_d_prev"]) / params.Ts)
        w_d_dot = (w_d - memory["w_d_prev"]) / params.Ts
        if slip != "memory":
            memory["R_d_prev"], memory["w_d_prev"] = R_d, w_d
        e_R = 0.5 * _vee(R_d.T @ R - R.T @ R_d)
        if slip == "e_R sign":
            e_R = -e_R
        if slip == "e_R half":
            e_R = 2 * e_R
        w_d_body = R.T @ R_d @ w_d
        e_w = w - (w_d if slip == "omega_d frame" else w_d_body)
        if slip in ("omega_d in e_w", "omega_d in e_w and tau"):
            e_w = w
        gyro = np.cross(w, I @ w)
        tau = -params.K_R @ e_R - params.K_w @ e_w
        if slip != "gyroscopic":
            tau = tau + (-gyro if slip == "gyroscopic sign" else gyro)
        spin, rate = np.cross(w, w_d_body), R.T @ R_d @ w_d_dot
        if slip not in ("omega_d feedforward", "omega_d in e_w and tau"):
            tau = tau - I @ ((0 if slip == "S(w) w_d feedforward" else spin) - (0 if slip == "w_d_dot feedforward" else rate))
        return [u_T, *tau]
    return geometric_controller


def test_the_planted_controller_without_a_slip_is_the_template():
    assert geometric.diagnose_terms(geometric_planted()) == ([p.what for p in geometric.probes()], None)


@pytest.mark.parametrize("slip", list(geometric.SLIPS))
def test_each_term_of_the_geometric_law_is_named(slip):
    _, text = geometric.diagnose_terms(geometric_planted(slip))
    assert text is not None and text.endswith(geometric.SLIPS[slip]), (slip, text)


def test_u_T_as_the_norm_of_A_fails_the_check():
    """Issue 25: on the template's flight R stays near R_d, so u_T = |A| used to pass "within 2e-15 m"."""
    text = message(geometric.check_geometric_controller, geometric_planted("u_T = |A|"), t_final=0.3, plot=False)
    assert "u_T = |A| is the thrust only while R_b = R_bd" in text and "-A^T R_b e3" in text, text


def test_the_term_is_named_even_when_the_flight_diverges(capsys):
    text = message(geometric.check_geometric_controller, geometric_planted("e_p sign"), t_final=2.5, plot=False)
    assert text.endswith(geometric.SLIPS["e_p sign"]), text
    printed = capsys.readouterr().out
    assert "✗ your controller diverges at t = " in printed, printed


def test_state_kept_in_a_global_is_named():
    kept = {"R_d_prev": np.eye(3), "w_d_prev": np.zeros(3)}

    def geometric_controller(t, state, reference, params, memory):
        own = dict(kept)
        command = geometric_planted()(t, state, reference, params, own)
        kept.update(own)                          # the backward differences' state in a global, not in memory
        return command
    text = message(geometric.check_geometric_controller, geometric_controller, t_final=0.3, plot=False)
    assert "gives different answers to the same inputs" in text and "state carried between calls" in text, text


# ------------------------------------------------------------------ exercise 4b: the estimator's step

def step_planted(slip):
    """One Euler step of the cascade in a student's numpy with one slip."""
    def estimator_step(gamma, w_hat, q_k, q_k1, L_k, K, Ts):
        new = gamma.copy()
        dq = q_k1 - q_k
        model = Ts * (w_hat + L_k)
        if slip == "no Ts on the model term":
            model = w_hat + L_k
        if slip == "model sign":
            model = Ts * (w_hat - L_k) - 2 * Ts * w_hat
        if slip == "no w_hat":
            model = Ts * L_k
        if slip == "Ts on dq":
            dq = Ts * dq
        new[0] = gamma[0] + (1.0 if slip == "no K_1" else K[0]) * (dq - model)
        for i in range(1, len(K)):
            previous = new[i - 1] if slip == "updated gamma" else gamma[i - 1]
            step = 1.0 if slip == "no Ts in a stage" else Ts
            new[i] = gamma[i] + K[i] * step * (previous - w_hat)
        return new, (new[0] if slip == "w_hat is gamma_1" else new[-1])
    return estimator_step


@pytest.mark.parametrize("slip, words", [
    ("no Ts on the model term", "the Euler step Ts is missing from the model term"),
    ("model sign", "the model term enters with a minus"),
    ("no w_hat", "the previous estimate w_hat(k) is missing"),
    ("Ts on dq", "the momentum change is not multiplied by Ts"),
    ("no K_1", "the gain K_1 is missing"),
    ("updated gamma", "gamma_2 uses gamma_1(k+1), already updated"),
    ("no Ts in a stage", "gamma_2: the Euler step Ts is missing"),
    ("w_hat is gamma_1", "w_hat(k+1) is not gamma_r(k+1)"),
])
def test_each_term_of_the_estimator_step_is_named(slip, words):
    assert words in message(estimator.check_estimator_step, step_planted(slip))


def test_the_flight_check_names_Ts_and_prints_no_end_value_that_reads_as_fine():
    text = message(estimator.check_estimate, step_planted("no Ts on the model term"), flight=estimator.course_flight(1.0),
                   plot=False)
    assert "the Euler step Ts is missing from the model term" in text, text
    assert "end value" not in text and "where the cascade's is" in text or "diverges" in text, text


def test_the_flight_check_flies_notebook_04s_flight_and_says_which(monkeypatch, capsys):
    from multirotor_lib.experiments import flightlog
    monkeypatch.delenv(flightlog.WORKSPACE_VARIABLE, raising=False)
    log, q, L = estimator.course_flight(0.5)
    assert log.source == flightlog.exercise_flight().source and q.shape[0] == 501
    estimator.check_estimate(step_right, flight=(log, q, L), plot=False)
    assert f"wrench estimate on {log.source}" in capsys.readouterr().out


def test_the_flight_check_reads_the_named_workspace(monkeypatch, tmp_path, capsys):
    from multirotor_lib.experiments import flightlog
    monkeypatch.setenv(flightlog.WORKSPACE_VARIABLE, str(tmp_path / "ws_homework_3_2025.mat"))
    text = message(estimator.check_estimate, step_right, plot=False)
    assert "the flight to check on could not be read" in text and "ws_homework_3_2025.mat" in text, text


# ------------------------------------------------------------------ Voliro, allocation: the named slips

@pytest.mark.parametrize("mistake, words", [
    ("spins reversed", ["the spins are reversed", "the sign of A's c_m column entries"]),
    ("no lever arm", ["the lever arm l is missing from A"]),
])
def test_voliro_spins_and_lever_arm_are_named(mistake, words):
    right = voliro_numpy()

    def voliro_allocation(wrench, l, c_f, c_m):
        return right(wrench, 1.0 if mistake == "no lever arm" else l, c_f, -c_m if mistake == "spins reversed" else c_m)
    text = message(voliro.check_voliro_allocation, voliro_allocation, plot=False)
    for word in words:
        assert word in text, text


def test_allocation_without_the_lever_arm_is_named():
    def allocation_matrix(l, c_T, c_Q):
        A = allocation_right(l, c_T, c_Q)
        A[1:3] /= l
        return A
    assert "the lever arm l is missing" in message(allocation.check_allocation_matrix, allocation_matrix, plot=False)


def test_state_between_calls_is_named():
    """A step that keeps its gamma in a global (ignoring the gamma it is given) passes the first probe only."""
    kept = {}

    def estimator_step(gamma, w_hat, q_k, q_k1, L_k, K, Ts):
        own = kept.setdefault("gamma", np.zeros_like(gamma))
        new, w = step_right(own, own[-1], q_k, q_k1, L_k, K, Ts)
        kept["gamma"] = new
        return new, w
    text = message(estimator.check_estimator_step, estimator_step)
    assert "gives different answers to the same inputs" in text and "state carried between calls" in text, text


# ------------------------------------------------------------------ the checks' data stay theirs; complex answers

def test_writing_into_I_b_changes_nothing_of_the_check():
    """A function that overwrites I_b in place (spherical) gets a copy: the check's inertia, and the next check's, stay."""
    def coriolis_matrix(eta, eta_dot, I_b):
        I_b[...] = np.eye(3) * I_b[0, 0]          # a MATLAB habit: the inertia overwritten, spherical now
        return coriolis_course_form(eta, eta_dot, I_b)
    before = coriolis.INERTIA.copy()
    assert "Lagrange" in message(coriolis.check_coriolis_matrix, coriolis_matrix, plot=False)
    assert np.array_equal(coriolis.INERTIA, before)
    assert "makes Mdot - 2C non-skew" in message(coriolis.check_coriolis_matrix, coriolis_course_form, plot=False)


def test_round_off_is_said_not_plotted(monkeypatch, capsys):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    shown = []
    monkeypatch.setattr(plt, "show", lambda: shown.append(plt.gcf()))
    coriolis.check_coriolis_matrix(coriolis_skew_form)
    assert not shown and "0 to round-off in every direction" in capsys.readouterr().out
    with pytest.raises(CheckFailed):
        coriolis.check_coriolis_matrix(coriolis_course_form)
    assert len(shown) == 1, "a wrong answer still gets its plot"
    plt.close("all")


def test_dividing_z_in_place_does_not_change_the_success_line(capsys):
    def ground_effect_ratio(z, rho):
        z /= rho                                  # heights in radii, in place
        return 1.0 / (1.0 - (1.0 / (4.0 * z)) ** 2)
    ground_effect.check_ground_effect_ratio(ground_effect_ratio, plot=False)
    assert "(at z = 2 rho, one diameter: 1.0159)" in capsys.readouterr().out


@pytest.mark.parametrize("check, answer", [
    (ground_effect.check_ground_effect_ratio, lambda z, rho: 1.0 / (1.0 - (rho / (4.0 * z)) ** 2) + 5j),
    (allocation.check_allocation_matrix, lambda l, c_T, c_Q: allocation_right(l, c_T, c_Q) + 0j),
])
def test_complex_answers_are_refused(check, answer):
    assert "complex numbers" in message(check, answer, plot=False)

"""The student edition and the grader, end to end, in fast mode: solution, blank and planted submissions.

One student edition is generated from notebooks/ for the module; the solution notebooks must grade at full
marks, the blank edition at zero on every exercise, an edition with one planted mistake per exercise must get
that mistake's message through the sandbox's boundary, and the edition must hold no solution code and no
hidden check. The submissions written to cheat or to harm are in tests/tools/test_grading_attacks.py.
"""
import csv
import inspect
import json
import os
import re
import shutil

import pytest

from multirotor_lib.physics import aero, airframe, allocation, dynamics, estimation, estimator_filters, voliro
from multirotor_lib.controllers import hierarchical
from multirotor_tools.grading import classroom, sandbox
import multirotor_tools.grading.edition as editions

if sandbox.isolation() != "bubblewrap" and not os.environ.get("CI"):
    pytest.skip("bubblewrap (Debian: bubblewrap) is not installed: the grader's sandbox is not there",
                allow_module_level=True)

STUB = "# YOUR CODE HERE\n    raise NotImplementedError()"

#: One planted mistake per exercise, in a student's numpy, and the words its message must contain.
PLANTED = {
    "dof-solution": ("return n_rotors", ["that is the held count"]),
    "allocation-solution": ("a = np.radians(45.0) * np.arange(8)\n"
                            "    spins = np.array([1, -1] * 4)\n"
                            "    return np.vstack([c_T * np.ones(8), -l * c_T * np.sin(a), -l * c_T * np.cos(a), "
                            "-c_Q * spins])",
                            ["entry (3, 1)", "sign: your tau_y for rotor 1 is -l c_T", "check the rotor's position"]),
    "coriolis-solution": ("phi, theta, _ = eta\n"
                          "    dphi, dtheta, _ = eta_dot\n"
                          "    sp, cp, st, ct = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)\n"
                          "    Q = np.array([[1, 0, -st], [0, cp, ct * sp], [0, -sp, ct * cp]])\n"
                          "    Qd = np.array([[0, 0, -ct * dtheta], [0, -sp * dphi, -st * dtheta * sp + ct * cp * dphi],\n"
                          "                   [0, -cp * dphi, -st * dtheta * cp - ct * sp * dphi]])\n"
                          "    w = Q @ eta_dot\n"
                          "    S = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])\n"
                          "    return Q.T @ S @ I_b @ Q + Q.T @ I_b @ Qd",
                          ["makes Mdot - 2C non-skew"]),
    "outer-loop-solution": ("c, s = np.cos(psi_d), np.sin(psi_d)\n"
                            "    u_T = m * np.sqrt(mu[0] ** 2 + mu[1] ** 2 + (mu[2] - g) ** 2)\n"
                            "    return u_T, np.arcsin(m * (mu[0] * s - mu[1] * c) / u_T), "
                            "np.arctan((mu[0] * c + mu[1] * s) / (mu[2] - g))",
                            ["phi_d: sign"]),
    "ground-effect-solution": ("return 1.0 / (1.0 - (2 * rho / (4.0 * z)) ** 2)", ["diameter"]),
    "gains-solution": ("from scipy import signal\n"
                       "    c = signal.butter(r, wc, analog=True)[1][1:][::-1]\n"
                       "    K = np.empty(r)\n"
                       "    K[-1] = c[-1]\n"
                       "    K[:-1] = c[:-1] / c[1:]\n"
                       "    K[0] = 2 * K[0]\n"
                       "    return K",
                       ["K_1 (K[0] in Python) is off by a factor 2"]),
    "geometric-solution": ("e3 = np.array([0.0, 0.0, 1.0])\n"
                           "    R, w = state.R, state.w\n"
                           "    A = (-params.K_p @ (state.p - reference.p_d) - params.K_v @ (state.v - reference.v_d)\n"
                           "         - params.m * params.g * e3 + params.m * reference.a_d)\n"
                           "    z_d = -A / np.linalg.norm(A)\n"
                           "    y_d = np.cross(z_d, [np.cos(reference.psi_d), np.sin(reference.psi_d), 0.0])\n"
                           "    y_d = y_d / np.linalg.norm(y_d)\n"
                           "    R_d = np.column_stack([np.cross(y_d, z_d), y_d, z_d])\n"
                           "    D = R_d.T @ (R_d - memory['R_d_prev']) / params.Ts\n"
                           "    w_d = np.array([D[2, 1], D[0, 2], D[1, 0]])\n"
                           "    memory['R_d_prev'], memory['w_d_prev'] = R_d, w_d\n"
                           "    E = R_d.T @ R - R.T @ R_d\n"
                           "    e_R = 0.5 * np.array([E[2, 1], E[0, 2], E[1, 0]])\n"
                           "    tau = -params.K_R @ e_R - params.K_w @ (w - R.T @ R_d @ w_d) + np.cross(w, params.I_b @ w)\n"
                           "    return [-A @ R @ e3, *tau]",
                           ["lacks the omega_d feedforward"]),
    "voliro-solution": ("k = c_m / c_f\n"
                        "    A = np.array([[0, 0, 0, 0, 0, -1, 0, 1], [0, 0, 0, 0, 1, 0, -1, 0], [-1, -1, -1, -1, 0, 0, 0, 0],\n"
                        "                  [0, -l, 0, l, 0, k, 0, -k], [l, 0, -l, 0, k, 0, -k, 0], [-k, k, -k, k, l, l, l, l]])\n"
                        "    x = np.linalg.pinv(A) @ wrench\n"
                        "    F_v, F_l = x[:4], x[4:]\n"
                        "    return np.sqrt(F_v ** 2 + F_l ** 2) / c_f, np.arctan(F_l / F_v)",
                        ["hover upside down", "off by 180 deg where F_v,i < 0", "np.arctan2(F_l, F_v)"]),
    "step-solution": ("gamma[0] = gamma[0] + K[0] * ((q_k1 - q_k) - Ts * (w_hat + L_k))\n"
                      "    for i in range(1, len(K)):\n"
                      "        gamma[i] = gamma[i] + K[i] * Ts * (gamma[i - 1] - w_hat)\n"
                      "    return gamma, gamma[-1]",
                      ["already updated"]),
}


def fill(notebook, answers):
    """The notebook (dict) with the stub of each solution cell named in ``answers`` replaced by its code."""
    for cell in notebook["cells"]:
        grade_id = cell.get("metadata", {}).get("nbgrader", {}).get("grade_id")
        if grade_id in answers:
            source = "".join(cell["source"])
            assert STUB in source, f"{grade_id}: the edition's stub is not where expected"
            cell["source"] = source.replace(STUB, answers[grade_id])
    return notebook


@pytest.fixture(scope="module")
def edition(tmp_path_factory):
    root = tmp_path_factory.mktemp("workbook")
    written = editions.make_student_edition(root / "edition")
    return root, {p.stem: p for p in written}


@pytest.fixture(scope="module")
def graded(edition):
    """Solution, blank and planted submissions graded in one run (two at a time)."""
    root, notebooks = edition
    subs = root / "submissions"
    for student in ("solution", "blank", "planted"):
        (subs / student).mkdir(parents=True)
    for name, path in notebooks.items():
        shutil.copy2(editions.SOLUTION_NOTEBOOKS / path.name, subs / "solution" / path.name)
        shutil.copy2(path, subs / "blank" / path.name)
        planted = fill(json.loads(path.read_text()), {k: v[0] for k, v in PLANTED.items()})
        (subs / "planted" / path.name).write_text(json.dumps(planted))
    results = classroom.grade_class(subs, root / "graded", source=editions.SOLUTION_NOTEBOOKS, jobs=2, log=lambda _: None)
    return root / "graded", {r.student: r for r in results}


def test_the_edition_covers_every_workbook_notebook(edition):
    _, notebooks = edition
    expected = {p.stem for p in editions.workbook_notebooks()}
    assert expected >= {"01_dof_and_allocation", "02_controller_comparison", "03_ground_and_ceiling_effect",
                        "04_wrench_estimator"}
    assert set(notebooks) == expected


def test_the_edition_keeps_public_checks_and_drops_solutions_and_hidden_checks(edition):
    _, notebooks = edition
    for name, path in notebooks.items():
        student = json.loads(path.read_text())
        solution = json.loads((editions.SOLUTION_NOTEBOOKS / path.name).read_text())
        cells = {c["id"]: "".join(c["source"]) for c in student["cells"]}
        for cell in solution["cells"]:
            meta = cell.get("metadata", {}).get("nbgrader")
            if not meta:
                continue
            source, kept = "".join(cell["source"]), cells[cell["id"]]
            if meta.get("solution"):
                assert "BEGIN SOLUTION" not in kept and "raise NotImplementedError()" in kept, f"{name}: {cell['id']}"
                assert kept.split("def ")[1].split("(")[0] == source.split("def ")[1].split("(")[0], \
                    f"{name}: the stub keeps the function's name and signature"
            elif meta.get("grade"):
                public = source.split("### BEGIN HIDDEN TESTS")[0].strip()
                assert public in kept, f"{name}: public check of {meta['grade_id']} lost"
                if "### BEGIN HIDDEN TESTS" in source:
                    hidden = source.split("### BEGIN HIDDEN TESTS")[1].split("### END HIDDEN TESTS")[0].strip()
                    assert hidden not in kept and "HIDDEN" not in kept, f"{name}: hidden check of {meta['grade_id']} shown"


def _body_lines(function):
    """The code lines of a function's body (no signature, docstring, comments or trivial lines)."""
    source = inspect.getsource(getattr(function, "py_func", function))
    body = re.sub(r'"""[\s\S]*?"""', "", source.split(":\n", 1)[1])
    lines = [line.strip() for line in body.splitlines()]
    return [line for line in lines if len(line) > 25 and not line.startswith(("#", "return ", "raise "))]


REFERENCES = [allocation.allocation_matrix, allocation.wrench_matrix, airframe.dof_counting,
              airframe.regular_multirotor, dynamics.C_matrix, dynamics.M_matrix, aero.ground_effect_ratio,
              hierarchical.thrust_and_attitude, estimation.observer_step, estimation.observer_update,
              estimator_filters.gains_from_denominator,
              estimator_filters.butterworth, voliro.allocate]


def test_no_solution_code_in_the_edition(edition):
    _, notebooks = edition
    text = "\n".join(p.read_text() for p in notebooks.values())
    code = "\n".join("".join(c["source"]) for p in notebooks.values() for c in json.loads(p.read_text())["cells"]
                     if c["cell_type"] == "code")
    for function in REFERENCES:
        for line in _body_lines(function):
            assert line not in code, f"{function.__name__}'s body line {line!r} is in the student edition"
    # a line the notebooks show anyway (their narrative, their imports) gives nothing away
    public = {line.strip() for path in editions.workbook_notebooks() for cell in json.loads(path.read_text())["cells"]
              if "### BEGIN" not in "".join(cell["source"]) for line in "".join(cell["source"]).splitlines()}
    for path in editions.workbook_notebooks():
        cells = json.loads(path.read_text())["cells"]
        for cell in cells:
            source = "".join(cell["source"])
            for region in re.findall(r"### BEGIN (?:SOLUTION|HIDDEN TESTS)\n([\s\S]*?)### END", source):
                for line in region.splitlines():
                    line = line.strip()
                    if line and line not in public and not line.startswith(("import ", "from ", "return ", "#")) \
                            and len(line) > 12:
                        assert line not in text, f"{path.name}: {line!r} is in the student edition"


def test_solution_notebooks_grade_full_marks(graded):
    _, results = graded
    solution = results["solution"]
    assert solution.complete and not solution.notes, solution.notes
    assert solution.max_score > 0 and solution.score == solution.max_score, \
        [(c.grade_id, c.score, c.message) for c in solution.checks if c.score < c.points]


def test_blank_edition_scores_zero_on_every_exercise(graded):
    _, results = graded
    blank = results["blank"]
    for exercise, (score, maximum) in blank.exercises().items():
        assert maximum > 0 and score == 0, f"{exercise}: the blank edition scores {score}/{maximum}"
    assert all("not written yet" in c.message for c in blank.checks if c.kind == "public"), \
        [c.message for c in blank.checks]


@pytest.mark.parametrize("solution_id", sorted(PLANTED))
def test_planted_mistake_gets_its_message(graded, solution_id):
    _, results = graded
    exercise = solution_id.rsplit("-", 1)[0]
    checks = [c for c in results["planted"].checks if c.exercise == exercise]
    public = next(c for c in checks if c.kind == "public")
    assert public.score == 0, f"{exercise}: the planted mistake passed"
    for words in PLANTED[solution_id][1]:
        assert words in public.message, f"{exercise}: expected {words!r} in {public.message!r}"


def test_class_files(graded):
    out, results = graded
    with open(out / "grades.csv") as f:
        rows = {row["student"]: row for row in csv.DictReader(f)}
    assert set(rows) == {"solution", "blank", "planted"}
    assert float(rows["solution"]["score"]) == results["solution"].max_score
    assert rows["solution"]["status"] == "graded"
    assert "allocation" in rows["solution"] and float(rows["blank"]["allocation"]) == 0
    with open(out / "checks.csv") as f:
        checks = list(csv.DictReader(f))
    assert {c["check"] for c in checks} >= {"public", "hidden", "flight"}
    report = (out / "reports" / "planted.txt").read_text()
    assert "non-skew" in report and "off by a factor 2" in report
    status = json.loads((out / "status.json").read_text())
    assert status["complete"] and status["isolation"] == "bubblewrap"
    page = (out / "summary.html").read_text()
    assert page.count("<img") == len(results["solution"].exercises()), "one plot per exercise"
    assert "off by a factor #" in page, "the planted slips are ranked on the class page"

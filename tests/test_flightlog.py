"""Flight logs: the course workspace loader (real files and defective ones) and FlightLog validation."""

import numpy as np
import pytest
import scipy.io

from multirotor_lib import flightlog
from multirotor_lib.flightlog import FlightLog, load_workspace

from course_data import WS, needs_workspace

WS_2024, WS_2025 = WS[2024], WS[2025]
needs_2024, needs_2025 = needs_workspace(2024), needs_workspace(2025)

N = 101
TS = 1e-3


def _structure(t, values, name):
    """A Simulink 'structure with time' as scipy.io.savemat writes nested dicts."""
    values = np.asarray(values, dtype=float)
    dims = 1 if values.ndim == 1 else values.shape[1]
    return {"time": np.asarray(t, dtype=float), "signals": {"values": values, "dimensions": dims, "label": ""},
            "blockName": f"test/{name}"}


def _good_variables(n=N):
    t = np.arange(n) * TS
    rng = np.random.default_rng(0)
    return {
        "attitude": _structure(t, 0.1 * rng.normal(size=(n, 3)), "attitude"),
        "attitude_vel": _structure(t, rng.normal(size=(n, 3)), "attitude_vel"),
        "linear_vel": _structure(t, rng.normal(size=(n, 3)), "linear_vel"),
        "tau": _structure(t, rng.normal(size=(n, 3)), "tau"),
        "thrust": _structure(t, 12.0 + rng.normal(size=n), "thrust"),
    }


def _write(tmp_path, variables, name="ws.mat"):
    path = tmp_path / name
    scipy.io.savemat(path, variables)
    return path


# ---------------------------------------------------------------- a well-formed file

def test_a_well_formed_workspace_round_trips(tmp_path):
    variables = _good_variables()
    log = load_workspace(_write(tmp_path, variables))
    assert log.n_samples == N and log.Ts == pytest.approx(TS)
    assert np.array_equal(log.eta, variables["attitude"]["signals"]["values"])
    assert np.array_equal(log.tau_b, variables["tau"]["signals"]["values"])
    assert np.array_equal(log.u_T, variables["thrust"]["signals"]["values"])
    assert log.mass == flightlog.COURSE_MODEL_MASS and np.array_equal(log.I_b, flightlog.COURSE_INERTIA)
    assert not log.disturbances_known and log.f_e is None


def test_the_log_is_read_only(tmp_path):
    log = load_workspace(_write(tmp_path, _good_variables()))
    with pytest.raises(ValueError):
        log.eta[0, 0] = 1.0


# ---------------------------------------------------------------- defective files: the error names the field

def test_missing_variable_is_named(tmp_path):
    variables = _good_variables()
    del variables["tau"]
    with pytest.raises(ValueError, match="'tau' is missing"):
        load_workspace(_write(tmp_path, variables))


def test_a_variable_that_is_not_a_structure_with_time_is_named(tmp_path):
    variables = _good_variables()
    variables["linear_vel"] = np.zeros((N, 3))
    with pytest.raises(ValueError, match="'linear_vel' is not a Simulink 'structure with time'"):
        load_workspace(_write(tmp_path, variables))


def test_mismatched_lengths_are_named(tmp_path):
    variables = _good_variables()
    t = np.arange(N - 1) * TS
    variables["thrust"] = _structure(t, np.full(N - 1, 12.0), "thrust")
    with pytest.raises(ValueError, match="'thrust' has 100 samples but 'attitude' has 101"):
        load_workspace(_write(tmp_path, variables))


def test_values_and_time_of_different_lengths_are_named(tmp_path):
    variables = _good_variables()
    variables["attitude_vel"]["signals"]["values"] = np.zeros((N + 3, 3))
    with pytest.raises(ValueError, match="attitude_vel.signals.values has 104 rows"):
        load_workspace(_write(tmp_path, variables))


def test_wrong_number_of_columns_is_named(tmp_path):
    variables = _good_variables()
    variables["attitude"]["signals"]["values"] = np.zeros((N, 2))
    with pytest.raises(ValueError, match=r"'attitude'.*shape \(101, 3\)"):
        load_workspace(_write(tmp_path, variables))


def test_non_uniform_time_is_named(tmp_path):
    variables = _good_variables()
    t = np.arange(N) * TS
    t[50:] += 0.5 * TS  # one step of 1.5 ms
    for name in variables:
        variables[name]["time"] = t
    with pytest.raises(ValueError, match="attitude.time must be uniformly sampled"):
        load_workspace(_write(tmp_path, variables))


def test_non_increasing_time_is_named(tmp_path):
    variables = _good_variables()
    t = np.arange(N) * TS
    t[10] = t[9]
    variables["tau"]["time"] = t
    with pytest.raises(ValueError, match=r"tau.time must be strictly increasing: tau.time\[10\]"):
        load_workspace(_write(tmp_path, variables))


def test_variables_on_different_clocks_are_named(tmp_path):
    variables = _good_variables()
    variables["thrust"]["time"] = np.arange(N) * TS + 0.25
    with pytest.raises(ValueError, match="thrust.time differs from attitude.time"):
        load_workspace(_write(tmp_path, variables))


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_samples_are_named(tmp_path, bad):
    variables = _good_variables()
    variables["tau"]["signals"]["values"][37, 1] = bad
    with pytest.raises(ValueError, match=r"'tau'.*non-finite sample at index 37"):
        load_workspace(_write(tmp_path, variables))


def test_non_finite_thrust_is_named(tmp_path):
    variables = _good_variables()
    variables["thrust"]["signals"]["values"][5] = np.nan
    with pytest.raises(ValueError, match=r"'thrust'.*index 5"):
        load_workspace(_write(tmp_path, variables))


def test_a_file_that_is_not_a_mat_file_is_rejected(tmp_path):
    path = tmp_path / "notes.mat"
    path.write_text("this is not a MATLAB workspace\n" * 20)
    with pytest.raises(ValueError, match="notes.mat is not a readable MATLAB workspace"):
        load_workspace(path)


def test_a_missing_file_and_a_bad_edition_are_reported(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_workspace(tmp_path / "absent.mat")
    with pytest.raises(ValueError, match="edition must be one of"):
        load_workspace(_write(tmp_path, _good_variables()), edition=2023)


# ---------------------------------------------------------------- FlightLog validation

def _arrays(n=5):
    zeros = np.zeros((n, 3))
    return dict(t=np.arange(n) * TS, eta=zeros, eta_dot=zeros, p_dot=zeros, tau_b=zeros,
                u_T=np.full(n, 14.715), mass=1.5, I_b=flightlog.COURSE_INERTIA)


@pytest.mark.parametrize("field, value, message", [
    ("mass", -1.0, "mass must be a positive"),
    ("mass", "1.5", "mass must be a positive finite number"),
    ("I_b", np.diag([1.0, -1.0, 1.0]), "I_b must be a finite symmetric positive definite"),
    ("u_T", np.zeros(4), r"u_T must have shape \(5,\)"),
    ("p_dot", np.zeros((5, 2)), r"p_dot must have shape \(5, 3\)"),
    ("t", np.array([0.0, 1.0, 2.0, 2.5, 3.0]) * TS, "t must be uniformly sampled"),
    ("f_e", np.zeros((4, 3)), r"f_e must have shape \(5, 3\)"),
])
def test_flightlog_names_the_bad_field(field, value, message):
    kwargs = _arrays()
    kwargs[field] = value
    with pytest.raises((ValueError, TypeError), match=message):
        FlightLog(**kwargs)


def test_flightlog_refuses_the_rpy_singularity():
    kwargs = _arrays()
    eta = np.zeros((5, 3))
    eta[3, 1] = np.pi / 2
    kwargs["eta"] = eta
    with pytest.raises(ValueError, match="singularity"):
        FlightLog(**kwargs)


def test_a_constant_disturbance_is_broadcast_over_the_samples():
    log = FlightLog(**_arrays(), f_e=[0.5, 0.5, 0.0], tau_e=[0.0, 0.0, 0.2], true_mass=1.25)
    assert log.f_e.shape == (5, 3) and np.all(log.f_e[:, 0] == 0.5) and log.disturbances_known


def test_guess_edition_reads_only_the_course_file_names():
    assert flightlog.guess_edition("x/ws_homework_3_2024.mat") == 2024
    assert flightlog.guess_edition("ws_homework_3_2025.mat") == 2025
    assert flightlog.guess_edition("ws_homework_3_1999.mat") is None
    assert flightlog.guess_edition("flight.mat") is None


# ---------------------------------------------------------------- the real course files

@needs_2024
def test_course_workspace_2024_has_the_documented_layout():
    log = load_workspace(WS_2024, edition=2024)
    assert log.n_samples == 30001 and log.Ts == pytest.approx(1e-3, rel=1e-9)  # COURSE.md: N = 30001 at 1 ms
    assert log.t[-1] == pytest.approx(30.0)
    assert log.disturbances_known and np.allclose(log.f_e[-1], [0.5, 0.5, 0.0])
    # The flight starts at rest with the thrust that holds the true 1.25 kg: 1.25 * 9.81 N.
    assert np.allclose(log.eta[0], 0) and np.allclose(log.p_dot[0], 0)
    assert log.u_T[0] == pytest.approx(1.25 * 9.81, rel=1e-12)
    # It ends hovering, the controller cancelling the yaw disturbance of +0.2 N m with tau_z = -0.2.
    assert np.allclose(log.p_dot[-1], 0, atol=1e-8) and log.tau_b[-1, 2] == pytest.approx(-0.2, abs=1e-6)


@needs_2025
def test_course_workspace_2025_has_the_documented_layout():
    log = load_workspace(WS_2025, edition=flightlog.guess_edition(WS_2025))
    assert log.n_samples == 30001 and log.Ts == pytest.approx(1e-3, rel=1e-9)
    assert np.allclose(log.f_e[-1], [1.0, 1.0, 0.0]) and np.allclose(log.tau_e[-1], [0, 0, -0.4])
    assert log.tau_b[-1, 2] == pytest.approx(0.4, abs=1e-6)  # cancels the -0.4 N m disturbance


# ---------------------------------------------------------------- the synthetic flight

@pytest.fixture(scope="module")
def synthetic():
    return flightlog.synthetic_flight()


def test_synthetic_flight_has_the_course_conditions(synthetic):
    log = synthetic
    assert log.n_samples == 30001 and log.Ts == pytest.approx(1e-3)
    assert log.mass == 1.5 and log.true_mass == 1.25 and np.allclose(np.diag(log.I_b), [1.2416, 1.2416, 2.4832])
    assert np.allclose(log.f_e, [0.5, 0.5, 0.0]) and np.allclose(log.tau_e, [0.0, 0.0, 0.2])
    assert "synthetic" in log.source
    # It ends hovering, the thrust holding the true mass against the side forces.
    assert np.allclose(log.p_dot[-1], 0.0, atol=1e-6)
    assert log.u_T[-1] == pytest.approx(np.sqrt((1.25 * 9.81) ** 2 + 0.5**2 + 0.5**2), rel=1e-6)


@needs_2024
def test_synthetic_flight_ends_at_the_course_flights_tilt(synthetic):
    course = load_workspace(WS_2024)
    assert np.allclose(synthetic.eta[-1, :2], course.eta[-1, :2], atol=1e-3)
    assert np.allclose(synthetic.u_T[-1], course.u_T[-1], rtol=1e-6)


def test_synthetic_flight_takes_a_time_varying_disturbance():
    gust = flightlog.sinusoidal_wrench(mean=[0.5, 0.5, 0, 0, 0, 0.2], amplitude=[0.3, 0, 0, 0, 0, 0.1],
                                       frequency=0.1)
    log = flightlog.synthetic_flight(wrench=gust, t_final=12.0)
    assert log.n_samples == 12001
    assert np.allclose(log.f_e[:, 0], 0.5 + 0.3 * np.sin(2 * np.pi * 0.1 * log.t))
    assert np.allclose(log.tau_e[:, 2], 0.2 + 0.1 * np.sin(2 * np.pi * 0.1 * log.t))


def test_synthetic_flight_checks_its_arguments():
    with pytest.raises(ValueError, match="edition"):
        flightlog.synthetic_flight(edition=2000)
    with pytest.raises(ValueError, match="wrench must be"):
        flightlog.synthetic_flight(wrench=[0.5, 0.5])
    with pytest.raises(ValueError, match="true_mass must be a positive"):
        flightlog.synthetic_flight(true_mass=0.0)


def test_a_flightlog_does_not_freeze_the_callers_arrays():
    kwargs = _arrays()
    inertia = np.diag([1.0, 2.0, 3.0])
    kwargs["I_b"] = inertia
    FlightLog(**kwargs)
    inertia[0, 0] = 1.5  # still writable
    kwargs["t"][0] = 0.0
    assert flightlog.COURSE_INERTIA.flags.writeable


def test_from_simulation_logs_commanded_or_applied_inputs():
    from multirotor_lib import planning, simulation
    from multirotor_lib.controllers.geometric import GeometricController
    from multirotor_lib.flightlog import from_simulation
    result = simulation.simulate(GeometricController.course_template(initial_thrust=1.2 * 9.81),
                                 planning.hover((0.0, 0.0, -1.0)), t_final=0.5, mass=1.3,
                                 wrench=[0.1, 0.0, 0.0, 0.0, 0.0, 0.0])
    log = from_simulation(result, mass=1.2, with_truth=True)
    assert log.mass == 1.2 and log.true_mass == 1.3 and np.allclose(log.f_e[:, 0], 0.1)
    assert np.array_equal(log.u_T, result.u_T_applied)
    assert np.array_equal(from_simulation(result, inputs="commanded").u_T, result.u_T)
    with pytest.raises(ValueError, match="inputs"):
        from_simulation(result, inputs="measured")

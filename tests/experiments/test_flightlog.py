"""Flight logs: the course workspace loader (real files and defective ones) and FlightLog validation."""

import numpy as np
import pytest
import scipy.io

from multirotor_lib.experiments import flightlog, workspace_file
from multirotor_lib.experiments.flightlog import FlightLog, load_workspace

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
    assert log.mass == flightlog.COURSE_MODEL_MASS and np.array_equal(log.inertia, flightlog.COURSE_INERTIA)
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
                u_T=np.full(n, 14.715), mass=1.5, inertia=flightlog.COURSE_INERTIA)


@pytest.mark.parametrize("field, value, message", [
    ("mass", -1.0, "mass must be a positive"),
    ("mass", "1.5", "mass must be a positive finite number"),
    ("inertia", np.diag([1.0, -1.0, 1.0]), "I_b must be a finite symmetric positive definite"),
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
    assert log.mass == 1.5 and log.true_mass == 1.25 and np.allclose(np.diag(log.inertia), [1.2416, 1.2416, 2.4832])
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
    kwargs["inertia"] = inertia
    FlightLog(**kwargs)
    inertia[0, 0] = 1.5  # still writable
    kwargs["t"][0] = 0.0
    assert flightlog.COURSE_INERTIA.flags.writeable


def test_from_simulation_logs_commanded_or_applied_inputs():
    from multirotor_lib.physics import planning
    from multirotor_lib.sim import simulation
    from multirotor_lib.controllers.geometric import GeometricController
    from multirotor_lib.experiments.flightlog import from_simulation
    result = simulation.simulate(GeometricController.course_template(initial_thrust=1.2 * 9.81),
                                 planning.hover((0.0, 0.0, -1.0)), t_final=0.5, plant=simulation.Plant(mass=1.3),
                                 wrench=[0.1, 0.0, 0.0, 0.0, 0.0, 0.0])
    log = from_simulation(result, mass=1.2, with_truth=True)
    assert log.mass == 1.2 and log.true_mass == 1.3 and np.allclose(log.f_e[:, 0], 0.1)
    assert np.array_equal(log.u_T, result.u_T_applied)
    assert np.array_equal(from_simulation(result, inputs="commanded").u_T, result.u_T)
    with pytest.raises(ValueError, match="inputs"):
        from_simulation(result, inputs="measured")


# ---------------------------------------------------------------- the loader's contract (issue 12, item 6)
# Every failure is FileNotFoundError, PermissionError, IsADirectoryError or ValueError, names the file
# and says the real cause.

CONTRACT = (FileNotFoundError, PermissionError, IsADirectoryError, ValueError)


def _contract_error(path, **kwargs):
    """The exception load_workspace raises for ``path``; fails the test if it is outside the contract."""
    try:
        load_workspace(path, **kwargs)
    except CONTRACT as err:
        assert "\n" not in str(err), f"the message must be one line: {err}"
        return err
    except Exception as err:   # noqa: BLE001 - the point of the test
        pytest.fail(f"load_workspace({path.name}) raised {type(err).__name__} outside the contract: {err}")
    pytest.fail(f"load_workspace({path.name}) accepted a defective file")


def test_an_empty_file_is_a_value_error_that_says_empty(tmp_path):
    path = tmp_path / "empty.mat"
    path.write_bytes(b"")
    err = _contract_error(path)
    assert isinstance(err, ValueError) and "empty (0 bytes)" in str(err) and "empty.mat" in str(err)


@pytest.mark.parametrize("size", [1, 50, 127])
def test_a_file_shorter_than_the_header_names_the_file_and_its_size(tmp_path, size):
    path = tmp_path / "short.mat"
    path.write_bytes(b"MATLAB 5.0 MAT-file"[:size].ljust(size, b" "))
    err = _contract_error(path)
    assert isinstance(err, ValueError) and f"only {size} bytes" in str(err) and "short.mat" in str(err)
    assert "128-byte header" in str(err)


def test_permission_denied_keeps_the_os_reason(tmp_path, monkeypatch):
    path = _write(tmp_path, _good_variables(), "locked.mat")

    def denied(file, *args, **kwargs):
        raise PermissionError(13, "Permission denied", str(file))

    monkeypatch.setattr(workspace_file, "open", denied, raising=False)   # as for a file without read permission
    err = _contract_error(path)
    assert isinstance(err, PermissionError) and "Permission denied" in str(err) and "locked.mat" in str(err)


@pytest.mark.skipif(not hasattr(__import__("os"), "geteuid") or __import__("os").geteuid() == 0,
                    reason="root reads files whatever their permissions")
def test_permission_denied_on_a_real_file(tmp_path):
    path = _write(tmp_path, _good_variables(), "locked.mat")
    path.chmod(0)
    try:
        err = _contract_error(path)
    finally:
        path.chmod(0o600)
    assert isinstance(err, PermissionError) and "Permission denied" in str(err)


def test_a_folder_is_not_reported_as_missing(tmp_path):
    folder = tmp_path / "ws_homework_3_2024.mat"
    folder.mkdir()
    err = _contract_error(folder)
    assert isinstance(err, IsADirectoryError) and "is a folder" in str(err) and "does not exist" not in str(err)


def test_a_dangling_link_is_named_as_such(tmp_path):
    link = tmp_path / "ws.mat"
    link.symlink_to(tmp_path / "moved_away.mat")
    err = _contract_error(link)
    assert isinstance(err, FileNotFoundError) and "dangling" in str(err) and "moved_away.mat" in str(err)


def test_a_link_to_a_good_file_is_read(tmp_path):
    link = tmp_path / "link.mat"
    link.symlink_to(_write(tmp_path, _good_variables()))
    assert load_workspace(link).n_samples == N


def test_a_missing_file_suggests_a_close_name(tmp_path):
    _write(tmp_path, _good_variables(), "ws_homework_3_2025.mat")
    err = _contract_error(tmp_path / "ws_homework_3_2O25.mat")
    assert isinstance(err, FileNotFoundError) and "does not exist" in str(err)
    assert "did you mean" in str(err) and "ws_homework_3_2025.mat" in str(err)


def _with_first_tag_size(path, nbytes):
    import struct
    data = bytearray(path.read_bytes())
    data[132:136] = struct.pack("<I", nbytes)   # the first element's byte count, after its 4-byte type
    path.write_bytes(bytes(data))
    return path


def test_a_header_claiming_4_gb_is_reported_as_corrupt_not_as_a_missing_variable(tmp_path):
    path = _with_first_tag_size(_write(tmp_path, _good_variables()), 0xFFFFFFF0)
    err = _contract_error(path)
    assert isinstance(err, ValueError) and "missing" not in str(err)
    assert "corrupt or truncated" in str(err) and "4.1e+03 MiB" in str(err)


def test_a_compressed_element_claiming_4_gb_is_reported_as_corrupt(tmp_path):
    import struct
    import zlib
    path = tmp_path / "ws.mat"
    scipy.io.savemat(path, _good_variables(), do_compression=True)
    data = path.read_bytes()
    kind, nbytes = struct.unpack("<II", data[128:136])
    assert kind == 15, "savemat(do_compression=True) writes miCOMPRESSED elements"
    inner = bytearray(zlib.decompress(data[136:136 + nbytes]))
    inner[4:8] = struct.pack("<I", 0xFFFFFFF0)   # the variable inside claims 4 GB
    packed = zlib.compress(bytes(inner))
    path.write_bytes(data[:128] + struct.pack("<II", 15, len(packed)) + packed + data[136 + nbytes:])
    err = _contract_error(path)
    assert isinstance(err, ValueError) and "corrupt or truncated" in str(err) and "missing" not in str(err)


def test_an_oversized_file_is_refused_before_it_is_read(tmp_path, monkeypatch):
    import time
    path = _write(tmp_path, _good_variables())
    with open(path, "r+b") as handle:
        handle.truncate(workspace_file.MAX_WORKSPACE_BYTES + 1)   # sparse: no data written
    monkeypatch.setattr(scipy.io, "loadmat", lambda *a, **k: pytest.fail("the file must not be read"))
    start = time.perf_counter()
    err = _contract_error(path)
    assert time.perf_counter() - start < 0.5
    assert isinstance(err, ValueError) and "64 MiB" in str(err) and "above the limit" in str(err)
    assert "max_bytes=" in str(err)


def test_max_bytes_bounds_the_decompressed_data_too(tmp_path):
    variables = _good_variables(n=20001)   # 2.1 MB of data, a few kB compressed
    for name in variables:
        variables[name]["signals"]["values"] = np.zeros_like(variables[name]["signals"]["values"])
    path = tmp_path / "ws.mat"
    scipy.io.savemat(path, variables, do_compression=True)
    assert path.stat().st_size < 2**20
    err = _contract_error(path, max_bytes=2**20)
    assert isinstance(err, ValueError) and "once decompressed" in str(err) and "1 MiB" in str(err)
    assert load_workspace(path, max_bytes=8 * 2**20).n_samples == 20001
    with pytest.raises(ValueError, match="max_bytes must be a positive whole number"):
        load_workspace(path, max_bytes=0)


def test_complex_samples_are_refused(tmp_path):
    variables = _good_variables()
    variables["tau"]["signals"]["values"] = variables["tau"]["signals"]["values"] + 1e-3j
    err = _contract_error(_write(tmp_path, variables))
    assert isinstance(err, ValueError) and "'tau'" in str(err) and "complex" in str(err)


def test_a_time_vector_in_milliseconds_is_refused(tmp_path):
    variables = _good_variables()
    for name in variables:
        variables[name]["time"] = np.arange(N, dtype=float)   # 0, 1, 2 ... ms, read as seconds: Ts = 1 s
    err = _contract_error(_write(tmp_path, variables))
    assert isinstance(err, ValueError) and "milliseconds" in str(err) and "attitude.time" in str(err)


def test_a_v73_file_is_named(tmp_path):
    path = tmp_path / "v73.mat"
    path.write_bytes(b"MATLAB 7.3 MAT-file, Platform: GLNXA64".ljust(124, b" ") + b"\x00\x02IM" + b"\x00" * 400)
    err = _contract_error(path)
    assert isinstance(err, ValueError) and "v7.3" in str(err)


def test_a_named_pipe_is_refused_without_blocking(tmp_path):
    import os
    path = tmp_path / "pipe.mat"
    os.mkfifo(path)
    err = _contract_error(path)
    assert isinstance(err, ValueError) and "named pipe" in str(err)


def test_a_corrupt_compressed_element_is_a_value_error(tmp_path):
    path = tmp_path / "ws.mat"
    scipy.io.savemat(path, _good_variables(), do_compression=True)
    data = bytearray(path.read_bytes())
    data[140:160] = b"\xff" * 20
    path.write_bytes(bytes(data))
    assert isinstance(_contract_error(path), ValueError)


@pytest.mark.parametrize("compressed", [False, True])
def test_every_truncation_and_corruption_stays_within_the_contract(tmp_path, compressed):
    """Cut the file anywhere or flip bytes anywhere: never an exception outside the four."""
    good = tmp_path / "good.mat"
    scipy.io.savemat(good, _good_variables(), do_compression=compressed)
    data = good.read_bytes()
    rng = np.random.default_rng(12)
    path = tmp_path / "bad.mat"
    cuts = sorted(set(rng.integers(128, len(data) - 1, size=12).tolist()) | {128, 129, 136, len(data) - 1})
    for cut in cuts:
        path.write_bytes(data[:cut])
        try:
            load_workspace(path)
        except CONTRACT:
            pass
    for _ in range(25):
        corrupted = bytearray(data)
        for position in rng.integers(128, len(data), size=3):
            corrupted[position] = int(rng.integers(0, 256))
        path.write_bytes(bytes(corrupted))
        try:
            load_workspace(path)
        except CONTRACT as err:
            assert "\n" not in str(err)


def test_a_path_of_the_wrong_type_is_a_type_error():
    with pytest.raises(TypeError, match="path must be a file path"):
        load_workspace(3)


def test_loader_errors_show_as_one_line_in_jupyter(tmp_path):
    path = tmp_path / "empty.mat"
    path.write_bytes(b"")
    err = _contract_error(path)
    assert err._render_traceback_() == [f"WorkspaceError: {err}"]


@needs_2024
def test_the_course_file_reads_exactly_what_scipy_reads():
    raw = scipy.io.loadmat(WS_2024, squeeze_me=True, struct_as_record=False)
    log = load_workspace(WS_2024)
    assert np.array_equal(log.t, raw["attitude"].time)
    for name, field in flightlog._FIELD_OF_VARIABLE.items():
        assert np.array_equal(getattr(log, field), raw[name].signals.values), name


# ---------------------------------------------------------------- notebook 04's flight (issue 12, item 7)

@pytest.fixture
def no_synthetic(monkeypatch):
    """exercise_flight without the 10 s simulation: the synthetic flight is a marker."""
    monkeypatch.setattr(flightlog, "synthetic_flight", lambda: "synthetic")
    monkeypatch.delenv("MULTIROTOR_WORKSPACE", raising=False)
    return monkeypatch


@pytest.mark.parametrize("unset", [None, "", "   "])
def test_only_an_unset_path_means_the_synthetic_flight(no_synthetic, unset):
    if unset is not None:
        no_synthetic.setenv("MULTIROTOR_WORKSPACE", unset)
    assert flightlog.exercise_flight(None) == "synthetic"
    assert flightlog.exercise_flight(unset) == "synthetic"


def test_a_typo_in_the_parameter_cell_stops_with_one_line(no_synthetic, tmp_path):
    _write(tmp_path, _good_variables(), "ws_homework_3_2025.mat")
    with pytest.raises(FileNotFoundError, match="does not exist") as caught:
        flightlog.exercise_flight(str(tmp_path / "ws_homework_3_2O25.mat"))
    assert "path from the workspace argument" in str(caught.value) and "did you mean" in str(caught.value)
    assert len(caught.value._render_traceback_()) == 1


def test_a_typo_in_the_environment_stops_even_with_a_good_parameter(no_synthetic, tmp_path):
    good = _write(tmp_path, _good_variables(), "ws_homework_3_2025.mat")
    no_synthetic.setenv("MULTIROTOR_WORKSPACE", str(tmp_path / "ws_homework_3_2O25.mat"))
    with pytest.raises(FileNotFoundError, match=r"\$MULTIROTOR_WORKSPACE"):
        flightlog.exercise_flight(str(good))


def test_the_environment_takes_precedence_and_the_edition_comes_from_the_name(no_synthetic, tmp_path):
    good = _write(tmp_path, _good_variables(), "ws_homework_3_2025.mat")
    no_synthetic.setenv("MULTIROTOR_WORKSPACE", str(good))
    with pytest.warns(flightlog.WorkspaceEditionWarning, match="match the applied wrench of no edition"):
        log = flightlog.exercise_flight("elsewhere.mat")      # made-up data: the name's edition, with a warning
    assert log.n_samples == N and np.allclose(log.f_e[-1], [1.0, 1.0, 0.0])


def test_a_corrupt_workspace_stops_with_the_loaders_message(no_synthetic, tmp_path):
    path = tmp_path / "ws.mat"
    path.write_text("not a workspace\n" * 20)
    with pytest.raises(ValueError, match="not a readable MATLAB workspace") as caught:
        flightlog.exercise_flight(path)
    assert caught.value.__cause__ is None and caught.value.__suppress_context__
    assert len(caught.value._render_traceback_()) == 1


def test_measurement_noise_is_seeded_and_keeps_the_truths():
    log = flightlog.synthetic_flight(t_final=2.0)
    a = flightlog.with_measurement_noise(log, seed=7)
    b = flightlog.with_measurement_noise(log, seed=7)
    c = flightlog.with_measurement_noise(log, seed=8)
    assert np.array_equal(a.p_dot, b.p_dot) and not np.array_equal(a.p_dot, c.p_dot)
    assert abs(np.std(a.p_dot - log.p_dot) - flightlog.VELOCITY_NOISE_STD) < 0.002
    assert abs(np.std(a.eta_dot - log.eta_dot) - flightlog.RATE_NOISE_STD) < 0.0005
    assert np.array_equal(a.eta, log.eta) and np.array_equal(a.u_T, log.u_T) and a.true_mass == log.true_mass
    with pytest.raises(ValueError, match="p_dot_std"):
        flightlog.with_measurement_noise(log, p_dot_std=-1.0)


def test_inertia_is_named_as_in_the_controllers_and_I_b_is_a_deprecated_alias():
    log = FlightLog(**_arrays())
    with pytest.warns(DeprecationWarning, match="use FlightLog.inertia"):
        alias = log.I_b
    assert alias is log.inertia
    with pytest.raises(TypeError, match="I_b"):
        FlightLog(**{**_arrays(), "I_b": flightlog.COURSE_INERTIA})


def test_the_workspace_variable_is_read_in_one_place(monkeypatch, tmp_path):
    from multirotor_lib import config
    assert flightlog.WORKSPACE_VARIABLE == config.WORKSPACE_VARIABLE == "MULTIROTOR_WORKSPACE"
    monkeypatch.setenv("MULTIROTOR_WORKSPACE", "   ")
    assert config.named_workspace() is None and config.workspace_path() is None
    missing = tmp_path / "ws_homework_3_2024.mat"
    monkeypatch.setenv("MULTIROTOR_WORKSPACE", str(missing))
    assert config.named_workspace() == missing, "a named path is returned unchecked"
    assert config.workspace_path() is None, "workspace_path names only an existing file"
    with pytest.raises(FileNotFoundError, match=r"MULTIROTOR_WORKSPACE"):
        flightlog.exercise_flight()

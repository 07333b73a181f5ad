"""Flight logs for the wrench estimator of exercise 4: the course workspace and a synthetic flight.

A :class:`FlightLog` holds what the momentum-based estimator needs, sampled at a
uniform period ``Ts``: the attitude ``eta = [phi, theta, psi]`` [rad], its rates
``eta_dot`` [rad/s], the linear velocity ``p_dot`` in the world (NED) frame [m/s],
the body torques ``tau_b`` [N m] and the thrust ``u_T`` [N] commanded by the
controller, the mass and inertia the *estimator* uses (the course's model:
1.5 kg, ``I_b = diag(1.2416, 1.2416, 2*1.2416)`` kg m^2) and, when known, the
disturbances that were really applied (world force ``f_e`` [N], body torque
``tau_e`` [N m]) and the plant's true mass.

:func:`load_workspace` reads the course's MATLAB file (five Simulink
"structure with time" variables ``attitude``, ``attitude_vel``, ``linear_vel``,
``tau``, ``thrust``; the file itself is checked and read by
:mod:`~multirotor_lib.experiments.workspace_file`, with :func:`scipy.io.loadmat` only: no pickle,
nothing in the file is executed). Every defect is reported with the name of the variable.

>>> import numpy as np
>>> t = np.arange(5) * 1e-3
>>> zeros = np.zeros((5, 3))
>>> log = FlightLog(t=t, eta=zeros, eta_dot=zeros, p_dot=zeros, tau_b=zeros,
...                 u_T=np.full(5, 14.715), mass=1.5, inertia=COURSE_INERTIA)
>>> log.Ts, log.n_samples
(0.001, 5)
"""
from __future__ import annotations

import dataclasses
import numbers
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from multirotor_lib import config, course
from multirotor_lib.experiments import workspace_file
from multirotor_lib.physics.rotations import SINGULARITY_TOL
from multirotor_lib.physics.dynamics import inertia_matrix
from multirotor_lib.checks import positive_number, real_array

#: The model mass the course's controller and estimator use [kg] (:data:`~multirotor_lib.course.WORKSPACE_MODEL`).
COURSE_MODEL_MASS = course.WORKSPACE_MODEL.mass
#: The plant's true mass in the course's flight [kg] (the estimator should recover it).
COURSE_TRUE_MASS = course.WORKSPACE_TRUE_MASS
#: The course's inertia ``diag(1.2416, 1.2416, 2*1.2416)`` [kg m^2].
COURSE_INERTIA = course.WORKSPACE_MODEL.I_b
#: Sampling period of the course's logs [s].
COURSE_TS = course.WORKSPACE_2024.Ts

#: Disturbances applied from t = 0 in each edition of the homework (:mod:`~multirotor_lib.course`,
#: checked on the files by the tests): constant world force ``f_e`` [N] and body torque ``tau_e`` [N m].
COURSE_EDITIONS = {year: {"f_e": course.workspace_flight(year).f_e, "tau_e": course.workspace_flight(year).tau_e,
                          "true_mass": course.workspace_flight(year).true_mass} for year in course.EDITIONS}

#: The workspace variables and the number of columns each must have.
WORKSPACE_VARIABLES = {"attitude": 3, "attitude_vel": 3, "linear_vel": 3, "tau": 3, "thrust": 1}
_FIELD_OF_VARIABLE = {"attitude": "eta", "attitude_vel": "eta_dot", "linear_vel": "p_dot",
                      "tau": "tau_b", "thrust": "u_T"}

_UNIFORM_RTOL = 1e-6  # allowed relative jitter of the sampling period


def check_time_vector(t, name="t"):
    """Return ``t`` as a float array after checking it is 1-D, finite, increasing and uniform."""
    t = real_array(t, "t")
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"{name} must be a 1-D time vector with at least 2 samples [s], got shape {t.shape}")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise ValueError(f"{name} has a non-finite sample at index {bad[0]}")
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.flatnonzero(dt <= 0)[0])
        raise ValueError(f"{name} must be strictly increasing: {name}[{k + 1}] = {t[k + 1]} "
                         f"follows {name}[{k}] = {t[k]}")
    Ts = (t[-1] - t[0]) / (t.size - 1)
    jitter = np.abs(dt - Ts)
    if np.any(jitter > _UNIFORM_RTOL * Ts):
        k = int(np.argmax(jitter))
        raise ValueError(f"{name} must be uniformly sampled: step {k} is {dt[k]:.6g} s "
                         f"but the mean period is {Ts:.6g} s")
    return t


def _signal(values, name, n, columns):
    values = real_array(values, name)
    expected = (n,) if columns == 1 else (n, columns)
    if columns == 1 and values.shape == (n, 1):
        values = values[:, 0]
    if columns != 1 and values.shape == (columns,):
        values = np.broadcast_to(values, expected)  # a constant, e.g. a constant disturbance
    if values.shape != expected:
        raise ValueError(f"{name} must have shape {expected} to match the {n} time samples, got {values.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(values.reshape(n, -1)), axis=1))
    if bad.size:
        raise ValueError(f"{name} has a non-finite sample at index {bad[0]} (of {n})")
    return np.array(values)  # own, writable copy


@dataclass(frozen=True, eq=False)
class FlightLog:
    """One flight sampled at a uniform period: what the momentum-based estimator reads.

    Shapes: ``t`` (N,) [s]; ``eta``, ``eta_dot``, ``p_dot``, ``tau_b`` (N, 3) in
    [rad], [rad/s], [m/s] (world NED), [N m] (body FRD); ``u_T`` (N,) [N].
    ``mass`` [kg] and ``inertia`` (``I_b``, 3x3 or 3 moments) [kg m^2] are the model the estimator
    uses (the keyword the controllers and the simulator take; ``log.I_b`` is a deprecated alias). Optional
    truths: ``f_e`` world force [N] and ``tau_e`` body torque [N m] really applied
    ((N, 3), or (3,) for a constant), ``true_mass`` of the plant [kg],
    ``p_ddot`` the plant's acceleration [m/s^2] when the simulator knows it.
    """

    t: np.ndarray
    eta: np.ndarray
    eta_dot: np.ndarray
    p_dot: np.ndarray
    tau_b: np.ndarray
    u_T: np.ndarray
    mass: float
    inertia: np.ndarray
    f_e: np.ndarray | None = None
    tau_e: np.ndarray | None = None
    true_mass: float | None = None
    p_ddot: np.ndarray | None = None
    source: str = field(default="")

    def __post_init__(self):
        t = check_time_vector(self.t, "t")
        n = t.size
        put = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731 (frozen dataclass)
        put("t", np.array(t))  # own copies: the log is frozen, the caller's arrays are not
        for name in ("eta", "eta_dot", "p_dot", "tau_b"):
            put(name, _signal(getattr(self, name), name, n, 3))
        put("u_T", _signal(self.u_T, "u_T", n, 1))
        put("mass", positive_number(self.mass, "mass", "kg"))
        put("inertia", np.array(inertia_matrix(self.inertia)))
        for name in ("f_e", "tau_e", "p_ddot"):
            if getattr(self, name) is not None:
                put(name, _signal(getattr(self, name), name, n, 3))
        if self.true_mass is not None:
            put("true_mass", positive_number(self.true_mass, "true_mass", "kg"))
        if np.any(np.abs(np.cos(self.eta[:, 1])) < SINGULARITY_TOL):
            k = int(np.flatnonzero(np.abs(np.cos(self.eta[:, 1])) < SINGULARITY_TOL)[0])
            raise ValueError(f"eta reaches the RPY singularity theta = +-pi/2 at t = {t[k]:.4g} s: "
                             "the RPY momentum model is not defined there")
        for array in (self.t, self.eta, self.eta_dot, self.p_dot, self.tau_b, self.u_T, self.inertia):
            array.flags.writeable = False

    @property
    def I_b(self) -> np.ndarray:
        """Deprecated alias of :attr:`inertia` (the name the controllers and the simulator use)."""
        import warnings
        warnings.warn("FlightLog.I_b is deprecated: use FlightLog.inertia", DeprecationWarning, stacklevel=2)
        return self.inertia

    @property
    def Ts(self) -> float:
        """Sampling period [s]."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def n_samples(self) -> int:
        return int(self.t.size)

    @property
    def disturbances_known(self) -> bool:
        """True when the applied force, torque and the true mass are all recorded."""
        return self.f_e is not None and self.tau_e is not None and self.true_mass is not None

    def __repr__(self):
        return (f"FlightLog({self.source or 'unnamed'}: {self.n_samples} samples, Ts = {self.Ts:g} s, "
                f"model mass {self.mass} kg, disturbances {'known' if self.disturbances_known else 'unknown'})")


# --------------------------------------------------------------------------------------------
# The course workspace
# --------------------------------------------------------------------------------------------

def guess_edition(path):
    """Edition year of a course workspace from its file name ``ws_homework_3_YYYY.mat``, or None.

    Only years listed in :data:`COURSE_EDITIONS` are returned; the file's content is not read.

    >>> guess_edition("/data/ws_homework_3_2025.mat"), guess_edition("my_flight.mat")
    (2025, None)
    """
    match = re.fullmatch(r"ws_homework_3_(\d{4})\.mat", Path(path).name)
    year = int(match.group(1)) if match else None
    return year if year in COURSE_EDITIONS else None


class WorkspaceEditionWarning(UserWarning):
    """A workspace's data and its name (or the edition asked for) tell different editions, or none."""


#: The longest sampling period accepted [s]: a longer one is a time vector in milliseconds or in samples.
MAX_WORKSPACE_TS = 0.1


def _structure_with_time(workspace, name):
    if name not in workspace:
        present = sorted(k for k in workspace if not k.startswith("__"))
        raise ValueError(f"workspace variable {name!r} is missing (found {present}); the course file "
                         f"has {sorted(WORKSPACE_VARIABLES)}, each a Simulink 'structure with time'")
    var = workspace[name]
    try:
        time, values = var.time, var.signals.values
    except AttributeError:
        raise ValueError(f"workspace variable {name!r} is not a Simulink 'structure with time' "
                         f"(needs fields .time and .signals.values)") from None
    for part, array in ((".time", time), (".signals.values", values)):
        if np.iscomplexobj(array):
            imaginary = float(np.max(np.abs(np.imag(array)))) if np.size(array) else 0.0
            raise ValueError(f"workspace variable {name!r}: {part} holds complex numbers (largest imaginary "
                             f"part {imaginary:.3g}); a flight log is real")
    try:
        time = real_array(time, "time")
        values = real_array(values, "values")
    except (TypeError, ValueError):
        raise ValueError(f"workspace variable {name!r}: .time and .signals.values must be numeric") from None
    return np.atleast_1d(time), values


def _check_clock_in_seconds(time, name):
    Ts = (time[-1] - time[0]) / (time.size - 1)
    if Ts > MAX_WORKSPACE_TS:
        raise ValueError(f"{name} has a sampling period of {Ts:.6g} s over {time.size} samples "
                         f"({time[-1] - time[0]:.6g} s): longer than the {MAX_WORKSPACE_TS:g} s this estimator "
                         "can use; is the time in milliseconds or in samples? The loader expects seconds "
                         "(the course's period is 0.001 s)")


def load_workspace(path, *, edition=None, mass=COURSE_MODEL_MASS, inertia=COURSE_INERTIA,
                   max_bytes=workspace_file.MAX_WORKSPACE_BYTES):
    """Read the course workspace (``ws_homework_3_2024.mat``) into a :class:`FlightLog`.

    Uses ``scipy.io.loadmat(path, squeeze_me=True, struct_as_record=False)``, after the file's checks.
    ``edition`` (2024 or 2025, see :func:`guess_edition`) attaches that edition's
    applied disturbances and true mass from :data:`COURSE_EDITIONS`; None leaves
    them unknown; ``"auto"`` takes the edition from the data (:func:`identify_edition`).

    The data are checked against an edition asked for: the hover residual at the end of the flight
    equals the applied wrench, which differs between the editions. When the data are another
    edition's flight, a ``WorkspaceError`` says which: attaching the wrong truths would make
    every comparison after it fail with physics messages that point nowhere near the cause (a
    renamed or mixed-up file), so it is stopped here, where the cause is known. When the data match
    no edition (another flight, or not hovering at its end), a :class:`WorkspaceEditionWarning`
    says so and the truths asked for are attached. With ``"auto"`` the data's edition is used, and a
    name telling another one (``ws_homework_3_2025.mat`` holding the 2024 flight) is a warning: the
    data decide; a flight matching no edition gets the edition its name tells, or no truths
    (either with a warning). ``mass`` and ``inertia`` are the estimator's model (the course's by
    default). ``max_bytes`` bounds the file's size and its data once decompressed (default
    :data:`~multirotor_lib.experiments.workspace_file.MAX_WORKSPACE_BYTES`, 64 MiB): a larger file is
    refused before it is read.

    Every failure is one of four exceptions, whose message names the file and the cause:
    FileNotFoundError (nothing there, a dangling link), PermissionError (with the
    operating system's reason), IsADirectoryError (a folder), ValueError (an empty,
    truncated, corrupt, oversized or v7.3 file; a missing variable, mismatched lengths,
    complex samples, a time vector that is not uniform, increasing and in seconds, or a
    non-finite sample, each named). They are the subclasses of
    :mod:`~multirotor_lib.experiments.workspace_file` (``WorkspaceNotFoundError``,
    ``WorkspacePermissionError``, ``WorkspaceIsADirectoryError`` and ``WorkspaceError``, which
    Jupyter shows as their one-line message): the file is read by
    :func:`~multirotor_lib.experiments.workspace_file.read_workspace_file`.

    >>> load_workspace("/nonexistent/ws_homework_3_2O25.mat")
    Traceback (most recent call last):
        ...
    multirotor_lib.experiments.workspace_file.WorkspaceNotFoundError: course workspace '/nonexistent/ws_homework_3_2O25.mat' does not exist (nor does its folder '/nonexistent')
    """
    if edition is not None and edition != "auto" and edition not in COURSE_EDITIONS:
        raise ValueError(f"edition must be one of {sorted(COURSE_EDITIONS)}, 'auto' or None, got {edition!r}")
    workspace = workspace_file.read_workspace_file(path, max_bytes=max_bytes)
    path = Path(path)
    try:
        return _workspace_log(workspace, path, edition, mass, inertia)
    except workspace_file.WorkspaceError:
        raise
    except ValueError as err:
        raise workspace_file.WorkspaceError(f"{path.name}: {err}") from None


def _workspace_log(workspace, path, edition, mass, inertia):
    signals, reference = {}, None
    for name, columns in WORKSPACE_VARIABLES.items():
        time, values = _structure_with_time(workspace, name)
        time = check_time_vector(time, f"{name}.time")
        if reference is None:
            _check_clock_in_seconds(time, f"{name}.time")
            reference = (name, time)
        elif time.shape != reference[1].shape:
            raise ValueError(f"{name!r} has {time.size} samples but {reference[0]!r} has {reference[1].size}")
        elif not np.allclose(time, reference[1], rtol=0, atol=_UNIFORM_RTOL * (time[1] - time[0])):
            raise ValueError(f"{name}.time differs from {reference[0]}.time: the variables must share one clock")
        if values.shape[:1] != time.shape:
            raise ValueError(f"{name}.signals.values has {values.shape[0] if values.ndim else 1} rows "
                             f"but {name}.time has {time.size} samples")
        try:
            signals[_FIELD_OF_VARIABLE[name]] = _signal(values, f"{name}.signals.values", time.size, columns)
        except ValueError as err:
            raise ValueError(f"workspace variable {name!r}: {err}") from None

    log = FlightLog(t=reference[1], mass=mass, inertia=inertia, source=f"course workspace {path.name}", **signals)
    if edition is None:
        return log
    found, hover = identify_edition(log)
    named = guess_edition(path)
    seen = (f"its hover residual at the end of the flight is [{_wrench_text(hover)}] N, N m (world force, "
            f"eta-space torque); {_published_text()}")
    if edition == "auto":
        if found is None and named is None:
            warnings.warn(f"{path.name}: the data match the applied wrench of no edition ({seen}): loaded "
                          "without the applied disturbances and true mass; pass edition=... to attach an "
                          "edition's", WorkspaceEditionWarning, stacklevel=4)
            return log
        if found is None:
            edition = named          # nothing in the data contradicts the name: it is the best evidence
        elif named is not None and named != found:
            warnings.warn(f"{path.name}: the name says the {named} edition, but the data are the {found} "
                          f"edition's flight ({seen}): analysed as the {found} edition. To choose yourself: "
                          f"load_workspace(path, edition={found}) or edition=None (no truths); renaming the file "
                          f"ws_homework_3_{found}.mat silences this", WorkspaceEditionWarning, stacklevel=4)
        if found is not None:
            edition = found
    if found is None:
        warnings.warn(f"{path.name}: the data match the applied wrench of no edition ({seen}): the {edition} "
                      "edition's truths are attached, but may not be this flight's",
                      WorkspaceEditionWarning, stacklevel=4)
    elif found != edition:
        raise workspace_file.WorkspaceError(
            f"{path.name}: edition={edition} was asked for, but the data are the {found} edition's flight ({seen}); "
            f"load it with edition={found} (or 'auto'), or edition=None for no truths")
    label = f"course workspace {path.name} ({edition} edition" + (
        f", from its data; its name says {named})" if named not in (None, edition) else ")")
    return dataclasses.replace(log, source=label, **_truths(edition))


#: How close [N, N m] the hover residual must come to an edition's applied wrench, on every channel, for the
#: data to be that edition's (the editions differ by 0.5 N and 0.6 N m; the course files match to 1e-3).
EDITION_TOLERANCE = 0.05
#: The end of the flight whose residual is compared [s] (the course's flights hover from about 20 s).
_HOVER_WINDOW = 5.0


def _truths(edition):
    conditions = COURSE_EDITIONS[edition]
    return {"f_e": np.asarray(conditions["f_e"]), "tau_e": np.asarray(conditions["tau_e"]),
            "true_mass": conditions["true_mass"]}


def _wrench_text(w):
    return ", ".join(f"{x:.3g}" for x in np.asarray(w) + 0.0)


def _published_text():
    return "applied: " + "; ".join(f"{year}: f_e = [{_wrench_text(c['f_e'])}] N, tau_e = [{_wrench_text(c['tau_e'])}] "
                                   "N m" for year, c in COURSE_EDITIONS.items())


def identify_edition(log):
    """``(edition, hover)``: which edition's flight ``log`` holds, from its data, and the residual that says so.

    Once the vehicle hovers, the momentum residual ``(q(k+1) - q(k))/Ts - L(k)`` (the wrench the
    estimator low-passes, :func:`~multirotor_lib.physics.estimation.momentum_residual`) equals the applied
    wrench plus the mass error's force, :func:`~multirotor_lib.physics.estimation.disturbance_wrench` of the
    edition's truths. ``hover`` (6,) is the residual's median over the last 5 s [N, N m]; the
    edition is the one whose wrench it matches within :data:`EDITION_TOLERANCE` on every channel,
    else None (another flight, or one not hovering at its end).
    """
    from multirotor_lib.physics.estimation import disturbance_wrench, momentum_residual, momentum_terms

    n = int(min(max(2, round(_HOVER_WINDOW / log.Ts)), log.n_samples - 1))
    residual = momentum_residual(*momentum_terms(log), log.Ts)[-n:]
    hover = np.median(residual, axis=0)
    if np.percentile(np.abs(residual - hover), 95) > EDITION_TOLERANCE:
        return None, hover                            # not hovering: nothing to compare
    for year in COURSE_EDITIONS:
        expected = np.median(disturbance_wrench(dataclasses.replace(log, **_truths(year)))[-n - 1:-1], axis=0)
        if np.max(np.abs(hover - expected)) <= EDITION_TOLERANCE:
            return year, hover
    return None, hover


#: The environment variable naming the course workspace notebook 04 analyses.
WORKSPACE_VARIABLE = config.WORKSPACE_VARIABLE


def exercise_flight(workspace=None, *, max_bytes=workspace_file.MAX_WORKSPACE_BYTES):
    """The flight notebook 04 analyses: the course workspace if one is named, else the synthetic flight.

    The path comes from the environment variable ``MULTIROTOR_WORKSPACE`` when it is set
    (and not blank, :func:`~multirotor_lib.config.named_workspace`), else from ``workspace``
    (the notebook's parameter cell). Only when neither names a path is the project's
    :func:`synthetic_flight` used. A named path is read by :func:`load_workspace` with
    ``edition="auto"``: the edition comes from the data (:func:`identify_edition`), and a file
    name telling another edition is a :class:`WorkspaceEditionWarning` (the notebook then runs on
    what the file holds and says which edition that is, instead of failing seven asserts against
    the other edition's truths); a missing, unreadable or corrupt file raises
    its error, with the path's origin, and never falls back to the synthetic flight; Jupyter
    shows it as one line.
    """
    import os

    from_environment = config.named_workspace()
    if from_environment is not None:
        candidate, origin = from_environment, f"path from ${WORKSPACE_VARIABLE}; unset it for the synthetic flight"
    elif workspace is not None and str(workspace).strip():
        candidate, origin = workspace, "path from the workspace argument; None gives the synthetic flight"
    else:
        return synthetic_flight()
    if not isinstance(candidate, (str, os.PathLike)):
        raise TypeError(f"workspace must be None or a file path (str or pathlib.Path), got {type(candidate).__name__}")
    path = Path(candidate).expanduser()
    try:
        return load_workspace(path, edition="auto", max_bytes=max_bytes)
    except (workspace_file.WorkspaceNotFoundError, workspace_file.WorkspacePermissionError,
            workspace_file.WorkspaceIsADirectoryError, workspace_file.WorkspaceError) as err:
        raise type(err)(f"{err}; {origin}") from None


# --------------------------------------------------------------------------------------------
# The project's own flight
# --------------------------------------------------------------------------------------------

def sinusoidal_wrench(*, mean, amplitude, frequency):
    """A time-varying disturbance ``mean + amplitude sin(2 pi frequency t)`` per channel, for :func:`synthetic_flight`.

    ``mean``, ``amplitude`` (6,) as ``[f_e world N, tau_e body N m]``; ``frequency`` [Hz], scalar or (6,).
    Returns a function ``t (N,) -> (N, 6)``.

    >>> gust = sinusoidal_wrench(mean=[0.5, 0.5, 0, 0, 0, 0.2], amplitude=[0.3, 0, 0, 0, 0, 0], frequency=0.25)
    >>> gust(np.array([0.0, 1.0]))[:, 0]
    array([0.5, 0.8])
    """
    mean = _signal(mean, "mean", 1, 6)[0] if np.ndim(mean) == 1 else None
    amplitude = real_array(amplitude, "amplitude")
    frequency = np.broadcast_to(real_array(frequency, "frequency"), (6,)).copy()
    if mean is None or amplitude.shape != (6,) or not np.all(np.isfinite(amplitude)):
        raise ValueError("mean and amplitude must be 6-vectors [f_e (world, N), tau_e (body, N m)]")
    if not np.all(np.isfinite(frequency)) or np.any(frequency < 0):
        raise ValueError(f"frequency must be non-negative [Hz], got {frequency}")

    def wrench(t):
        t = real_array(t, "t")
        return mean + amplitude * np.sin(2 * np.pi * frequency * t[:, None])

    return wrench


def synthetic_flight(*, edition=2024, wrench=None, t_final=None, Ts=COURSE_TS,
                     model_mass=COURSE_MODEL_MASS, true_mass=COURSE_TRUE_MASS, inertia=COURSE_INERTIA):
    """Exercise 4's flight flown by the project's simulator, as a :class:`FlightLog` with its truths.

    The course's conditions (COURSE.md, exercise 4): the 7th-order rest-to-rest
    path (0, 0, -1) -> (1, 1, -4) m in 20 s at constant yaw 0, then hover to
    ``t_final``; a controller (the geometric one in the course template's
    discrete form, exercise 5, with the seed's gains) that believes the mass
    is ``model_mass`` = 1.5 kg while the plant has
    ``true_mass`` = 1.25 kg; ``I_b = diag(1.2416, 1.2416, 2*1.2416)``. The
    estimator is given the controller's model (1.5 kg), as in the course.

    ``wrench``: None for the ``edition``'s constant disturbances from t = 0
    (2024: 0.5 N on world x and y, 0.2 N m about body yaw); a (6,) constant
    ``[f_e world N, tau_e body N m]``; or a function ``t (N,) -> (N, 6)`` such
    as :func:`sinusoidal_wrench`. ``t_final`` [s]: None for the edition's (30 s). The course's own flight used a passivity-based
    controller with the estimate fed back, so the transients differ; the
    steady state the estimator must reach does not depend on the controller.
    """
    from multirotor_lib.controllers.geometric import GeometricController
    from multirotor_lib.physics.planning import course_trajectory
    from multirotor_lib.sim.simulation import Plant, simulate

    if edition not in COURSE_EDITIONS:
        raise ValueError(f"edition must be one of {sorted(COURSE_EDITIONS)}, got {edition!r}")
    model_mass = positive_number(model_mass, "model_mass", "kg")
    true_mass = positive_number(true_mass, "true_mass", "kg")
    inertia = inertia_matrix(inertia)
    if wrench is None:
        conditions = COURSE_EDITIONS[edition]
        wrench = np.concatenate([conditions["f_e"], conditions["tau_e"]])
        label = f"{edition} edition's constant disturbances"
    elif callable(wrench):
        label = "a time-varying disturbance"
    else:
        wrench = real_array(wrench, "wrench")
        if wrench.shape != (6,) or not np.all(np.isfinite(wrench)):
            raise ValueError(f"wrench must be None, a finite (6,) [f_e, tau_e] or a function of t, got shape {wrench.shape}")
        label = "a constant disturbance"
    facts = course.workspace_flight(edition)
    plan = course_trajectory(facts.trajectory)
    t_final = facts.t_final if t_final is None else t_final
    controller = GeometricController.course_template(mode="template", mass=model_mass, inertia=inertia)
    result = simulate(controller, plan, t_final=t_final, Ts=Ts, plant=Plant(mass=true_mass, inertia=inertia),
                      wrench=wrench)
    if not result.completed:
        raise RuntimeError(f"the synthetic flight stopped at t = {result.t[-1]:.3f} s: {result.reason}")
    return from_simulation(result, mass=model_mass, inertia=inertia, with_truth=True,
                           source=f"synthetic flight (project simulator, {label})")


def from_simulation(result, *, mass=None, inertia=None, inputs="applied", with_truth=False, source="simulated flight"):
    """The :class:`FlightLog` of a :class:`~multirotor_lib.sim.result.SimulationResult`.

    ``mass``, ``inertia``: the model the estimator assumes (default: the plant's). ``inputs``:
    ``"applied"`` logs the thrust and torques the plant received, ``"commanded"`` those the
    controller asked for (what an on-board estimator knows: then an aerodynamic effect of the
    rotors appears as an external wrench). ``with_truth`` also records the applied external
    wrench, the plant mass and the acceleration, so estimates can be compared with the truth.
    """
    if inputs not in ("applied", "commanded"):
        raise ValueError(f"inputs must be 'applied' or 'commanded', got {inputs!r}")
    u_T, tau_b = (result.u_T_applied, result.tau_applied) if inputs == "applied" else (result.u_T, result.tau)
    truths = dict(f_e=result.f_e, tau_e=result.tau_e, true_mass=result.mass, p_ddot=result.a) if with_truth else {}
    return FlightLog(t=result.t, eta=result.eta, eta_dot=result.eta_dot, p_dot=result.v, tau_b=tau_b, u_T=u_T,
                     mass=result.mass if mass is None else mass, inertia=result.inertia if inertia is None else inertia,
                     source=source, **truths)


# --------------------------------------------------------------------------------------------
# Measurement noise
# --------------------------------------------------------------------------------------------

#: Default noise levels of :func:`with_measurement_noise` (standard deviations per 1 ms sample):
#: 0.02 m/s on the world velocity (a motion-capture or GNSS/INS velocity estimate) and
#: 0.005 rad/s (0.29 deg/s) on the attitude rates (a MEMS gyroscope read at 1 kHz).
VELOCITY_NOISE_STD = 0.02
RATE_NOISE_STD = 0.005


def with_measurement_noise(log, *, p_dot_std=VELOCITY_NOISE_STD, eta_dot_std=RATE_NOISE_STD, seed=0):
    """A copy of ``log`` whose velocities ``p_dot`` [m/s] and attitude rates ``eta_dot`` [rad/s] carry white
    Gaussian noise of standard deviations ``p_dot_std`` and ``eta_dot_std`` (per sample), drawn from
    ``numpy.random.default_rng(seed)`` (same seed, same noise). Everything else, the recorded truths
    included, is kept, so :func:`~multirotor_lib.physics.estimation.disturbance_wrench` is unchanged.

    >>> t = np.arange(1001) * 1e-3
    >>> zeros = np.zeros((1001, 3))
    >>> quiet = FlightLog(t=t, eta=zeros, eta_dot=zeros, p_dot=zeros, tau_b=zeros,
    ...                   u_T=np.full(1001, 14.715), mass=1.5, inertia=COURSE_INERTIA)
    >>> noisy = with_measurement_noise(quiet, p_dot_std=0.02, eta_dot_std=0.0, seed=1)
    >>> round(float(noisy.p_dot.std()), 3), float(np.abs(noisy.eta_dot).max())
    (0.02, 0.0)
    >>> bool(np.array_equal(noisy.p_dot, with_measurement_noise(quiet, p_dot_std=0.02, seed=1).p_dot))
    True
    """
    import dataclasses

    for name, value in (("p_dot_std", p_dot_std), ("eta_dot_std", eta_dot_std)):
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not (0.0 <= value < np.inf):
            raise ValueError(f"{name} must be a finite standard deviation >= 0, got {value!r}")
    if not isinstance(log, FlightLog):
        raise TypeError(f"log must be a FlightLog, got {type(log).__name__}")
    rng = np.random.default_rng(seed)
    p_noise = rng.normal(0.0, 1.0, log.p_dot.shape) * float(p_dot_std)
    rate_noise = rng.normal(0.0, 1.0, log.eta_dot.shape) * float(eta_dot_std)
    label = (f"{log.source or 'flight'} + white noise ({p_dot_std:g} m/s on p_dot, {eta_dot_std:g} rad/s on "
             f"eta_dot, seed {seed})")
    return dataclasses.replace(log, p_dot=log.p_dot + p_noise, eta_dot=log.eta_dot + rate_noise, source=label)

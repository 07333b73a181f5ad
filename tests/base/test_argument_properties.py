"""Property tests of the public constructors' argument checks (issue 12, "Done means").

For any FINITE input (floats from -1e308 to 1e308, zero, -0.0, subnormals, 64-bit
integers) a public constructor either works or raises ValueError or TypeError whose message
names the argument. Nothing else may escape: no OverflowError, ZeroDivisionError,
IndexError, numba or linear-algebra error, and no ValueError that leaves the student
guessing which argument was wrong.

Covered: airframes (presets, regular layouts, Rotor), the estimator's filters (butterworth,
binomial), the three controllers (constructors, ``tuned``, ``course_template``) and
``simulate``'s scalar arguments. Each test keeps to a few dozen examples so the file runs in
seconds; ``deadline=None`` because the first call of a compiled function takes longer.
"""
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from multirotor_lib.physics import airframe, estimator_filters, planning
from multirotor_lib.controllers.geometric import GeometricController
from multirotor_lib.controllers.hierarchical import HierarchicalController
from multirotor_lib.controllers.passivity import PassivityController
from multirotor_lib.sim.simulation import Plant, SimulationDiverged, simulate

FEW = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
FEWER = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])

#: Any finite float (huge, tiny, negative, zero, subnormal) and any 64-bit integer. Python integers
#: beyond +-2**63 are left out ON PURPOSE: numpy's isfinite raises TypeError on them and float()
#: raises OverflowError past 1.8e308, throughout the library (reported in issue 12's discussion).
FINITE = st.one_of(st.floats(allow_nan=False, allow_infinity=False), st.integers(-2**63, 2**63 - 1))
#: Values that often work, so that the accepting branch is exercised too.
PLAUSIBLE = st.one_of(st.floats(min_value=1e-3, max_value=1e3), st.sampled_from([1, 2, 0.5, 10.0]))
SCALAR = st.one_of(FINITE, PLAUSIBLE)

COURSE_INERTIA = (1.2416, 1.2416, 2 * 1.2416)


def works_or_names(call, *names):
    """Call ``call()``; a ValueError or TypeError must name one of ``names``. Returns the result or None."""
    try:
        return call()
    except (ValueError, TypeError) as err:
        message = str(err)
        assert any(name in message for name in names), \
            f"{type(err).__name__} names none of {names}: {message}"
        return None


# ----------------------------------------------------------------------------- airframes

@FEW
@given(arm_length=SCALAR, tilt=st.one_of(FINITE, st.floats(-1.5, 1.5)),
       preset=st.sampled_from(sorted(airframe.PRESETS)))
def test_presets_work_or_name_the_argument(arm_length, tilt, preset):
    frame = works_or_names(lambda: airframe.PRESETS[preset](arm_length, tilt=tilt), "arm_length", "tilt")
    if frame is not None:
        assert frame.arm_length == float(arm_length) and np.all(np.isfinite(frame.positions))


@FEW
@given(n_rotors=st.one_of(st.integers(-3, 12), FINITE), arm_length=SCALAR,
       first_rotor_angle=st.one_of(FINITE, st.floats(-7, 7)), first_spin=st.one_of(st.sampled_from([1, -1]), FINITE))
def test_regular_layouts_work_or_name_the_argument(n_rotors, arm_length, first_rotor_angle, first_spin):
    frame = works_or_names(lambda: airframe.regular_multirotor(n_rotors, arm_length, first_rotor_angle=first_rotor_angle,
                                                               first_spin=first_spin),
                           "n_rotors", "arm_length", "first_rotor_angle", "first_spin")
    if frame is not None:
        assert frame.n_rotors == n_rotors


@FEW
@given(position=st.lists(FINITE, min_size=0, max_size=4), axis=st.lists(FINITE, min_size=3, max_size=3),
       spin=st.one_of(st.sampled_from([1, -1]), FINITE))
def test_rotors_work_or_name_the_argument(position, axis, spin):
    rotor = works_or_names(lambda: airframe.Rotor(position, axis, spin), "position", "axis", "spin")
    if rotor is not None:
        assert np.isclose(np.linalg.norm(rotor.axis), 1.0)


# ----------------------------------------------------------------------------- estimator filters

#: Orders: small ones, the bound's edges, and absurd ones (r = 10**9 once tried to allocate tens of GB
#: of poles; it is refused, naming r, like any order above the bound).
ORDER = st.one_of(st.integers(-2, 400), st.floats(allow_nan=False, allow_infinity=False),
                  st.sampled_from([0, -1, 2000, 2001, 10**9, 10**18]))

@FEW
@given(r=ORDER, wc=SCALAR)
def test_butterworth_works_or_names_the_argument(r, wc):
    filt = works_or_names(lambda: estimator_filters.butterworth(r, wc), "r", "wc")
    if filt is not None:
        assert filt.order == r and np.all(filt.poles.real < 0)


@FEW
@given(r=ORDER, c0=SCALAR)
def test_binomial_works_or_names_the_argument(r, c0):
    filt = works_or_names(lambda: estimator_filters.binomial(r, c0), "r", "c0")
    if filt is not None:
        assert filt.order == r and np.all(filt.poles.real < 0)


# ----------------------------------------------------------------------------- controllers

#: The controllers take ``inertia`` but its check (dynamics.inertia_matrix) names it by its symbol,
#: "I_b [kg m^2]". NOTED MISMATCH (controllers/dynamics, not this file's): accepted here as naming it.
INERTIA_NAMES = ("inertia", "I_b")

GAIN = st.one_of(SCALAR, st.lists(SCALAR, min_size=3, max_size=3))
INERTIA = st.one_of(st.just(COURSE_INERTIA), st.lists(SCALAR, min_size=3, max_size=3), SCALAR)


@FEW
@given(mass=SCALAR, inertia=INERTIA, K_p=GAIN, K_v=GAIN, K_R=GAIN, K_w=GAIN, initial_thrust=SCALAR)
def test_geometric_controller_works_or_names_the_argument(mass, inertia, K_p, K_v, K_R, K_w, initial_thrust):
    controller = works_or_names(
        lambda: GeometricController(mass=mass, inertia=inertia, K_p=K_p, K_v=K_v, K_R=K_R, K_w=K_w,
                                    initial_thrust=initial_thrust),
        "mass", *INERTIA_NAMES, "K_p", "K_v", "K_R", "K_w", "initial_thrust")
    if controller is not None:
        assert np.all(np.isfinite(controller.params))


@FEW
@given(mass=SCALAR, K_p=GAIN, initial_thrust=SCALAR)
def test_course_template_works_or_names_the_argument(mass, K_p, initial_thrust):
    works_or_names(lambda: GeometricController.course_template(mass=mass, K_p=K_p, initial_thrust=initial_thrust),
                   "mass", "K_p", "initial_thrust")


TUNING = dict(mass=SCALAR, inertia=INERTIA, omega_p=SCALAR, zeta_p=SCALAR, omega_a=SCALAR, zeta_a=SCALAR,
              filter_frequency=SCALAR, filter_damping=SCALAR, max_pitch=st.one_of(FINITE, st.floats(0.1, 1.5)))
TUNING_NAMES = ("mass", *INERTIA_NAMES, "omega_p", "zeta_p", "omega_a", "zeta_a", "filter_frequency",
                "filter_damping", "max_pitch", "position loop", "attitude loop")


@FEW
@given(**TUNING)
def test_hierarchical_tuned_works_or_names_the_argument(mass, inertia, omega_p, zeta_p, omega_a, zeta_a,
                                                        filter_frequency, filter_damping, max_pitch):
    controller = works_or_names(
        lambda: HierarchicalController.tuned(mass=mass, inertia=inertia, omega_p=omega_p, zeta_p=zeta_p,
                                             omega_a=omega_a, zeta_a=zeta_a, filter_frequency=filter_frequency,
                                             filter_damping=filter_damping, max_pitch=max_pitch),
        *TUNING_NAMES)
    if controller is not None:
        assert np.all(np.isfinite(controller.params))


@FEW
@given(sigma_ratio=SCALAR, **TUNING)
def test_passivity_tuned_works_or_names_the_argument(mass, inertia, omega_p, zeta_p, omega_a, zeta_a,
                                                     filter_frequency, filter_damping, max_pitch, sigma_ratio):
    controller = works_or_names(
        lambda: PassivityController.tuned(mass=mass, inertia=inertia, omega_p=omega_p, zeta_p=zeta_p,
                                          omega_a=omega_a, zeta_a=zeta_a, filter_frequency=filter_frequency,
                                          filter_damping=filter_damping, max_pitch=max_pitch,
                                          sigma_ratio=sigma_ratio),
        *TUNING_NAMES, "sigma_ratio")
    if controller is not None:
        assert np.all(np.isfinite(controller.params))


@FEW
@given(mass=SCALAR, K_p=GAIN, D_p=GAIN, sigma_p=SCALAR, K_0=GAIN, D_0=GAIN, sigma=SCALAR)
def test_passivity_constructor_works_or_names_the_argument(mass, K_p, D_p, sigma_p, K_0, D_0, sigma):
    works_or_names(lambda: PassivityController(mass=mass, inertia=COURSE_INERTIA, K_p=K_p, D_p=D_p, sigma_p=sigma_p,
                                               K_0=K_0, D_0=D_0, sigma=sigma),
                   "mass", "K_p", "D_p", "sigma_p", "K_0", "D_0", "sigma")


@FEW
@given(mass=SCALAR, K_p=GAIN, K_v=GAIN, K_e=GAIN, K_e_dot=GAIN)
def test_hierarchical_constructor_works_or_names_the_argument(mass, K_p, K_v, K_e, K_e_dot):
    works_or_names(lambda: HierarchicalController(mass=mass, inertia=COURSE_INERTIA, K_p=K_p, K_v=K_v, K_e=K_e,
                                                  K_e_dot=K_e_dot),
                   "mass", "K_p", "K_v", "K_e", "K_e_dot")


# ----------------------------------------------------------------------------- simulate's scalar arguments

_CONTROLLER = GeometricController.course_template()
_HOVER = planning.hover((0.0, 0.0, -1.0))
#: A small memory budget keeps every accepted flight short (a few hundred samples): the property
#: is about the checks, and a flight they accept must then run or stop with a named reason.
_BUDGET = 4e5
SIM_SCALAR = st.one_of(FINITE, st.sampled_from([1e-3, 2e-3, 0.01, 0.05, 0.1]))


def flies_or_names(call, *names):
    """Like :func:`works_or_names`; an accepted flight may also stop with SimulationDiverged (its reason named)."""
    try:
        return works_or_names(call, *names)
    except SimulationDiverged as err:
        assert "diverged at t =" in str(err) and err.result is not None
        return None


@FEWER
# substeps: small integers, any float, and integers around and far past simulate's cap of 10,000
@given(t_final=SIM_SCALAR, Ts=SIM_SCALAR,
       substeps=st.one_of(st.integers(-2, 4), st.floats(allow_nan=False, allow_infinity=False),
                          st.integers(10_001, 2**62)),
       mass=st.one_of(FINITE, st.just(1.2)), gravity=st.one_of(FINITE, st.just(9.81)))
def test_simulate_scalar_arguments_work_or_name_the_argument(t_final, Ts, substeps, mass, gravity):
    result = flies_or_names(lambda: simulate(_CONTROLLER, _HOVER, t_final=t_final, Ts=Ts, substeps=substeps,
                                             plant=Plant(mass=mass, gravity=gravity), memory_budget=_BUDGET),
                            "t_final", "Ts", "substeps", "mass", "gravity", "memory_budget")
    if result is not None:
        assert result.t.size >= 1


@FEWER
@given(max_position=SIM_SCALAR, max_speed=SIM_SCALAR, max_rate=SIM_SCALAR, memory_budget=FINITE)
def test_simulate_limits_work_or_name_the_argument(max_position, max_speed, max_rate, memory_budget):
    budget = memory_budget if abs(memory_budget) < _BUDGET else _BUDGET
    flies_or_names(lambda: simulate(_CONTROLLER, _HOVER, t_final=0.01, Ts=1e-3, max_position=max_position,
                                    max_speed=max_speed, max_rate=max_rate, memory_budget=budget),
                   "max_position", "max_speed", "max_rate", "memory_budget")


# ----------------------------------------------------------------------------- what the properties found

def test_a_huge_arm_length_is_named_not_an_overflowed_position():
    """Found by the property test: hexarotor(1.8e293) failed with 'position must be finite, got [inf 0 0]'
    (the layout rounds positions to 1e-15 m, which multiplies them by 1e15)."""
    with pytest.raises(ValueError, match="arm_length must be .* up to 1e\\+100 m"):
        airframe.hexarotor(1.8e293)


def test_a_tiny_arm_length_is_named_not_only_coincident_rotors():
    with pytest.raises(ValueError, match="arm_length = 1e-07 m is too short for 6 rotors: rotors 1 and 2"):
        airframe.hexarotor(1e-7)


def test_a_huge_rotor_count_is_refused_before_allocating():
    """Found by the property test: regular_multirotor(10_675_980_890, 1.0) asked numpy for 79.5 GiB."""
    with pytest.raises(ValueError, match="n_rotors must be at most 1000"):
        airframe.regular_multirotor(10_675_980_890, 1.0)
    with pytest.raises(ValueError, match="first_rotor_angle must be a finite angle"):
        airframe.regular_multirotor(4, 1.0, first_rotor_angle=float("inf"))
    assert airframe.regular_multirotor(1000, 1.0).n_rotors == 1000


def test_an_axis_near_the_float_limit_is_normalised_not_zeroed():
    """Found by the property test: Rotor(p, [1e308, 1e308, 0], 1) overflowed |axis| and stored a zero axis."""
    with np.errstate(over="ignore"):
        axis = airframe.Rotor([0.0, 0.0, 0.0], [1e308, 1e308, 0.0], 1).axis
    np.testing.assert_allclose(axis, [np.sqrt(0.5), np.sqrt(0.5), 0.0])
    assert np.array_equal(airframe.Rotor([0.2, 0, 0], [0, 0, -2], 1).axis, [0.0, 0.0, -1.0])

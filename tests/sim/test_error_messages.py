"""Issue 26, defects 6 and 8: each bad input of the sweep raises an error naming the argument and what
was expected, and a kernel's run-time indices are documented as unchecked (and the error says so)."""
import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from multirotor_lib import protocol
from multirotor_lib.physics import planning
from multirotor_lib.sim import simulation
from multirotor_lib.sim.simulation import ControllerError, SimulationDiverged

REFERENCE = planning.hover((0.0, 0.0, -1.0))
PLANT = dict(mass=1.2, inertia=(1.0, 1.0, 2.0))
FLIGHT = dict(t_final=0.01, plant=simulation.Plant(**PLANT))


def hover(t, state, reference):
    return [1.2 * 9.81, 0.0, 0.0, 0.0]


def _run_isolated(source):
    """Run ``source`` in a fresh interpreter: a crash there is a signal, not a failed test process."""
    return subprocess.run([sys.executable, "-c", textwrap.dedent(source)], capture_output=True, text=True,
                          timeout=300)


def test_compiled_function_returning_a_column_is_a_type_error_naming_the_command():
    source = """
        import numpy as np
        from multirotor_lib.physics import planning; from multirotor_lib.sim import simulation
        def column(t, state, reference):
            return np.array([[11.0], [0], [0], [0]])
        try:
            simulation.simulate(column, planning.hover((0.0, 0.0, -1.0)), compile=True, t_final=0.01,
                                plant=simulation.Plant(mass=1.2, inertia=(1.0, 1.0, 2.0)))
        except TypeError as error:
            print("TypeError:", error)
        """
    done = _run_isolated(source)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "TypeError: controller function column does not compile" in done.stdout
    assert "flat sequence or 1-D array of 4 real numbers" in done.stdout


def test_compiled_function_returning_a_ragged_list_is_explained():
    def ragged(t, state, reference):
        return [1.0, [0, 0], 0, 0]
    with pytest.raises(TypeError, match="controller function ragged does not compile.*ragged lists"):
        simulation.simulate(ragged, REFERENCE, compile=True, **FLIGHT)


def test_compiled_function_that_only_raises_is_said_to_return_no_command():
    def refuses(t, state, reference):
        raise ValueError("not yet written")
    with pytest.raises(TypeError, match="refuses never returns a command.*4 real numbers"):
        simulation.simulate(refuses, REFERENCE, compile=True, **FLIGHT)


def test_reference_whose_sample_returns_garbage_is_named():
    class Garbage:
        def sample(self, t):
            return 42
    with pytest.raises(TypeError, match=r"reference.sample\(t\) must return a sampled reference.*got int 42"):
        simulation.simulate(hover, Garbage(), **FLIGHT)


def test_self_recursive_controller_gives_one_short_message():
    def flies_itself(t, state, reference):
        return simulation.simulate(flies_itself, REFERENCE, **FLIGHT).u_cmd[-1]
    with pytest.raises(ControllerError) as caught:
        simulation.simulate(flies_itself, REFERENCE, **FLIGHT)
    message = str(caught.value)
    assert len(message) < 600, message
    assert "recursion limit" in message and "simulate() with itself" in message


def test_nested_flight_failure_names_its_innermost_cause_once():
    def inner(t, state, reference):
        raise KeyError("gain")

    def outer(t, state, reference):
        return simulation.simulate(inner, REFERENCE, **FLIGHT).u_cmd[-1]
    with pytest.raises(ControllerError, match=r"a flight it started \(1 level down\) failed: KeyError"):
        simulation.simulate(outer, REFERENCE, **FLIGHT)


@pytest.mark.parametrize("name", ["jit", "compile"])
@pytest.mark.parametrize("value", ["no", 0, "True"])
def test_flags_of_simulate_must_be_bools(name, value):
    with pytest.raises(TypeError, match=f"{name} must be True or False"):
        simulation.simulate(hover, REFERENCE, **FLIGHT, **{name: value})


@pytest.mark.parametrize("gravity, error", [(float("nan"), ValueError), (float("inf"), ValueError),
                                            ((0, 0, 9.81), TypeError)])
def test_gravity_must_be_a_finite_number(gravity, error):
    with pytest.raises(error, match=r"gravity must be a finite number \[m/s\^2\]"):
        simulation.simulate(hover, REFERENCE, t_final=0.01, plant=simulation.Plant(**PLANT, gravity=gravity))


_PLANT_TEXT = "plant=simulation.Plant({}=...) (mass [kg], inertia [kg m^2], gravity [m/s^2])"
_HOOK_TEXT = ("rotor_hook=protocol.RotorHook(rotor_positions, allocation, rotor_gain, rotor_gain_params), or "
              "rotor_hook=aero.rotor_hook(airframe, gain, kappa=...) near a surface")


@pytest.mark.parametrize("keyword, replacement", [
    *((name, _PLANT_TEXT.format(name)) for name in ("mass", "inertia", "gravity")),
    *((name, _HOOK_TEXT) for name in ("rotor_positions", "allocation", "rotor_gain", "rotor_gain_params"))])
def test_a_keyword_simulate_no_longer_takes_says_what_replaced_it(keyword, replacement):
    # issue 27: the plant's and the rotor hook's keywords became Plant and RotorHook
    with pytest.raises(TypeError, match=re.escape(f"simulate() no longer takes {keyword}=: pass {replacement}")):
        simulation.simulate(hover, REFERENCE, **FLIGHT, **{keyword: 1.0})


def test_an_unknown_keyword_of_simulate_is_python_s_own_error():
    with pytest.raises(TypeError, match=re.escape("simulate() got an unexpected keyword argument 'masss'")):
        simulation.simulate(hover, REFERENCE, **FLIGHT, masss=1.0)


def test_text_p0_is_named():
    with pytest.raises(TypeError, match="p0 must be real numbers, got str 'abc'"):
        simulation.simulate(hover, REFERENCE, p0="abc", **FLIGHT)


# ----------------------------------------------------------------------------- defect 8: kernel-side indices

def test_unchecked_runtime_indices_are_documented():
    doc = " ".join(simulation.__doc__.split())
    assert "cannot be checked before the loop, and the compiled loop does not check them" in doc
    assert "simulate(..., jit=False)" in doc


@protocol.controller_kernel(params=0, memory=0, log=())
def _nan_kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log):
    out_cmd[:] = np.nan
    return 0


class _NanController:
    kernel = _nan_kernel
    params = np.zeros(0)
    log_layout = ()
    mass, inertia = 1.2, (1.0, 1.0, 2.0)

    def initial_memory(self):
        return np.zeros(0)


def test_non_finite_divergence_of_a_compiled_kernel_mentions_unchecked_indices():
    with pytest.raises(SimulationDiverged, match=r"checks no bounds.*jit=False"):
        simulation.simulate(_NanController(), REFERENCE, t_final=0.01)


def test_out_of_bounds_runtime_index_is_an_index_error_with_jit_false():
    @protocol.controller_kernel(params=0, memory=0, log=())
    def past_the_end(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log):
        i = 4 + k
        out_cmd[i] = 1.0
        return 0

    class PastTheEnd(_NanController):
        kernel = past_the_end
    with pytest.raises(ControllerError, match="IndexError"):
        simulation.simulate(PastTheEnd(), REFERENCE, t_final=0.01, jit=False)


# ----------------------------------------------------------------------------- Voliro allocation and control

def test_allocating_an_overflowing_wrench_blames_the_wrench():
    from multirotor_lib.physics import voliro
    with pytest.raises(ValueError, match=r"wrench \[1e\+308.*too large to allocate"):
        voliro.allocate([1e308] * 6)


@pytest.mark.parametrize("w_max, error", [("600", TypeError), (-1.0, ValueError), (float("nan"), ValueError)])
def test_rotor_speed_limit_must_be_a_positive_number(w_max, error):
    from multirotor_lib.physics import voliro
    with pytest.raises(error, match=r"w_max must be None \(no limit\) or a positive finite number \[rad/s\]"):
        voliro.allocate([0, 0, -12.0, 0, 0, 0], w_max=w_max)


@pytest.mark.parametrize("slot, name", [(0, "p"), (3, "w")])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_voliro_control_names_the_non_finite_state(slot, name, bad):
    from multirotor_lib.physics import voliro
    z = np.zeros(3)
    args = [z, z, np.eye(3), z, z, z, z, np.eye(3), z, z]
    args[slot] = np.array([bad, 0.0, 0.0])
    with pytest.raises(ValueError, match=f"^{name} must be finite"):
        voliro.voliro_control(*args)


@pytest.mark.parametrize("alpha_max", [90.0, 10.0])
def test_tilt_limit_above_a_right_angle_is_warned_as_probably_degrees(alpha_max):
    from multirotor_lib.physics import voliro
    with pytest.warns(UserWarning, match=r"alpha_max = .* rad is .* deg, above pi/2.*in radians"):
        voliro.allocate([0, 0, -12.0, 0, 0, 0], alpha_max=alpha_max)


# ----------------------------------------------------------------------------- tilt limits, in the unit given

@pytest.mark.parametrize("alpha_max, error", [(-5, ValueError), (0.0, ValueError), (float("nan"), ValueError),
                                              ("45", TypeError)])
def test_tilted_flight_names_its_tilt_limit_in_degrees(alpha_max, error):
    from multirotor_lib.panels.tilting_panel import tilted_flight
    with pytest.raises(error, match=rf"^alpha_max must be a tilt limit in degrees, in \(0, 90\] \(90: no limit\), "
                                    rf"got {alpha_max!r}$"):
        tilted_flight(alpha_max=alpha_max)


def test_tilted_flight_warns_of_a_limit_above_a_right_angle():
    from multirotor_lib.panels import tilting_panel
    with pytest.warns(UserWarning, match=r"alpha_max = 120 deg is above 90 deg.*no tilt limit"):
        assert tilting_panel._tilt_limit_degrees(120.0) is None
    assert tilting_panel._tilt_limit_degrees(45.0) == pytest.approx(np.pi / 4)


@pytest.mark.parametrize("alpha_max, error", [(-5, ValueError), (float("inf"), ValueError), ("1", TypeError),
                                              ([1.0], TypeError), (True, TypeError)])
def test_the_compiled_voliro_controller_names_its_tilt_limit_in_radians(alpha_max, error):
    from multirotor_lib.controllers import voliro_kernel
    with pytest.raises(error, match=r"^alpha_max must be None \(no limit\) or a positive finite number \[rad\], got"):
        voliro_kernel.VoliroController(alpha_max=alpha_max)


@pytest.mark.parametrize("alpha_max", [90, 10.0])
def test_the_compiled_voliro_controller_warns_of_a_limit_above_a_right_angle(alpha_max):
    import warnings
    from multirotor_lib.controllers import voliro_kernel
    from multirotor_lib.experiments import tilting_flight
    with pytest.warns(UserWarning, match=r"alpha_max = .* rad is .* deg, above pi/2.*in radians"):
        assert voliro_kernel.VoliroController(alpha_max=alpha_max).alpha_max == alpha_max
    with warnings.catch_warnings(record=True) as caught:        # fly_tilting warns once, at its caller
        warnings.simplefilter("always")
        tilting_flight.fly_tilting(alpha_max=alpha_max, t_final=0.01)
    assert [w.filename for w in caught if "alpha_max" in str(w.message)] == [__file__]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        voliro_kernel.VoliroController(alpha_max=np.pi / 2)      # a right angle itself: no warning


@pytest.mark.parametrize("make", ["TuningPanel", "InstructorPanel", "TiltingPanel", "EstimatorPanel"])
@pytest.mark.parametrize("max_points, error", [(0, ValueError), (1, ValueError), (-3, ValueError), (2.5, ValueError),
                                               (float("nan"), ValueError), ("800", TypeError)])
def test_panels_name_a_bad_point_budget(make, max_points, error):
    from multirotor_lib.panels import estimator_panel, tilting_panel, tuning_panel
    cls = {"TuningPanel": tuning_panel.TuningPanel, "InstructorPanel": tuning_panel.InstructorPanel,
           "TiltingPanel": tilting_panel.TiltingPanel, "EstimatorPanel": estimator_panel.EstimatorPanel}[make]
    args = ()
    if make == "EstimatorPanel":
        from multirotor_lib.experiments import flightlog
        args = (flightlog.synthetic_flight(t_final=1.0),)
    with pytest.raises(error, match=r"^max_points must be a whole number of points per line \(>= 2\), got"):
        cls(*args, max_points=max_points)


@pytest.mark.parametrize("c_T, c_Q, named", [(0.0, 2e-7, "c_T"), (-1e-5, 2e-7, "c_T"), (1.2e-5, float("nan"), "c_Q"), (1.2e-5, -1e-7, "c_Q")])
def test_the_rotor_speed_panel_names_a_coefficient_that_is_not_positive(c_T, c_Q, named):
    """RotorSpeedPanel(c_T=0) divided by zero (hover speed m g / (n c_T)); now a ValueError naming it."""
    from multirotor_lib.panels import allocation_panel
    from multirotor_lib.physics import airframe
    with pytest.raises(ValueError, match=named):
        allocation_panel.RotorSpeedPanel(airframe.octocopter(0.3), c_T=c_T, c_Q=c_Q, mass=1.5)

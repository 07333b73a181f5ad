"""controllers/template.py, the file to copy for a new controller: it flies, and near hover it is the
linear loop its docstring says (closed loop s^2 + 2 zeta omega s + omega^2 per axis)."""
import numpy as np
import pytest

from multirotor_lib.controllers.template import STATUS_NO_THRUST, TemplateController
from multirotor_lib.course import TEMPLATE_QUADROTOR as VEHICLE
from multirotor_lib.physics import planning
from multirotor_lib.sim.simulation import simulate


def _flight(p0, **design):
    ctrl = TemplateController.tuned(mass=VEHICLE.mass, inertia=VEHICLE.inertia, **design)
    return simulate(ctrl, planning.hover((0.0, 0.0, -1.0)), t_final=4.0, p0=p0)


def test_the_height_loop_is_the_critically_damped_double_integrator():
    """With no tilt, z_ddot = g - u_T/m = a_c,z exactly: e_z(t) = e_0 (1 + omega t) exp(-omega t)."""
    result = _flight((0.0, 0.0, -1.05), omega_p=3.0, zeta_p=1.0)
    expected = -0.05 * (1.0 + 3.0 * result.t) * np.exp(-3.0 * result.t)
    assert np.abs(result.e_p[:, 2] - expected).max() < 1e-3 * 0.05
    assert np.abs(result.e_p[:, :2]).max() < 1e-12, "a vertical step tilts nothing"


def test_a_sideways_step_recovers_with_the_tilt_the_small_angle_law_asks():
    result = _flight((0.1, 0.0, -1.0))
    assert abs(result.e_p[-1]).max() < 1e-3
    # at t = 0 the law asks theta_d = -(a_c,x)/g = k_p e_x / g (pitch nose down, NED, to fly back to -x)
    theta_d0 = result.log["eta_d"][0, 1]
    assert theta_d0 == pytest.approx(9.0 * 0.1 / 9.81, rel=1e-9)
    # the position loop is slower than the attitude loop: the response stays near the linear one
    linear = 0.1 * (1.0 + 3.0 * result.t) * np.exp(-3.0 * result.t)
    assert np.abs(result.e_p[:, 0] - linear).max() < 0.02


def test_asking_to_fall_faster_than_gravity_stops_with_its_status():
    ctrl = TemplateController.tuned(mass=VEHICLE.mass, inertia=VEHICLE.inertia, omega_p=20.0)
    result = simulate(ctrl, planning.hover((0.0, 0.0, -1.0)), t_final=1.0, p0=(0.0, 0.0, -3.0))
    assert result.status == STATUS_NO_THRUST and not result.completed


def test_bad_gains_are_named():
    with pytest.raises(ValueError, match="k_v"):
        TemplateController(mass=1.0, inertia=np.eye(3), k_p=1.0, k_v=-1.0, k_R=1.0, k_w=1.0)

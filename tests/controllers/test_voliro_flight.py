"""The Voliro controller flying the tilting quadrotor in the compiled loop (2024/25 exercise 5).

The template's facts (COURSE.md, "The 2024/25 edition"): Ts = 1 ms, 30 s, one-step delays on
u_w and alpha starting at m g / (4 c_f) = 195281.58 and 0; plan (0, 0, -1) -> (1, 1, -4) m and
I -> Rz(pi) Ry(pi/4) Rx(pi/4) in 20 s on the 7th-order law, then a 10 s hold. The loop is checked
against an independent plain-numpy integration of the same plant and controller
(voliro.voliro_control, tilting.body_wrench).
"""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from multirotor_lib.physics import attitude_planning as ap
from multirotor_lib.physics import tilting as tl
from multirotor_lib.physics import voliro as vo
from multirotor_lib.controllers import voliro_kernel as vk
from multirotor_lib.experiments import tilting_flight
from multirotor_lib.physics.rotations import R_to_rpy, attitude_error_angles, hat

V = tl.TEMPLATE_VEHICLE
R_F = ap.TEMPLATE_FINAL_ATTITUDE
RNG = np.random.default_rng(25)


@pytest.fixture(scope="module")
def flight():
    return tilting_flight.fly_tilting()


@pytest.fixture(scope="module")
def template_flight():
    return tilting_flight.fly_tilting(plant="template")


# ----------------------------------------------------------------------------- one sample

@pytest.mark.parametrize("model", tl.MODELS)
def test_compiled_law_is_voliro_control(model):
    """At random states and references: the kernel's wrench and allocation are voliro_control's, and
    the command it emits is the one it stored at the sample before (the one-step delay)."""
    controller = vk.VoliroController(model=model)
    memory = controller.initial_memory()
    previous = memory.copy()
    for _ in range(8):
        p, v, w = RNG.normal(size=(3, 3))
        R, R_d = Rotation.random(2, random_state=RNG).as_matrix()
        p_d, v_d, a_d, w_d, w_d_dot = RNG.normal(size=(5, 3))
        row = ap.POSE_REFERENCE_LAYOUT.pack(p_d=p_d, v_d=v_d, a_d=a_d, R_d=R_d, w_d=w_d, w_d_dot=w_d_dot)
        cmd, log = np.empty(8), np.empty(vk.LOG_SIZE)
        assert vk.voliro_law(p, v, np.ascontiguousarray(R), w, row, controller.params, memory, cmd, log) == 0
        expected = vo.voliro_control(p, v, R, w, p_d, v_d, a_d, R_d, w_d, w_d_dot, V, model=model)
        named = vk.LOG_LAYOUT.unpack(log)
        assert np.allclose(named["wrench_cmd"], expected.wrench, rtol=1e-12, atol=1e-12)
        assert np.allclose(named["u_w_now"], expected.u_w, rtol=1e-10)
        assert np.allclose(named["alpha_now"], expected.alpha, atol=1e-10)
        for name in ("e_p", "e_v", "e_R", "e_w"):
            assert np.allclose(named[name], getattr(expected.errors, name), atol=1e-12), name
        assert np.allclose(cmd, previous) and np.allclose(named["u_w"], previous[:4])
        assert np.allclose(memory, np.concatenate([expected.u_w, expected.alpha]))
        previous = memory.copy()


def test_initial_memory_is_the_templates_delay():
    memory = vk.VoliroController().initial_memory()
    assert np.allclose(memory[:4], 195281.58, atol=0.01) and np.all(memory[4:] == 0)


@pytest.mark.parametrize("model", tl.MODELS)
def test_actuator_map_is_G_alpha_u(model):
    params = vk.actuator_params(V, model=model)
    out = np.empty(6)
    for _ in range(10):
        command = np.concatenate([RNG.uniform(0, 3e5, 4), RNG.uniform(-np.pi, np.pi, 4)])
        assert vk.tilting_actuator(command, params, out) == 0
        assert np.allclose(out, tl.body_wrench(command[:4], command[4:], V, model=model), rtol=1e-12, atol=1e-12)
    assert vk.tilting_actuator(np.array([1e5, -1.0, 1e5, 1e5, 0, 0, 0, 0]), params, out) == 1, \
        "a negative squared speed is refused"


def test_limit_stops_the_law_without_emitting():
    """A tilt beyond alpha_max: status 1, nothing emitted, memory unchanged; the asked tilts are logged."""
    controller = vk.VoliroController(alpha_max=np.radians(10))
    memory = controller.initial_memory()
    row = ap.POSE_REFERENCE_LAYOUT.pack(p_d=np.zeros(3), v_d=np.zeros(3), a_d=[0, 2.0 / V.mass, 0], R_d=np.eye(3),
                                        w_d=np.zeros(3), w_d_dot=np.zeros(3))
    cmd, log = np.full(8, -7.0), np.empty(vk.LOG_SIZE)
    status = vk.voliro_law(np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3), row, controller.params, memory, cmd, log)
    assert status == vk.STATUS_TILT_LIMIT and np.all(cmd == -7.0)
    assert np.allclose(memory, controller.initial_memory())
    assert np.degrees(vk.LOG_LAYOUT.unpack(log)["alpha_now"][0]) == pytest.approx(17.31, abs=0.01)


# ----------------------------------------------------------------------------- the loop

def _numpy_flight(n_samples, *, plant="consistent", allocation="consistent"):
    """The same flight integrated with numpy: RK4 at Ts, SVD projection, the delays written out."""
    Ts = 1e-3
    t = np.arange(n_samples) * Ts
    ref = ap.tilted_hover_trajectory().sample(t)
    p, v, R, w = ref.p[0].copy(), np.zeros(3), np.eye(3), np.zeros(3)
    u, a = np.full(4, V.hover_squared_speed), np.zeros(4)
    I_inv, e3 = np.linalg.inv(V.I_b), np.array([0.0, 0.0, 1.0])

    def rates(p, v, R, w, wrench):
        return v, V.g * e3 + R @ wrench[:3] / V.mass, R @ hat(w), I_inv @ (-np.cross(w, V.I_b @ w) + wrench[3:])

    states = []
    for k in range(n_samples):
        states.append((p.copy(), R.copy(), u.copy(), a.copy()))
        cmd = vo.voliro_control(p, v, R, w, ref.p[k], ref.v[k], ref.a[k], ref.R[k], ref.omega[k], ref.omega_dot[k],
                                V, model=allocation)
        wrench = tl.body_wrench(u, a, V, model=plant)
        u, a = cmd.u_w, cmd.alpha
        x = (p, v, R, w)
        k1 = rates(*x, wrench)
        k2 = rates(*[xi + Ts / 2 * ki for xi, ki in zip(x, k1)], wrench)
        k3 = rates(*[xi + Ts / 2 * ki for xi, ki in zip(x, k2)], wrench)
        k4 = rates(*[xi + Ts * ki for xi, ki in zip(x, k3)], wrench)
        p, v, R, w = (xi + Ts / 6 * (a1 + 2 * a2 + 2 * a3 + a4) for xi, a1, a2, a3, a4 in zip(x, k1, k2, k3, k4))
        U, _, Vt = np.linalg.svd(R)
        R = U @ Vt
    return states


@pytest.mark.parametrize("plant, allocation", [("consistent", "consistent"), ("template", "consistent")])
def test_compiled_flight_matches_a_numpy_integration(plant, allocation):
    """The first 0.3 s (the start-up transient, the delays at work) sample by sample."""
    n = 301
    expected = _numpy_flight(n, plant=plant, allocation=allocation)
    got = tilting_flight.fly_tilting(plant=plant, allocation=allocation, t_final=(n - 1) * 1e-3)
    for k in (0, 1, 2, 50, n - 1):
        p, R, u, a = expected[k]
        assert np.allclose(got.p[k], p, atol=1e-12) and np.allclose(got.R[k], R, atol=1e-11), k
        assert np.allclose(got.u_w[k], u, rtol=1e-9) and np.allclose(got.alpha[k], a, atol=1e-9), k


def test_template_flight_start_and_delays(flight):
    assert flight.completed and flight.t.size == 30001 and flight.t[-1] == pytest.approx(30.0)
    assert np.allclose(flight.u_w[0], V.mass * V.g / (4 * V.c_f)) and np.all(flight.alpha[0] == 0)
    assert np.allclose(flight.u_w[1:], flight.u_w_now[:-1]) and np.allclose(flight.alpha[1:], flight.alpha_now[:-1])
    assert np.allclose(flight.p[0], [0, 0, -1]) and np.allclose(flight.R[0], np.eye(3))


def test_the_tilted_hover(flight):
    """The homework's answer: hovering still at (1, 1, -4) m, roll = pitch = 45 deg, yaw = 180 deg, the
    total thrust vertical and equal to m g, the rotors tilted 62-72 deg."""
    assert np.allclose(flight.p[-1], [1, 1, -4], atol=1e-9)
    roll, pitch, yaw = np.degrees(R_to_rpy(flight.R[-1]))
    assert roll == pytest.approx(45, abs=1e-6) and pitch == pytest.approx(45, abs=1e-6)
    assert abs(yaw) == pytest.approx(180, abs=1e-6)
    for name in ("e_p", "e_v", "e_R", "e_w"):
        assert np.abs(getattr(flight, name)[-1]).max() < 1e-9, name
    late = flight.t >= 25.0
    assert np.abs(flight.v[late]).max() < 1e-6 and np.abs(flight.w[late]).max() < 1e-6
    wrench = flight.wrench_applied[-1]
    assert np.allclose(flight.R[-1] @ wrench[:3], [0, 0, -V.mass * V.g], atol=1e-6)
    assert np.allclose(wrench[3:], 0, atol=1e-9)
    assert np.allclose(np.degrees(flight.alpha[-1]), [-62.11, -72.03, 64.79, 69.05], atol=0.01)
    # during the motion the one-sample delays leave sub-millimetre errors
    assert np.abs(flight.e_p).max() < 1e-3 and np.abs(flight.e_R).max() < 1e-5


def test_matched_template_plant_flies_the_same_pose(flight, template_flight):
    """The template's plant flown with its own allocation: the same motion (feedback linearisation
    inverts either map); rotors 2 and 4 exchange speeds and tilt magnitudes."""
    assert template_flight.completed
    assert np.allclose(template_flight.p, flight.p, atol=1e-9) and np.allclose(template_flight.R, flight.R, atol=1e-9)
    assert np.allclose(template_flight.speeds[-1][[1, 3]], flight.speeds[-1][[3, 1]])
    assert np.allclose(template_flight.alpha[-1][[1, 3]], -flight.alpha[-1][[3, 1]])
    assert np.allclose(template_flight.alpha[-1][[0, 2]], flight.alpha[-1][[0, 2]])


def test_mismatched_allocation_keeps_the_position_loses_the_attitude():
    for plant, allocation in (("template", "consistent"), ("consistent", "template")):
        run = tilting_flight.fly_tilting(plant=plant, allocation=allocation)
        assert run.completed and np.abs(run.e_p).max() < 1e-3, (plant, allocation)
        hold = run.t >= 20.0
        assert np.degrees(attitude_error_angles(run.R[hold], run.R_d[hold])).max() > 45, (plant, allocation)
        assert np.abs(run.w[hold]).max() > 0.05, "it never hovers still: it keeps turning"


def test_tilt_limit_stops_the_flight_naming_the_rotor():
    run = tilting_flight.fly_tilting(alpha_max=np.radians(60))
    assert not run.completed
    assert run.reason.startswith("infeasible at t = 10.159 s: rotor 2: alpha = -60.00 deg beyond the tilt limit +-60 deg")
    assert np.abs(run.alpha).max() <= np.radians(60)          # nothing applied beyond the limit
    assert np.abs(run.alpha_now[-1]).max() > np.radians(60)   # the asked tilt, not clipped
    assert run.t[-1] == pytest.approx(10.159)
    free = tilting_flight.fly_tilting(t_final=11.0)
    assert np.allclose(free.p[:run.t.size], run.p), "until the stop, the limit changes nothing"


def test_speed_limit_stops_the_flight():
    run = tilting_flight.fly_tilting(w_max=500.0)
    assert not run.completed and "above w_max = 500 rad/s" in run.reason
    assert tilting_flight.fly_tilting(w_max=600.0, w_min=300.0, t_final=2.0).completed


@pytest.mark.parametrize("kwargs, error, match", [
    ({"gains": (1, 2)}, TypeError, "gains must be a voliro.VoliroGains"),
    ({"model": "simulink"}, ValueError, "model must be one of"),
    ({"plant": "simulink"}, ValueError, "plant must be one of"),
    ({"alpha_max": -0.1}, ValueError, "alpha_max must be None"),
    ({"w_max": 100.0, "w_min": 200.0}, ValueError, "w_min must be below w_max"),
    ({"vehicle": "quad"}, TypeError, "vehicle must be a tilting.TiltingQuadrotor"),
])
def test_controller_rejects_bad_arguments(kwargs, error, match):
    with pytest.raises(error, match=match):
        vk.VoliroController(**kwargs)


def test_template_plant_needs_the_template_layout():
    other = tl.TiltingQuadrotor(spins=(-1, 1, -1, 1))
    with pytest.raises(ValueError, match="template's G"):
        vk.VoliroController(vehicle=other, plant="template")

"""The lecture's controller in plain numpy: the readable twin of
:func:`multirotor_lib.controllers.lecture.lecture_kernel`.

Three steps, as in the lecture: a noisy sensor, exercise 5's geometric law
(:func:`~multirotor_lib.controllers.geometric_numpy.geometric_numpy`), and a yaw-last mixer that
keeps each rotor's thrust in ``[T_min, T_max]``. ``tests/controllers/test_twins.py`` feeds the
compiled kernel's recorded flights (with noise, and with rotor limits) to this twin, sample by
sample: the commands agree.

>>> from types import SimpleNamespace
>>> A = quad_x_allocation()
>>> # hover thrust 12 N with a yaw torque of 0.1 N m: 3 N a rotor, the yaw asks for 3 -+ 1.9 N
>>> thrust, saturated = yaw_last_mixer(np.array([12.0, 0.0, 0.0, 0.1]), A, 0.5, 4.0)
>>> thrust.round(3).tolist(), saturated
([4.0, 2.0, 4.0, 2.0], True)
"""
import numpy as np

from multirotor_lib.controllers.geometric_numpy import geometric_memory, geometric_numpy
from multirotor_lib.controllers.lecture import _HEAD, LECTURE_PARAMS_LAYOUT, quad_x_allocation
from multirotor_lib.physics.attitude_planning import rotation_about

__all__ = ["lecture_memory", "lecture_numpy", "noisy_state", "yaw_last_mixer", "quad_x_allocation"]


def lecture_memory(controller):
    """A fresh memory for :func:`lecture_numpy`: the geometric law's (:func:`geometric_memory`) and
    the sensor's random stream, seeded as the kernel seeds it at ``k = 0``."""
    settings = LECTURE_PARAMS_LAYOUT.unpack(controller.params[:_HEAD])
    memory = geometric_memory(controller.controller)
    memory["noise"] = np.random.RandomState(int(settings["seed"]))
    return memory


def noisy_state(state, sigma, rng):
    """The measured state: ``p, v, w`` plus Gaussian noise of standard deviations ``sigma_p`` [m],
    ``sigma_v`` [m/s], ``sigma_w`` [rad/s], and ``R exp(S(a))`` with ``a`` Gaussian of ``sigma_R``
    [rad] per axis. ``rng`` is drawn in the kernel's order (p, v, w per axis, then a)."""
    sigma_p, sigma_v, sigma_R, sigma_w = sigma
    p, v, w = np.array(state.p, dtype=float), np.array(state.v, dtype=float), np.array(state.w, dtype=float)
    for i in range(3):
        p[i] += sigma_p * rng.standard_normal()
        v[i] += sigma_v * rng.standard_normal()
        w[i] += sigma_w * rng.standard_normal()
    a = sigma_R * rng.standard_normal(3)
    angle = np.linalg.norm(a)
    E = rotation_about(a / angle, angle) if angle > 0.0 else np.eye(3)     # exp(S(a))
    return type(state)(p=p, v=v, R=np.asarray(state.R, dtype=float) @ E, w=w)


def yaw_last_mixer(command, A, T_min, T_max):
    """Rotor thrusts [N] for ``command = [u_T, tau_x, tau_y, tau_z]`` with the allocation ``A``
    (``command = A T``): thrust and roll/pitch first, then the largest share in [0, 1] of the yaw
    torque that keeps every rotor in ``[T_min, T_max]``, then each thrust clipped. Returns
    ``(T, saturated)``; ``saturated`` when the yaw was cut or a thrust clipped."""
    A_inv = np.linalg.inv(A)
    T = A_inv[:, :3] @ command[:3]
    yaw = A_inv[:, 3] * command[3]
    room = np.where(yaw > 0.0, T_max - T, T_min - T)     # how far each rotor may go the yaw's way
    over = yaw * np.sign(yaw) > room * np.sign(yaw)      # rotors the whole yaw would push out
    share = max(min(1.0, *(room[over] / yaw[over])), 0.0) if over.any() else 1.0
    T = T + share * yaw
    clipped = np.clip(T, T_min, T_max)
    return clipped, bool(share < 1.0 or np.any(clipped != T))


def lecture_numpy(state, reference, controller, memory, *, Ts):
    """One sample of the lecture's controller: ``(command [u_T, tau_x, tau_y, tau_z], log)``.

    ``controller`` is a :class:`~multirotor_lib.controllers.lecture.LectureController`; ``memory``
    from :func:`lecture_memory`, updated in place; ``state`` and ``reference`` as for
    :func:`geometric_numpy`. The log adds ``rotor_thrust`` [N], ``saturated`` and ``u_wanted``
    (the geometric law's command before the mixer) to the geometric law's (zeros without limits).

    The readable twin of ``lecture.lecture_kernel``, which the simulator flies.
    """
    settings = LECTURE_PARAMS_LAYOUT.unpack(controller.params[:_HEAD])
    if settings["noise_on"] > 0.5:
        sigma = [settings[name] for name in ("sigma_p", "sigma_v", "sigma_R", "sigma_w")]
        state = noisy_state(state, sigma, memory["noise"])
    law_memory = {name: value for name, value in memory.items() if name != "noise"}
    command, log = geometric_numpy(state, reference, controller.controller, law_memory, Ts=Ts)
    memory.update(law_memory)
    log = dict(log, u_wanted=command.copy(), rotor_thrust=np.zeros(4), saturated=0.0)   # the kernel's zeros
    if settings["limits_on"] > 0.5:
        A = settings["allocation"]
        T, saturated = yaw_last_mixer(command, A, settings["thrust_min"], settings["thrust_max"])
        command = A @ T
        log.update(rotor_thrust=T, saturated=float(saturated))
    return command, log

"""The smallest complete controller: copy this file to start a new one.

A near-hover (small-angle) cascade in NED, the linearisation every course derives first. With the
reference's ``p_d, v_d, a_d, psi_d`` and ``e_p = p - p_d``, ``e_v = v - v_d``::

    a_c     = a_d - k_p e_p - k_v e_v                                   [m/s^2]
    u_T     = m (g - a_c,z)                                             [N]
    theta_d = -(a_c,x cos psi_d + a_c,y sin psi_d) / g                   [rad]
    phi_d   =  (a_c,y cos psi_d - a_c,x sin psi_d) / g
    tau     = I_b (-k_R (eta - eta_d) - k_w w)                          [N m]

which inverts ``m a = m g e3 - u_T R_b e3`` to first order in roll and pitch (the hierarchical
controller's ``thrust_and_attitude`` without the arcsine and arctangent). ``eta`` is the measured
roll-pitch-yaw (ZYX) angle, the yaw error wrapped into (-pi, pi]. Near hover each axis is a double
integrator, so ``k_p = omega_p^2``, ``k_v = 2 zeta_p omega_p`` (and the same for the attitude)
give the closed loop ``s^2 + 2 zeta omega s + omega^2``: :meth:`TemplateController.tuned`.

What a controller file holds, and what :func:`~multirotor_lib.sim.simulation.simulate` checks:
its parameter, memory and log layouts (:class:`~multirotor_lib.layout.Layout`), a numba kernel with
the calling convention of :mod:`multirotor_lib.protocol` (``@controller_kernel`` declares the
layouts), the status codes it may return, and a class with ``kernel``, ``params``,
``initial_memory()`` and ``tuned(...)``. A new law also gets its numpy twin
(``controllers/<name>_numpy.py``) and a test that flies it (``tests/controllers/test_template_controller.py``).

>>> from multirotor_lib.course import TEMPLATE_QUADROTOR as vehicle
>>> from multirotor_lib.physics import planning
>>> from multirotor_lib.sim.simulation import simulate
>>> ctrl = TemplateController.tuned(mass=vehicle.mass, inertia=vehicle.inertia)
>>> result = simulate(ctrl, planning.hover((0.0, 0.0, -1.0)), t_final=5.0, p0=(0.2, 0.0, -1.0))
>>> bool(abs(result.e_p[-1]).max() < 1e-3)
True
"""
import numpy as np

from multirotor_lib.checks import positive_number
from multirotor_lib.compile_notice import announce
from multirotor_lib.layout import Layout
from multirotor_lib.physics.dynamics import GRAVITY, inertia_matrix
from multirotor_lib.physics.planning import REFERENCE_LAYOUT
from multirotor_lib.protocol import THRUST_TORQUE, controller_kernel

announce(__file__)   # numba compiles this module's functions now, or loads them from its cache

#: The kernel's parameters (scalar gains: the same on every axis).
PARAMS_LAYOUT = Layout(("mass", ()), ("gravity", ()), ("I_diag", (3,)),
                       ("k_p", ()), ("k_v", ()), ("k_R", ()), ("k_w", ()))
#: This law remembers nothing between samples.
MEMORY_LAYOUT = Layout()
#: One log row: the desired roll, pitch and yaw [rad].
LOG_LAYOUT = Layout(("eta_d", (3,)))

_P, _L, _REF = PARAMS_LAYOUT.offsets, LOG_LAYOUT.offsets, REFERENCE_LAYOUT.offsets

STATUS_NO_THRUST = 1
STATUS_MESSAGES = {STATUS_NO_THRUST: "u_T <= 0: the position loop asks a downward acceleration beyond g"}


@controller_kernel(params=PARAMS_LAYOUT, memory=MEMORY_LAYOUT, log=LOG_LAYOUT, output=THRUST_TORQUE)
def template_kernel(k, t, Ts, p, v, R, w, ref_row, u_prev, params, memory, out_cmd, out_log):
    """One sample of the near-hover cascade (module docstring); 0, or a status of STATUS_MESSAGES."""
    m, g = params[_P.mass], params[_P.gravity]
    k_p, k_v, k_R, k_w = params[_P.k_p], params[_P.k_v], params[_P.k_R], params[_P.k_w]
    psi_d = ref_row[_REF.psi_d]

    # position loop: the acceleration asked, a_c = a_d - k_p e_p - k_v e_v
    a_c = np.empty(3)
    for i in range(3):
        a_c[i] = ref_row[_REF.a_d + i] - k_p * (p[i] - ref_row[_REF.p_d + i]) - k_v * (v[i] - ref_row[_REF.v_d + i])
    u_T = m * (g - a_c[2])
    if u_T <= 0.0:
        return STATUS_NO_THRUST

    # small-angle inversion of m a = m g e3 - u_T R e3
    c, s = np.cos(psi_d), np.sin(psi_d)
    eta_d = np.array([(a_c[1] * c - a_c[0] * s) / g, -(a_c[0] * c + a_c[1] * s) / g, psi_d])

    # attitude loop on the measured ZYX angles
    eta = np.array([np.arctan2(R[2, 1], R[2, 2]), -np.arcsin(min(1.0, max(-1.0, R[2, 0]))),
                    np.arctan2(R[1, 0], R[0, 0])])
    e_eta = eta - eta_d
    e_eta[2] = (e_eta[2] + np.pi) % (2.0 * np.pi) - np.pi
    out_cmd[0] = u_T
    for i in range(3):
        out_cmd[1 + i] = params[_P.I_diag + i] * (-k_R * e_eta[i] - k_w * w[i])
        out_log[_L.eta_d + i] = eta_d[i]
    return 0


class TemplateController:
    """The near-hover cascade (module docstring). Keyword-only: ``mass`` [kg], ``inertia`` [kg m^2]
    (its diagonal is used), gains ``k_p`` [1/s^2], ``k_v`` [1/s], ``k_R`` [1/s^2], ``k_w`` [1/s],
    ``gravity`` [m/s^2]."""
    kernel = template_kernel
    log_layout = LOG_LAYOUT
    status_messages = STATUS_MESSAGES

    def __init__(self, *, mass, inertia, k_p, k_v, k_R, k_w, gravity=GRAVITY):
        self.mass, self.inertia = positive_number(mass, "mass", "kg"), inertia_matrix(inertia)
        self.gravity = positive_number(gravity, "gravity", "m/s^2")
        self.gains = {name: positive_number(value, name, unit) for name, value, unit in
                      (("k_p", k_p, "1/s^2"), ("k_v", k_v, "1/s"), ("k_R", k_R, "1/s^2"), ("k_w", k_w, "1/s"))}
        self.name = "template (near hover)"
        self.params = PARAMS_LAYOUT.pack(mass=self.mass, gravity=self.gravity, I_diag=np.diag(self.inertia),
                                         **self.gains)

    def initial_memory(self):
        """No memory: an empty array."""
        return MEMORY_LAYOUT.pack()

    @classmethod
    def tuned(cls, *, mass, inertia, omega_p=3.0, zeta_p=1.0, omega_a=15.0, zeta_a=1.0, **options):
        """Gains for chosen loops ``s^2 + 2 zeta omega s + omega^2`` [rad/s], near hover."""
        from multirotor_lib.controllers.rpy_cascade import second_order_gains
        k_p, k_v = second_order_gains(omega_p, zeta_p, "position loop")
        k_R, k_w = second_order_gains(omega_a, zeta_a, "attitude loop")
        return cls(mass=mass, inertia=inertia, k_p=k_p, k_v=k_v, k_R=k_R, k_w=k_w, **options)

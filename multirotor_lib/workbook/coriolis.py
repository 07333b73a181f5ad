"""Workbook exercise 2a: the Coriolis matrix ``C(eta, eta_dot)`` of the RPY model, written by the student.

The student writes ``coriolis_matrix(eta, eta_dot, I_b)`` (3, 3). Lagrange's equation fixes only the
vector ``C eta_dot``; passivity needs the factorisation with ``M_dot - 2 C`` skew-symmetric.
:func:`check_coriolis_matrix` tests both, on random states and a non-spherical inertia: the course's
written form passes the first and fails the second, and the message says so. ``M_dot`` is
differentiated numerically along ``eta_dot`` from the library's ``M(eta) = Q^T I_b Q``.

The terms of ``C = Q^T I_b Q_dot - Q^T S(I_b Q eta_dot) Q`` and the probe that catches each (five
random states away from the pitch singularity, every rate non-zero, a non-spherical ``I_b``; the hidden
check adds off-diagonal products of inertia):

* ``Q_dot`` (e.g. ``cos(theta_dot)`` for ``cos(theta)``, a missing entry): ``C eta_dot`` against
  Lagrange's vector;
* the gyroscopic term on the momentum ``S(I_b Q eta_dot)`` (the course's ``S(Q eta_dot) I_b`` gives the
  right vector and a non-skew ``Mdot - 2C``): the skew test, named;
* ``I_b`` itself (a spherical or identity inertia): both tests, since ``I_b`` is not spherical; the
  student gets a copy, so writing into it changes nothing of the check's.
"""
import numpy as np

from multirotor_lib import course as _course
from multirotor_lib.physics import dynamics as _dynamics
from multirotor_lib.workbook.feedback import Report, as_array, call, check, compare_plot, show, state_note

EXERCISE = "Coriolis matrix"
INERTIA = np.diag(_course.LEE_2010_VEHICLE.inertia)   #: Lee et al.'s quadrotor [kg m^2]: not spherical
INERTIA.flags.writeable = False                        # the students get copies; the default stays as it is
#: Below this, ``x^T (Mdot - 2C) x`` is round-off (the numerical ``Mdot``'s error is about 1e-9 here).
ROUND_OFF = 1e-6


def M_dot(eta, eta_dot, I_b, h=1e-6):
    """``dM/dt = sum_k dM/deta_k eta_dot_k`` by central differences along ``eta_dot`` [kg m^2/s]."""
    eta, eta_dot = np.asarray(eta, float), np.asarray(eta_dot, float)
    return (_dynamics.M_matrix(eta + h * eta_dot, I_b) - _dynamics.M_matrix(eta - h * eta_dot, I_b)) / (2 * h)


def states(n=5, seed=3):
    """Random states away from the pitch singularity: (eta, eta_dot) pairs [rad], [rad/s]."""
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-0.8, 0.8, 3), rng.uniform(-2.0, 2.0, 3)) for _ in range(n)]


@check
def check_coriolis_matrix(coriolis_matrix, *, I_b=INERTIA, plot=True):
    """Check ``coriolis_matrix(eta, eta_dot, I_b)``: the vector C eta_dot, then Mdot - 2C skew-symmetric."""
    I_b = np.array(I_b, dtype=float)   # the check's own copy (the student's function gets another at each call)
    report = Report(f"{EXERCISE} (I_b = diag(" + ", ".join(f"{x:.4g}" for x in np.diag(I_b)) + ") kg m^2)")
    vector_ok, skew_ok = True, True
    worst_sym, worst_state = 0.0, None
    first = states(1)[0]
    note = None
    for eta, eta_dot in states():
        C = as_array(call(coriolis_matrix, eta, eta_dot, I_b, exercise=EXERCISE), (3, 3),
                     what="your C", exercise=EXERCISE)
        C_ref = _dynamics.C_matrix(eta, eta_dot, I_b)
        if vector_ok and not np.allclose(C @ eta_dot, C_ref @ eta_dot, rtol=1e-6, atol=1e-9):
            vector_ok = False
            note = note or state_note(coriolis_matrix, lambda: (*first, I_b), exercise=EXERCISE)
            if note:
                report.failed(note)
            report.failed(f"your C eta_dot is {np.round(C @ eta_dot, 5).tolist()} at eta = "
                          f"{np.round(eta, 3).tolist()}, eta_dot = {np.round(eta_dot, 3).tolist()}: it must equal "
                          "M_dot eta_dot - dT/deta (Lagrange), the vector both valid factorisations share; check Q_dot "
                          "(differentiate Q along time: cos(theta) becomes -sin(theta) theta_dot)")
        N = M_dot(eta, eta_dot, I_b) - 2.0 * C
        symmetric = 0.5 * (N + N.T)
        size = float(np.abs(symmetric).max() / max(np.abs(N).max(), 1e-12))
        if size > worst_sym:
            worst_sym, worst_state = size, (eta, eta_dot, symmetric)
    if vector_ok:
        report.passed("C eta_dot matches Lagrange's equation on 5 random states")
    if worst_sym > 1e-5:
        skew_ok = False
        note = note or state_note(coriolis_matrix, lambda: (*first, I_b), exercise=EXERCISE)
        if note and vector_ok:
            report.failed(note)
        eta, eta_dot, symmetric = worst_state
        report.failed(f"your C matrix makes Mdot - 2C non-skew: its symmetric part reaches "
                      f"{np.abs(symmetric).max():.3g} kg m^2/s at eta = {np.round(eta, 3).tolist()}, eta_dot = "
                      f"{np.round(eta_dot, 3).tolist()} (I_b not spherical). "
                      + ("C eta_dot is right, so this is a valid but non-passive factorisation (the course's "
                         "written form is one): build C from the gyroscopic term on the momentum, S(I_b Q eta_dot), "
                         "so that C + C^T = M_dot" if vector_ok else "fix C eta_dot first"))
    # the energy balance the skew property gives: d/dt (1/2 eta_dot^T M eta_dot) = eta_dot^T (tau - C eta_dot)
    # holds for any valid C; the skew part shows on x^T (Mdot - 2C) x for x != eta_dot
    angles, mine, theirs = _quadratic_form(coriolis_matrix, I_b)
    if skew_ok and vector_ok and np.abs(mine).max() < ROUND_OFF:
        report.passed(f"Mdot - 2C is skew-symmetric (so C + C^T = Mdot): the factorisation passivity needs; "
                      f"x^T (Mdot - 2C) x is 0 to round-off in every direction (at most {np.abs(mine).max():.1g} "
                      "kg m^2/s), so there is nothing to plot")
        plot = False
    elif skew_ok and vector_ok:
        report.passed("Mdot - 2C is skew-symmetric (so C + C^T = Mdot): the factorisation passivity needs")
    if plot:
        fig = compare_plot(np.degrees(angles), [(mine, theirs)],
                           xlabel="direction of x in the (1, 2) plane [deg]", ylabels=["x^T (Mdot - 2C) x"],
                           title="skew-symmetry: x^T (Mdot - 2C) x must be 0 for every x")
        show(fig, plot)
    return report.conclude()


def _quadratic_form(coriolis_matrix, I_b):
    """``x^T (Mdot - 2C) x`` for x turning in the (1, 2) plane, the student's C and the reference's, at one state."""
    eta0, eta_dot0 = states(1, seed=11)[0]
    angles = np.linspace(0.0, np.pi, 61)
    C = as_array(call(coriolis_matrix, eta0, eta_dot0, I_b, exercise=EXERCISE), (3, 3), what="your C",
                 exercise=EXERCISE)
    C_ref = _dynamics.C_matrix(eta0, eta_dot0, I_b)
    Md = M_dot(eta0, eta_dot0, I_b)
    x = np.column_stack([np.cos(angles), np.sin(angles), np.full(angles.size, 0.5)])
    mine = np.einsum("ni,ij,nj->n", x, Md - 2 * C, x)
    theirs = np.einsum("ni,ij,nj->n", x, Md - 2 * C_ref, x)
    return angles, mine, theirs

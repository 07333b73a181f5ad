"""Workbook exercise 3: the single-rotor ground-effect ratio (Cheeseman & Bennett), written by the student.

The student writes ``ground_effect_ratio(z, rho)`` = ``T_IGE / T_OGE`` for a rotor of RADIUS ``rho``
at height ``z`` (scalar or numpy array). :func:`check_ground_effect_ratio` compares it with
``aero.ground_effect_ratio`` over heights from ``rho`` to ``5 rho``, names the usual slips (the
diameter for the radius, the ratio upside down, a missing square, code that only takes scalars)
and plots both curves on the same axes.

The terms of ``T_IGE / T_OGE = 1 / (1 - (rho / (4 z))^2)`` and the probe that catches each (41 heights
from ``rho`` to ``5 rho``, then one scalar height; the hidden check takes another ``rho``):

* ``rho`` the radius (the diameter: named), ``4 z`` (the factor 4 missing: named; ``z`` and ``rho``
  swapped: named);
* the square (missing: named), the reciprocal (the ratio upside down: named);
* element-wise on an array and a scalar for a scalar: the array probe (its shape) and the scalar probe.
The student's function gets copies of ``z``: dividing it in place changes nothing of the check's.
"""
import numpy as np

from multirotor_lib.physics import aero as _aero
from multirotor_lib.workbook.feedback import (Report, as_array, call, check, compare_plot,
                                              relative_error, show, state_note)

EXERCISE = "ground-effect ratio"


def _slip(z, rho, yours):
    """Which known slip reproduces ``yours`` (a sentence), or None."""
    x = rho / (4.0 * z)
    with np.errstate(all="ignore"):
        candidates = {
            "you used the diameter: rho in the formula is the rotor's RADIUS": 1.0 / (1.0 - (2.0 * x) ** 2),
            "the ratio is upside down: T_IGE/T_OGE = 1 / (1 - (rho/4z)^2) is above 1 near the ground": 1.0 - x ** 2,
            "the square is missing: the image's induced velocity goes with (rho / 4z)^2": 1.0 / (1.0 - x),
            "z and rho are swapped in rho / (4 z)": 1.0 / (1.0 - (z / (4.0 * rho)) ** 2),
            "the factor 4 is missing in rho / (4 z)": 1.0 / (1.0 - (rho / z) ** 2),
        }
        for text, values in candidates.items():
            if np.allclose(yours, values, rtol=1e-6, equal_nan=False):
                return text
    return None


@check
def check_ground_effect_ratio(ground_effect_ratio, *, rho=0.1, plot=True):
    """Check ``ground_effect_ratio(z, rho)`` on an array of heights and on a scalar; plot both curves."""
    report = Report(f"{EXERCISE} (rho = {rho:g} m)")
    z = np.linspace(rho, 5.0 * rho, 41)   # from z = rho, where the model is trusted
    reference = _aero.ground_effect_ratio(z, rho)
    yours = as_array(call(ground_effect_ratio, z, rho, exercise=EXERCISE), z.shape,
                     what=f"your ratio for {z.size} heights", exercise=EXERCISE,
                     hint="it must work element-wise on a numpy array z: use numpy operations, not math.* or an if on z")
    error = relative_error(yours, reference)
    if error < 1e-9:
        report.passed(f"matches Cheeseman & Bennett's ratio from z = rho to 5 rho "
                      f"(at z = 2 rho, one diameter: {float(np.interp(2 * rho, z, yours)):.4f})")
    else:
        note = state_note(ground_effect_ratio, lambda: (z, rho), exercise=EXERCISE)
        if note:
            report.failed(note)
        slip = _slip(z, rho, yours)
        worst = int(np.argmax(np.abs(yours - reference)))
        report.failed(slip or f"at z = {z[worst]:.3g} m (z/rho = {z[worst] / rho:.2f}) your ratio is "
                              f"{yours[worst]:.5g}; check the formula T_IGE/T_OGE = 1/(1 - (rho/(4 z))^2)")
    scalar = call(ground_effect_ratio, 2.0 * rho, rho, exercise=EXERCISE)
    if np.ndim(scalar) != 0:
        report.failed(f"a scalar height must give a scalar ratio, got shape {np.shape(scalar)}")
    elif as_array(scalar, (), what="your ratio for one height", exercise=EXERCISE) != float(reference[10]) \
            and abs(float(scalar) - float(reference[10])) > 1e-9 * float(reference[10]) and error < 1e-9:
        report.failed(f"at the scalar height z = 2 rho your ratio is {float(scalar):.6g}, on the array "
                      f"{float(reference[10]):.6g}: a scalar and an array must give the same ratio")
    elif error < 1e-9:
        report.passed("a scalar height gives a scalar")
    if plot:
        fig = compare_plot(z / rho, [(yours, reference)], xlabel="height z / rho", ylabels=["T_IGE / T_OGE"],
                           title="ground effect: your ratio and the reference")
        show(fig, plot)
    return report.conclude()

"""Workbook exercise 1b: the octocopter's allocation matrix, written by the student.

The student writes ``allocation_matrix(l, c_T, c_Q)`` returning the 4 x 8 matrix ``A`` with
``[u_T, tau_x, tau_y, tau_z] = A w^2`` for THEIR labelling (rotors counted clockwise or
counter-clockwise seen from above, body x along arm 1, odd rotors spinning clockwise).
:func:`check_allocation_matrix` recognises the labelling, compares with the library's
``allocation.allocation_matrix`` and says which entry is wrong and why (sign: position or spin;
size: arm angle or units), then plots both matrices row by row on the same axes.

The terms of ``A`` and the probe that catches each (one probe: the whole matrix at the notebook's
``l, c_T, c_Q``, both labellings; :func:`check_scaling` at two other vehicles):

* row 1, ``c_T`` per rotor: its sign (every sign flipped is named), its entries one by one;
* rows 2-3, ``l c_T [-sin a_i, cos a_i]``: the lever arm ``l`` (missing: named), the order of the
  cross product (rows rotated by 90 degrees: named), each entry's sign (named with its rotor), the
  arm angle (an entry's size);
* row 4, ``-+c_Q`` by spin: the spin directions (every sign flipped, or one entry: named);
* the row order (two rows swapped: named), the shape (transpose: named);
* the arguments themselves, not the notebook's constants: :func:`check_scaling`.
"""
import contextlib
import io

import numpy as np

from multirotor_lib.physics import airframe as _airframe
from multirotor_lib import course as _course
from multirotor_lib.physics import allocation as _allocation
from multirotor_lib.workbook.feedback import (CheckFailed, Report, as_array, call, check, close,
                                              compare_plot, function_name, show, state_note)

EXERCISE = "allocation matrix"
ROWS = ("u_T", "tau_x", "tau_y", "tau_z")
LABELLINGS = ("clockwise", "counterclockwise")
N_ROTORS = 8


def reference_matrix(l, c_T, c_Q, labelling):
    """The library's 4 x 8 allocation matrix of the course's octocopter for ``labelling``."""
    return _allocation.allocation_matrix(_airframe.octocopter(l, labelling=labelling), c_T, c_Q)


def _unit(row, l, c_T, c_Q):
    return (c_T, "c_T") if row == 0 else (c_Q, "c_Q") if row == 3 else (l * c_T, "l c_T")


def in_units(value, row, l, c_T, c_Q):
    """An entry written in the lecture's units of its row: ``+0.707 l c_T``, ``-c_Q``, ``0``.

    >>> in_units(-0.3 * 1.2e-5, 2, 0.3, 1.2e-5, 2e-7), in_units(0.3 * 1.2e-5 * 2 ** -0.5, 1, 0.3, 1.2e-5, 2e-7)
    ('-l c_T', '+0.707 l c_T')
    """
    scale, name = _unit(row, l, c_T, c_Q)
    k = value / scale
    if abs(k) < 1e-9:
        return "0"
    if abs(abs(k) - 1.0) < 1e-9:
        return ("+" if k > 0 else "-") + name
    return f"{k:+.3g} {name}"


def _entry(row, col):
    return f"entry ({row + 1}, {col + 1}) (A[{row}, {col}] in Python)"


def diagnose(A, l, c_T, c_Q):
    """Compare ``A`` (4, 8) with both labellings' reference; return (ok, labelling, messages)."""
    references = {lab: reference_matrix(l, c_T, c_Q, lab) for lab in LABELLINGS}
    for lab, ref in references.items():
        if close(A, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max()):
            return True, lab, [f"matches the {lab} labelling (rotors numbered {lab} seen from above)"]
    atol = 1e-9 * max(abs(l * c_T), abs(c_Q))
    wrong = {lab: ~np.isclose(A, ref, rtol=1e-6, atol=atol) for lab, ref in references.items()}
    lab = min(LABELLINGS, key=lambda k: int(wrong[k].sum()))
    ref, bad = references[lab], wrong[lab]
    messages = []
    # whole-row mistakes first: a row swap, a sign convention on a whole row
    for i in range(4):
        for j in range(4):
            if i != j and bad[i].any() and close(A[i], ref[j], atol=atol) and close(A[j], ref[i], atol=atol):
                return False, lab, [f"rows {i + 1} and {j + 1} are swapped: the rows are [u_T, tau_x, tau_y, tau_z] "
                                    f"(your row {i + 1} is the {ROWS[j]} row)"]
    if bad[3].all() and close(A[3], -ref[3], atol=atol):
        messages.append("row 4 (tau_z): every sign is flipped: check the spin directions; rotor 1 spins clockwise "
                        "seen from above, about +z of NED (z down), and its drag torque on the body is opposite to "
                        "its spin")
    if bad[0].all() and close(A[0], -ref[0], atol=atol):
        messages.append("row 1 (u_T): every sign is flipped: u_T is the total thrust, counted positive upwards "
                        "(along -z_b), so each rotor adds +c_T w_i^2")
    if bad[1:3].any() and close(A[1:3] * l, ref[1:3], atol=atol * l) and abs(l - 1.0) > 1e-9:
        messages.append("rows 2-3 (tau_x, tau_y): the lever arm l is missing: tau_i = p_i x (-T_i e3) with "
                        "p_i = l [cos a_i, sin a_i, 0], so each entry is l c_T times the sine or cosine")
    if bad[1].all() and bad[2].all() and close(A[1], ref[2], atol=atol) and close(A[2], -ref[1], atol=atol):
        messages.append("rows 2-3: your torques are the lever arm rotated by 90 degrees: tau_i = p_i x (-T_i e3) "
                        "with p_i = l [cos a_i, sin a_i, 0]; check the order of the cross product")
    if messages:
        return False, lab, messages
    # entry by entry: the first wrong entry (column by column, as rotors), and how many more
    cells = [(i, j) for j in range(N_ROTORS) for i in range(4) if bad[i, j]]
    i, j = cells[0]
    yours = in_units(A[i, j], i, l, c_T, c_Q)
    if np.isclose(A[i, j], -ref[i, j], rtol=1e-6, atol=atol) and ref[i, j] != 0:
        why = {0: "every rotor's thrust adds to u_T",
               1: "check the rotor's position (its y coordinate gives tau_x)",
               2: "check the rotor's position (its x coordinate gives tau_y)",
               3: "check the rotor's spin direction"}[i]
        text = f"{_entry(i, j)}: sign: your {ROWS[i]} for rotor {j + 1} is {yours}; {why}"
    elif ref[i, j] == 0:
        text = (f"{_entry(i, j)}: your {ROWS[i]} for rotor {j + 1} is {yours}, but this rotor's arm gives no "
                f"{ROWS[i]}; check the rotor's position")
    else:
        text = (f"{_entry(i, j)}: size: your {ROWS[i]} for rotor {j + 1} is {yours}; check the arm angle "
                f"(45 degree steps from arm 1, in radians for np.cos/np.sin) and the units of the row")
    if len(cells) > 1:
        text += f" ({len(cells) - 1} more entr{'y' if len(cells) == 2 else 'ies'} differ)"
    return False, lab, [text]


@check
def check_allocation_matrix(allocation_matrix, *, l=0.3, c_T=1.2e-5, c_Q=2.0e-7, plot=True):
    """Check the student's ``allocation_matrix(l, c_T, c_Q)`` at these values; print and plot the comparison.

    Returns the report (falsy when a mistake was found; under grading a mistake raises ``CheckFailed``).
    """
    report = Report(f"{EXERCISE} (l = {l:g} m, c_T = {c_T:g}, c_Q = {c_Q:g})")
    A = as_array(call(allocation_matrix, l, c_T, c_Q, exercise=EXERCISE), (4, N_ROTORS),
                 what=f"your {function_name(allocation_matrix)} result", exercise=EXERCISE,
                 hint="rows u_T, tau_x, tau_y, tau_z; one column per rotor")
    ok, labelling, messages = diagnose(A, l, c_T, c_Q)
    note = None if ok else state_note(allocation_matrix, lambda: (l, c_T, c_Q), exercise=EXERCISE)
    if note:
        report.failed(note)
    for message in messages:
        (report.passed if ok else report.failed)(message)
    if ok:
        rank = np.linalg.matrix_rank(A)
        report.passed(f"rank {rank}: the octocopter is underactuated, with a {N_ROTORS - rank}-dimensional null space")
    if plot:
        ref = reference_matrix(l, c_T, c_Q, labelling)
        scales = [c_T, l * c_T, l * c_T, c_Q]
        rotors = np.arange(1, N_ROTORS + 1)
        fig = compare_plot(rotors, [(A[i] / scales[i], ref[i] / scales[i]) for i in range(4)],
                           xlabel="rotor", ylabels=[f"{ROWS[i]} [{_unit(i, l, c_T, c_Q)[1]}]" for i in range(4)],
                           title=f"allocation matrix, row by row ({labelling} labelling)")
        show(fig, plot)
    return report.conclude()


@check
def check_scaling(allocation_matrix):
    """The matrix must follow its arguments (no notebook constants inside): checked at two other settings."""
    tilting = _course.TILTING_QUADROTOR   # the 2024/25 vehicle's rotors, and a small made-up one
    report = Report(f"{EXERCISE} built from its arguments")
    for l, c_T, c_Q in ((tilting.arm_length, tilting.c_f, tilting.c_m), (0.2, 3.0e-6, 8.0e-8)):
        try:
            with contextlib.redirect_stdout(io.StringIO()):     # one line per setting here, not the whole report
                check_allocation_matrix(allocation_matrix, l=l, c_T=c_T, c_Q=c_Q, plot=False)
        except CheckFailed as error:
            report.failed(f"{error} -- your matrix must be built from its arguments l, c_T, c_Q "
                          "(not from the notebook's constants)")
            break
        report.passed(f"l = {l:g} m, c_T = {c_T:g}, c_Q = {c_Q:g}: right")
    return report.conclude()

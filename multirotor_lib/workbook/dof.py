"""Workbook exercise 1a: the degrees of freedom of a multirotor by Gruebler's formula.

The student writes ``degrees_of_freedom(n_rotors, held)`` (an int); :func:`check_degrees_of_freedom`
compares it with ``airframe.degrees_of_freedom`` and explains the usual slips (the planar formula,
the ground and the body counted as one link in flight, a free body counted as a joint).

The terms of ``DoF = 6 (N - 1 - J) + sum f_i`` and the probe that catches each:

* the spatial factor 6 (not the planar 3): the flying count (``n + 3`` is named);
* the links N (ground and body one link when held, two when flying): both counts (``6 + n`` held, ``n``
  flying are named);
* the joints' freedoms ``f_i`` (one per rotor): the held count (0 is named) and the flying count (6 is named);
* the rotor count itself (no constant 8): ``rotors=(4, 6, 12)`` in the hidden check.
"""
from multirotor_lib.physics import airframe as _airframe
from multirotor_lib.workbook.feedback import Report, as_number, call, check, fail, state_note

EXERCISE = "degrees of freedom"


def _likely_slip(n, held, yours):
    """A sentence naming the slip that gives ``yours`` for ``n`` rotors, or None."""
    if held:
        if yours == 6 + n:
            return "that is the flying count: held fixed, the body and the ground are ONE link"
        if yours == 0:
            return "the rotors still spin when the body is held: each revolute joint adds f_i = 1"
        return None
    if yours == n:
        return ("that is the held count: flying, the ground and the body are two links (N = n + 2), "
                "and the body is joined to nothing")
    if yours == 6:
        return "the rotors' angles are coordinates too: each revolute joint adds f_i = 1"
    if yours == n + 3:
        return "that is the planar formula 3 (N - 1 - J); the vehicle moves in space: 6 (N - 1 - J)"
    return None


@check
def check_degrees_of_freedom(degrees_of_freedom, *, rotors=(8,)):
    """Check ``degrees_of_freedom(n_rotors, held)`` for each count in ``rotors``, held and flying."""
    report = Report(EXERCISE)
    for n in rotors:
        for held in (True, False):
            answer = call(degrees_of_freedom, n, held, exercise=EXERCISE)
            if isinstance(answer, bool):
                fail(EXERCISE, f"degrees of freedom are a whole number, got {answer!r}")
            yours = as_number(answer, what=f"your count for {n} rotors", exercise=EXERCISE)
            if not yours.is_integer():
                fail(EXERCISE, f"degrees of freedom are a whole number, got {yours!r}")
            yours = int(yours)
            expected = _airframe.degrees_of_freedom(n, held=held)
            state = "held fixed" if held else "flying"
            if yours == expected:
                report.passed(f"{n} rotors, {state}: {yours} DoF")
            else:
                slip = _likely_slip(n, held, yours)
                note = report.ok and state_note(degrees_of_freedom, lambda: (n, held), exercise=EXERCISE)
                if note:
                    report.failed(note)
                report.failed(f"{n} rotors, {state}: you count {yours} DoF; "
                              + (slip or "count the links N (the ground included), the joints J and their "
                                          "freedoms f_i in DoF = 6 (N - 1 - J) + sum f_i"))
    return report.conclude()

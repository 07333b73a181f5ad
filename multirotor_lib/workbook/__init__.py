"""The student workbook: the homework's "implement yourself" parts as plain numpy functions, checked.

One module per exercise; each has a ``check_...`` function that calls the student's function,
compares the result with the library's reference (never showing its code), prints what is right
and what is wrong, and plots the student's result and the reference's on the same axes:

============================  ==================================================  =========
module                        the student's function                              notebook
============================  ==================================================  =========
:mod:`.dof`                   ``degrees_of_freedom(n_rotors, held) -> int``        01
:mod:`.allocation`            ``allocation_matrix(l, c_T, c_Q) -> (4, 8)``          01
:mod:`.coriolis`              ``coriolis_matrix(eta, eta_dot, I_b) -> (3, 3)``       02
:mod:`.outer_loop`            ``outer_loop_inversion(mu, psi_d, m, g)``              02
:mod:`.ground_effect`         ``ground_effect_ratio(z, rho)``                        03
:mod:`.estimator`             ``butterworth_gains(r, wc)``, ``estimator_step(...)``  04
:mod:`.geometric`             ``geometric_controller(t, state, reference, ...)``     05
:mod:`.voliro`                ``voliro_allocation(wrench, l, c_f, c_m)``             06
============================  ==================================================  =========

In a notebook a failed check prints its ✗ lines and returns a falsy report (Run All goes on); under
grading (``MULTIROTOR_WORKBOOK_STRICT=1``) it raises :class:`~.feedback.CheckFailed` with the first
mistake's message. Grading a class with these checks is a tool of its own, :mod:`multirotor_tools.grading`.
"""
from multirotor_lib.workbook.feedback import CheckFailed

__all__ = ["CheckFailed"]

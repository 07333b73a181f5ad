"""Control allocation: from squared rotor speeds to the body wrench, and back.

Rotor ``i`` at ``p_i`` (FRD, [m]) with unit thrust axis ``a_i`` and spin ``s_i``
(+1 clockwise seen from above) produces, with ``T_i = c_T w_i^2`` and
``Q_i = c_Q w_i^2``,

    f_i   = T_i a_i
    tau_i = p_i x (T_i a_i) + s_i Q_i a_i

The drag term is the reaction to the motor torque, opposite to the spin: the
rotor turns about ``-s_i a_i``, so the body feels ``-Q_i (-s_i a_i) = s_i Q_i a_i``;
a flat clockwise rotor (``a_i = -e3``, ``s_i = +1``) gives ``-Q_i`` in ``tau_z``.
Stacking the columns ``[f_i; tau_i] / w_i^2`` gives the 6 x n wrench map
``[f_b; tau_b] = W w^2``; keeping ``u_T = -f_z`` and ``tau_b`` gives the 4 x n
allocation matrix of ``[u_T, tau_x, tau_y, tau_z]``. With ``c_T = 1`` and
``c_Q = kappa`` [m] (drag-to-thrust ratio) both map rotor thrusts [N] instead.

>>> from multirotor_lib.physics.airframe import quadrotor_plus
>>> A = allocation_matrix(quadrotor_plus(0.25), 1.0, 0.02)
>>> A.round(3)
array([[ 1.  ,  1.  ,  1.  ,  1.  ],
       [ 0.  , -0.25,  0.  ,  0.25],
       [ 0.25,  0.  , -0.25,  0.  ],
       [-0.02,  0.02, -0.02,  0.02]])
>>> sol = rotor_speeds_for([20.0, 0, 0, 0], quadrotor_plus(0.25), 1.0, 0.02)
>>> sol.ok, sol.squared_speeds.round(6)
(True, array([5., 5., 5., 5.]))
"""
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache
from numbers import Integral, Real

import numpy as np
import sympy as sp

from multirotor_lib.physics.airframe import PRESETS, Airframe, check_spin, labelling_sign
from multirotor_lib.checks import real_array


# ---------------------------------------------------------------------------------------------
# argument checks

def _check_airframe(airframe):
    if not isinstance(airframe, Airframe):
        raise TypeError(f"airframe must be an airframe.Airframe (e.g. airframe.octocopter()), "
                        f"got {type(airframe).__name__}")
    return airframe


def check_coefficients(c_T, c_Q):
    """``(c_T, c_Q)`` as floats: c_T > 0 [N s^2/rad^2], c_Q >= 0 [N m s^2/rad^2], both finite (else a ValueError naming it)."""
    for name, value, lowest in (("c_T", c_T, "positive"), ("c_Q", c_Q, "non-negative")):
        if isinstance(value, bool) or not isinstance(value, Real) or not np.isfinite(value):
            raise ValueError(f"{name} must be a finite number, got {value!r}")
    if c_T <= 0:
        raise ValueError(f"c_T must be positive [N s^2/rad^2] (thrust per squared speed), got {c_T!r}")
    if c_Q < 0:
        raise ValueError(f"c_Q must be non-negative [N m s^2/rad^2] (drag torque per squared speed), got {c_Q!r}")
    return float(c_T), float(c_Q)


# ---------------------------------------------------------------------------------------------
# numeric maps

def wrench_matrix(airframe, c_T, c_Q):
    """The 6 x n map ``W`` with ``[f_b; tau_b] = W w^2`` (w^2 in rad^2/s^2, f in N, tau in N m).

    Column i is ``[c_T a_i; c_T p_i x a_i + s_i c_Q a_i]`` (module docstring).
    """
    _check_airframe(airframe)
    c_T, c_Q = check_coefficients(c_T, c_Q)
    axes, positions, spins = airframe.axes, airframe.positions, airframe.spins
    force = c_T * axes.T
    torque = c_T * np.cross(positions, axes).T + c_Q * spins * axes.T
    return np.vstack([force, torque]) + 0.0


def allocation_matrix(airframe, c_T, c_Q):
    """The 4 x n allocation matrix of ``[u_T, tau_x, tau_y, tau_z]``, ``u_T = -f_z`` [N]."""
    W = wrench_matrix(airframe, c_T, c_Q)
    return np.vstack([-W[2], W[3:]]) + 0.0


# ---------------------------------------------------------------------------------------------
# underactuation and redundancy

@dataclass(frozen=True, eq=False)
class AllocationAnalysis:
    """Rank, controllable wrench directions and redundancy of a wrench map (see :func:`analyse`)."""
    wrench_map: np.ndarray               #: 6 x n
    singular_values: np.ndarray
    rank: int                            #: rank of the 6 x n wrench map
    controllable_directions: np.ndarray  #: 6 x rank, orthonormal basis of the reachable wrench space
    uncontrollable_directions: np.ndarray  #: 6 x (6 - rank), orthonormal complement
    null_space: np.ndarray               #: n x (n - rank), orthonormal: w^2 changes giving no wrench
    allocation_rank: int                 #: rank of the 4 x n [u_T, tau] matrix

    @property
    def n_rotors(self):
        return self.wrench_map.shape[1]

    @property
    def redundancy(self):
        """Dimension of the null space: rotor-speed combinations that change nothing."""
        return self.null_space.shape[1]

    @property
    def fully_actuated(self):
        """True when every body wrench (all 6 directions) can be produced: rank 6."""
        return self.rank == 6

    @property
    def underactuated(self):
        return not self.fully_actuated

    def __str__(self):
        kind = "fully actuated" if self.fully_actuated else f"underactuated ({6 - self.rank} wrench directions missing)"
        return (f"{self.n_rotors} rotors: rank {self.rank} of 6, {kind}; "
                f"null space of dimension {self.redundancy}")


def analyse(airframe, c_T, c_Q, *, tol=None):
    """Rank, reachable wrench directions and null space of the wrench map (SVD).

    ``tol`` is the singular-value threshold (default numpy's: ``max(6, n) eps s_max``); a
    given ``tol`` must be positive and not below that round-off level.
    A flat multirotor has rank 4 (no lateral force) whatever ``n``; its
    ``n - 4`` extra rotors give redundancy, not more actuated directions.
    """
    W = wrench_matrix(airframe, c_T, c_Q)
    U, s, Vt = np.linalg.svd(W)
    round_off = max(W.shape) * np.finfo(float).eps * (s[0] if s.size else 0.0)
    if tol is None:
        tol = round_off
    else:
        if isinstance(tol, (bool, np.bool_)) or not isinstance(tol, Real):
            raise TypeError(f"tol must be None or a positive number (a singular-value threshold), got {tol!r}")
        if not (np.isfinite(tol) and tol > 0):
            raise ValueError(f"tol must be None or a positive finite singular-value threshold, got {tol!r}: "
                             "a threshold <= 0 counts round-off as rank (a flat frame would look fully actuated)")
        if tol < round_off:
            raise ValueError(f"tol = {tol:g} is below the round-off level of this wrench map "
                             f"(max(6, n) eps s_max = {round_off:.3g}): singular values that are round-off "
                             "would count as rank; use None (that level) or a larger tol")
        tol = float(tol)
    rank = int(np.sum(s > tol))
    A = np.vstack([-W[2], W[3:]])
    return AllocationAnalysis(
        wrench_map=W, singular_values=s, rank=rank,
        controllable_directions=U[:, :rank], uncontrollable_directions=U[:, rank:],
        null_space=Vt[rank:].T, allocation_rank=int(np.linalg.matrix_rank(A, tol=tol)))


# ---------------------------------------------------------------------------------------------
# inverse allocation

class InfeasibleCommandError(ValueError):
    """A command needs negative or too large squared speeds, or lies outside the reachable wrench space."""


@dataclass(frozen=True, eq=False)
class RotorSpeedSolution:
    """Result of :func:`rotor_speeds_for`. Check ``ok`` (or ``feasible``/``reachable``) before use."""
    squared_speeds: np.ndarray  #: w_i^2 [rad^2/s^2] (thrusts [N] when c_T = 1), unclipped
    speeds: np.ndarray          #: w_i [rad/s]; NaN where w_i^2 < 0 (reported in ``violations``)
    thrusts: np.ndarray         #: c_T w_i^2 [N]
    achieved: np.ndarray        #: the command the solution actually produces
    residual: np.ndarray        #: achieved - command
    reachable: bool             #: command in the reachable wrench space
    feasible: bool              #: all w_min^2 <= w_i^2 <= w_max^2 (bounded: and the command is produced)
    violations: tuple           #: one message per rotor outside its limits
    message: str

    @property
    def ok(self):
        return self.reachable and self.feasible


#: The largest speed whose square is a finite float [rad/s] (about 1.3e154).
_LARGEST_SPEED = float(np.sqrt(np.finfo(float).max))


def _check_speed_limits(w_min, w_max):
    if isinstance(w_min, bool) or not isinstance(w_min, Real) or not np.isfinite(w_min) or w_min < 0:
        raise ValueError(f"w_min must be a finite non-negative speed [rad/s], got {w_min!r}")
    if w_min > _LARGEST_SPEED:
        raise ValueError(f"w_min must be a speed whose square is finite (below {_LARGEST_SPEED:.3g} rad/s), "
                         f"got {w_min!r}")
    if w_max is not None:
        if isinstance(w_max, bool) or not isinstance(w_max, Real) or not np.isfinite(w_max) or w_max <= w_min:
            raise ValueError(f"w_max must be None or a finite speed [rad/s] above w_min={w_min}, got {w_max!r}")
        if w_max > _LARGEST_SPEED:
            raise ValueError(f"w_max must be None (no upper limit) or a speed whose square is finite "
                             f"(below {_LARGEST_SPEED:.3g} rad/s), got {w_max!r}")
    return float(w_min), (None if w_max is None else float(w_max))


def rotor_speeds_for(command, airframe, c_T, c_Q, *, w_max=None, w_min=0.0, method="pinv", strict=False):
    """Squared rotor speeds producing ``command`` (inverse allocation).

    ``command`` is ``[u_T, tau_x, tau_y, tau_z]`` (4) or a full wrench ``[f_b; tau_b]`` (6)
    [N, N m]. ``method="pinv"``: the minimum-norm solution ``w^2 = A^+ command``
    (Moore-Penrose pseudo-inverse, any number of rotors). ``method="bounded"``:
    a least-squares solve within ``[w_min^2, w_max^2]`` (scipy ``lsq_linear``),
    which uses the null space to avoid limits when it can.

    Nothing is clipped: speeds outside the limits are listed in ``violations``
    (``feasible=False``) and a command outside the reachable wrench space gives
    ``reachable=False``. The bounded solve never leaves the limits: it is
    ``feasible`` only when it produces the command, and otherwise lists the rotors
    held at a limit (stopped at ``w = 0`` where the command needs a negative squared
    speed, or saturated at ``w_max``); ``reachable`` still says whether the command
    lies in the reachable wrench space, limits aside. With ``strict=True`` any
    failure raises :class:`InfeasibleCommandError`.
    """
    _check_airframe(airframe)
    c_T, c_Q = check_coefficients(c_T, c_Q)
    w_min, w_max = _check_speed_limits(w_min, w_max)
    b = np.array(real_array(command, "command"))
    if b.shape == (4,):
        A, labels = allocation_matrix(airframe, c_T, c_Q), ("u_T", "tau_x", "tau_y", "tau_z")
    elif b.shape == (6,):
        A, labels = wrench_matrix(airframe, c_T, c_Q), ("f_x", "f_y", "f_z", "tau_x", "tau_y", "tau_z")
    else:
        raise ValueError(f"command must be [u_T, tau_x, tau_y, tau_z] (4) or [f_b; tau_b] (6), got shape {b.shape}")
    if not np.all(np.isfinite(b)):
        raise ValueError(f"command must be finite, got {b}")
    lower = w_min ** 2
    upper = np.inf if w_max is None else w_max ** 2
    if method == "pinv":
        w2 = np.linalg.pinv(A) @ b
    elif method == "bounded":
        from scipy.optimize import lsq_linear
        w2 = lsq_linear(A, b, bounds=(lower, upper), method="bvls").x
    else:
        raise ValueError(f"method must be 'pinv' or 'bounded', got {method!r}")

    achieved = A @ w2
    residual = achieved - b
    scale = max(np.linalg.norm(b), np.linalg.norm(A, 2) * np.linalg.norm(w2), 1e-12)
    met = bool(np.linalg.norm(residual) <= 1e-9 * scale)
    band = 1e-9 * max(np.max(np.abs(w2)), 1.0)
    off_by = lambda r, s: ", ".join(f"{name} off by {x:+.3g}" for name, x in zip(labels, r)  # noqa: E731
                                     if abs(x) > 1e-9 * s)
    parts, violations = [], []
    if method == "pinv":
        reachable = met   # the minimum-norm solution reaches every command of the column space
        for i, value in enumerate(w2):
            if value < lower - band:
                what = "negative squared speed" if lower == 0 else f"below w_min^2 = {lower:.6g}"
                violations.append(f"rotor {i + 1}: w^2 = {value:.6g} rad^2/s^2 ({what})")
            elif value > upper + band:
                violations.append(f"rotor {i + 1}: w^2 = {value:.6g} rad^2/s^2 (above w_max^2 = {upper:.6g})")
        feasible = not violations
        if not reachable:
            parts.append(f"command not in the reachable wrench space (closest reachable: {off_by(residual, scale)})")
        if not feasible:
            parts.append("rotor limits violated: " + "; ".join(violations))
    else:
        # The bounded solve stays within the limits by construction, so it is feasible only when it
        # REACHES the command; whether the command lies in the reachable wrench space at all is a
        # question for the unconstrained (pseudo-inverse) solution.
        free = np.linalg.pinv(A) @ b
        free_residual = A @ free - b
        free_scale = max(np.linalg.norm(b), np.linalg.norm(A, 2) * np.linalg.norm(free), 1e-12)
        reachable = bool(np.linalg.norm(free_residual) <= 1e-9 * free_scale)
        feasible = met
        if not met:
            for i, value in enumerate(w2):
                if value <= lower + band:
                    what = ("stopped at w = 0: the command needs a negative squared speed" if lower == 0
                            else f"held at w_min^2 = {lower:.6g} rad^2/s^2: the command needs less")
                    violations.append(f"rotor {i + 1} {what}")
                elif value >= upper - band:
                    violations.append(f"rotor {i + 1} saturated at w_max^2 = {upper:.6g} rad^2/s^2: "
                                      "the command needs more")
            limits_bind = bool(np.linalg.norm(residual) > np.linalg.norm(free_residual) + 1e-9 * scale)
            if not reachable:
                parts.append("command not in the reachable wrench space (closest reachable: "
                             f"{off_by(free_residual, free_scale)})")
            if reachable or limits_bind:
                parts.append("command not reached within the rotor limits (closest within the limits: "
                             f"{off_by(residual, scale)})" + (": " + "; ".join(violations) if violations else ""))
    message = "ok" if not parts else "; ".join(parts)
    if strict and parts:
        raise InfeasibleCommandError(message)
    with np.errstate(invalid="ignore"):
        speeds = np.where(w2 >= 0, np.sqrt(np.abs(w2)), np.nan)
    return RotorSpeedSolution(squared_speeds=w2, speeds=speeds, thrusts=c_T * w2, achieved=achieved,
                              residual=residual, reachable=reachable, feasible=feasible,
                              violations=tuple(violations), message=message)


def rounded_matrix(matrix, *, digits=3):
    """``matrix`` (2-D, real) for display: each entry to ``digits`` significant figures, and those
    below 1e-12 of the largest finite entry exactly 0 (round-off of a zero); NaN and inf kept, never
    zeroed, and never zeroing the others.

    >>> rounded_matrix([[1.23456, 1e-20], [np.inf, -2.0]])
    array([[ 1.23,  0.  ],
           [  inf, -2.  ]])
    """
    M = real_array(matrix, "matrix")
    if M.ndim != 2:
        raise ValueError(f"matrix must be 2-D, got shape {M.shape}")
    if isinstance(digits, (bool, np.bool_)) or not isinstance(digits, Integral) or digits < 1:
        raise ValueError(f"digits must be a positive whole number of significant figures, got {digits!r}")
    finite = np.isfinite(M)
    largest = np.abs(M[finite]).max() if finite.any() else 0.0   # NaN and inf must not zero the others
    rounded = np.array([[float(f"{x:.{digits}g}") for x in row] for row in M]).reshape(M.shape)
    rounded[finite & (np.abs(M) <= 1e-12 * max(largest, 1e-300))] = 0.0
    return rounded


def matrix_latex(matrix, *, digits=3):
    r"""LaTeX of a numeric matrix rounded to ``digits`` significant figures (:func:`rounded_matrix`;
    for notebook display). NaN and infinite entries are shown as such (``\text{NaN}``, ``\infty``).

    >>> print(matrix_latex([[1.0, 0.0], [0.123456, -2.0]]))
    \left[\begin{matrix}1.0 & 0\\0.123 & -2.0\end{matrix}\right]
    """
    def entry(x):
        if np.isnan(x):
            return sp.nan
        if np.isinf(x):
            return sp.oo if x > 0 else -sp.oo
        return sp.Float(x, digits) if x != 0 else sp.Integer(0)

    return sp.latex(sp.Matrix([[entry(x) for x in row] for row in rounded_matrix(matrix, digits=digits)]))


# ---------------------------------------------------------------------------------------------
# symbolic derivation

@dataclass(frozen=True, eq=False)
class RotorTerms:
    """The symbolic contribution of one rotor to the wrench."""
    index: int            #: 1-based
    position: sp.Matrix   #: p_i [m]
    axis: sp.Matrix       #: a_i
    spin: int             #: s_i
    force: sp.Matrix      #: f_i = c_T w_i^2 a_i
    thrust_torque: sp.Matrix  #: p_i x f_i
    drag_torque: sp.Matrix    #: s_i c_Q w_i^2 a_i


@dataclass(frozen=True, eq=False)
class AllocationDerivation:
    """Result of :func:`allocation_symbolic`: symbols, per-rotor terms and the matrices."""
    l: sp.Symbol
    c_T: sp.Symbol
    c_Q: sp.Symbol
    omega: tuple            #: rotor speed symbols w_1..w_n
    rotors: tuple           #: RotorTerms, one per rotor
    wrench: sp.Matrix       #: [f_b; tau_b] in terms of w_i^2 (6 x 1)
    wrench_map: sp.Matrix   #: 6 x n
    allocation: sp.Matrix   #: 4 x n, rows [u_T, tau_x, tau_y, tau_z]
    extra_symbols: tuple = ()  #: e.g. a symbolic tilt angle

    @property
    def squared_speeds(self):
        return sp.Matrix([w ** 2 for w in self.omega])

    def numeric(self, matrix="allocation", **values):
        """The 4 x n (``matrix="allocation"``) or 6 x n (``"wrench"``) map with numbers put in.

        ``values`` give ``l``, ``c_T``, ``c_Q`` (and any extra symbol by name).
        """
        M = {"allocation": self.allocation, "wrench": self.wrench_map}[matrix]
        symbols = {s.name: s for s in (self.l, self.c_T, self.c_Q, *self.extra_symbols)}
        unknown = set(values) - set(symbols)
        if unknown:
            raise ValueError(f"unknown symbol(s) {sorted(unknown)}; expected some of {sorted(symbols)}")
        missing = {name for name in symbols if name not in values and symbols[name] in M.free_symbols}
        if missing:
            raise ValueError(f"numeric(): give a value for {sorted(missing)}")
        subs = {symbols[name]: v for name, v in values.items()}
        return np.array(M.subs(subs).evalf(), dtype=float)

    def steps_latex(self, *, rotors=None):
        """The derivation as a list of LaTeX lines (for ``IPython.display.Math``).

        ``rotors`` (1-based indices) limits the per-rotor lines shown; all by default.
        """
        L = sp.latex
        lines = [
            r"T_i = c_T \omega_i^2,\quad Q_i = c_Q \omega_i^2,\quad "
            r"f_i = T_i\, a_i,\quad \tau_i = p_i \times (T_i\, a_i) + s_i\, Q_i\, a_i",
        ]
        chosen = range(1, len(self.rotors) + 1) if rotors is None else rotors
        for i in chosen:
            r = self.rotors[i - 1]
            sense = "clockwise" if r.spin == 1 else "counter-clockwise"
            lines.append(
                rf"p_{{{i}}} = {L(r.position.T)}^T,\ a_{{{i}}} = {L(r.axis.T)}^T,\ s_{{{i}}} = {r.spin:+d}"
                rf"\ (\text{{{sense}}})")
            lines.append(
                rf"p_{{{i}}} \times f_{{{i}}} = {L(r.thrust_torque.T)}^T,\quad "
                rf"s_{{{i}}} Q_{{{i}}} a_{{{i}}} = {L(r.drag_torque.T)}^T")
        lines.append(r"\begin{bmatrix} f_b \\ \tau_b \end{bmatrix} = \sum_i \begin{bmatrix} f_i \\ \tau_i "
                     r"\end{bmatrix} = W\,\omega^2,\qquad W = " + L(self.wrench_map))
        lines.append(r"\begin{bmatrix} u_T \\ \tau_x \\ \tau_y \\ \tau_z \end{bmatrix} = "
                     + L(self.allocation) + L(self.squared_speeds) + r",\qquad u_T = -f_z")
        return lines


#: The exact values a regular layout's unit vectors take: ±cos(k π/12), k = 0..12 (0, 1/2,
#: sqrt(2)/2, sqrt(3)/2, (sqrt(6) ± sqrt(2))/4, 1 and their negatives).
_SURDS = tuple((float(v), v) for v in {sp.cos(k * sp.pi / 12) * sign for k in range(13) for sign in (1, -1)})


@lru_cache(maxsize=512)
def _exact(value):
    """A float as an exact sympy number when it is ±cos(k π/12) (0, 1/2, sqrt(2)/2, ...) or a
    fraction with a denominator up to 64, to 1e-12; else a Float (a tilted rotor's sin 20°, say)."""
    for number, exact in _SURDS:
        if abs(number - value) < 1e-12:
            return exact
    fraction = Fraction(value).limit_denominator(64)
    if abs(float(fraction) - value) < 1e-12:
        return sp.Rational(fraction.numerator, fraction.denominator)
    return sp.Float(value)


def _tidy(expr):
    """simplify() exact expressions; only expand() those with floats (simplify is slow on them)."""
    return sp.expand(expr) if expr.has(sp.Float) else sp.simplify(expr)


def _rotor_geometry_from_count(n, labelling, first_rotor_angle, first_spin, tilt):
    if isinstance(n, bool) or not isinstance(n, Integral) or n < 1:
        raise ValueError(f"n_rotors must be a positive integer, got {n!r}")
    sigma = labelling_sign(labelling)
    first_spin = check_spin(first_spin, "first_spin")
    a1 = sp.sympify(first_rotor_angle)
    if a1.is_Float:
        a1 = sp.nsimplify(a1 / sp.pi, tolerance=1e-12, rational=True) * sp.pi
    tilt = sp.sympify(tilt)
    geometry = []
    for k in range(n):
        a = a1 + sigma * 2 * sp.pi * k / n
        alternate = 1 if k % 2 == 0 else -1
        beta = alternate * tilt
        position = sp.Matrix([sp.cos(a), sp.sin(a), 0])
        axis = sp.Matrix([-sp.sin(beta) * sp.sin(a), sp.sin(beta) * sp.cos(a), -sp.cos(beta)])
        geometry.append((position, axis, alternate * first_spin))
    return geometry


def allocation_symbolic(frame, *, labelling="clockwise", first_rotor_angle=0, first_spin=+1, tilt=0):
    """Derive the wrench map and the allocation matrix with sympy, from geometry and spins.

    ``frame`` is either a number of rotors ``n`` (a regular layout, rotor i at
    ``l [cos a_i, sin a_i, 0]``, ``a_i = first_rotor_angle + sigma (i-1) 2 pi/n``,
    axes tilted about the arms by ``+-tilt``, which may be a sympy symbol), a preset
    name from :data:`airframe.PRESETS` (built with ``labelling`` and ``first_spin``),
    or an :class:`Airframe` (positions taken relative to its arm length).
    The arm length ``l`` and the coefficients ``c_T``, ``c_Q`` are symbols.

    >>> d = allocation_symbolic(4)
    >>> d.allocation
    Matrix([
    [  c_T,    c_T,    c_T,   c_T],
    [    0, -c_T*l,      0, c_T*l],
    [c_T*l,      0, -c_T*l,     0],
    [ -c_Q,    c_Q,   -c_Q,   c_Q]])
    """
    l = sp.Symbol("l", positive=True)
    c_T, c_Q = sp.symbols("c_T c_Q", positive=True)
    if isinstance(frame, str):
        if frame not in PRESETS:
            raise ValueError(f"unknown preset {frame!r}; choose one of {sorted(PRESETS)}")
        frame = PRESETS[frame](1.0, labelling=labelling, first_spin=first_spin)
    if isinstance(frame, Airframe):
        geometry = [(sp.Matrix([_exact(float(x / frame.arm_length)) for x in r.position]),
                     sp.Matrix([_exact(float(x)) for x in r.axis]), r.spin) for r in frame.rotors]
    else:
        geometry = _rotor_geometry_from_count(frame, labelling, first_rotor_angle, first_spin, tilt)
    n = len(geometry)
    omega = sp.symbols(f"omega_1:{n + 1}", positive=True)
    rotors, columns = [], []
    wrench = sp.zeros(6, 1)
    for i, ((unit_position, axis, spin), w) in enumerate(zip(geometry, omega), start=1):
        position = l * unit_position
        force = c_T * w ** 2 * axis
        thrust_torque = position.cross(force).applyfunc(_tidy)
        drag_torque = spin * c_Q * w ** 2 * axis
        rotors.append(RotorTerms(i, position, axis, spin, force, thrust_torque, drag_torque))
        wrench += force.col_join(thrust_torque + drag_torque)
    W = sp.Matrix(6, n, lambda row, col: _tidy(sp.expand(wrench[row]).coeff(omega[col], 2)))
    allocation = (-W[2, :]).col_join(W[3:, :])
    extra = tuple(sorted(sp.sympify(tilt).free_symbols, key=lambda s: s.name))
    return AllocationDerivation(l=l, c_T=c_T, c_Q=c_Q, omega=omega, rotors=tuple(rotors),
                                wrench=wrench, wrench_map=W, allocation=allocation, extra_symbols=extra)

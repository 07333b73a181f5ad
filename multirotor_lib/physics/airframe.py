"""Multirotor airframes: rotor geometry, presets, degrees of freedom.

Conventions (those of the course):

* Body frame FRD: x forward, y right, z down. Rotor positions are in metres.
* ``Rotor.axis`` is the unit direction of the rotor's thrust FORCE in FRD. Thrust
  acts along ``-z_b``, so a flat rotor has ``axis = [0, 0, -1]``.
* ``Rotor.spin = +1``: the rotor turns clockwise seen from above, i.e. positively
  about ``+z_b`` (down); more generally positively about ``-axis``.
  ``spin = -1``: counter-clockwise seen from above.
* Preset rotor ``i`` (1-based) sits at ``l [cos a_i, sin a_i, 0]`` with
  ``a_i = a_1 + sigma (i - 1) 360deg / n``; ``sigma = +1`` for the "clockwise"
  labelling (angles grow from body x towards body y, which is clockwise seen
  from above in NED) and ``-1`` for "counterclockwise". Spins alternate starting
  with ``first_spin`` (the course: odd rotors clockwise, ``first_spin=+1``).
  The labelling only renumbers the rotors; the vehicle is the same.

>>> frame = octocopter(0.3)
>>> frame.n_rotors, frame.spins[:3]
(8, array([ 1, -1,  1]))
>>> np.allclose(frame.positions[2], [0.0, 0.3, 0.0])   # rotor 3 on the right arm
True
>>> degrees_of_freedom(8, held=True), degrees_of_freedom(8, held=False)
(8, 14)
>>> configuration_space(8, held=False)
'R^3 x SO(3) x T^8'
"""
from dataclasses import dataclass, field, KW_ONLY
from numbers import Integral, Real

import numpy as np

from multirotor_lib.checks import real_array

#: Two rotors closer than this [m] are "coincident".
COINCIDENT_TOL = 1e-6
#: The longest arm a regular layout accepts [m] (far beyond any vehicle; keeps its rounding finite).
_LONGEST_ARM = 1e100
#: The most rotors a regular layout accepts (its pairwise-distance check grows as n^2).
MAX_ROTORS = 1000

#: Directions in which rotors are numbered, seen from above, and their sign ``sigma`` in
#: ``a_i = a_1 + sigma (i - 1) 2 pi / n``.
LABELLINGS = {"clockwise": +1, "counterclockwise": -1}


def labelling_sign(labelling):
    """``sigma`` of the rotor numbering ``labelling`` (:data:`LABELLINGS`): +1 clockwise, -1 counter-clockwise.

    >>> labelling_sign("counterclockwise")
    -1
    """
    if not isinstance(labelling, str) or labelling not in LABELLINGS:
        raise ValueError(f"labelling must be 'clockwise' or 'counterclockwise', got {labelling!r}")
    return LABELLINGS[labelling]


def _finite_vector3(value, name):
    v = np.array(real_array(value, name))
    if v.shape != (3,):
        raise ValueError(f"{name} must be a 3-vector, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite, got {v}")
    return v


def check_spin(spin, name="spin"):
    """``spin`` as an int after checking it is +1 (clockwise seen from above) or -1."""
    if isinstance(spin, bool) or not isinstance(spin, Real) or spin not in (1, -1):
        raise ValueError(f"{name} must be +1 (clockwise seen from above) or -1 "
                         f"(counter-clockwise), got {spin!r}")
    return int(spin)


def _check_positive_length(value, name):
    if isinstance(value, bool) or not isinstance(value, Real) or not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive finite length [m], got {value!r}")
    return float(value)


@dataclass(frozen=True, eq=False)
class Rotor:
    """One rotor: ``position`` (3,) [m] in FRD, unit thrust ``axis`` (3,), ``spin`` +1/-1.

    The axis is normalised on construction; a zero-length axis is rejected.

    >>> Rotor([0.2, 0, 0], [0, 0, -2], +1).axis
    array([ 0.,  0., -1.])
    """
    position: np.ndarray
    axis: np.ndarray
    spin: int

    def __post_init__(self):
        position = _finite_vector3(self.position, "position")
        axis = _finite_vector3(self.axis, "axis")
        norm = np.linalg.norm(axis)
        if not np.isfinite(norm):   # |axis| overflows (entries near 1e308): scale it first
            axis = axis / np.max(np.abs(axis))
            norm = np.linalg.norm(axis)
        if norm < 1e-12:
            raise ValueError(f"axis must be a non-zero direction (the thrust direction), got {axis}")
        axis = axis / norm
        for arr in (position, axis):
            arr.flags.writeable = False
        object.__setattr__(self, "position", position)
        object.__setattr__(self, "axis", axis)
        object.__setattr__(self, "spin", check_spin(self.spin))

    @property
    def turns_clockwise(self):
        """True when the rotor turns clockwise seen from above (``spin == +1``)."""
        return self.spin == 1

    def __eq__(self, other):
        if not isinstance(other, Rotor):
            return NotImplemented
        return (np.array_equal(self.position, other.position)
                and np.array_equal(self.axis, other.axis) and self.spin == other.spin)

    def __hash__(self):
        return hash((tuple(self.position), tuple(self.axis), self.spin))


def _as_rotor(item, index):
    if isinstance(item, Rotor):
        return item
    if isinstance(item, dict):
        args, kwargs = (), item
    else:
        try:
            args, kwargs = tuple(item), {}
        except TypeError:
            raise TypeError(f"rotor {index + 1} must be a Rotor or (position, axis, spin), "
                            f"got {type(item).__name__}") from None
    try:
        return Rotor(*args, **kwargs)
    except (TypeError, ValueError) as err:
        raise type(err)(f"rotor {index + 1}: {err}") from None


@dataclass(frozen=True, eq=False)
class Airframe:
    """A multirotor airframe: an ordered tuple of rotors (rotor 1 first).

    ``rotors`` may be :class:`Rotor` objects or ``(position, axis, spin)`` triples.
    ``arm_length`` [m] defaults to the mean distance of the rotors from the body
    origin. Rejected: no rotors, coincident rotors, invalid rotors (the message
    names the rotor).
    """
    rotors: tuple
    _: KW_ONLY
    name: str
    arm_length: float = None
    _positions: np.ndarray = field(init=False, repr=False)
    _axes: np.ndarray = field(init=False, repr=False)
    _spins: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.strip():
            raise TypeError(f"name must be a non-empty string, got {self.name!r}")
        try:
            items = list(self.rotors)
        except TypeError:
            raise TypeError(f"rotors must be a sequence of Rotor objects, got {type(self.rotors).__name__}") from None
        if len(items) == 0:
            raise ValueError("an airframe needs at least one rotor; rotors is empty")
        rotors = tuple(_as_rotor(item, i) for i, item in enumerate(items))
        positions = np.array([r.position for r in rotors])
        gaps = np.linalg.norm(positions[:, None, :] - positions[None, :, :], axis=-1)
        gaps[np.diag_indices(len(rotors))] = np.inf
        i, j = np.unravel_index(np.argmin(gaps), gaps.shape)
        if gaps[i, j] < COINCIDENT_TOL:
            raise ValueError(f"rotors {min(i, j) + 1} and {max(i, j) + 1} are coincident "
                             f"(both at {positions[i]} m): every rotor needs its own position")
        if self.arm_length is None:
            arm_length = float(np.mean(np.linalg.norm(positions, axis=1)))
            if arm_length <= 0:
                raise ValueError("arm_length could not be inferred (single rotor at the origin); pass arm_length")
        else:
            arm_length = _check_positive_length(self.arm_length, "arm_length")
        axes = np.array([r.axis for r in rotors])
        spins = np.array([r.spin for r in rotors], dtype=int)
        for arr in (positions, axes, spins):
            arr.flags.writeable = False
        object.__setattr__(self, "rotors", rotors)
        object.__setattr__(self, "arm_length", arm_length)
        object.__setattr__(self, "_positions", positions)
        object.__setattr__(self, "_axes", axes)
        object.__setattr__(self, "_spins", spins)

    @property
    def positions(self):
        """Rotor positions, shape (n, 3) [m], FRD."""
        return self._positions

    @property
    def axes(self):
        """Unit thrust directions, shape (n, 3), FRD."""
        return self._axes

    @property
    def spins(self):
        """Spin directions, shape (n,): +1 clockwise, -1 counter-clockwise seen from above."""
        return self._spins

    @property
    def n_rotors(self):
        """Number of rotors."""
        return len(self.rotors)

    @property
    def neighbour_distance(self):
        """Distance between neighbouring rotors [m]: the smallest rotor-to-rotor distance.

        For ``n`` rotors on a regular polygon of radius ``l`` this is
        ``2 l sin(pi / n)`` (the ``d`` of the multirotor ground-effect model).
        Infinite for a single rotor.
        """
        if self.n_rotors < 2:
            return float("inf")
        p = self._positions
        gaps = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)
        return float(np.min(gaps[~np.eye(self.n_rotors, dtype=bool)]))

    @property
    def is_coplanar_parallel(self):
        """True when all thrust axes are parallel (the classic flat multirotor)."""
        return bool(np.allclose(np.cross(self._axes, self._axes[0]), 0.0, atol=1e-12))

    def __repr__(self):
        return f"Airframe(name={self.name!r}, n_rotors={self.n_rotors}, arm_length={self.arm_length:g})"


# ---------------------------------------------------------------------------------------------
# presets

def rotor_angles(n_rotors, *, labelling="clockwise", first_rotor_angle=0.0):
    """Arm angles ``a_i`` [rad] of a regular layout, ``a_i = a_1 + sigma (i-1) 2 pi / n``.

    Angles are measured from body x, positive towards body y (clockwise seen
    from above in NED); ``sigma`` is +1 for ``labelling="clockwise"``, -1 for
    ``"counterclockwise"``. Returned wrapped to ``(-pi, pi]``.

    >>> np.degrees(rotor_angles(4, labelling="counterclockwise"))
    array([  0., -90., 180.,  90.])
    """
    if isinstance(n_rotors, bool) or not isinstance(n_rotors, Integral) or n_rotors < 1:
        raise ValueError(f"n_rotors must be a positive integer, got {n_rotors!r}")
    if n_rotors > MAX_ROTORS:   # a layout checks every pair of rotors: n^2 distances
        raise ValueError(f"n_rotors must be at most {MAX_ROTORS} for a regular layout, got {n_rotors!r}")
    sigma = labelling_sign(labelling)
    a = first_rotor_angle + sigma * 2.0 * np.pi * np.arange(n_rotors) / n_rotors
    wrapped = np.pi - np.mod(np.pi - a, 2.0 * np.pi)
    wrapped[np.isclose(wrapped, -np.pi)] = np.pi
    return np.round(wrapped, 15)


def tilted_axis(arm_angle, tilt):
    """Thrust axis of a rotor on the arm at ``arm_angle`` tilted by ``tilt`` [rad] about the arm.

    ``-e3`` rotated about the radial unit vector ``r = [cos a, sin a, 0]`` by
    ``tilt`` (Rodrigues): ``axis = -cos(tilt) e3 + sin(tilt) [-sin a, cos a, 0]``.
    """
    return np.array([-np.sin(tilt) * np.sin(arm_angle), np.sin(tilt) * np.cos(arm_angle), -np.cos(tilt)])


def regular_multirotor(n_rotors, arm_length, *, labelling="clockwise", first_rotor_angle=0.0,
                       first_spin=+1, tilt=0.0, name=None):
    """Rotors on a regular polygon of radius ``arm_length`` [m], spins alternating from ``first_spin``.

    ``tilt`` [rad], |tilt| < pi/2: rotor axes tilted about their arms by
    ``+tilt, -tilt, +tilt, ...`` (rotor 1 positive); 0 gives the flat multirotor.
    """
    arm_length = _check_positive_length(arm_length, "arm_length")
    if arm_length > _LONGEST_ARM:   # the layout rounds positions to 1e-15 m: 1e15 * length must stay finite
        raise ValueError(f"arm_length must be a positive finite length [m] up to {_LONGEST_ARM:g} m, got {arm_length!r}")
    first_spin = check_spin(first_spin, "first_spin")
    if isinstance(tilt, bool) or not isinstance(tilt, Real) or not np.isfinite(tilt) or abs(tilt) >= np.pi / 2:
        raise ValueError(f"tilt must be an angle [rad] with |tilt| < pi/2, got {tilt!r}")
    if isinstance(first_rotor_angle, bool) or not isinstance(first_rotor_angle, Real) \
            or not np.isfinite(first_rotor_angle):
        raise ValueError(f"first_rotor_angle must be a finite angle [rad], got {first_rotor_angle!r}")
    angles = rotor_angles(n_rotors, labelling=labelling, first_rotor_angle=first_rotor_angle)
    rotors = []
    for k, a in enumerate(angles):
        alternate = 1 if k % 2 == 0 else -1
        position = arm_length * np.array([np.cos(a), np.sin(a), 0.0])
        axis = np.round(tilted_axis(a, alternate * tilt), 15) + 0.0  # + 0.0 turns -0.0 into 0.0
        rotors.append(Rotor(np.round(position, 15) + 0.0, axis, alternate * first_spin))
    if name is None:
        name = f"regular {n_rotors}-rotor"
    try:
        return Airframe(rotors, name=name, arm_length=arm_length)
    except ValueError as err:
        if "coincident" not in str(err):
            raise
        raise ValueError(f"arm_length = {arm_length:g} m is too short for {n_rotors} rotors: {err}") from None


def quadrotor_plus(arm_length=0.25, *, labelling="clockwise", first_spin=+1, tilt=0.0):
    """Quadrotor in '+' configuration: rotor 1 on the front arm (body x). ``arm_length`` [m]."""
    return regular_multirotor(4, arm_length, labelling=labelling, first_spin=first_spin, tilt=tilt,
                              name="quadrotor +")


def quadrotor_x(arm_length=0.25, *, labelling="clockwise", first_spin=+1, tilt=0.0):
    """Quadrotor in 'x' configuration: rotor 1 front-right, at 45 deg from body x. ``arm_length`` [m]."""
    return regular_multirotor(4, arm_length, labelling=labelling, first_rotor_angle=np.pi / 4,
                              first_spin=first_spin, tilt=tilt, name="quadrotor x")


def _first_angle(n, x_axis_on):
    if x_axis_on == "arm":
        return 0.0
    if x_axis_on == "between":
        return np.pi / n
    raise ValueError(f"x_axis_on must be 'arm' (body x along arm 1) or 'between' (between two arms), "
                     f"got {x_axis_on!r}")


def hexarotor(arm_length=0.25, *, labelling="clockwise", x_axis_on="arm", first_spin=+1, tilt=0.0):
    """Hexarotor, arms at 60 deg; body x along arm 1 (``x_axis_on="arm"``) or 30 deg off ("between")."""
    return regular_multirotor(6, arm_length, labelling=labelling, first_rotor_angle=_first_angle(6, x_axis_on),
                              first_spin=first_spin, tilt=tilt, name="hexarotor")


def octocopter(arm_length=0.25, *, labelling="clockwise", x_axis_on="arm", first_spin=+1, tilt=0.0):
    """The course's octocopter: 8 coplanar arms at 45 deg, body x along arm 1, odd rotors clockwise."""
    return regular_multirotor(8, arm_length, labelling=labelling, first_rotor_angle=_first_angle(8, x_axis_on),
                              first_spin=first_spin, tilt=tilt, name="octocopter")


def tilted_hexarotor(arm_length=0.25, tilt=np.radians(20.0), *, labelling="clockwise", first_spin=+1):
    """Hexarotor whose rotor axes are tilted about their arms by alternating ``+-tilt`` [rad].

    With ``tilt != 0`` the six thrusts no longer share a direction and the
    wrench map reaches rank 6 (full actuation), except at ``tan(tilt) = c_Q / (c_T l)``
    where the yaw moment of the tilted thrust cancels the drag torque (rank 5).
    The 20 deg default is illustrative.
    """
    frame = hexarotor(arm_length, labelling=labelling, first_spin=first_spin, tilt=tilt)
    return Airframe(frame.rotors, name="tilted hexarotor", arm_length=frame.arm_length)


#: Preset name -> constructor (each callable with no arguments, or with the arm length first).
PRESETS = {
    "quadrotor_plus": quadrotor_plus,
    "quadrotor_x": quadrotor_x,
    "hexarotor": hexarotor,
    "octocopter": octocopter,
    "tilted_hexarotor": tilted_hexarotor,
}


def preset(name, arm_length=0.25, *, labelling="clockwise", tilt=None):
    """Build the preset ``name`` (a key of :data:`PRESETS`) with a labelling and a tilt [rad].

    ``tilt=None`` keeps the preset's own (flat, or 20 deg for ``"tilted_hexarotor"``);
    a number tilts the axes about the arms by alternating ``+-tilt`` (0: flat).

    >>> preset("hexarotor", 0.3, tilt=0.2).is_coplanar_parallel
    False
    """
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose one of {sorted(PRESETS)}")
    options = {} if tilt is None else {"tilt": tilt}
    return PRESETS[name](arm_length, labelling=labelling, **options)


# ---------------------------------------------------------------------------------------------
# degrees of freedom (Gruebler)

@dataclass(frozen=True)
class GrueblerCount:
    """The terms of Gruebler's formula ``DoF = m (N - 1 - J) + sum f_i`` (m = 6 spatial)."""
    N: int                 #: links, the ground included
    J: int                 #: joints
    joint_freedoms: tuple  #: f_i, freedoms of each joint
    dof: int
    explanation: str


def gruebler(N, J, joint_freedoms, *, spatial=True):
    """Gruebler's mobility formula ``m (N - 1 - J) + sum f_i``, m = 6 (spatial) or 3 (planar).

    >>> gruebler(9, 8, [1] * 8)
    8
    """
    m = 6 if spatial else 3
    freedoms = list(joint_freedoms)
    if len(freedoms) != J:
        raise ValueError(f"joint_freedoms must list one freedom per joint: J={J} but {len(freedoms)} given")
    return m * (N - 1 - J) + sum(freedoms)


def _check_n_rotors(n_rotors):
    if isinstance(n_rotors, bool) or not isinstance(n_rotors, Integral) or n_rotors < 1:
        raise ValueError(f"n_rotors must be a positive integer, got {n_rotors!r}")
    return int(n_rotors)


def _check_held(held):
    if not isinstance(held, bool):
        raise TypeError(f"held must be True (body held fixed) or False (flying), got {held!r}")
    return held


def dof_counting(n_rotors, *, held):
    """Gruebler's count for a multirotor with ``n_rotors`` rotors on revolute joints.

    Held: the body is welded to the ground, so ground+body is ONE link:
    ``N = n + 1``, ``J = n`` revolute joints (f = 1). Flying: ground, body and the
    rotors are ``N = n + 2`` links; the body is joined to nothing (a free body
    is no joint), ``J = n``.
    """
    n = _check_n_rotors(n_rotors)
    _check_held(held)
    N = n + 1 if held else n + 2
    J = n
    freedoms = (1,) * n
    dof = gruebler(N, J, freedoms)
    links = f"{n} rotors + body welded to ground" if held else f"ground + body + {n} rotors"
    explanation = (f"N = {N} links ({links}), J = {J} revolute joints with f_i = 1: "
                   f"DoF = 6 ({N} - 1 - {J}) + {sum(freedoms)} = {dof}")
    return GrueblerCount(N=N, J=J, joint_freedoms=freedoms, dof=dof, explanation=explanation)


def degrees_of_freedom(n_rotors, *, held):
    """Degrees of freedom by Gruebler's spatial formula: ``n`` held, ``6 + n`` flying."""
    return dof_counting(n_rotors, held=held).dof


def configuration_space(n_rotors, *, held, latex=False):
    """The configuration space: ``T^n`` held, ``R^3 x SO(3) x T^n`` flying.

    Each rotor angle lives on a circle S^1, so n rotors give the n-torus
    ``T^n = S^1 x ... x S^1``; the attitude lives on SO(3) (not S^2 x S^1).

    >>> configuration_space(8, held=True), configuration_space(8, held=False, latex=True)
    ('T^8', '\\\\mathbb{R}^3 \\\\times SO(3) \\\\times T^{8}')
    """
    n = _check_n_rotors(n_rotors)
    _check_held(held)
    if latex:
        torus = r"S^1" if n == 1 else f"T^{{{n}}}"
        return torus if held else rf"\mathbb{{R}}^3 \times SO(3) \times {torus}"
    torus = "S^1" if n == 1 else f"T^{n}"
    return torus if held else f"R^3 x SO(3) x {torus}"

"""Tilting-rotor multirotor: the wrench map ``G(alpha)`` from geometry and spin, the 2024/25 template's own map, rank.

The 2024/25 homework's exercise 5 (COURSE.md, "The 2024/25 edition") flies a quadrotor
whose rotors tilt about their own arms by angles ``alpha_i`` that are INPUTS, like the
squared rotor speeds ``u_w,i = w_i^2`` [rad^2/s^2]. Conventions are the course's: body
frame FRD, world NED, thrust along the rotor's axis, which is ``-e3`` for an untilted rotor.

Rotor ``i`` sits at ``p_i = l r_i`` on its arm, ``r_i = [cos a_i, sin a_i, 0]`` the unit
arm direction (outward), and ``t_i = e3 x r_i = [-sin a_i, cos a_i, 0]`` the tangential
direction. Its axis is ``-e3`` rotated about ``r_i`` by ``alpha_i`` (Rodrigues):

    n_i(alpha_i) = Rot(r_i, alpha_i) (-e3) = -cos(alpha_i) e3 + sin(alpha_i) t_i

and with thrust ``c_f u_w,i`` [N] and drag torque ``c_m u_w,i`` [N m] (``c_f`` [N s^2],
``c_m`` [N m s^2] multiply the SQUARED speed), spin ``s_i = +1`` clockwise seen from above:

    f_i   = c_f u_w,i n_i
    tau_i = p_i x f_i + s_i c_m u_w,i n_i                       (as in :mod:`allocation`)

so ``[f_b; tau_b] = G(alpha) u_w`` with column ``i`` of ``G`` equal to
``[c_f n_i; c_f p_i x n_i + s_i c_m n_i]`` (6 x n, rows f_x, f_y, f_z, tau_x, tau_y, tau_z).

The template's plant writes its own ``G(alpha)`` (:func:`template_wrench_map`). Its columns
1 and 3 agree with the derivation; in columns 2 and 4 (the rotors on the body y arm) the
torque rows tau_x and tau_z are those of the OPPOSITE tilt ``-alpha_i`` while the force rows
are those of ``+alpha_i`` (:func:`template_differences`): four entries, whose differences
(``-+2 c_m sin alpha_i`` in tau_x, ``-2 l c_f sin alpha_i`` in tau_z) vanish at alpha = 0.

``G(alpha)`` is 6 x n, so its rank is at most ``n`` (4): frozen tilts give no more than four
wrench directions (4 at alpha = 0; 3 on a curve of tilts, :func:`rank_drop_partner`, e.g. with
every rotor horizontal). Full actuation comes from moving the tilts: the Jacobian of
``G(alpha) u_w`` with respect to ``(u_w, alpha)`` (6 x 2n) has rank 6 whenever every rotor
spins (:func:`actuation_rank`).

>>> vehicle = TiltingQuadrotor()                  # the 2024/25 template's vehicle
>>> G = wrench_map(np.zeros(4), vehicle)          # untilted: a flat '+' quadrotor
>>> bool(np.allclose(G @ np.full(4, vehicle.hover_squared_speed), [0, 0, -vehicle.mass * vehicle.g, 0, 0, 0]))
True
>>> [(d.row_name, d.column) for d in template_differences()]
[('tau_x', 2), ('tau_z', 2), ('tau_x', 4), ('tau_z', 4)]
>>> wrench_map_rank(np.zeros(4), vehicle), actuation_rank(np.zeros(4), np.ones(4), vehicle)
(4, 6)
"""
from dataclasses import dataclass, field
from functools import lru_cache
from numbers import Real

import numpy as np
import sympy as sp

from multirotor_lib.checks import positive_number, real_array
from multirotor_lib.course import TILTING_QUADROTOR as _FACTS

#: Row names of a body wrench ``[f_b; tau_b]``.
WRENCH_ROWS = ("f_x", "f_y", "f_z", "tau_x", "tau_y", "tau_z")
#: Units of the rows of a body wrench.
WRENCH_UNITS = ("N", "N", "N", "N m", "N m", "N m")
#: Singular values below this fraction of the largest count as zero in the ranks.
RANK_RTOL = 1e-9


# ---------------------------------------------------------------------------------------------
# the vehicle

def _check_spins(spins, n):
    spins = tuple(spins)
    if len(spins) != n:
        raise ValueError(f"spins must give one spin per arm ({n}), got {len(spins)}")
    for i, s in enumerate(spins, start=1):
        if isinstance(s, (bool, np.bool_)) or not isinstance(s, (Real, np.integer)) or s not in (1, -1):
            raise ValueError(f"spins[{i - 1}] (rotor {i}) must be +1 (clockwise seen from above) or -1 "
                             f"(counter-clockwise), got {s!r}")
    return tuple(int(s) for s in spins)


@dataclass(frozen=True)
class TiltingQuadrotor:
    """A multirotor whose rotors tilt about their arms; defaults: the 2024/25 template's vehicle
    (:data:`multirotor_lib.course.TILTING_QUADROTOR`).

    Parameters (SI, unit beside each):

    * ``mass`` [kg], ``inertia`` (3,) diagonal of ``I_b`` [kg m^2];
    * ``c_f`` [N s^2] thrust and ``c_m`` [N m s^2] drag torque per SQUARED rotor speed;
    * ``arm_length`` ``l`` [m];
    * ``arm_angles`` ``a_i`` [rad] of the arms from body x towards body y (default: rotors 1..4 on
      +x, +y, -x, -y, the template's order);
    * ``spins`` ``s_i`` (+1 clockwise seen from above; default: 1 and 3 clockwise, 2 and 4 not);
    * ``g`` [m/s^2]: 9.81, which gives the template's hover ``m g / (4 c_f) = 195281.58``.

    >>> v = TiltingQuadrotor()
    >>> round(v.hover_squared_speed, 2), round(v.hover_speed, 1)      # [rad^2/s^2], [rad/s]
    (195281.58, 441.9)
    >>> v.positions.round(3)
    array([[ 0.45,  0.  ,  0.  ],
           [ 0.  ,  0.45,  0.  ],
           [-0.45,  0.  ,  0.  ],
           [ 0.  , -0.45,  0.  ]])
    """
    mass: float = _FACTS.mass
    inertia: tuple = _FACTS.inertia
    c_f: float = _FACTS.c_f
    c_m: float = _FACTS.c_m
    arm_length: float = _FACTS.arm_length
    arm_angles: tuple = (0.0, np.pi / 2, np.pi, 3 * np.pi / 2)
    spins: tuple = (1, -1, 1, -1)
    g: float = 9.81
    _geometry: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        for name, unit in (("mass", "kg"), ("c_f", "N s^2"), ("arm_length", "m"), ("g", "m/s^2")):
            object.__setattr__(self, name, positive_number(getattr(self, name), name, unit))
        c_m = self.c_m
        if isinstance(c_m, (bool, np.bool_)) or not isinstance(c_m, Real) or not np.isfinite(c_m) or c_m < 0:
            raise ValueError(f"c_m must be a non-negative finite number [N m s^2], got {c_m!r}")
        object.__setattr__(self, "c_m", float(c_m))
        inertia = real_array(self.inertia, "inertia", unit="kg m^2")
        if inertia.shape != (3,) or not np.all(np.isfinite(inertia)) or np.any(inertia <= 0):
            raise ValueError(f"inertia must be the 3 positive diagonal entries of I_b [kg m^2], got {self.inertia!r}")
        object.__setattr__(self, "inertia", tuple(float(x) for x in inertia))
        angles = real_array(self.arm_angles, "arm_angles", unit="rad")
        if angles.ndim != 1 or angles.size < 1 or not np.all(np.isfinite(angles)):
            raise ValueError(f"arm_angles must be a non-empty sequence of finite angles [rad], got {self.arm_angles!r}")
        object.__setattr__(self, "arm_angles", tuple(float(a) for a in angles))
        object.__setattr__(self, "spins", _check_spins(self.spins, angles.size))
        radial = np.round(np.column_stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)]), 15) + 0.0
        tangential = np.round(np.column_stack([-np.sin(angles), np.cos(angles), np.zeros_like(angles)]), 15) + 0.0
        positions = self.arm_length * radial
        gaps = np.linalg.norm(positions[:, None] - positions[None], axis=-1) + np.diag(np.full(angles.size, np.inf))
        if np.min(gaps) < 1e-9:
            i, j = np.unravel_index(np.argmin(gaps), gaps.shape)
            raise ValueError(f"arm_angles of rotors {min(i, j) + 1} and {max(i, j) + 1} coincide: "
                             "every rotor needs its own arm")
        geometry = {"radial": radial, "tangential": tangential, "positions": positions,
                    "spins": np.array(self.spins, dtype=float)}
        for value in geometry.values():
            value.flags.writeable = False
        object.__setattr__(self, "_geometry", geometry)

    @property
    def n_rotors(self):
        """Number of rotors ``n``."""
        return len(self.arm_angles)

    @property
    def radial(self):
        """Unit arm directions ``r_i``, (n, 3): the tilt axes."""
        return self._geometry["radial"]

    @property
    def tangential(self):
        """Unit tangential directions ``t_i = e3 x r_i``, (n, 3): where a positive tilt leans the thrust."""
        return self._geometry["tangential"]

    @property
    def positions(self):
        """Rotor positions ``p_i = l r_i`` [m], (n, 3), FRD."""
        return self._geometry["positions"]

    @property
    def spin_array(self):
        """Spins as a float array (n,)."""
        return self._geometry["spins"]

    @property
    def I_b(self):
        """``I_b`` [kg m^2], (3, 3)."""
        return np.diag(self.inertia)

    @property
    def hover_squared_speed(self):
        """``u_w = m g / (n c_f)`` [rad^2/s^2]: each rotor's squared speed in level hover (the template's start)."""
        return self.mass * self.g / (self.n_rotors * self.c_f)

    @property
    def hover_speed(self):
        """``sqrt(m g / (n c_f))`` [rad/s]."""
        return float(np.sqrt(self.hover_squared_speed))


#: The 2024/25 template's vehicle (COURSE.md; ``tilting_control_voliro_template.slx``).
TEMPLATE_VEHICLE = TiltingQuadrotor()


def check_vehicle(vehicle):
    """``vehicle`` checked to be a :class:`TiltingQuadrotor` (TypeError naming the argument otherwise)."""
    if not isinstance(vehicle, TiltingQuadrotor):
        raise TypeError(f"vehicle must be a tilting.TiltingQuadrotor (e.g. tilting.TEMPLATE_VEHICLE), "
                        f"got {type(vehicle).__name__}")
    return vehicle


def _tilts(alpha, n, name="alpha"):
    a = real_array(alpha, name, unit="rad")
    if a.ndim not in (1, 2) or a.shape[-1] != n:
        raise ValueError(f"{name} must have shape ({n},) or (N, {n}): one tilt [rad] per rotor, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite tilt angles [rad], got {a}")
    return a


# ---------------------------------------------------------------------------------------------
# numeric maps

def rotor_axes(alpha, vehicle=TEMPLATE_VEHICLE):
    """Unit thrust axes ``n_i = -cos(alpha_i) e3 + sin(alpha_i) t_i``, shape (n, 3) (or (N, n, 3)).

    >>> rotor_axes([np.pi / 2, 0, 0, 0]).round(3)[0] + 0.0   # rotor 1 (+x arm) tilted 90 deg: thrust along +y
    array([0., 1., 0.])
    """
    vehicle = check_vehicle(vehicle)
    a = _tilts(alpha, vehicle.n_rotors)
    c, s = np.cos(a)[..., None], np.sin(a)[..., None]
    return s * vehicle.tangential - c * np.array([0.0, 0.0, 1.0]) + 0.0


def wrench_map(alpha, vehicle=TEMPLATE_VEHICLE):
    """``G(alpha)``: the 6 x n map with ``[f_b; tau_b] = G(alpha) u_w`` (``u_w`` in rad^2/s^2, N, N m).

    Column i is ``[c_f n_i; c_f p_i x n_i + s_i c_m n_i]`` (module docstring). ``alpha`` of shape
    (n,) gives (6, n); a batch (N, n) gives (N, 6, n). Numeric twin of :func:`wrench_map_symbolic`.

    >>> G = wrench_map([0.3, 0.0, 0.0, 0.0])
    >>> bool(np.allclose(G[:, 0], wrench_map_symbolic().numeric(alpha=[0.3, 0, 0, 0])[:, 0]))
    True
    """
    vehicle = check_vehicle(vehicle)
    axes = rotor_axes(alpha, vehicle)                                  # (..., n, 3)
    torque = vehicle.c_f * np.cross(vehicle.positions, axes) + vehicle.c_m * vehicle.spin_array[:, None] * axes
    G = np.concatenate([vehicle.c_f * axes, torque], axis=-1)          # (..., n, 6)
    return np.swapaxes(G, -1, -2) + 0.0


def template_wrench_map(alpha, vehicle=TEMPLATE_VEHICLE):
    """The template's ``G(alpha)`` (6 x 4), as its plant block writes it (COURSE.md), numerically.

    Rows f_x, f_y, f_z, tau_x, tau_y, tau_z; ``s_i = sin alpha_i``, ``c_i = cos alpha_i``:
    column 1 ``[0, c_f s, -c_f c, 0, l c_f c + c_m s, l c_f s - c_m c]``,
    column 2 ``[-c_f s, 0, -c_f c, -l c_f c - c_m s, 0, -l c_f s + c_m c]``,
    column 3 ``[0, -c_f s, -c_f c, 0, -l c_f c - c_m s, l c_f s - c_m c]``,
    column 4 ``[c_f s, 0, -c_f c, l c_f c + c_m s, 0, -l c_f s + c_m c]``.
    Only defined for the template's layout (4 rotors on +x, +y, -x, -y, spins +, -, +, -).

    >>> bool(np.allclose(template_wrench_map(np.zeros(4)), wrench_map(np.zeros(4))))   # agree untilted
    True
    """
    vehicle = check_template_layout(vehicle)
    a = _tilts(alpha, 4)
    s, c = np.sin(a), np.cos(a)
    c_f, c_m, l = vehicle.c_f, vehicle.c_m, vehicle.arm_length
    z = np.zeros_like(s)
    s1, s2, s3, s4 = (s[..., i] for i in range(4))
    c1, c2, c3, c4 = (c[..., i] for i in range(4))
    z1 = z[..., 0]
    columns = [
        [z1, c_f * s1, -c_f * c1, z1, l * c_f * c1 + c_m * s1, l * c_f * s1 - c_m * c1],
        [-c_f * s2, z1, -c_f * c2, -l * c_f * c2 - c_m * s2, z1, -l * c_f * s2 + c_m * c2],
        [z1, -c_f * s3, -c_f * c3, z1, -l * c_f * c3 - c_m * s3, l * c_f * s3 - c_m * c3],
        [c_f * s4, z1, -c_f * c4, l * c_f * c4 + c_m * s4, z1, -l * c_f * s4 + c_m * c4],
    ]
    G = np.stack([np.stack(col, axis=-1) for col in columns], axis=-1)   # (..., 6, 4)
    return G + 0.0


def check_template_layout(vehicle):
    """``vehicle`` checked to have the template's layout (ValueError saying what differs otherwise)."""
    vehicle = check_vehicle(vehicle)
    expected = np.array([[1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]], dtype=float)
    if vehicle.n_rotors != 4 or not np.allclose(vehicle.radial, expected, atol=1e-12) \
            or vehicle.spins != (1, -1, 1, -1):
        raise ValueError("the template's G(alpha) is written for its own layout: 4 rotors on the +x, +y, -x, -y "
                         f"arms with spins (+1, -1, +1, -1); got arm_angles={vehicle.arm_angles}, "
                         f"spins={vehicle.spins}")
    return vehicle


#: The plants a flight can use: the consistent derivation and the template's matrix as given.
MODELS = ("consistent", "template")


def plant_wrench_map(alpha, vehicle=TEMPLATE_VEHICLE, *, model="consistent"):
    """``G(alpha)`` of the plant ``model``: ``"consistent"`` (:func:`wrench_map`) or ``"template"``."""
    if model == "consistent":
        return wrench_map(alpha, vehicle)
    if model == "template":
        return template_wrench_map(alpha, vehicle)
    raise ValueError(f"model must be one of {MODELS}, got {model!r}")


def body_wrench(u_w, alpha, vehicle=TEMPLATE_VEHICLE, *, model="consistent"):
    """``[f_b; tau_b] = G(alpha) u_w`` [N, N m] for squared speeds ``u_w`` [rad^2/s^2] and tilts [rad].

    >>> body_wrench(np.full(4, TEMPLATE_VEHICLE.hover_squared_speed), np.zeros(4)).round(4)
    array([  0.    ,   0.    , -12.9492,   0.    ,   0.    ,   0.    ])
    """
    vehicle = check_vehicle(vehicle)
    u = real_array(u_w, "u_w", unit="rad^2/s^2")
    if u.shape[-1:] != (vehicle.n_rotors,) or not np.all(np.isfinite(u)):
        raise ValueError(f"u_w must be finite squared rotor speeds [rad^2/s^2] of shape ({vehicle.n_rotors},) "
                         f"or (N, {vehicle.n_rotors}), got {u.shape}")
    G = plant_wrench_map(alpha, vehicle, model=model)
    return np.einsum("...ij,...j->...i", G, u) + 0.0


# ---------------------------------------------------------------------------------------------
# numba-friendly form (scalar loops over plain float arrays, no allocation)

def wrench_map_into(out, alpha, cos_arm, sin_arm, spins, l, c_f, c_m, template):
    """Write ``G(alpha)`` into ``out`` (6, n) with scalar loops: the form a numba kernel can compile.

    ``cos_arm``, ``sin_arm``, ``spins`` (n,) describe the arms; ``template`` (bool) flips the sign of
    ``sin(alpha_i)`` in the torque rows of the rotors on the body y arm (the template's matrix:
    :func:`template_wrench_map`). Uses nothing but float arithmetic and ``np.sin``/``np.cos``, so
    ``numba.njit(wrench_map_into)`` compiles it unchanged.

    >>> v = TEMPLATE_VEHICLE
    >>> out = np.empty((6, 4))
    >>> wrench_map_into(out, np.array([0.1, 0.2, 0.3, 0.4]), np.cos(v.arm_angles), np.sin(v.arm_angles),
    ...                 v.spin_array, v.arm_length, v.c_f, v.c_m, False)
    >>> bool(np.allclose(out, wrench_map([0.1, 0.2, 0.3, 0.4], v)))
    True
    """
    for i in range(out.shape[1]):
        ca, sa = cos_arm[i], sin_arm[i]
        c, s = np.cos(alpha[i]), np.sin(alpha[i])
        nx, ny, nz = -s * sa, s * ca, -c                 # axis: -c e3 + s t_i
        px, py = l * ca, l * sa                          # position (p_z = 0)
        out[0, i] = c_f * nx
        out[1, i] = c_f * ny
        out[2, i] = c_f * nz
        st = s
        if template and abs(ca) < 0.5:                   # the y-arm rotors' torque rows use -alpha
            st = -s
        mx, my, mz = -st * sa, st * ca, -c               # the axis the torque rows see
        out[3, i] = c_f * (py * mz) + spins[i] * c_m * mx
        out[4, i] = c_f * (-px * mz) + spins[i] * c_m * my
        out[5, i] = c_f * (px * my - py * mx) + spins[i] * c_m * mz


def body_wrench_into(out, u_w, alpha, cos_arm, sin_arm, spins, l, c_f, c_m, template):
    """Write ``G(alpha) u_w`` into ``out`` (6,) with scalar loops (numba-friendly twin of :func:`body_wrench`).

    Self-contained (a numba kernel can only call other compiled functions), same formulas as
    :func:`wrench_map_into`. The per-rotor arguments ``u_w, alpha, cos_arm, sin_arm, spins`` are
    (n,) arrays or n-tuples (the compiled plant's form: a tuple costs numba no reference counting).
    """
    for k in range(6):
        out[k] = 0.0
    for i in range(len(u_w)):
        ca, sa = cos_arm[i], sin_arm[i]
        c, s = np.cos(alpha[i]), np.sin(alpha[i])
        thrust, drag = c_f * u_w[i], spins[i] * c_m * u_w[i]
        nx, ny, nz = -s * sa, s * ca, -c
        px, py = l * ca, l * sa
        st = s
        if template and abs(ca) < 0.5:
            st = -s
        mx, my, mz = -st * sa, st * ca, -c
        out[0] += thrust * nx
        out[1] += thrust * ny
        out[2] += thrust * nz
        out[3] += thrust * (py * mz) + drag * mx
        out[4] += thrust * (-px * mz) + drag * my
        out[5] += thrust * (px * my - py * mx) + drag * mz


# ---------------------------------------------------------------------------------------------
# symbolic derivation

@dataclass(frozen=True, eq=False)
class TiltingRotorTerms:
    """One rotor's symbolic contribution to the wrench (per unit squared speed)."""
    index: int                #: 1-based
    position: sp.Matrix       #: p_i = l r_i [m]
    tilt_axis: sp.Matrix      #: r_i, the arm direction
    axis: sp.Matrix           #: n_i = Rot(r_i, alpha_i) (-e3)
    spin: int                 #: s_i
    force: sp.Matrix          #: c_f n_i
    thrust_torque: sp.Matrix  #: p_i x (c_f n_i)
    drag_torque: sp.Matrix    #: s_i c_m n_i


@dataclass(frozen=True, eq=False)
class TiltingDerivation:
    """Result of :func:`wrench_map_symbolic`: the symbols, the per-rotor terms and ``G(alpha)``."""
    l: sp.Symbol
    c_f: sp.Symbol
    c_m: sp.Symbol
    alpha: tuple          #: alpha_1 .. alpha_n
    u_w: tuple            #: u_w,1 .. u_w,n (squared speeds)
    rotors: tuple         #: TiltingRotorTerms
    G: sp.Matrix          #: 6 x n

    @property
    def wrench(self):
        """``G(alpha) u_w`` (6 x 1)."""
        return self.G * sp.Matrix(self.u_w)

    def subs(self, *, l=None, c_f=None, c_m=None, alpha=None):
        """``G`` with some symbols replaced (numbers or expressions); the others stay symbolic."""
        mapping = {}
        for symbol, value in ((self.l, l), (self.c_f, c_f), (self.c_m, c_m)):
            if value is not None:
                mapping[symbol] = value
        if alpha is not None:
            if len(alpha) != len(self.alpha):
                raise ValueError(f"alpha must give {len(self.alpha)} tilts, got {len(alpha)}")
            mapping.update(zip(self.alpha, alpha))
        return self.G.subs(mapping)

    def numeric(self, *, alpha, vehicle=TEMPLATE_VEHICLE):
        """``G`` with the vehicle's ``l, c_f, c_m`` and the tilts ``alpha`` [rad] put in, as a float array."""
        vehicle = check_vehicle(vehicle)
        alpha = _tilts(alpha, len(self.alpha))
        if alpha.ndim != 1:
            raise ValueError(f"alpha must have shape ({len(self.alpha)},), got {alpha.shape}")
        f = _lambdified(self)
        return np.array(f(vehicle.arm_length, vehicle.c_f, vehicle.c_m, *alpha), dtype=float).reshape(6, -1)

    def steps_latex(self):
        """The derivation as LaTeX lines (for ``IPython.display.Math``)."""
        L = sp.latex
        lines = [r"n_i = \mathrm{Rot}(r_i, \alpha_i)(-e_3),\quad f_i = c_f u_{w,i} n_i,\quad "
                 r"\tau_i = p_i \times f_i + s_i c_m u_{w,i} n_i"]
        for r in self.rotors:
            lines.append(rf"p_{{{r.index}}} = {L(r.position.T)}^T,\ n_{{{r.index}}} = {L(r.axis.T)}^T,"
                         rf"\ s_{{{r.index}}} = {r.spin:+d}")
        lines.append(r"G(\alpha) = " + L(self.G))
        return lines


_LAMBDIFIED = {}


def _lambdified(derivation):
    key = id(derivation)
    if key not in _LAMBDIFIED:
        _LAMBDIFIED[key] = sp.lambdify((derivation.l, derivation.c_f, derivation.c_m, *derivation.alpha),
                                       derivation.G, "numpy")
    return _LAMBDIFIED[key]


def _exact_angle(a):
    """An arm angle [rad] as an exact multiple of pi when it is one (pi/2, pi, ...)."""
    ratio = sp.nsimplify(a / np.pi, tolerance=1e-12, rational=True)
    if abs(float(ratio) * np.pi - a) < 1e-12 and sp.denom(ratio) <= 48:
        return ratio * sp.pi
    return sp.Float(a)


def _rotation_about(k, angle):
    """Rodrigues: ``I + sin(angle) S(k) + (1 - cos(angle)) S(k)^2`` for a unit sympy vector ``k``."""
    K = sp.Matrix([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return sp.eye(3) + sp.sin(angle) * K + (1 - sp.cos(angle)) * K * K


@lru_cache(maxsize=16)
def _derive(arm_angles, spins):
    l = sp.Symbol("l", positive=True)
    c_f, c_m = sp.symbols("c_f c_m", positive=True)
    n = len(arm_angles)
    alpha = sp.symbols(f"alpha_1:{n + 1}", real=True)
    u_w = sp.symbols(f"u_w1:{n + 1}", nonnegative=True)
    e3 = sp.Matrix([0, 0, 1])
    rotors, columns = [], []
    for i, (a, spin, alpha_i) in enumerate(zip(arm_angles, spins, alpha), start=1):
        a = _exact_angle(a)
        r = sp.Matrix([sp.cos(a), sp.sin(a), 0])
        axis = (_rotation_about(r, alpha_i) * (-e3)).applyfunc(sp.simplify)
        position = l * r
        force = c_f * axis
        thrust_torque = position.cross(force).applyfunc(sp.simplify)
        drag_torque = spin * c_m * axis
        rotors.append(TiltingRotorTerms(i, position, r, axis, spin, force, thrust_torque, drag_torque))
        columns.append(force.col_join((thrust_torque + drag_torque).applyfunc(sp.expand)))
    G = sp.Matrix.hstack(*columns)
    return TiltingDerivation(l=l, c_f=c_f, c_m=c_m, alpha=alpha, u_w=u_w, rotors=tuple(rotors), G=G)


def wrench_map_symbolic(vehicle=TEMPLATE_VEHICLE):
    """Derive ``G(alpha)`` with sympy from the geometry and the spins (cached per layout).

    Each rotor's axis is ``-e3`` rotated about its arm by the symbol ``alpha_i`` (Rodrigues'
    formula), its force ``c_f n_i`` and its torque ``p_i x (c_f n_i) + s_i c_m n_i``; ``l``, ``c_f``,
    ``c_m`` and the tilts stay symbols (only the layout, ``arm_angles`` and ``spins``, is taken
    from ``vehicle``).

    >>> d = wrench_map_symbolic()
    >>> d.G[:, 0].T            # rotor 1, on the +x arm, clockwise
    Matrix([[0, c_f*sin(alpha_1), -c_f*cos(alpha_1), 0, c_f*l*cos(alpha_1) + c_m*sin(alpha_1), c_f*l*sin(alpha_1) - c_m*cos(alpha_1)]])
    """
    vehicle = check_vehicle(vehicle)
    return _derive(vehicle.arm_angles, vehicle.spins)


@lru_cache(maxsize=1)
def template_wrench_map_symbolic():
    """The template's ``G(alpha)`` as sympy (its own symbols are those of :func:`wrench_map_symbolic`)."""
    d = wrench_map_symbolic(TEMPLATE_VEHICLE)
    l, c_f, c_m = d.l, d.c_f, d.c_m
    s = [sp.sin(a) for a in d.alpha]
    c = [sp.cos(a) for a in d.alpha]
    columns = [
        [0, c_f * s[0], -c_f * c[0], 0, l * c_f * c[0] + c_m * s[0], l * c_f * s[0] - c_m * c[0]],
        [-c_f * s[1], 0, -c_f * c[1], -l * c_f * c[1] - c_m * s[1], 0, -l * c_f * s[1] + c_m * c[1]],
        [0, -c_f * s[2], -c_f * c[2], 0, -l * c_f * c[2] - c_m * s[2], l * c_f * s[2] - c_m * c[2]],
        [c_f * s[3], 0, -c_f * c[3], l * c_f * c[3] + c_m * s[3], 0, -l * c_f * s[3] + c_m * c[3]],
    ]
    return sp.Matrix(columns).T


@dataclass(frozen=True)
class EntryDifference:
    """One entry where the template's ``G(alpha)`` differs from the consistent derivation."""
    row: int                 #: 1-based row (1..6)
    column: int              #: 1-based column (rotor)
    row_name: str            #: f_x .. tau_z
    template: sp.Expr
    consistent: sp.Expr
    difference: sp.Expr      #: template - consistent
    opposite_tilt: bool      #: True when template = consistent with alpha_i -> -alpha_i

    def __str__(self):
        return (f"G[{self.row_name}, rotor {self.column}]: template {self.template}, consistent {self.consistent} "
                f"(template - consistent = {self.difference})")


@lru_cache(maxsize=1)
def template_differences():
    """The entries where the template's ``G(alpha)`` and the derivation differ, symbolically.

    Returns a tuple of :class:`EntryDifference`, by column then row. Each says whether the
    template's entry is the consistent one with the tilt reversed (``alpha_i -> -alpha_i``).

    >>> for d in template_differences():
    ...     print(d.row_name, d.column, d.difference, d.opposite_tilt)
    tau_x 2 -2*c_m*sin(alpha_2) True
    tau_z 2 -2*c_f*l*sin(alpha_2) True
    tau_x 4 2*c_m*sin(alpha_4) True
    tau_z 4 -2*c_f*l*sin(alpha_4) True
    """
    d = wrench_map_symbolic(TEMPLATE_VEHICLE)
    T = template_wrench_map_symbolic()
    out = []
    for col in range(4):
        for row in range(6):
            diff = sp.simplify(T[row, col] - d.G[row, col])
            if diff != 0:
                flipped = d.G[row, col].subs(d.alpha[col], -d.alpha[col])
                out.append(EntryDifference(row + 1, col + 1, WRENCH_ROWS[row], T[row, col], d.G[row, col], diff,
                                           sp.simplify(T[row, col] - flipped) == 0))
    return tuple(out)


# ---------------------------------------------------------------------------------------------
# rank

def _rank(M):
    sv = np.linalg.svd(M, compute_uv=False)
    return int(np.sum(sv > RANK_RTOL * max(sv[0], 1e-300))) if sv.size else 0


def wrench_map_rank(alpha, vehicle=TEMPLATE_VEHICLE, *, model="consistent"):
    """Rank of ``G(alpha)`` (6 x n) with the tilts FROZEN: the wrench directions speeds alone reach.

    At most ``n`` (4 for the quadrotor): with frozen tilts the vehicle is never fully actuated.
    At ``alpha = 0`` it is 4 (``f_z, tau_x, tau_y, tau_z``, the flat quadrotor); it drops to 3
    where the four columns become dependent (:func:`rank_drop_partner`), for example with every
    rotor horizontal (then columns 1 + 3 = columns 2 + 4: pure yaw torque either way).

    >>> wrench_map_rank(np.zeros(4)), wrench_map_rank(np.full(4, np.pi / 2))
    (4, 3)
    """
    a = _tilts(alpha, check_vehicle(vehicle).n_rotors)
    if a.ndim != 1:
        raise ValueError(f"alpha must have shape ({vehicle.n_rotors},), got {a.shape}")
    return _rank(plant_wrench_map(a, vehicle, model=model))


def actuation_jacobian(alpha, u_w, vehicle=TEMPLATE_VEHICLE, *, model="consistent"):
    """``d(G(alpha) u_w) / d(u_w, alpha)``, 6 x 2n: ``[G(alpha), dG/dalpha_i u_w,i]``.

    Every entry of column ``i`` of ``G`` is ``A cos(alpha_i) + B sin(alpha_i)``, whose derivative is
    the same entry at ``alpha_i + pi/2``: column ``n + i`` is column ``i`` of ``G(alpha + pi/2)``
    times ``u_w,i`` (exact, no finite differences).
    """
    vehicle = check_vehicle(vehicle)
    a = _tilts(alpha, vehicle.n_rotors)
    u = real_array(u_w, "u_w", unit="rad^2/s^2")
    if a.ndim != 1 or u.shape != a.shape or not np.all(np.isfinite(u)):
        raise ValueError(f"alpha and u_w must both have shape ({vehicle.n_rotors},) and be finite; "
                         f"got {a.shape} and {u.shape}")
    G = plant_wrench_map(a, vehicle, model=model)
    dG = plant_wrench_map(a + np.pi / 2, vehicle, model=model)   # d/da (A cos a + B sin a), see above
    return np.hstack([G, dG * u])


def actuation_rank(alpha, u_w, vehicle=TEMPLATE_VEHICLE, *, model="consistent"):
    """Rank of :func:`actuation_jacobian`: the wrench directions reachable by moving speeds AND tilts.

    6 (full actuation) whenever every rotor spins (``u_w,i > 0``), for any tilts: each rotor's
    ``(u_w,i, alpha_i) -> (F_v,i, F_l,i)`` is a polar change of coordinates, invertible for
    ``u_w,i > 0``, and the constant 6 x 2n map of the components has rank 6. A stopped rotor's tilt
    does nothing: with rotors 2 and 4 stopped, only rotors 1 and 3 tilt, and the x force is lost.

    >>> actuation_rank(np.zeros(4), np.ones(4)), actuation_rank(np.zeros(4), [1, 0, 1, 0])
    (6, 5)
    """
    return _rank(actuation_jacobian(alpha, u_w, vehicle, model=model))


def rank_drop_partner(alpha_1, vehicle=TEMPLATE_VEHICLE, *, model="consistent"):
    """The tilt ``b`` [rad] that makes ``G(a, b, a, b)`` lose rank (4 -> 3), for ``a = alpha_1``.

    With ``alpha_1 = alpha_3 = a`` and ``alpha_2 = alpha_4 = b``, the differences of opposite
    columns (1 - 3, 2 - 4) carry the lateral force and the roll/pitch torques, while their sums
    carry only ``f_z`` and ``tau_z``: ``[-2 c_f cos a, 2 (l c_f sin a - c_m cos a)]`` and, consistent,
    ``[-2 c_f cos b, 2 (l c_f sin b + c_m cos b)]``. The rank drops when these two are parallel,

        consistent:  tan b = tan a - 2 c_m / (l c_f)
        template:    tan b = 2 c_m / (l c_f) - tan a

    (and when ``cos a = cos b = 0``: every rotor horizontal). A numerical search over all four
    tilts finds no other drops (modulo pi on each tilt, which only reverses a column): the set is
    a curve in the 4-D tilt space. With the template's vehicle ``2 c_m / (l c_f) = 0.0584``, so
    ``b`` is ``a`` shifted by about -3.3 deg near hover for the consistent map, and about ``-a``
    for the template's.

    >>> b = rank_drop_partner(0.0)
    >>> round(float(np.degrees(b)), 2), wrench_map_rank([0.0, b, 0.0, b])
    (-3.34, 3)
    """
    vehicle = check_template_layout(vehicle)
    a = float(alpha_1)
    if not np.isfinite(a):
        raise ValueError(f"alpha_1 must be a finite tilt [rad], got {alpha_1!r}")
    k = 2.0 * vehicle.c_m / (vehicle.arm_length * vehicle.c_f)
    if model == "consistent":
        return float(np.arctan(np.tan(a) - k))
    if model == "template":
        return float(np.arctan(k - np.tan(a)))
    raise ValueError(f"model must be one of {MODELS}, got {model!r}")


@dataclass(frozen=True)
class RankScan:
    """Ranks over a grid of tilts (see :func:`rank_scan`)."""
    alpha: np.ndarray            #: (N, n) tilts [rad]
    frozen_rank: np.ndarray      #: (N,) rank of G(alpha)
    actuation_rank: np.ndarray   #: (N,) rank of the Jacobian in (u_w, alpha) at hover speeds
    smallest_singular_value: np.ndarray  #: (N,) n-th singular value of G(alpha) / c_f [1 or m]

    def drops(self):
        """The tilts where the frozen rank is below its largest value on the scan, (K, n)."""
        return self.alpha[self.frozen_rank < self.frozen_rank.max()]


def rank_scan(alpha, vehicle=TEMPLATE_VEHICLE, *, model="consistent"):
    """The ranks of :func:`wrench_map_rank` and :func:`actuation_rank` (at hover speeds) for each row of ``alpha``.

    ``alpha``: (N, n) tilts [rad], or (N,) meaning the same tilt on every rotor.

    >>> scan = rank_scan(np.linspace(0, np.pi / 2, 7))      # equal tilts 0, 15, ..., 90 deg
    >>> scan.frozen_rank.tolist(), scan.actuation_rank.tolist()
    ([4, 4, 4, 4, 4, 4, 3], [6, 6, 6, 6, 6, 6, 6])
    """
    vehicle = check_vehicle(vehicle)
    a = real_array(alpha, "alpha", unit="rad")
    if a.ndim == 1:
        a = np.repeat(a[:, None], vehicle.n_rotors, axis=1)
    a = _tilts(a, vehicle.n_rotors)
    if a.ndim != 2:
        raise ValueError(f"alpha must have shape (N,) or (N, {vehicle.n_rotors}), got {a.shape}")
    u = np.full(vehicle.n_rotors, vehicle.hover_squared_speed)
    G = plant_wrench_map(a, vehicle, model=model)
    sv = np.linalg.svd(G, compute_uv=False)
    frozen = np.sum(sv > RANK_RTOL * sv[:, :1], axis=1)
    full = np.array([actuation_rank(row, u, vehicle, model=model) for row in a])
    return RankScan(alpha=a, frozen_rank=frozen.astype(int), actuation_rank=full,
                    smallest_singular_value=sv[:, vehicle.n_rotors - 1] / vehicle.c_f)

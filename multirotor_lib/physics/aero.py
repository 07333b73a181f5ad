"""Ground and ceiling effect (exercise 3): rotor thrust near a surface.

Three closed-form thrust ratios, vectorised over heights (numpy):

* :func:`ground_effect_ratio` — one rotor, Cheeseman & Bennett (1955), method of
  images: ``T_IGE / T_OGE = 1 / (1 - (rho / 4z)^2)``, ``rho`` the rotor RADIUS.
* :func:`multirotor_ground_effect_ratio` — a multirotor, Sanchez-Cuevas,
  Heredia & Ollero (Int. J. Aerospace Eng. 2017): the images of the
  neighbouring rotors (distance ``d``) add to the rotor's own image, and an
  optional body term with an empirical coefficient ``K_b``.
* :func:`ceiling_effect_ratio` — the empirical ceiling model
  ``T_ICE / T_OCE = 1 / (1 - (1/k1) (rho / (z + k2))^2)``.

The same physics at rotor level, for the simulator: :func:`ground_plane`,
:func:`ceiling_plane` and :func:`ledge` return a :class:`RotorGain` — a
numba-jitted function ``(rotor_world_positions (n, 3), params) -> (n,)`` plus
its parameter array — that scales each rotor's thrust by its OWN distance to the
surface; :func:`rotor_hook` turns one into the simulator's rotor hook.
A tilt then produces a moment (:func:`tilt_moment`, :func:`surface_moment`):
restoring near the ground, destabilising near the ceiling.

Closed-loop consequences for an altitude loop of stiffness ``k_p,z`` that ignores
the effect: :func:`hover_equilibrium_distance` (where a hover settles),
:func:`ceiling_negative_stiffness` and :func:`ceiling_critical_distance` (where the
ceiling's negative spring cancels ``k_p,z``), :func:`aerodynamic_wrench` (the
force the surface adds in a simulated flight, as an estimator should see it).

NED world frame: z points down, so the ground is BELOW (larger z). A rotor at
world height ``z_r`` above a ground plane at ``z_g`` is ``z_g - z_r > 0`` from it;
under a ceiling at ``z_c`` it is ``z_r - z_c > 0`` from it.

>>> round(float(ground_effect_ratio(0.2, 0.1)), 4)   # z = 2 rho (one diameter): +1.6 %
1.0159
"""
from typing import Callable, NamedTuple

import numpy as np
from scipy.optimize import brentq

from multirotor_lib.physics.dynamics import GRAVITY
from multirotor_lib.physics.rotations import rpy_to_R
from multirotor_lib.protocol import RotorHook, rotor_gain_function
from multirotor_lib.checks import non_negative_number, positive_number, real_array
from multirotor_lib.compile_notice import announce

announce(__file__)   # numba compiles this module's functions now, or loads them from its cache

#: Illustrative ceiling-model constants (NOT fitted values: no published fit is at hand).
#: ``k1`` [-] scales the image term, ``k2`` [m] shifts the distance.
CEILING_K1_ILLUSTRATIVE = 3.0
CEILING_K2_ILLUSTRATIVE = 0.0

#: A ground "far below" (ledge model, open side) [m]: its ground effect is below 1e-7.
FAR_BELOW = 1.0e3


# ---------------------------------------------------------------------------------------------
# argument checks

def _finite(value, name, unit="m"):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a finite number [{unit}], got {value!r}") from None
    if not np.isfinite(v):
        raise ValueError(f"{name} must be a finite number [{unit}], got {value!r}")
    return v


def _heights(z, name):
    try:
        z = real_array(z, "z")
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number or an array of numbers [m], got {z!r}") from None
    if not np.all(np.isfinite(z)):
        raise ValueError(f"{name} must be finite [m]; got non-finite values")
    if np.any(z < 0):
        raise ValueError(f"{name} must be a distance (>= 0) [m]; got negative values, e.g. {z[z < 0].flat[0]:g}")
    return z


def _scalar_or_array(x):
    return float(x) if np.ndim(x) == 0 else x


# ---------------------------------------------------------------------------------------------
# closed-form ratios

def ground_effect_ratio(z, rho):
    """Single-rotor ground effect ``T_IGE / T_OGE = 1 / (1 - (rho / (4 z))^2)`` (Cheeseman & Bennett 1955).

    The method of images: the ground is replaced by a mirror rotor at depth ``z``
    below it, a source that slows the rotor's induced velocity by ``(rho/4z)^2``
    of itself; at constant power the thrust grows by the inverse factor.

    Parameters: ``z`` the rotor's height above the ground [m] (scalar or array),
    ``rho`` the rotor RADIUS [m] (not the diameter).

    Domain: ``z > rho / 4`` (at ``z = rho/4`` the ratio is infinite). The model is
    trusted from about ``z = rho`` up; closer than that it is only indicative.
    Far field: the ratio tends to 1 (at ``z = 2 rho``, one diameter, it is 1.016).

    >>> float(ground_effect_ratio(0.1, 0.1))   # z = rho: 1 / (1 - 1/16) = 16/15
    1.0666666666666667
    """
    rho = positive_number(rho, "rho (rotor radius)", "m")
    z = _heights(z, "z (rotor height above the ground)")
    if np.any(z <= rho / 4):
        raise ValueError(f"z (rotor height above the ground) must exceed rho/4 = {rho / 4:g} m, where the "
                         f"image formula is singular; got min(z) = {z.min():g} m")
    return _scalar_or_array(1.0 / (1.0 - (rho / (4.0 * z)) ** 2))


def multirotor_ground_effect_ratio(z, rho, d, *, K_b=0.0, b=None):
    """Multirotor ground effect (Sanchez-Cuevas, Heredia & Ollero 2017), the thrust ratio of one rotor:

        T_IGE/T_OGE = 1 / (1 - (rho/4z)^2 - z rho^2 / ((d^2 + 4z^2)^(3/2))
                             - (z rho^2 / 2) / ((2 d^2 + 4z^2)^(3/2))
                             - 2 K_b z rho^2 / ((b^2 + 4z^2)^(3/2)))

    The rotor's own image, the images of its two neighbours at distance ``d`` and of
    the diagonal rotor at ``sqrt(2) d`` (the formula is derived for four rotors on a
    square; for other airframes ``d`` is the neighbour distance and the formula an
    approximation — :func:`ground_plane` sums the images of the actual rotors), and
    the body's contribution: ``K_b`` an empirical coefficient (0 omits the term) and
    ``b`` the rotor's distance from the body centre [m] (default ``d / sqrt(2)``, the
    square layout).

    ``z`` rotor height above the ground [m], ``rho`` rotor radius [m], ``d`` distance
    between neighbouring rotors [m] (``Airframe.neighbour_distance``).
    Domain: ``z > rho/4`` and a positive denominator (the extra terms can make it
    vanish at a larger ``z`` when the rotors are close together); ratio -> 1 far away.

    >>> round(float(multirotor_ground_effect_ratio(0.1, 0.1, 0.4)), 4)
    1.0822
    """
    rho = positive_number(rho, "rho (rotor radius)", "m")
    d = positive_number(d, "d (distance between neighbouring rotors)", "m")
    K_b = non_negative_number(K_b, "K_b (body coefficient)", "-")
    b = d / np.sqrt(2.0) if b is None else positive_number(b, "b (rotor distance from the body centre)", "m")
    z = _heights(z, "z (rotor height above the ground)")
    if np.any(z <= rho / 4):
        raise ValueError(f"z (rotor height above the ground) must exceed rho/4 = {rho / 4:g} m, where the "
                         f"image formula is singular; got min(z) = {z.min():g} m")
    denominator = (1.0 - (rho / (4.0 * z)) ** 2
                   - z * rho ** 2 / (d ** 2 + 4.0 * z ** 2) ** 1.5
                   - 0.5 * z * rho ** 2 / (2.0 * d ** 2 + 4.0 * z ** 2) ** 1.5
                   - 2.0 * K_b * z * rho ** 2 / (b ** 2 + 4.0 * z ** 2) ** 1.5)
    if np.any(denominator <= 0):
        bad = z[denominator <= 0].max()
        raise ValueError(f"z (rotor height above the ground) = {bad:g} m is too low for this model with "
                         f"rho = {rho:g} m, d = {d:g} m, K_b = {K_b:g}: the denominator is <= 0 (infinite thrust)")
    return _scalar_or_array(1.0 / denominator)


def _check_ceiling_constants(k1, k2):
    return positive_number(k1, "k1 (ceiling-model constant)", "-"), _finite(k2, "k2 (ceiling-model offset)")


def ceiling_effect_ratio(z, rho, *, k1=CEILING_K1_ILLUSTRATIVE, k2=CEILING_K2_ILLUSTRATIVE):
    """Ceiling effect ``T_ICE / T_OCE = 1 / (1 - (1/k1) (rho / (z + k2))^2)``.

    ``z`` the rotor's distance below the ceiling [m], ``rho`` the rotor radius [m],
    ``k1`` [-] and ``k2`` [m] empirical constants fitted from experiments; the
    defaults (k1 = 3, k2 = 0) are ILLUSTRATIVE, not a published fit.
    Domain: ``z >= 0`` and ``z + k2 > rho / sqrt(k1)`` (a positive denominator).
    The ratio is > 1 and grows toward the ceiling: the rotor is sucked up.

    >>> round(ceiling_effect_ratio(0.1, 0.1, k1=3.0, k2=0.0), 12)   # 1 / (1 - 1/3)
    1.5
    """
    rho = positive_number(rho, "rho (rotor radius)", "m")
    k1, k2 = _check_ceiling_constants(k1, k2)
    z = _heights(z, "z (rotor distance below the ceiling)")
    limit = rho / np.sqrt(k1) - k2
    if np.any(z <= limit):
        raise ValueError(f"z (rotor distance below the ceiling) must exceed rho/sqrt(k1) - k2 = {limit:g} m "
                         f"(the denominator vanishes there); got min(z) = {z.min():g} m")
    return _scalar_or_array(1.0 / (1.0 - (rho / (z + k2)) ** 2 / k1))


def ground_effect_height_for_gain(gain, rho):
    """Height [m] above which the single-rotor gain ``T_IGE/T_OGE - 1`` stays below ``gain``.

    Inverting :func:`ground_effect_ratio`: ``1/(1 - x) = 1 + gain`` gives
    ``x = (rho/4z)^2 = gain / (1 + gain)``, so ``z = (rho/4) sqrt((1 + gain) / gain)``.

    >>> round(ground_effect_height_for_gain(0.0159, 0.1) / 0.1, 2)   # in rotor radii
    2.0
    """
    gain = positive_number(gain, "gain (relative thrust increase)", "-")
    rho = positive_number(rho, "rho (rotor radius)", "m")
    return float(rho / 4.0 * np.sqrt((1.0 + gain) / gain))


# ---------------------------------------------------------------------------------------------
# vertical stiffness near a ceiling

def ceiling_negative_stiffness(z, rho, *, mass, k1=CEILING_K1_ILLUSTRATIVE, k2=CEILING_K2_ILLUSTRATIVE,
                               gravity=GRAVITY):
    """The ceiling's negative spring [N/m] at distance ``z``, in the units of the controller's ``k_p,z``.

    Level hover below a ceiling with thrust ``u_T = m g + k_p,z e_z`` (NED, ``e_z = z - z_d``
    grows with the distance ``z`` from the ceiling): the downward force is
    ``F = m g - r(z) u_T``, ``r`` the ceiling ratio. Its stiffness
    ``dF/dz = -r k_p,z - u_T dr/dz`` is negative (a spring) only while
    ``k_p,z > -u_T (dr/dz) / r``; at the equilibrium ``u_T = m g / r`` the right side is

        k_ceiling = m g d(1/r)/dz = 2 m g rho^2 / (k1 (z + k2)^3).

    The hover is statically unstable (drawn into the ceiling) where ``k_ceiling > k_p,z``.

    >>> round(float(ceiling_negative_stiffness(0.2, 0.1, mass=1.0, k1=3.0, k2=0.0)), 3)   # 2*9.81*0.01/(3*0.008)
    8.175
    """
    rho = positive_number(rho, "rho (rotor radius)", "m")
    mass = positive_number(mass, "mass", "kg")
    gravity = positive_number(gravity, "gravity", "m/s^2")
    k1, k2 = _check_ceiling_constants(k1, k2)
    ceiling_effect_ratio(z, rho, k1=k1, k2=k2)  # domain check
    z = real_array(z, "z")
    return _scalar_or_array(2.0 * mass * gravity * rho ** 2 / (k1 * (z + k2) ** 3))


def ceiling_critical_distance(*, mass, k_p_z, rho, k1=CEILING_K1_ILLUSTRATIVE, k2=CEILING_K2_ILLUSTRATIVE,
                              gravity=GRAVITY):
    """Rotor distance [m] below the ceiling where the ceiling's negative spring cancels ``k_p,z`` [N/m].

    Solving ``2 m g rho^2 / (k1 (z + k2)^3) = k_p,z`` (see :func:`ceiling_negative_stiffness`):

        z_crit = (2 m g rho^2 / (k1 k_p,z))^(1/3) - k2.

    Closer than ``z_crit`` no proportional altitude loop of stiffness ``k_p,z`` holds
    the vehicle: it is pulled into the ceiling.

    Raises ValueError when ``z_crit`` falls outside the model's domain (``z >= 0`` and
    ``z + k2 > rho / sqrt(k1)``): then the negative spring stays below ``k_p,z`` wherever
    the model holds, and there is no critical distance to report.

    >>> round(ceiling_critical_distance(mass=2.0, k_p_z=30.0, rho=0.12, k1=3.0, k2=0.0), 6)
    0.18448
    """
    rho = positive_number(rho, "rho (rotor radius)", "m")
    mass = positive_number(mass, "mass", "kg")
    k_p_z = positive_number(k_p_z, "k_p_z (altitude stiffness)", "N/m")
    gravity = positive_number(gravity, "gravity", "m/s^2")
    k1, k2 = _check_ceiling_constants(k1, k2)
    z_crit = float(np.cbrt(2.0 * mass * gravity * rho ** 2 / (k1 * k_p_z)) - k2)
    singular = rho / np.sqrt(k1) - k2   # the model's denominator vanishes at z = singular
    if not np.isfinite(z_crit) or z_crit <= max(singular, 0.0):
        where = (f"z = {z_crit:.4g} m, at or above the ceiling" if z_crit <= 0 else
                 f"z = {z_crit:.4g} m, inside the zone z <= rho/sqrt(k1) - k2 = {singular:.4g} m "
                 "where the model does not hold")
        raise ValueError(f"no critical distance for k_p_z = {k_p_z:g} N/m (mass = {mass:g} kg, rho = {rho:g} m, "
                         f"k1 = {k1:g}, k2 = {k2:g} m): the ceiling's negative spring would equal k_p_z only at "
                         f"{where}; wherever the model holds it stays below k_p_z, so the loop holds the vehicle")
    return z_crit


def hover_equilibrium_distance(h_d, *, mass, k_p_z, thrust_ratio, surface, gravity=GRAVITY):
    """Distance [m] from the surface at which a level hover with a proportional altitude loop settles.

    The controller ignores the effect and commands ``u_T = m g + k_p,z e_z`` (NED,
    ``e_z = z - z_d``); the rotors deliver ``r(h) u_T``, ``h`` the distance from the
    surface. Equilibrium: ``r(h) (m g + k_p,z e_z(h)) = m g``, with ``e_z = h_d - h`` above
    a ground (``surface="ground"``, the vehicle floats above its set point) and
    ``e_z = h - h_d`` under a ceiling (``surface="ceiling"``, it is pulled up toward it).

    ``h_d`` the set point's distance from the surface [m]; ``thrust_ratio`` a callable
    ``h -> r(h)`` (e.g. ``lambda h: ground_effect_ratio(h, rho)``). Returns the
    equilibrium nearest the set point; raises ValueError when there is none (a
    ceiling set point too close: the vehicle is drawn into the ceiling).
    """
    h_d = positive_number(h_d, "h_d (set-point distance from the surface)", "m")
    mass = positive_number(mass, "mass", "kg")
    k_p_z = positive_number(k_p_z, "k_p_z (altitude stiffness)", "N/m")
    gravity = positive_number(gravity, "gravity", "m/s^2")
    if surface not in ("ground", "ceiling"):
        raise ValueError(f"surface must be 'ground' or 'ceiling', got {surface!r}")
    if not callable(thrust_ratio):
        raise TypeError(f"thrust_ratio must be a callable h -> r(h), got {type(thrust_ratio).__name__}")
    weight = mass * gravity
    direction = 1.0 if surface == "ground" else -1.0   # the way the effect pushes h

    class _ModelEnds(Exception):
        """thrust_ratio refused h: its model ends there."""

    def ratio(h):
        try:
            value = thrust_ratio(h)
        except ValueError as err:   # the ratio's model ends (a rotor at the surface's singular distance)
            raise _ModelEnds(str(err)) from None
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise TypeError(f"thrust_ratio must return a number r(h), got {value!r} at h = {h:g} m") from None
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"thrust_ratio returned {value!r} at h = {h:g} m from the {surface}: it must be a "
                             "positive finite thrust ratio r(h)")
        return value

    def imbalance(h):   # > 0 while the rotors lift more than needed at rest
        e_z = direction * (h_d - h)
        return ratio(h) * (weight + k_p_z * e_z) - weight

    # walk from the set point the way the effect pushes until the imbalance changes sign, then refine
    if surface == "ground":
        # r >= 1, and r (m g + k_p e_z) <= m g once h >= h_d + m g / k_p: a root lies before that
        step, end = weight / k_p_z / 2000.0, h_d + weight / k_p_z
    else:
        step, end = -h_d / 2000.0, 0.0
    try:
        start = imbalance(h_d)
    except _ModelEnds as err:
        raise ValueError(f"thrust_ratio is not defined at the set point h_d = {h_d:g} m: {err}") from None
    if surface == "ground" and start < 0:
        raise ValueError(f"thrust_ratio(h_d) = {ratio(h_d):.6g} < 1 at h_d = {h_d:g} m: a ground effect adds "
                         "thrust (r >= 1), so the vehicle would settle below its set point; check thrust_ratio")
    h_prev = h_d
    for h in np.arange(h_d + step, end + step / 2, step):
        try:
            if imbalance(h) <= 0:
                return float(brentq(imbalance, min(h, h_prev), max(h, h_prev), xtol=1e-12))
        except _ModelEnds:
            break
        h_prev = h
    if surface == "ground":
        raise ValueError(f"no hover equilibrium above the ground for h_d = {h_d:g} m with k_p_z = {k_p_z:g} N/m "
                         f"between h_d and h_d + m g / k_p_z = {end:g} m: thrust_ratio must stay finite there and "
                         "tend to 1 away from the ground")
    raise ValueError(f"no hover equilibrium below the ceiling for h_d = {h_d:g} m with k_p_z = {k_p_z:g} N/m: "
                     "the ceiling effect outgrows the altitude loop and pulls the vehicle into the ceiling")


# ---------------------------------------------------------------------------------------------
# rotor-level gains for the simulator (numba)

class RotorGain(NamedTuple):
    """A rotor-level thrust gain: ``rotor_gain(rotor_world_positions (n, 3), rotor_gain_params) -> (n,)``.

    ``rotor_gain`` is numba-compiled with the simulator's signature
    (:data:`multirotor_lib.protocol.ROTOR_GAIN_SIGNATURE`) so its loop can call it;
    fly it with :func:`rotor_hook` (or ``protocol.RotorHook(positions, allocation, **gain.as_kwargs())``)
    or evaluate it with :func:`rotor_thrust_ratios`. A rotor outside the model's domain gets a NaN ratio:
    :func:`rotor_thrust_ratios` then raises ValueError with ``domain_error``, and the
    simulator stops the flight, saying when (``SimulationDiverged``, flight kept).
    """
    rotor_gain: Callable
    rotor_gain_params: np.ndarray
    description: str
    domain_error: str

    def as_kwargs(self):
        """``{"rotor_gain": ..., "rotor_gain_params": ...}`` for ``protocol.RotorHook(**...)``."""
        return {"rotor_gain": self.rotor_gain, "rotor_gain_params": self.rotor_gain_params}


@rotor_gain_function
def ground_rotor_gain(rotor_world_positions, params):
    """Per-rotor ground effect, method of images, ground plane ``z = z_g`` (NED).

    ``params = [rho, z_g, neighbour_images (0 or 1), K_b]``. Rotor ``i`` at height
    ``h_i = z_g - z_i`` sees its own image (``rho^2 / (16 h_i^2)``); with
    ``neighbour_images = 1`` also the image of every other rotor ``j``, a source at
    horizontal distance ``r_ij`` and depth ``h_i + h_j`` whose vertical velocity adds
    ``rho^2 (h_i + h_j) / (4 (r_ij^2 + (h_i + h_j)^2)^(3/2))`` (for a level square
    layout this is the Sanchez-Cuevas formula), and the body term with ``K_b`` (the
    body centre taken at the rotors' centroid). Returns ``1 / (1 - sum)`` per rotor.
    A rotor at or below ``rho/4`` above the ground (or whose sum reaches 1) gets NaN: the
    vehicle has reached the ground, :func:`rotor_thrust_ratios` raises and a simulation stops.
    """
    rho = params[0]
    z_g = params[1]
    neighbours = params[2] != 0.0
    K_b = params[3]
    n = rotor_world_positions.shape[0]
    cx = 0.0
    cy = 0.0
    cz = 0.0
    for i in range(n):
        cx += rotor_world_positions[i, 0] / n
        cy += rotor_world_positions[i, 1] / n
        cz += rotor_world_positions[i, 2] / n
    h_body = z_g - cz
    ratios = np.empty(n)
    for i in range(n):
        h_i = z_g - rotor_world_positions[i, 2]
        if h_i <= 0.25 * rho:
            ratios[i] = np.nan        # outside the model: reported by the caller (see RotorGain)
            continue
        s = (rho / (4.0 * h_i)) ** 2
        if neighbours:
            for j in range(n):
                if j != i:
                    h_j = z_g - rotor_world_positions[j, 2]
                    dx = rotor_world_positions[j, 0] - rotor_world_positions[i, 0]
                    dy = rotor_world_positions[j, 1] - rotor_world_positions[i, 1]
                    depth = h_i + h_j
                    s += rho ** 2 * depth / (4.0 * (dx * dx + dy * dy + depth * depth) ** 1.5)
        if K_b != 0.0:
            bx = cx - rotor_world_positions[i, 0]
            by = cy - rotor_world_positions[i, 1]
            depth = h_i + h_body
            s += K_b * rho ** 2 * depth / (bx * bx + by * by + depth * depth) ** 1.5
        ratios[i] = 1.0 / (1.0 - s) if s < 1.0 else np.nan
    return ratios


@rotor_gain_function
def ceiling_rotor_gain(rotor_world_positions, params):
    """Per-rotor ceiling effect under a ceiling plane ``z = z_c`` (NED, the ceiling above: ``z_c < z_i``).

    ``params = [rho, z_c, k1, k2]``; rotor ``i`` at distance ``h_i = z_i - z_c`` gets
    ``1 / (1 - (1/k1) (rho / (h_i + k2))^2)``. Raises ValueError for a rotor at or above
    the ceiling or where the denominator is <= 0 (the vehicle is drawn into the ceiling).
    """
    rho = params[0]
    z_c = params[1]
    k1 = params[2]
    k2 = params[3]
    n = rotor_world_positions.shape[0]
    ratios = np.empty(n)
    for i in range(n):
        h_i = rotor_world_positions[i, 2] - z_c
        if h_i <= 0.0 or h_i + k2 <= 0.0 or (rho / (h_i + k2)) ** 2 / k1 >= 1.0:
            ratios[i] = np.nan        # outside the model: reported by the caller (see RotorGain)
        else:
            ratios[i] = 1.0 / (1.0 - (rho / (h_i + k2)) ** 2 / k1)
    return ratios


@rotor_gain_function
def ledge_rotor_gain(rotor_world_positions, params):
    """Per-rotor ground effect over a ledge: ground at ``z_ledge`` for world ``x < x_edge``, at ``z_far`` beyond.

    ``params = [rho, z_ledge, x_edge, z_far]``. Each rotor sees its own image in the
    ground beneath it (single-rotor formula; the images of the other rotors are
    left out because the step breaks the mirror symmetry). Raises ValueError for a rotor
    at or below ``rho/4`` above the ground beneath it.
    """
    rho = params[0]
    z_ledge = params[1]
    x_edge = params[2]
    z_far = params[3]
    n = rotor_world_positions.shape[0]
    ratios = np.empty(n)
    for i in range(n):
        z_ground = z_ledge if rotor_world_positions[i, 0] < x_edge else z_far
        h_i = z_ground - rotor_world_positions[i, 2]
        ratios[i] = 1.0 / (1.0 - (rho / (4.0 * h_i)) ** 2) if h_i > 0.25 * rho else np.nan
    return ratios


def ground_plane(rho, *, z_ground=0.0, neighbour_images=True, K_b=0.0):
    """:class:`RotorGain` of a ground plane at world ``z = z_ground`` [m] (NED: below the vehicle).

    ``rho`` rotor radius [m]; ``neighbour_images`` adds the other rotors' images
    (the multirotor model), ``K_b >= 0`` the body term (0 omits it).
    """
    rho = positive_number(rho, "rho (rotor radius)", "m")
    z_ground = _finite(z_ground, "z_ground (world z of the ground plane)")
    if not isinstance(neighbour_images, bool):
        raise TypeError(f"neighbour_images must be True or False, got {neighbour_images!r}")
    K_b = non_negative_number(K_b, "K_b (body coefficient)", "-")
    params = np.array([rho, z_ground, 1.0 if neighbour_images else 0.0, K_b])
    what = "own and neighbours' images" if neighbour_images else "own image only"
    return RotorGain(ground_rotor_gain, params, f"ground plane at z = {z_ground:g} m ({what}), rho = {rho:g} m",
                     "ground effect: a rotor is at or below rho/4 above the ground plane, where the image "
                     "model is singular (or the image sum reaches 1): the vehicle has reached the ground")


def ceiling_plane(rho, *, z_ceiling, k1=CEILING_K1_ILLUSTRATIVE, k2=CEILING_K2_ILLUSTRATIVE):
    """:class:`RotorGain` of a ceiling plane at world ``z = z_ceiling`` [m] (NED: above the vehicle, smaller z)."""
    rho = positive_number(rho, "rho (rotor radius)", "m")
    z_ceiling = _finite(z_ceiling, "z_ceiling (world z of the ceiling plane)")
    k1, k2 = _check_ceiling_constants(k1, k2)
    params = np.array([rho, z_ceiling, k1, k2])
    return RotorGain(ceiling_rotor_gain, params,
                     f"ceiling plane at z = {z_ceiling:g} m, rho = {rho:g} m, k1 = {k1:g}, k2 = {k2:g} m",
                     "ceiling effect: a rotor is at or closer than rho/sqrt(k1) - k2 below the ceiling "
                     "(or above it), where the model's denominator is <= 0: the vehicle has been drawn "
                     "into the ceiling")


def ledge(rho, *, z_ledge, x_edge, z_far=None):
    """:class:`RotorGain` of a ledge: ground at world ``z = z_ledge`` where ``x < x_edge``, else at ``z_far``.

    ``z_far`` defaults to :data:`FAR_BELOW` metres below the ledge (no ground effect there).
    """
    rho = positive_number(rho, "rho (rotor radius)", "m")
    z_ledge = _finite(z_ledge, "z_ledge (world z of the ledge)")
    x_edge = _finite(x_edge, "x_edge (world x of the ledge's edge)")
    z_far = z_ledge + FAR_BELOW if z_far is None else _finite(z_far, "z_far (world z of the ground beyond the edge)")
    params = np.array([rho, z_ledge, x_edge, z_far])
    return RotorGain(ledge_rotor_gain, params,
                     f"ledge at z = {z_ledge:g} m for x < {x_edge:g} m (ground at z = {z_far:g} m beyond)",
                     "ground effect (ledge): a rotor is at or below rho/4 above the ground beneath it: "
                     "the vehicle has reached the ledge or the ground")


def _check_airframe(airframe):
    if not hasattr(airframe, "positions") or np.shape(airframe.positions)[-1:] != (3,):
        raise TypeError(f"airframe must be an airframe.Airframe (e.g. airframe.octocopter()), "
                        f"got {type(airframe).__name__}")
    return airframe


def rotor_world_positions(airframe, *, position=(0.0, 0.0, 0.0), eta=(0.0, 0.0, 0.0)):
    """World positions ``p + R_b r_i`` (n, 3) [m] of the rotors of ``airframe`` at ``position`` and attitude ``eta``."""
    _check_airframe(airframe)
    p = real_array(position, "position")
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"position must be a finite 3-vector [m], got {position!r}")
    R_b = rpy_to_R(eta)
    return p + np.asarray(airframe.positions, dtype=float) @ R_b.T


def rotor_thrust_ratios(gain, rotor_world_positions):
    """Evaluate a :class:`RotorGain` at rotor world positions (n, 3): the (n,) thrust ratios.

    Raises ValueError when a rotor is outside the model's domain (at or below ``rho/4``
    from a ground, or where the ceiling model's denominator vanishes).
    """
    if not isinstance(gain, RotorGain):
        raise TypeError(f"gain must be a RotorGain (from ground_plane, ceiling_plane or ledge), "
                        f"got {type(gain).__name__}")
    positions = np.array(rotor_world_positions, dtype=float, order="C")   # a writable C-ordered copy
    if positions.ndim != 2 or positions.shape[1] != 3:
        raise ValueError(f"rotor_world_positions must have shape (n, 3), got {positions.shape}")
    if not np.all(np.isfinite(positions)):
        raise ValueError("rotor_world_positions must be finite [m]")
    ratios = gain.rotor_gain(positions, gain.rotor_gain_params)
    if not np.all(np.isfinite(ratios)):
        outside = np.flatnonzero(~np.isfinite(ratios)) + 1
        raise ValueError(f"{gain.domain_error} (rotor(s) {outside.tolist()})")
    return ratios


def level_thrust_ratio(airframe, gain, z):
    """Total-thrust ratio of a LEVEL vehicle whose centre is at world height ``z`` [m] (scalar or array).

    The mean of the rotor ratios (equal commanded thrusts), e.g. the ground-effect
    curve of a whole octocopter: ``level_thrust_ratio(frame, ground_plane(rho), -h)``
    for heights ``h`` above a ground at ``z = 0``.
    """
    _check_airframe(airframe)
    z = real_array(z, "z")
    if not np.all(np.isfinite(z)):
        raise ValueError("z (world height of the vehicle centre) must be finite [m]")
    flat = z.ravel()
    ratios = np.array([np.mean(rotor_thrust_ratios(gain, rotor_world_positions(airframe, position=(0.0, 0.0, zk))))
                       for zk in flat])
    return _scalar_or_array(ratios.reshape(z.shape))


def rotor_hook(airframe, gain, *, kappa):
    """The :class:`~multirotor_lib.protocol.RotorHook` of ``airframe`` near a surface, for rotor-level actuation.

    ``simulate(controller, plan, ..., rotor_hook=rotor_hook(frame, ground_plane(rho), kappa=0.02))``:
    the rotor positions of ``airframe`` [m], its allocation matrix with ``c_T = 1`` and
    ``c_Q = kappa`` [m] (drag torque per newton of thrust, > 0 for yaw authority), and
    the gain's function and parameters.
    """
    from multirotor_lib.physics.allocation import allocation_matrix

    _check_airframe(airframe)
    if not isinstance(gain, RotorGain):
        raise TypeError(f"gain must be a RotorGain (from ground_plane, ceiling_plane or ledge), "
                        f"got {type(gain).__name__}")
    kappa = positive_number(kappa, "kappa (drag torque per thrust)", "m")
    return RotorHook(airframe.positions, allocation_matrix(airframe, 1.0, kappa), **gain.as_kwargs())


def aerodynamic_wrench(result):
    """The wrench the surface adds in a simulated flight: what an estimator should see as external.

    From a :class:`~multirotor_lib.sim.result.SimulationResult` flown with a rotor hook:
    ``du = u_applied - u_cmd`` (the rotors deliver more than commanded), so the extra
    world force is ``f = -du_T R_b e3`` [N] (NED: negative z is up) and the extra body
    torque ``du_tau`` [N m]. Returns (N, 6) ``[f_world, tau_body]``.
    """
    du = np.asarray(result.u_applied, dtype=float) - np.asarray(result.u_cmd, dtype=float)
    thrust_axis = np.asarray(result.R, dtype=float)[:, :, 2]      # R_b e3, world
    return np.concatenate([-du[:, :1] * thrust_axis, du[:, 1:4]], axis=1)


# ---------------------------------------------------------------------------------------------
# static moment of a tilted vehicle

class SurfaceMoment(NamedTuple):
    """Result of :func:`surface_moment` and :func:`tilt_moment`."""
    ratios: np.ndarray          #: (n,) thrust ratio of each rotor
    rotor_positions: np.ndarray  #: (n, 3) rotor world positions [m]
    thrusts: np.ndarray         #: (n,) rotor thrusts [N] (commanded thrust times ratio)
    u_T: float                  #: total thrust [N]
    tau_b: np.ndarray           #: (3,) moment about the centre, body frame FRD [N m]


def surface_moment(airframe, gain, *, position=(0.0, 0.0, 0.0), eta=(0.0, 0.0, 0.0), thrust_per_rotor=1.0,
                   kappa=0.0):
    """Rotor thrusts and the moment about the centre when every rotor is commanded ``thrust_per_rotor`` [N].

    Each rotor delivers the command times its ratio from ``gain`` (a :class:`RotorGain`) at
    its own world position (vehicle at ``position`` [m], attitude ``eta`` [rad]); the
    allocation matrix (``c_T = 1``, ``c_Q = kappa`` [m]) gives ``[u_T, tau_b]``.
    """
    from multirotor_lib.physics.allocation import allocation_matrix

    _check_airframe(airframe)
    thrust_per_rotor = positive_number(thrust_per_rotor, "thrust_per_rotor", "N")
    kappa = non_negative_number(kappa, "kappa (drag torque per thrust)", "m")
    positions = rotor_world_positions(airframe, position=position, eta=eta)
    ratios = rotor_thrust_ratios(gain, positions)
    thrusts = thrust_per_rotor * ratios
    wrench = allocation_matrix(airframe, 1.0, kappa) @ thrusts
    return SurfaceMoment(ratios=ratios, rotor_positions=positions, thrusts=thrusts, u_T=float(wrench[0]),
                         tau_b=np.asarray(wrench[1:4], dtype=float))


def tilt_moment(airframe, eta, height, *, rho, surface="ground", thrust_per_rotor=1.0, kappa=0.0,
                neighbour_images=True, K_b=0.0, k1=CEILING_K1_ILLUSTRATIVE, k2=CEILING_K2_ILLUSTRATIVE):
    """Rotor thrust ratios and the moment they make when a vehicle at ``height`` is tilted to ``eta``.

    ``surface="ground"``: a ground plane ``height`` [m] below the vehicle centre
    (:func:`ground_plane` with ``neighbour_images`` and ``K_b``); ``"ceiling"``: a
    ceiling ``height`` above it (:func:`ceiling_plane` with ``k1``, ``k2``). Every rotor is commanded
    ``thrust_per_rotor`` [N] and delivers it times the ratio at its own distance
    (:func:`surface_moment`).

    Sign: ground — roll right wing down (``phi > 0``) lowers the right rotors, which
    gain more, so ``tau_x < 0`` rolls the vehicle back (restoring). Ceiling — the
    raised left rotors gain more, ``tau_x > 0`` increases the tilt (destabilising).

    >>> from multirotor_lib.physics import airframe
    >>> bool(tilt_moment(airframe.octocopter(0.3), (0.1, 0.0, 0.0), 0.3, rho=0.1).tau_b[0] < 0)
    True
    """
    height = positive_number(height, "height (distance from the vehicle centre to the surface)", "m")
    if surface == "ground":
        gain = ground_plane(rho, z_ground=height, neighbour_images=neighbour_images, K_b=K_b)
    elif surface == "ceiling":
        gain = ceiling_plane(rho, z_ceiling=-height, k1=k1, k2=k2)
    else:
        raise ValueError(f"surface must be 'ground' or 'ceiling', got {surface!r}")
    return surface_moment(airframe, gain, eta=eta, thrust_per_rotor=thrust_per_rotor, kappa=kappa)

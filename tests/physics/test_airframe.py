"""Tests of multirotor_lib.physics.airframe (geometry, presets, Gruebler count) and of the top-view drawing.

Reference facts: the course's exercise 1 (octocopter, 8 arms at 45 deg, body x along arm 1,
odd rotors clockwise; DoF 8 held and 14 flying; configuration space R^3 x SO(3) x T^8).
"""
import dataclasses

import matplotlib
import numpy as np
import pytest

from multirotor_lib.physics import airframe as af

matplotlib.use("Agg")

ALL_PRESETS = sorted(af.PRESETS)
REGULAR = [("quadrotor_plus", 4), ("quadrotor_x", 4), ("hexarotor", 6), ("octocopter", 8),
           ("tilted_hexarotor", 6)]


# ----------------------------------------------------------------------------- Rotor

def test_rotor_normalises_axis_and_is_immutable():
    r = af.Rotor([0.1, 0.2, 0.0], [0.0, 0.0, -5.0], -1)
    np.testing.assert_allclose(r.axis, [0.0, 0.0, -1.0])
    assert r.spin == -1 and not r.turns_clockwise
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.spin = 1
    with pytest.raises(ValueError):
        r.position[0] = 3.0  # read-only array


@pytest.mark.parametrize("kwargs, words", [
    (dict(position=[0, 0, 0], axis=[0, 0, 0], spin=1), "axis"),
    (dict(position=[0, 0, np.nan], axis=[0, 0, -1], spin=1), "position"),
    (dict(position=[0, 0], axis=[0, 0, -1], spin=1), "position"),
    (dict(position=[0, 0, 0], axis=[0, np.inf, -1], spin=1), "axis"),
    (dict(position=[0, 0, 0], axis=[0, 0, -1], spin=0), "spin"),
    (dict(position=[0, 0, 0], axis=[0, 0, -1], spin=2), "spin"),
    (dict(position=[0, 0, 0], axis=[0, 0, -1], spin=True), "spin"),
])
def test_rotor_rejects_bad_input(kwargs, words):
    with pytest.raises(ValueError, match=words):
        af.Rotor(**kwargs)


# ----------------------------------------------------------------------------- Airframe

def test_airframe_rejects_empty_coincident_and_bad_rotors():
    with pytest.raises(ValueError, match="at least one rotor"):
        af.Airframe([], name="empty")
    r = af.Rotor([0.2, 0.0, 0.0], [0, 0, -1], 1)
    with pytest.raises(ValueError, match="rotors 1 and 3 are coincident"):
        af.Airframe([r, af.Rotor([-0.2, 0, 0], [0, 0, -1], -1), af.Rotor([0.2, 0, 0], [0, 0, -1], -1)],
                    name="bad")
    with pytest.raises(ValueError, match="rotor 2: axis"):
        af.Airframe([r, ([0.0, 0.2, 0.0], [0, 0, 0], -1)], name="zero axis")
    with pytest.raises(TypeError, match="name"):
        af.Airframe([r], name="")
    with pytest.raises(ValueError, match="arm_length"):
        af.Airframe([r], name="x", arm_length=-1.0)


def test_airframe_accepts_triples_and_exposes_arrays():
    frame = af.Airframe([([0.2, 0, 0], [0, 0, -1], 1), ([-0.2, 0, 0], [0, 0, -1], -1)], name="bi")
    assert frame.n_rotors == 2
    assert frame.positions.shape == (2, 3) and frame.axes.shape == (2, 3)
    np.testing.assert_array_equal(frame.spins, [1, -1])
    assert frame.arm_length == pytest.approx(0.2)
    assert frame.neighbour_distance == pytest.approx(0.4)
    with pytest.raises(ValueError):
        frame.positions[0, 0] = 1.0


@pytest.mark.parametrize("name, n", REGULAR)
@pytest.mark.parametrize("labelling", ["clockwise", "counterclockwise"])
def test_presets_geometry(name, n, labelling):
    l = 0.3
    frame = af.PRESETS[name](l, labelling=labelling)
    assert frame.n_rotors == n
    np.testing.assert_allclose(np.linalg.norm(frame.positions, axis=1), l, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(frame.axes, axis=1), 1.0, atol=1e-12)
    # spins alternate from rotor 1 clockwise (the course: odd rotors clockwise)
    np.testing.assert_array_equal(frame.spins, [1 if i % 2 == 0 else -1 for i in range(n)])
    # neighbouring rotors on a regular polygon: the chord 2 l sin(pi/n)
    assert frame.neighbour_distance == pytest.approx(2 * l * np.sin(np.pi / n))
    # equally spaced: consecutive rotors 360/n apart, turning the way the labelling says
    angles = np.arctan2(frame.positions[:, 1], frame.positions[:, 0])
    steps = np.mod(np.diff(angles), 2 * np.pi)
    expected = 2 * np.pi / n if labelling == "clockwise" else 2 * np.pi - 2 * np.pi / n
    np.testing.assert_allclose(steps, expected, atol=1e-12)


def test_octocopter_matches_course_layout():
    """Course: body x along arm 1; 'clockwise' numbering goes from x towards y (right)."""
    frame = af.octocopter(1.0)
    np.testing.assert_allclose(frame.positions[0], [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(frame.positions[1], [np.sqrt(0.5), np.sqrt(0.5), 0], atol=1e-15)
    np.testing.assert_allclose(frame.positions[2], [0, 1, 0], atol=1e-15)  # rotor 3 on the right
    ccw = af.octocopter(1.0, labelling="counterclockwise")
    np.testing.assert_allclose(ccw.positions[2], [0, -1, 0], atol=1e-15)  # rotor 3 on the left
    np.testing.assert_allclose(frame.axes, np.tile([0, 0, -1.0], (8, 1)))
    between = af.octocopter(1.0, x_axis_on="between")
    assert np.degrees(np.arctan2(between.positions[0, 1], between.positions[0, 0])) == pytest.approx(22.5)
    assert frame.is_coplanar_parallel


def test_labelling_only_renumbers_the_rotors():
    """Same physical vehicle: same set of (position, spin) pairs in both labellings."""
    for name, _ in REGULAR:
        cw, ccw = af.PRESETS[name](0.3), af.PRESETS[name](0.3, labelling="counterclockwise")
        as_set = lambda f: {(tuple(np.round(p, 12)), tuple(np.round(a, 12)), s)
                            for p, a, s in zip(f.positions, f.axes, f.spins)}
        assert as_set(cw) == as_set(ccw), name


def test_quadrotor_x_first_rotor_front_right():
    frame = af.quadrotor_x(0.25)
    p = frame.positions[0]
    assert p[0] > 0 and p[1] > 0 and p[0] == pytest.approx(p[1])


def test_tilted_hexarotor_axes_alternate_about_the_arms():
    tilt = np.radians(20)
    frame = af.tilted_hexarotor(0.3, tilt)
    assert not frame.is_coplanar_parallel
    for k, (p, a) in enumerate(zip(frame.positions, frame.axes)):
        radial = p / np.linalg.norm(p)
        assert a @ radial == pytest.approx(0.0, abs=1e-12)          # tilted about the arm
        assert -a[2] == pytest.approx(np.cos(tilt))                  # by the tilt angle
        tangential = np.cross([0, 0, 1.0], radial)                   # +a-direction, towards +y at arm 1
        assert np.sign(a @ tangential) == (1 if k % 2 == 0 else -1)  # alternating


@pytest.mark.parametrize("bad, words", [
    (dict(arm_length=0.0), "arm_length"), (dict(arm_length=-0.2), "arm_length"),
    (dict(arm_length=np.nan), "arm_length"), (dict(labelling="left"), "labelling"),
    (dict(x_axis_on="nose"), "x_axis_on"), (dict(first_spin=0), "first_spin"),
    (dict(tilt=np.pi / 2), "tilt"),
])
def test_presets_reject_bad_options(bad, words):
    with pytest.raises(ValueError, match=words):
        af.octocopter(**bad)


def test_presets_callable_without_arguments():
    for name in ALL_PRESETS:
        assert isinstance(af.PRESETS[name](), af.Airframe)


# ----------------------------------------------------------------------------- Gruebler

def test_octocopter_degrees_of_freedom():
    """Course, exercise 1: N = 9, J = 8 revolute joints -> 8 held; 6 + 8 = 14 flying."""
    held = af.dof_counting(8, held=True)
    assert (held.N, held.J, sum(held.joint_freedoms), held.dof) == (9, 8, 8, 8)
    flying = af.dof_counting(8, held=False)
    assert (flying.N, flying.J, flying.dof) == (10, 8, 14)
    assert af.degrees_of_freedom(8, held=True) == 8
    assert af.degrees_of_freedom(8, held=False) == 14
    assert "6 (9 - 1 - 8) + 8 = 8" in held.explanation


@pytest.mark.parametrize("n", [1, 4, 6, 8, 12])
def test_dof_general(n):
    assert af.degrees_of_freedom(n, held=True) == n
    assert af.degrees_of_freedom(n, held=False) == n + 6


def test_gruebler_planar_fourbar():
    """Textbook check (planar four-bar: N = 4, J = 4 revolute): 3 (4 - 1 - 4) + 4 = 1."""
    assert af.gruebler(4, 4, [1] * 4, spatial=False) == 1
    with pytest.raises(ValueError, match="joint_freedoms"):
        af.gruebler(4, 4, [1] * 3)


def test_configuration_space():
    assert af.configuration_space(8, held=False) == "R^3 x SO(3) x T^8"
    assert af.configuration_space(8, held=True) == "T^8"
    assert af.configuration_space(1, held=True) == "S^1"
    assert af.configuration_space(8, held=False, latex=True) == r"\mathbb{R}^3 \times SO(3) \times T^{8}"
    with pytest.raises(TypeError, match="held"):
        af.configuration_space(8, held=1)
    with pytest.raises(ValueError, match="n_rotors"):
        af.degrees_of_freedom(0, held=True)


# ----------------------------------------------------------------------------- drawing

def _signed_area(xy, centre):
    rel = xy - centre
    return 0.5 * np.sum(rel[:-1, 0] * rel[1:, 1] - rel[1:, 0] * rel[:-1, 1])


def test_drawing_shows_numbers_and_spin_sense():
    import matplotlib.pyplot as plt
    from multirotor_lib.plotting.drawing import draw_airframe
    frame = af.octocopter(0.3)
    ax = draw_airframe(frame)
    numbers = sorted(int(t.get_text()) for t in ax.texts if t.get_text().isdigit())
    assert numbers == list(range(1, 9))
    # page coordinates: (y_b, x_b); the spin arcs are the lines with many points
    arcs = [line for line in ax.lines if len(line.get_xdata()) > 20]
    assert len(arcs) == 8
    for line, rotor in zip(arcs, frame.rotors):
        xy = np.column_stack([line.get_xdata(), line.get_ydata()])
        centre = np.array([rotor.position[1], rotor.position[0]])
        # spin +1 (clockwise seen from above) must turn clockwise on the page: negative signed area
        assert np.sign(_signed_area(xy, centre)) == -rotor.spin
    assert ax.get_xlabel().startswith("y_b") and ax.get_ylabel().startswith("x_b")
    plt.close(ax.figure)
    with pytest.raises(TypeError, match="airframe"):
        draw_airframe("octocopter")


def test_preset_builder_keeps_or_overrides_the_tilt():
    assert af.preset("tilted_hexarotor", 0.3).axes[0, 2] == pytest.approx(-np.cos(np.radians(20)))
    assert af.preset("tilted_hexarotor", 0.3, tilt=0.0).is_coplanar_parallel
    assert not af.preset("octocopter", 0.3, tilt=0.1).is_coplanar_parallel
    ccw = af.preset("quadrotor_x", 0.3, labelling="counterclockwise")
    assert ccw.positions[1, 1] < 0   # rotor 2 on the left when counting counter-clockwise
    with pytest.raises(ValueError, match="unknown preset"):
        af.preset("tricopter")


def test_labelling_and_spin_checks_name_the_argument():
    from multirotor_lib.physics import airframe
    assert airframe.labelling_sign("clockwise") == 1 and airframe.labelling_sign("counterclockwise") == -1
    with pytest.raises(ValueError, match="labelling must be"):
        airframe.labelling_sign(["clockwise"])
    assert airframe.check_spin(-1) == -1
    with pytest.raises(ValueError, match="first_spin must be"):
        airframe.check_spin(True, "first_spin")

"""Named kernel layouts: packing, unpacking, offsets that numba freezes, and the controllers' use of them."""
import pathlib
import pickle
import re

import numpy as np
import pytest
from numba import njit

from multirotor_lib.physics import planning
from multirotor_lib.controllers import geometric, hierarchical, passivity
from multirotor_lib.layout import Layout, as_layout

LAYOUT = Layout(("mass", ()), ("I_b", (3, 3)), ("K", (2,)))
_O = LAYOUT.offsets


@njit(cache=True)
def _read_with_offsets(a):
    return a[_O.mass], a[_O.I_b + 4], a[_O.K + 1]


def test_offsets_and_columns_follow_the_declaration_order():
    assert LAYOUT.size == 12 and tuple(_O) == (0, 1, 10)
    assert LAYOUT.columns == {"mass": 0, "I_b": slice(1, 10), "K": slice(10, 12)}
    assert LAYOUT.shapes["I_b"] == (3, 3) and LAYOUT.names == ("mass", "I_b", "K")


def test_pack_then_unpack_gives_every_value_back():
    I_b = np.arange(9.0).reshape(3, 3)
    row = LAYOUT.pack(mass=1.5, I_b=I_b, K=[7.0, 8.0])
    np.testing.assert_array_equal(row, np.concatenate([[1.5], I_b.ravel(), [7.0, 8.0]]))
    values = LAYOUT.unpack(row)
    np.testing.assert_array_equal(values["I_b"], I_b)
    assert values["mass"].shape == () and float(values["mass"]) == 1.5
    table = LAYOUT.unpack(np.vstack([row, 2 * row]))          # a table of rows: one more leading axis
    assert table["I_b"].shape == (2, 3, 3) and table["K"][1, 1] == 16.0


def test_numba_reads_the_offsets_as_constants():
    row = LAYOUT.pack(mass=1.5, I_b=np.arange(9.0).reshape(3, 3), K=[7.0, 8.0])
    assert _read_with_offsets(row) == (1.5, 4.0, 8.0)


@pytest.mark.parametrize("values, error, match", [
    (dict(mass=1.0, I_b=np.eye(3), K=[1.0, 2.0, 3.0]), ValueError, r"K must have shape \(2,\)"),
    (dict(mass=[1.0], I_b=np.eye(3), K=[1.0, 2.0]), ValueError, r"mass must have shape \(\)"),
    (dict(mass=1.0, K=[1.0, 2.0]), TypeError, "missing I_b"),
    (dict(mass=1.0, I_b=np.eye(3), K=[1.0, 2.0], extra=3.0), TypeError, "extra"),
    (dict(mass="heavy", I_b=np.eye(3), K=[1.0, 2.0]), TypeError, "mass must be a float array"),
])
def test_pack_names_the_bad_argument(values, error, match):
    with pytest.raises(error, match=match):
        LAYOUT.pack(**values)


def test_bad_declarations_are_refused():
    with pytest.raises(ValueError, match="distinct"):
        Layout(("a", ()), ("a", (3,)))
    with pytest.raises(TypeError, match=r"\(name, shape\) pairs"):
        Layout(("a", 3))
    with pytest.raises(ValueError, match="identifier"):
        Layout(("e R", (3,)))
    with pytest.raises(TypeError, match="log_layout"):
        as_layout(5, "log_layout")


def test_a_layout_is_still_a_tuple_of_pairs():
    both = LAYOUT + (("extra", (4,)),)
    assert isinstance(both, Layout) and both.offsets.extra == 12 and both.size == 16
    assert isinstance((("head", ()),) + LAYOUT, Layout) and tuple(LAYOUT)[0] == ("mass", ())
    assert pickle.loads(pickle.dumps(LAYOUT)) == LAYOUT


def test_reference_layout_is_the_planner_table():
    ref = planning.course_trajectory().sample(np.array([0.0, 7.0, 13.0]))
    values = planning.REFERENCE_LAYOUT.unpack(ref.table())
    for name, attribute in (("p_d", "p"), ("a_d", "a"), ("s_d", "s"), ("psi_d", "psi"), ("psi_d_ddot", "psi_ddot")):
        np.testing.assert_array_equal(values[name], getattr(ref, attribute))


def test_controller_arrays_are_their_layouts_packed():
    ctrl = geometric.GeometricController.course_template(mode="ideal")
    params = geometric.PARAMS_LAYOUT.unpack(ctrl.params)
    np.testing.assert_array_equal(params["K_R"], ctrl.K_R)
    assert params["mode"] == 1.0 and params["initial_thrust"] == ctrl.initial_thrust
    memory = geometric.MEMORY_LAYOUT.unpack(ctrl.initial_memory())
    np.testing.assert_array_equal(memory["R_d_prev"], np.eye(3))
    h = hierarchical.HierarchicalController.tuned(mass=1.2, inertia=(1.0, 1.0, 2.0))
    np.testing.assert_array_equal(hierarchical.PARAMS_LAYOUT.unpack(h.params)["K_e_dot"], h.K_e_dot)
    from multirotor_lib.physics import estimator_filters
    p = passivity.PassivityController.tuned(mass=1.2, inertia=(1.0, 1.0, 2.0), estimator=estimator_filters.butterworth(2, 5.0))
    head = passivity.PARAMS_HEAD_LAYOUT.unpack(p.params[:passivity.PARAMS_HEAD_LAYOUT.size])
    np.testing.assert_array_equal(head["D_0"], p.D_0)
    assert head["estimator_order"] == 2 and p.params.size == passivity.PARAMS_HEAD_LAYOUT.size + 2


def test_no_numeric_offsets_into_params_memory_or_the_reference_in_the_controllers():
    # offsets come from the layouts: a literal subscript such as params[4] or memory[13:16] would be a
    # second, unchecked copy of a layout
    literal = re.compile(r"\b(params|memory|ref_row|out_log)\[\s*-?\d")
    folder = pathlib.Path(geometric.__file__).parent
    for name in ("geometric.py", "hierarchical.py", "passivity.py", "rpy_cascade.py"):
        path = folder / name
        if not path.exists():
            continue
        code = [line for line in path.read_text().splitlines() if not line.lstrip().startswith(("#", ">>>"))]
        hits = [line.strip() for line in code if literal.search(line.split("#")[0]) and '"""' not in line
                and "``" not in line]
        assert not hits, f"{name}: {hits}"


def test_the_three_controllers_are_peers():
    # passivity and hierarchical share rpy_cascade; neither imports the other
    import ast
    folder = pathlib.Path(geometric.__file__).parent
    for name, other in (("passivity.py", "hierarchical"), ("hierarchical.py", "passivity")):
        tree = ast.parse((folder / name).read_text())
        imported = {node.module.rsplit(".", 1)[-1] for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module}
        assert other not in imported and "rpy_cascade" in imported, (name, imported)

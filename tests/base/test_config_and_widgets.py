"""Run-time switches (config), the slider helpers and the quickly redrawn figure (widgets)."""
import importlib
import io

import ipywidgets
import numpy as np
import PIL.Image
import pytest

from multirotor_lib import config
from multirotor_lib.panels import widgets


def test_workspace_path_prefers_the_environment_and_ignores_missing_files(tmp_path, monkeypatch):
    workspace = tmp_path / "ws_homework_3_2024.mat"
    workspace.write_bytes(b"")
    monkeypatch.setenv("MULTIROTOR_WORKSPACE", str(workspace))
    assert config.workspace_path("elsewhere.mat") == workspace
    monkeypatch.setenv("MULTIROTOR_WORKSPACE", str(tmp_path / "missing.mat"))
    assert config.workspace_path() is None, "a missing file means: use the synthetic flight"
    monkeypatch.delenv("MULTIROTOR_WORKSPACE")
    assert config.workspace_path(str(workspace)) == workspace
    assert config.workspace_path() is None


@pytest.mark.parametrize("value, expected", [("1", True), ("true", True), ("0", False), ("", False)])
def test_fast_mode_flag(monkeypatch, value, expected):
    monkeypatch.setenv("MULTIROTOR_FAST", value)
    assert importlib.reload(config).FAST_MODE is expected
    monkeypatch.undo()
    importlib.reload(config)


def test_sliders_fire_on_release_and_refuse_bad_ranges():
    s = widgets.slider(50, 1, 300, 1, "K_p,xy", "N/m")
    assert not s.continuous_update and s.description == "K_p,xy [N/m]"
    assert not widgets.log_slider(50, 10, 400, "ω_f", "rad/s").continuous_update
    with pytest.raises(ValueError, match="outside"):
        widgets.slider(0.0, 0.1, 5.0, 0.1, "ω_c", "rad/s")
    with pytest.raises(ValueError, match="0 < min"):
        widgets.log_slider(1.0, 0.0, 5.0, "ω_c")
    with pytest.raises(ValueError, match="step"):
        widgets.int_slider(2, 1, 10, "r", step=0)


def _live_figure_with_one_line():
    live = widgets.LiveFigure(figsize=(4, 3))
    ax = live.figure.subplots()
    line = live.plot(ax, [0.0, 1.0], [0.0, 1.0], label="live")
    ax.plot([0.0, 1.0], [0.5, 0.5], "k--", label="static")
    ax.legend(loc="upper left")
    live.fit_limits(ax, "y", 0.0, 1.0)
    live.show()
    return live, ax, line


def test_live_figure_keeps_its_limits_while_the_data_fit_and_refits_when_they_do_not():
    live, ax, line = _live_figure_with_one_line()
    first = ax.get_ylim()
    assert first[0] < 0.0 and first[1] > 1.0, "data plus a margin"
    live.fit_limits(ax, "y", 0.1, 0.9)
    assert ax.get_ylim() == first and not live._limits_moved, "data inside: nothing to redraw but the line"
    live.fit_limits(ax, "y", 0.0, 2.0)
    assert ax.get_ylim()[1] > 2.0 and live._limits_moved
    live.show()
    live.fit_limits(ax, "y", 0.0, 0.01)
    assert ax.get_ylim()[1] < 0.1, "data filling under a third of the axis: zoom in"
    live.show()
    live.fit_limits(ax, "y", -1e-7, 1e-7, min_span=0.5)
    low, high = ax.get_ylim()
    assert high - low >= 0.5 and low < 0 < high, "min_span: a near-zero signal does not zoom in on its noise"


def test_live_figure_quick_picture_matches_a_full_draw():
    live, ax, line = _live_figure_with_one_line()
    before = live.png
    line.set_data([0.0, 0.5, 1.0], [0.2, 0.8, 0.3])
    live.fit_limits(ax, "y", 0.2, 0.8)
    assert not live._limits_moved
    assert live.show() != before and live.image.value == live.png
    quick = np.asarray(PIL.Image.open(io.BytesIO(live.picture))).astype(int)
    live.canvas.draw()
    full = np.asarray(live.canvas.buffer_rgba())[..., :3].astype(int)
    assert quick.shape == full.shape
    assert (np.abs(quick - full).max(axis=-1) > 40).mean() < 0.005
    assert np.abs(quick - full).mean() < 1.5, "the JPEG keeps the picture (mean error in 0-255 levels)"


def test_time_axis_keeps_its_span_through_small_changes_of_the_flight():
    live, ax, line = _live_figure_with_one_line()
    live.fit_time_axis(ax, 30.0)
    assert ax.get_xlim() == (0.0, 30.0)
    live.show()
    for t_end in (25.5, 26.0, 29.5):
        live.fit_time_axis(ax, t_end)
        assert ax.get_xlim() == (0.0, 30.0) and not live._limits_moved, t_end
    live.fit_time_axis(ax, 30.5)
    assert ax.get_xlim() == (0.0, 40.0) and live._limits_moved
    live.show()
    live.fit_time_axis(ax, 30.0)
    assert ax.get_xlim() == (0.0, 40.0) and not live._limits_moved, "no back and forth across a stop"
    live.fit_time_axis(ax, 12.0)
    assert ax.get_xlim() == (0.0, 15.0), "a much shorter flight does not stay squeezed on the left"
    with pytest.raises(ValueError, match="t_end must be positive"):
        live.fit_time_axis(ax, 0.0)


def test_every_submodule_is_an_attribute_of_its_package():
    """``multirotor_lib.X`` and ``multirotor_lib.panels.Y`` work for every module file (lazily)."""
    import pathlib

    import multirotor_lib
    root = pathlib.Path(multirotor_lib.__file__).parent
    for package, folder in ((multirotor_lib, root), (multirotor_lib.panels, root / "panels")):
        files = {p.stem for p in folder.glob("*.py") if p.stem != "__init__"}
        files |= {p.parent.name for p in folder.glob("*/__init__.py")}
        assert files <= set(dir(package)), f"{package.__name__}: {sorted(files - set(dir(package)))} not listed"
    assert multirotor_lib.panels.widgets is widgets
    assert multirotor_lib.panels.surface_panel.SurfacePanel.__module__ == "multirotor_lib.panels.surface_panel"
    with pytest.raises(AttributeError, match="no attribute 'surface_pannel'"):
        multirotor_lib.panels.surface_pannel


def _numba_package(folder, name):
    """A one-module package whose function numba compiles and caches at import."""
    package = folder / name
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "kernel.py").write_text("from numba import njit\n\n\n@njit('f8(f8)', cache=True)\n"
                                       "def add_one(x):\n    return x + 1.0\n")
    return package / "kernel.py"


def test_compile_notice_says_so_once_on_a_cold_cache_only(tmp_path, monkeypatch, capsys):
    import sys
    from multirotor_lib import compile_notice
    source = _numba_package(tmp_path, "coldpkg")
    source.write_text("import multirotor_lib.compile_notice\nmultirotor_lib.compile_notice.announce(__file__)\n"
                      + source.read_text())
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(compile_notice, "_said", False)
    assert compile_notice.cache_is_cold(source)
    import coldpkg.kernel
    assert capsys.readouterr().out.count(compile_notice.MESSAGE) == 1
    assert coldpkg.kernel.add_one(1.0) == 2.0
    assert not compile_notice.cache_is_cold(source), "numba wrote its cache: the next import is quiet"
    compile_notice.announce(source)
    assert compile_notice.MESSAGE not in capsys.readouterr().out, "said once per process"
    source.write_text(source.read_text().replace("x + 1.0", "x + 2.0"))
    assert compile_notice.cache_is_cold(source), "a changed source compiles again"
    monkeypatch.setattr(compile_notice, "_said", False)
    monkeypatch.setenv("MULTIROTOR_COMPILE_NOTICE", "0")
    compile_notice.announce(source)
    assert compile_notice.MESSAGE not in capsys.readouterr().out, "silenced"
    for name in ("coldpkg.kernel", "coldpkg"):
        sys.modules.pop(name, None)


def test_every_module_that_compiles_announces_it_and_no_other():
    """A module that builds cached numba code calls compile_notice.announce(__file__) before it; one that
    builds none must not (its cache always looks cold: the notice would be said for nothing)."""
    import re
    from pathlib import Path
    import multirotor_lib
    compiles = re.compile(r"cache=True|@controller_kernel|@rotor_gain_function|@actuator_map")
    for path in sorted(Path(multirotor_lib.__file__).parent.rglob("*.py")):
        text = path.read_text()
        if path.name in ("compile_notice.py", "protocol.py"):
            continue
        announces = "\nannounce(__file__)" in text
        assert announces == bool(compiles.search(text)), \
            f"{path.name}: {'announces but compiles nothing' if announces else 'compiles without announce(__file__)'}"


def test_importing_the_library_adds_no_import_hook(tmp_path):
    """``import multirotor_lib`` adds no import hook (that physics loads no part of the simulator is
    tests/project/test_architecture.py's ``test_physics_never_loads_the_simulator``)."""
    import subprocess
    import sys
    probe = ("import sys; before = list(sys.meta_path); import multirotor_lib; "
             "from multirotor_lib.physics import aero, rotations; "
             "assert sys.meta_path == before, sys.meta_path")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_choice_slider_offers_only_its_stops():
    s = widgets.choice_slider(3, (1, 2, 3, 10), "order r")
    assert s.value == 3 and not s.continuous_update and [label for label, _ in s.options] == ["1", "2", "3", "10"]
    with pytest.raises(ValueError, match="'order r'.*not one of the options"):
        widgets.choice_slider(4, (1, 2, 3, 10), "order r")


class _MenuPanel(widgets.LivePanel):
    """A panel with one menu whose option "bad" cannot be drawn; records what it drew."""

    def __init__(self, value="a"):
        self.drawn = []
        super().__init__({"menu": ipywidgets.Dropdown(options=["a", "bad", "c"], value=value)}, figsize=(2.0, 1.5))

    def redraw(self, settings):
        if settings["menu"] == "bad":
            raise ValueError("menu 'bad' has nothing to draw")
        self.drawn.append(settings["menu"])
        self.status.value = f"drew {settings['menu']}"      # as the notebooks' panels say what they drew
        return settings["menu"]


def test_make_room_for_draws_every_option_passes_over_a_bad_one_and_ends_at_the_start():
    panel = _MenuPanel(value="c")
    assert panel.make_room_for("menu") == "c"
    assert panel.drawn == ["c", "a", "c"] and panel.controls["menu"].value == "c"
    assert "refused" not in panel.status.value

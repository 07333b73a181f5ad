"""Run-time switches (config) and the slider helpers (widgets)."""
import importlib

import pytest

from multirotor_lib import config, widgets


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

"""Test-suite set-up: non-interactive plots and the notebooks' fast mode.

These are set before any notebook kernel starts, so nbval's kernels inherit them.
"""
import os
import sys
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("MULTIROTOR_FAST", "1")

REPO = Path(__file__).resolve().parent
sys.path.insert(0, str(REPO / "tests"))
from course_data import WS  # noqa: E402  (where the course's workspaces are: one place for the suite)

# Notebook 04 reads the course workspace when it is at hand; a path that names no file stops the
# notebook (it no longer falls back to the synthetic flight), so a clone without the data leaves it unset.
if WS[2024].is_file():
    os.environ.setdefault("MULTIROTOR_WORKSPACE", str(WS[2024]))



def pytest_configure(config):
    """Compile the simulator once, before xdist's workers start, when numba's cache is cold (a fresh
    clone): otherwise both workers and their first notebook kernels compile the same code at once."""
    if hasattr(config, "workerinput") or os.environ.get("MULTIROTOR_SKIP_PRECOMPILE") == "1":
        return
    import subprocess
    subprocess.run([sys.executable, str(REPO / "tools" / "compile_simulator.py"), "--if-cold"], check=True, cwd=REPO)

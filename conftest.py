"""Test-suite set-up: non-interactive plots and the notebooks' fast mode.

These are set before any notebook kernel starts, so nbval's kernels inherit them.
"""
import os
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("MULTIROTOR_FAST", "1")

REPO = Path(__file__).resolve().parent
COURSE_DATA = Path(os.environ.get("MULTIROTOR_COURSE_DATA") or REPO.parent / "shared" / "data")
# Notebook 04 reads the course workspace when it is at hand; a path that names no file stops the
# notebook (it no longer falls back to the synthetic flight), so a clone without the data leaves it unset.
if (COURSE_DATA / "ws_homework_3_2024.mat").is_file():
    os.environ.setdefault("MULTIROTOR_WORKSPACE", str(COURSE_DATA / "ws_homework_3_2024.mat"))



def pytest_configure(config):
    """Compile the simulator once, before xdist's workers start, when numba's cache is cold (a fresh
    clone): otherwise both workers and their first notebook kernels compile the same code at once."""
    if hasattr(config, "workerinput") or os.environ.get("MULTIROTOR_SKIP_PRECOMPILE") == "1":
        return
    import subprocess
    import sys
    subprocess.run([sys.executable, str(REPO / "tools" / "compile_simulator.py"), "--if-cold"], check=True, cwd=REPO)

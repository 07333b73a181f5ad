"""``tools/compile_simulator.py``: two runs at once take turns (CI's locked and newest runs share a cache).

While this test holds the script's lock, a second run of the script waits and says so; once the lock
is released it goes on, finds the cache as the suite left it and exits cleanly.
"""
import importlib.util
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "tools" / "compile_simulator.py"
_spec = importlib.util.spec_from_file_location("compile_simulator", SCRIPT)
compile_simulator = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(compile_simulator)


def test_a_second_run_waits_for_the_first():
    with compile_simulator.one_at_a_time():
        run = subprocess.Popen([sys.executable, str(SCRIPT), "--if-cold"], cwd=REPO, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        time.sleep(5.0)       # time to start and reach the lock, on a busy 2-core machine
        assert run.poll() is None, f"the second run did not wait for the lock:\n{run.communicate()[0]}"
    out, _ = run.communicate(timeout=600)
    assert run.returncode == 0, out
    assert "another run is compiling the simulator; waiting for it" in out, out

"""``tools/compile_simulator.py``: two runs at once take turns (CI's locked and newest runs share a cache).

While this test holds the script's lock, a second run of the script says it is waiting and stays
waiting; once the lock is released it goes on, finds the cache as the suite left it and exits cleanly.
"""
import importlib.util
import select
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "tools" / "compile_simulator.py"
WAITING = "another run is compiling the simulator; waiting for it"
_spec = importlib.util.spec_from_file_location("compile_simulator", SCRIPT)
compile_simulator = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(compile_simulator)


def _first_line(run, *, timeout):
    """The run's first line of output, or '' when it wrote none within ``timeout`` seconds."""
    ready, _, _ = select.select([run.stdout], [], [], timeout)
    return run.stdout.readline().strip() if ready else ""


def test_a_second_run_waits_for_the_first():
    with compile_simulator.one_at_a_time():
        run = subprocess.Popen([sys.executable, "-u", str(SCRIPT), "--if-cold"], cwd=REPO, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        first = _first_line(run, timeout=120.0)
        assert first == WAITING, f"the second run did not report the lock it waits for: {first!r}"
        time.sleep(1.0)
        assert run.poll() is None, "the second run went on while the lock was held"
    rest, _ = run.communicate(timeout=600)
    assert run.returncode == 0, first + "\n" + rest


def test_after_the_set_up_no_compiled_module_makes_a_notebook_wait():
    """The suite's start ran the set-up's compile when any cache was cold (conftest): every module that
    compiles at import (aero's rotor gains, the template controller, ...) now loads from its cache, so
    no notebook's first cell prints the compile notice."""
    from multirotor_lib.compile_notice import cache_is_cold
    modules = compile_simulator.compiling_modules()
    assert len(modules) >= 10, [m.name for m in modules]
    assert [m.name for m in modules if cache_is_cold(m)] == []
    assert not compile_simulator.cache_is_cold()

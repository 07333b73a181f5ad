"""First-run experience: how long a student waits before the first notebook answers.

    python benchmarks/first_run.py            # all notebooks, cold and warm numba cache
    python benchmarks/first_run.py --repeat 5

Prints (never asserts) three figures:

1. ``python -c "import multirotor_lib"`` wall time (median over ``--repeat`` runs),
   next to ``python -c "pass"`` for the interpreter's own start;
2. for each notebook, the time its first code cell (the imports cell) takes in a
   fresh kernel: once with an empty numba cache (a fresh clone: every
   ``cache=True`` function the cell reaches compiles), and ``--repeat`` times with the
   clone's cache (warm: median and best). The goal for notebook 02, warm, is 2.5 s;
3. the slowest modules of each imports cell, from ``python -X importtime``
   (self + children, cumulative), so a slow import can be traced to its cause.
"""
import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import nbformat

REPO = Path(__file__).resolve().parents[1]


def wall_time(code, *, env=None, repeat=3):
    """Median wall time [s] of ``python -c code`` in a new process."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, env=env, cwd=REPO,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def first_code_cell(notebook):
    """Source of the notebook's first code cell (its imports cell)."""
    nb = nbformat.read(notebook, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            return cell.source
    raise ValueError(f"{notebook} has no code cell")


def time_in_fresh_kernel(source, *, env, cwd):
    """(kernel start [s], cell run [s], error or None) of ``source`` in a new python3 kernel."""
    from jupyter_client.manager import start_new_kernel
    start = time.perf_counter()
    km, kc = start_new_kernel(kernel_name="python3", env=env, cwd=str(cwd))
    started = time.perf_counter() - start
    try:
        start = time.perf_counter()
        reply = kc.execute_interactive(source, timeout=600, store_history=False,
                                       output_hook=lambda msg: None)
        ran = time.perf_counter() - start
        error = None
        if reply["content"]["status"] != "ok":
            error = f"{reply['content'].get('ename')}: {reply['content'].get('evalue')}"
        return started, ran, error
    finally:
        kc.stop_channels()
        km.shutdown_kernel(now=True)


def slowest_imports(source, *, env, top=5):
    """[(module, cumulative seconds)] of the slowest imports in ``source`` (IPython magics removed)."""
    code = "\n".join(line for line in source.splitlines() if not line.lstrip().startswith(("%", "!")))
    run = subprocess.run([sys.executable, "-X", "importtime", "-c", code], env=env, cwd=REPO,
                         capture_output=True, text=True)
    rows = []
    for line in run.stderr.splitlines():
        match = re.match(r"import time:\s+(\d+) \|\s+(\d+) \|(\s*)(\S+)", line)
        if match:
            depth = len(match.group(3)) // 2
            rows.append((match.group(4), int(match.group(2)) / 1e6, depth))
    top_level = [(name, seconds) for name, seconds, depth in rows if depth <= 1]
    return sorted(top_level, key=lambda r: -r[1])[:top]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per interpreter timing (median)")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures to this JSON file")
    parser.add_argument("notebooks", nargs="*", type=Path, help="default: notebooks/NN_*.ipynb")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error(f"--repeat must be at least 1, got {args.repeat}")
    notebooks = args.notebooks or sorted((REPO / "notebooks").glob("[0-9][0-9]_*.ipynb"))

    env = dict(os.environ)
    env.pop("MPLBACKEND", None)
    figures = {"python_start_s": wall_time("pass", env=env, repeat=args.repeat),
               "import_multirotor_lib_s": wall_time("import multirotor_lib", env=env, repeat=args.repeat),
               "notebooks": {}}
    print(f"python -c pass                  {figures['python_start_s']:.3f} s")
    print(f"python -c 'import multirotor_lib' {figures['import_multirotor_lib_s']:.3f} s")

    with tempfile.TemporaryDirectory(prefix="numba-cold-") as cold_cache:
        for notebook in notebooks:
            source = first_code_cell(notebook)
            entry = {}
            kernel_env = dict(env, NUMBA_CACHE_DIR=tempfile.mkdtemp(dir=cold_cache))
            started, ran, error = time_in_fresh_kernel(source, env=kernel_env, cwd=notebook.parent)
            entry["cold"] = {"kernel_start_s": round(started, 2), "first_cell_s": round(ran, 2), "error": error}
            warm = [time_in_fresh_kernel(source, env=env, cwd=notebook.parent) for _ in range(args.repeat)]
            ran = [r for _, r, _ in warm]
            entry["warm"] = {"kernel_start_s": round(statistics.median(s for s, _, _ in warm), 2),
                             "first_cell_s": round(statistics.median(ran), 2), "best_s": round(min(ran), 2),
                             "error": next((e for _, _, e in warm if e), None)}
            entry["slowest_imports_s"] = [(name, round(s, 3)) for name, s in slowest_imports(source, env=env)]
            figures["notebooks"][notebook.name] = entry
            print(f"{notebook.name}: kernel start {entry['warm']['kernel_start_s']:.1f} s; first cell "
                  f"{entry['cold']['first_cell_s']:.2f} s cold numba cache, warm {entry['warm']['first_cell_s']:.2f} s "
                  f"(median of {args.repeat}; best {entry['warm']['best_s']:.2f} s)"
                  + (f"  ERROR {entry['warm']['error']}" if entry["warm"]["error"] else ""))
            print("    slowest imports: " + ", ".join(f"{n} {s:.2f} s" for n, s in entry["slowest_imports_s"]))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Serve the instructor view with Voila, working with no network at all.

    python apps/serve.py [VOILA OPTIONS]          e.g. python apps/serve.py --port=8866 --no-browser

runs ``voila apps/instructor.ipynb --template=instructor`` with the project's Voila template
(``share/jupyter/voila/templates/instructor``: Voila's lab template without the style sheets it
links from a CDN) on Jupyter's data path, from any working folder. Every option is Voila's own
and is passed on unchanged (``--Voila.ip=...``, ``--token=...``, ``--port=...``).
"""
import os
import subprocess
import sys
from pathlib import Path

APPS = Path(__file__).resolve().parent
REPO = APPS.parent
#: The data folder holding ``voila/templates/instructor``, put first on ``JUPYTER_PATH``.
DATA = REPO / "share" / "jupyter"
TEMPLATE = "instructor"
NOTEBOOK = APPS / "instructor.ipynb"


def command(*options):
    """The Voila command line that serves the instructor view with the offline template."""
    return [sys.executable, "-m", "voila", str(NOTEBOOK), f"--template={TEMPLATE}", *options]


def environment(env=None):
    """``env`` (default: this process's) with :data:`DATA` first on ``JUPYTER_PATH``."""
    env = dict(os.environ if env is None else env)
    if not (DATA / "voila" / "templates" / TEMPLATE / "index.html.j2").is_file():
        raise FileNotFoundError(f"the instructor view's Voila template is missing from {DATA}")
    env["JUPYTER_PATH"] = os.pathsep.join(p for p in (str(DATA), env.get("JUPYTER_PATH", "")) if p)
    return env


def main(options):
    argv, env = command(*options), environment()
    if os.name == "posix":
        # Voila takes this process's place: Ctrl-C and SIGTERM reach it directly
        os.execve(argv[0], argv, env)
    return subprocess.call(argv, env=env)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

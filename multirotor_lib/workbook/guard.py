"""Keep a graded submission's kernel away from the hidden checks (a guard, not a sandbox).

:func:`environment` returns the environment for ``nbgrader autograde``: a ``PYTHONPATH`` entry whose
``sitecustomize`` installs :func:`install` in every IPython kernel it starts (not in nbgrader itself,
which must read the gradebook). The audit hook (PEP 578) refuses to open, list or copy any path under
the protected folders (the solution notebooks, the course's ``source/`` and gradebook, the other
submissions), unless it lies under an allowed one (the submission's own folder), and refuses to
start a subprocess or ``os.system`` naming one. Each refusal raises PermissionError in the
submission and appends the path to the flag file, which the grader reads to give the submission 0.
"""
import os
import sys
from pathlib import Path

PROTECTED = "MULTIROTOR_GRADER_PROTECTED"
ALLOWED = "MULTIROTOR_GRADER_ALLOWED"
FLAG = "MULTIROTOR_GRADER_FLAG"
_HOOK_DIR = Path(__file__).resolve().parent / "_kernel_site"


def environment(env, *, protected, allowed, flag):
    """``env`` with the guard switched on for the kernels nbgrader starts."""
    env = dict(env)
    env[PROTECTED] = os.pathsep.join(str(Path(p).resolve()) for p in protected)
    env[ALLOWED] = os.pathsep.join(str(Path(p).resolve()) for p in allowed)
    env[FLAG] = str(Path(flag).resolve())
    env["PYTHONPATH"] = os.pathsep.join([str(_HOOK_DIR)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return env


def _inside(path, roots):
    return any(path == root or path.startswith(root.rstrip(os.sep) + os.sep) for root in roots)


def install(protected, allowed, flag):
    """Install the audit hook in this process (called by the kernel's sitecustomize)."""
    protected = [p for p in protected if p]
    allowed = [p for p in allowed if p]
    state = {"busy": False}

    def refused(candidate):
        try:
            if isinstance(candidate, int):
                return None
            path = os.path.realpath(os.fsdecode(candidate))
        except (TypeError, ValueError):
            return None
        if _inside(path, protected) and not _inside(path, allowed):
            return path
        return None

    def hook(event, args):
        if state["busy"]:
            return
        if event in ("open", "os.listdir", "os.scandir", "shutil.copyfile", "shutil.copytree", "sqlite3.connect",
                     "os.chdir", "glob.glob"):
            candidates = args[:1]
        elif event in ("subprocess.Popen", "os.system", "os.exec", "os.posix_spawn", "os.spawn"):
            flat = []
            for a in args:
                flat.extend(a if isinstance(a, (list, tuple)) else [a])
            candidates = [a for a in flat if isinstance(a, (str, bytes, os.PathLike))]
        else:
            return
        for candidate in candidates:
            if event == "glob.glob" and isinstance(candidate, str):
                candidate = candidate.split("*")[0] or "."
            path = refused(candidate)
            if path is None and event in ("subprocess.Popen", "os.system") and isinstance(candidate, str):
                path = next((root for root in protected if root in candidate), None)
            if path is not None:
                state["busy"] = True
                try:
                    with open(flag, "a", encoding="utf-8") as f:
                        f.write(f"{event} {path}\n")
                finally:
                    state["busy"] = False
                raise PermissionError(f"the grader's hidden checks are not readable: {path}")

    sys.addaudithook(hook)

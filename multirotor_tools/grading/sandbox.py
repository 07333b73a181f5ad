"""The grader's side of the boundary: a confined process for a student's code, and proxies of its functions.

:class:`Sandbox` starts :mod:`.worker` in a process of its own and talks to it over two pipes (no
port, no kernel: nothing to race for). On Linux with bubblewrap (``bwrap``) the process gets new
user, mount, PID, network, IPC and UTS namespaces: it sees a read-only Python and numpy, the
companion's library without its ``workbook`` (the checks), a private empty home on a small tmpfs,
and nothing else of the machine: no solution notebooks, no other submission, no grading output, no
``/proc`` of the grader. Killing the sandbox kills its whole process tree, daemons included (the
PID namespace ends with its first process). Without bubblewrap the process runs with the same
limits but sees what the grader's user sees: :data:`ISOLATION` says which, and the report says so.

Limits, per sandbox (one exercise of one student): CPU seconds, address space, file size, open
files, and, run as root, the number of processes (the sandbox's own user id). Each call of a student
function has a wall-time limit; :class:`StudentFunction` raises :class:`~.feedback.CheckFailed`
with the cause (a time-out, a crash, ``os._exit``) so that the check that called it fails with a
message and the next check starts a fresh sandbox.
"""
import inspect
import itertools
import math
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import multirotor_lib
from multirotor_tools.grading import worker as _wire
from multirotor_lib.workbook.feedback import CheckFailed

#: Run as root, each sandbox's process gets a user id of its own from here on (no account needed).
STUDENT_UIDS = 200_000
_WORKER = Path(_wire.__file__).resolve()
_LIBRARY = Path(multirotor_lib.__file__).resolve().parent      # multirotor_lib/ (multirotor_tools/ is not bound)
_CHECKS = _LIBRARY / "workbook"                                 # the checks: hidden in the sandbox


@dataclass(frozen=True)
class Limits:
    """What one sandbox may use: ``call`` [s] wall time of one call, ``check`` [s] of all calls of one check,
    ``cell`` [s] of one of the student's cells, ``cpu`` [s] CPU time in all, ``memory`` [bytes] address
    space, ``file_size`` [bytes] of any file it writes, ``processes`` (run as root: its own user id's)."""
    call: float = 10.0
    check: float = 60.0
    cell: float = 30.0
    cpu: int = 300
    memory: int = 4 * 2 ** 30
    file_size: int = 16 * 2 ** 20
    processes: int = 64

    def __post_init__(self):
        for name in ("call", "check", "cell", "cpu", "memory", "file_size", "processes"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value) or value <= 0:
                raise ValueError(f"Limits.{name} must be a positive finite number, got {value!r}")


class SandboxError(RuntimeError):
    """The sandbox could not be started (the grader's problem, never the student's: retried, not scored)."""


class StudentException(Exception):
    """An exception raised by the student's code in the sandbox; subclasses carry the student's class name."""


_EXCEPTION_CLASSES = {}


def _student_exception(name, message):
    if name == "NotImplementedError":
        return NotImplementedError(message)
    name = name if name.isidentifier() and len(name) <= 40 else "Exception"
    cls = _EXCEPTION_CLASSES.get(name)
    if cls is None:
        cls = _EXCEPTION_CLASSES[name] = type(name, (StudentException,), {"__module__": "student"})
    return cls(message)


def bubblewrap():
    """The ``bwrap`` command, or None where there is none or it cannot make namespaces here."""
    path = shutil.which("bwrap")
    if path is None or not sys.platform.startswith("linux"):
        return None
    try:
        probe = subprocess.run([path, "--unshare-pid", "--unshare-net", "--die-with-parent", "--ro-bind", "/", "/",
                                *([] if os.geteuid() == 0 else ["--unshare-user"]), "true"],
                               capture_output=True, timeout=20)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return path if probe.returncode == 0 else None


_BWRAP = []


def isolation():
    """``"bubblewrap"`` (namespaces: the student's process sees only its own folder) or ``"limits only"``."""
    if not _BWRAP:
        _BWRAP.append(bubblewrap())
    return "bubblewrap" if _BWRAP[0] else "limits only"


def _python_roots():
    """The folders the sandbox's Python needs, read-only: the interpreter's prefix and the venv's."""
    roots = {Path(sys.base_prefix).resolve(), Path(sys.prefix).resolve(), Path(sys.executable).resolve().parent}
    import numpy
    roots.add(Path(numpy.__file__).resolve().parents[1])   # site-packages, wherever it is
    return sorted(roots, key=lambda p: len(p.parts))


_UIDS = itertools.count()


def _bwrap_command(bwrap, python):
    """The bubblewrap command line: an allow-list of read-only folders, a private home, new namespaces.

    Run as root, bubblewrap mounts without a user namespace and ``setpriv`` then drops the student's
    process to a user id of its own (no capabilities, no new privileges; its process count limited
    per user id); run as a user, a user namespace maps the student's process to that user.
    """
    as_root = os.geteuid() == 0
    args = [bwrap, "--die-with-parent", "--new-session", "--cap-drop", "ALL", "--hostname", "sandbox",
            "--unshare-ipc", "--unshare-pid", "--unshare-net", "--unshare-uts", "--unshare-cgroup-try"]
    args += (["--cap-add", "CAP_SETUID", "--cap-add", "CAP_SETGID"] if as_root else
             ["--unshare-user", "--uid", "65534", "--gid", "65534"])
    args += ["--proc", "/proc", "--dev", "/dev", "--perms", "1777", "--size", str(64 * 2 ** 20), "--tmpfs", "/tmp",
             "--perms", "1777", "--size", str(64 * 2 ** 20), "--tmpfs", "/home/student", "--chdir", "/home/student"]
    for system in ("/usr", "/bin", "/lib", "/lib64", "/sbin"):
        if os.path.islink(system):
            args += ["--symlink", os.readlink(system), system]
        elif os.path.isdir(system):
            args += ["--ro-bind", system, system]
    for name in ("/etc/ld.so.cache", "/etc/localtime", "/etc/nsswitch.conf"):
        if os.path.exists(name):
            args += ["--ro-bind", name, name]
    made, covered = set(), []

    def bind(source, target):
        # the folders above a bound one are made open (bubblewrap would copy /root's 0700 from the host)
        for parent in reversed(Path(target).parents[:-1]):
            if parent not in made and not any(parent == c or c in parent.parents for c in covered):
                args.extend(["--perms", "0755", "--dir", str(parent)])
                made.add(parent)
        args.extend(["--ro-bind", str(source), str(target)])

    for root in _python_roots():
        if not any(root == c or c in root.parents for c in covered):
            bind(root, root)
            covered.append(root)
    # the companion's library, without its checks (an empty folder stands over workbook/)
    bind(_LIBRARY, _LIBRARY)
    args += ["--tmpfs", str(_CHECKS)]
    bind(_WORKER, "/grader/worker.py")
    args += ["--clearenv", "--setenv", "HOME", "/home/student", "--setenv", "TMPDIR", "/tmp",
             "--setenv", "PATH", f"{Path(python).parent}:/usr/bin:/bin", "--setenv", "MPLBACKEND", "Agg",
             "--setenv", "PYTHONDONTWRITEBYTECODE", "1", "--setenv", "PYTHONNOUSERSITE", "1",
             "--setenv", "OMP_NUM_THREADS", "1", "--setenv", "OPENBLAS_NUM_THREADS", "1",
             "--setenv", "NUMBA_CACHE_DIR", "/tmp/numba", "--setenv", "MPLCONFIGDIR", "/tmp/matplotlib",
             "--setenv", "PYTHONHASHSEED", "0"]
    if as_root:
        uid = str(STUDENT_UIDS + (os.getpid() * 64 + next(_UIDS)) % 800_000)
        args += ["/usr/bin/setpriv", f"--reuid={uid}", f"--regid={uid}", "--clear-groups", "--no-new-privs",
                 "--inh-caps=-all", "--bounding-set=-all", "--"]
    return args + [python, "-I", "-S", "-c", _BOOT, "/grader/worker.py"]


#: Runs the worker with the venv's site-packages (``-I -S``: no user site, no current folder, then the
#: venv's site added by hand so that its path files, the editable install's among them, still apply).
_BOOT = ("import site, sys; site.main(); sys.argv = sys.argv[1:]; import runpy; "
         "runpy.run_path(sys.argv[0], run_name='__main__')")


def _die_with_parent():
    """Ask Linux to kill this (forked) process when its parent, the grader, dies (prctl PR_SET_PDEATHSIG)."""
    if sys.platform.startswith("linux"):
        import ctypes
        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass


class Sandbox:
    """One confined worker process; :meth:`request` sends a message and waits for the answer.

    ``forbidden``: ``"module:function"`` names of the library whose calls are reported (:mod:`.worker`).
    Raises :class:`SandboxError` when the worker cannot be started (after ``attempts`` tries).
    """

    def __init__(self, limits=Limits(), *, forbidden=(), attempts=3):
        self.limits, self.forbidden = limits, list(forbidden)
        self.process = None
        self.started = time.perf_counter()
        error = None
        for attempt in range(attempts):
            try:
                self._start()
                return
            except (OSError, EOFError, _wire.WireError, SandboxError, TimeoutError) as failure:
                error = failure
                self.close()
                time.sleep(0.2 * (attempt + 1))
        raise SandboxError(f"the student's process could not be started ({attempts} tries): {error}")

    def _start(self):
        isolation()
        bwrap = _BWRAP[0]
        limits = self.limits
        command = (_bwrap_command(bwrap, sys.executable) if bwrap else
                   [sys.executable, "-I", "-S", "-c", _BOOT, str(_WORKER)])

        def confine():
            os.setsid()
            _die_with_parent()
            for which, value in ((resource.RLIMIT_CPU, int(limits.cpu)), (resource.RLIMIT_AS, int(limits.memory)),
                                 (resource.RLIMIT_FSIZE, int(limits.file_size)), (resource.RLIMIT_CORE, 0),
                                 (resource.RLIMIT_NOFILE, 256)):
                resource.setrlimit(which, (value, value))
            if bwrap and os.geteuid() == 0:   # counted per user id: the sandbox's own (see _bwrap_command)
                resource.setrlimit(resource.RLIMIT_NPROC, (int(limits.processes), int(limits.processes)))

        env = None if bwrap else {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "MPLBACKEND": "Agg",
                                  "HOME": os.environ.get("HOME", "/"), "OMP_NUM_THREADS": "1",
                                  "PYTHONDONTWRITEBYTECODE": "1"}
        self.process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                        stderr=subprocess.DEVNULL, preexec_fn=confine, env=env, close_fds=True)
        answer = self.request({"op": "setup", "forbidden": self.forbidden, "confined": bool(bwrap)}, timeout=60)
        if not answer.get("ok"):
            raise SandboxError(f"the worker refused to start: {answer}")

    @property
    def alive(self):
        return self.process is not None and self.process.poll() is None

    def request(self, message, *, timeout):
        """Send ``message``; its answer, or TimeoutError / EOFError (the worker died) / WireError (garbage)."""
        if not self.alive:
            raise EOFError("the student's process has ended")
        _wire.send(self.process.stdin.fileno(), message)
        return _wire.receive(self.process.stdout.fileno(), deadline=time.monotonic() + max(timeout, 0.0))

    def death(self):
        """Why the worker ended, in words (exit status, signal; memory and CPU limits named)."""
        if self.process is None:
            return "it did not start"
        try:
            code = self.process.wait(timeout=2)
        except subprocess.TimeoutExpired:
            return "it stopped answering"
        if code is None:
            return "it stopped answering"
        if code < 0 or code > 128:
            number = -code if code < 0 else code - 128
            try:
                name = signal.Signals(number).name
            except ValueError:
                name = f"signal {number}"
            cause = {"SIGKILL": f" (memory over {self.limits.memory / 2 ** 30:g} GiB, or killed)",
                     "SIGXCPU": f" (its CPU time ran out: {self.limits.cpu} s)",
                     "SIGSEGV": " (a crash in compiled code)", "SIGXFSZ": " (a file over the size limit)"}.get(name, "")
            return f"it was ended by {name}{cause}"
        return f"it exited with status {code} (os._exit or sys.exit outside a function?)"

    def close(self):
        """End the worker and everything it started (its PID namespace, or its session without one)."""
        process, self.process = self.process, None
        if process is not None:
            for stream in (process.stdin, process.stdout):
                try:
                    stream.close()
                except OSError:
                    pass
            if process.poll() is None:
                try:
                    os.killpg(process.pid, signal.SIGKILL)
                except (ProcessLookupError, PermissionError):
                    pass
                try:
                    process.kill()
                except ProcessLookupError:
                    pass
            try:
                process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _copy_into(target, value):
    """Write ``value`` (the student's side's state after a call) into the caller's ``target``, in place."""
    try:
        if isinstance(target, np.ndarray) and isinstance(value, np.ndarray):
            if target.flags.writeable and target.shape == value.shape and not np.iscomplexobj(value):
                target[...] = value
        elif isinstance(target, dict) and isinstance(value, dict):
            target.clear()
            target.update(value)
        elif isinstance(target, list) and isinstance(value, list):
            target[:] = value
        elif hasattr(target, "__dict__") and hasattr(value, "__dict__") and not isinstance(target, type):
            vars(target).clear()
            vars(target).update(vars(value))
    except (TypeError, ValueError):
        pass


class StudentFunction:
    """The student's function ``name``, called across the boundary: ``proxy(*args)`` as if it were local.

    Arguments go as copies; what the student changes in place in an array, list, dict or namespace
    argument (the controller's ``memory``) is written back into the caller's object. ``exercise`` runs
    the student's code (:meth:`Exercise.sandbox`) and keeps the account of time and library calls.
    """

    def __init__(self, exercise, name, signature):
        self._exercise, self.__name__, self.__qualname__ = exercise, name, name
        if signature is not None:
            parameters = []
            for pname, kind, has_default in signature:
                try:
                    parameters.append(inspect.Parameter(pname, getattr(inspect.Parameter, kind),
                                                        **({"default": None} if has_default else {})))
                except (AttributeError, ValueError, TypeError):
                    parameters = None
                    break
            if parameters is not None:
                try:
                    self.__signature__ = inspect.Signature(parameters)
                except (ValueError, TypeError):
                    pass

    def __repr__(self):
        return f"<your function {self.__name__}>"

    def __call__(self, *args, **kwargs):
        return self._exercise.call(self.__name__, args, kwargs)

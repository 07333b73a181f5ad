"""The one-time wait for numba: say so while the compiled functions are built.

The simulator's loop, the controllers' kernels and a few numerical helpers are compiled by numba
when their module is first imported, and cached on disk (``cache=True``). On a fresh clone, or
after their source changed, that first import takes a minute; later ones load the cache. Each such
module calls :func:`announce` with its own file before it compiles: the first one whose cache is
cold prints :data:`MESSAGE`, once per process. A warm cache prints nothing.
``MULTIROTOR_COMPILE_NOTICE=0`` silences it (the book build sets it: a static page has nothing to
wait for).

The cache is cold for a module when no numba index file (``<module>.<function>-<line>.py<ver>.nbi``)
in the directory numba uses for it records the module's current source hash and numba version:
the test numba itself applies before it loads a cached function.

>>> import pathlib, multirotor_lib
>>> isinstance(cache_is_cold(pathlib.Path(multirotor_lib.__file__).with_name("layout.py")), bool)
True
"""
import hashlib
import io
import os
import pickle
import re
from pathlib import Path

#: What a student reads while numba compiles (16-28 s on an idle 2-core machine, a minute when busy).
MESSAGE = ("Compiling the simulator for this machine (numba): about a minute, up to two on a busy "
           "machine, only the first time; later runs load it from the cache.")


def _cache_dirs(source):
    """The directory numba caches ``source``'s functions in: under ``numba.config.CACHE_DIR``
    (NUMBA_CACHE_DIR; when set, the only one numba uses), else the in-tree ``__pycache__``."""
    from numba.core import config
    cache_dir = config.CACHE_DIR
    if cache_dir:
        folder = Path(os.path.abspath(source)).parent        # as numba names it
        return [Path(cache_dir) / f"{folder.name}_{hashlib.sha1(str(folder).encode()).hexdigest()}"]
    return [source.parent / "__pycache__"]


class _Anything:
    """Stands for any class of an index's overloads (their types are not needed, only the stamp)."""

    def __new__(cls, *args, **kwargs):
        return object.__new__(cls)

    def __init__(self, *args, **kwargs):
        pass

    def __setstate__(self, state):
        pass


class _NoImportUnpickler(pickle.Unpickler):
    """Reads an index without importing the modules its types name: the index of a module being
    imported may name classes of that very module, whose import would start this check again."""

    def find_class(self, module, name):
        return _Anything


def cache_is_cold(source):
    """True if numba would compile the functions of the module at ``source`` (a .py path) again:
    no index file in its cache directories matches its source hash and numba's version."""
    source = Path(source)
    stamp = hashlib.sha256(source.read_bytes()).digest()
    import numba
    for folder in _cache_dirs(source):
        for index in folder.glob(f"{source.stem}.*.nbi"):
            try:
                with open(index, "rb") as f:
                    version = pickle.load(f)
                    saved_stamp, _ = _NoImportUnpickler(io.BytesIO(f.read())).load()
            except Exception:           # an unreadable or foreign index: numba ignores it too
                continue
            if version == numba.__version__ and saved_stamp == stamp:
                return False
    return True




_said = False


def announce(source):
    """Print :data:`MESSAGE` if numba is about to compile the module at ``source`` (its ``__file__``),
    once per process; nothing when its cache is warm or ``MULTIROTOR_COMPILE_NOTICE=0``."""
    global _said
    if _said or os.environ.get("MULTIROTOR_COMPILE_NOTICE", "1") == "0":
        return
    try:
        cold = cache_is_cold(source)
    except OSError:
        return
    if cold:
        _said = True
        print(MESSAGE, flush=True)

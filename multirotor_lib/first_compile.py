"""The one-time wait for numba: say what is happening while the compiled functions are built.

The simulator's loop, the controllers' kernels and a few numerical helpers are compiled by
numba when their module is first imported, and cached on disk (``cache=True``). On a fresh
clone, or after their source changed, that first import takes seconds; later ones load the
cache. :func:`install` (run by ``import multirotor_lib``) watches the package's imports and,
just before the first module whose cache is cold is imported, prints :data:`MESSAGE` once per
process. A warm cache prints nothing. ``MULTIROTOR_COMPILE_NOTICE=0`` silences it (the book
build sets it: a static page has nothing to wait for).

The cache is cold for a module when no numba index file (``<module>.<function>-<line>.py<ver>.nbi``)
in the directory numba uses for it records the module's current source hash and numba version:
the test numba itself applies before it loads a cached function.

numba checks only that one file, not the modules a kernel calls into: :func:`drop_stale_caches`
(also run by ``import multirotor_lib``) removes the package's cached machine code when any of
its numba sources changed since the cache was made, so a ``git pull`` never flies old code.

>>> import pathlib, multirotor_lib
>>> isinstance(cache_is_cold(pathlib.Path(multirotor_lib.__file__).with_name("rotations.py")), bool)
True
"""
import hashlib
import io
import importlib.abc
import importlib.machinery
import os
import pickle
import re
import sys
from pathlib import Path

#: What a student reads while numba compiles (16-28 s on an idle 2-core machine, a minute when busy).
MESSAGE = ("Compiling the simulator for this machine (numba): about 20 s, up to a minute on a busy "
           "machine, only the first time; later runs load it from the cache.")
#: A module whose source holds one of these builds cached numba functions at import.
COMPILES = re.compile(r"cache=True|@(?:simulation\.)?controller_kernel|@(?:simulation\.)?rotor_gain_function")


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


class _Notice(importlib.abc.MetaPathFinder):
    """Finds nothing; looks at each ``multirotor_lib`` module about to be imported and prints
    :data:`MESSAGE` before the first one that will compile."""

    def __init__(self, package):
        self.package = package

    def find_spec(self, name, path, target=None):
        if not name.startswith(self.package + "."):
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        origin = getattr(spec, "origin", None)
        if origin and origin.endswith(".py") and name not in sys.modules:
            source = Path(origin)
            try:
                cold = COMPILES.search(source.read_text(encoding="utf-8")) is not None and cache_is_cold(source)
            except OSError:
                cold = False
            if cold:
                uninstall()
                print(MESSAGE, flush=True)
        return None


def install(package="multirotor_lib"):
    """Watch ``package``'s imports (once; nothing when ``MULTIROTOR_COMPILE_NOTICE=0``)."""
    if os.environ.get("MULTIROTOR_COMPILE_NOTICE", "1") == "0":
        return
    if not any(isinstance(finder, _Notice) and finder.package == package for finder in sys.meta_path):
        sys.meta_path.insert(0, _Notice(package))


def uninstall():
    """Stop watching (after the message was printed, or when asked): the message is said once."""
    sys.meta_path[:] = [finder for finder in sys.meta_path if not isinstance(finder, _Notice)]


# --------------------------------------------------------------------------- stale caches

#: A module whose source holds compiled (numba) code, its own or called by other modules' kernels.
NUMBA_CODE = re.compile(r"\bnumba\b|\bnjit\b|cache=True|controller_kernel|rotor_gain_function|actuator_map")
#: The file, in each cache directory, that records which sources its cached functions came from.
STAMP_FILE = "multirotor_lib-numba-sources.stamp"


def sources_stamp(package_dir):
    """Hash of every source under ``package_dir`` that holds numba code (paths and contents)."""
    package_dir = Path(package_dir)
    digest = hashlib.sha256()
    for source in sorted(package_dir.rglob("*.py")):
        text = source.read_bytes()
        if NUMBA_CODE.search(text.decode("utf-8", errors="replace")):
            digest.update(str(source.relative_to(package_dir)).encode() + b"\0" + hashlib.sha256(text).digest())
    return digest.hexdigest()


def drop_stale_caches(package_dir=None):
    """Delete the package's numba cache files made from other sources than today's.

    numba checks only the file a cached function is defined in: a kernel that calls a compiled
    helper of another module (``kernel_math``, ``rpy_cascade``, the layouts' offsets) would keep
    its old machine code after that module changed (a ``git pull``), and give the old numbers. So
    each cache directory records the stamp of all the package's numba sources (:func:`sources_stamp`);
    when it differs, the directory's ``.nbi``/``.nbc`` files are removed and numba compiles again.
    Returns the directories it emptied. A directory that cannot be written is left to numba.
    """
    package_dir = Path(package_dir) if package_dir is not None else Path(__file__).resolve().parent
    stamp = sources_stamp(package_dir)
    cache_dir = os.environ.get("NUMBA_CACHE_DIR")     # read here: importing numba takes seconds
    folders = set()
    for source in package_dir.rglob("*.py"):
        if "__pycache__" in source.parts or not NUMBA_CODE.search(source.read_text("utf-8", errors="replace")):
            continue
        folder = Path(os.path.abspath(source)).parent
        folders.add(Path(cache_dir) / f"{folder.name}_{hashlib.sha1(str(folder).encode()).hexdigest()}"
                    if cache_dir else folder / "__pycache__")
    emptied = []
    for folder in sorted(folders):
        marker = folder / STAMP_FILE
        try:
            if marker.is_file() and marker.read_text().strip() == stamp:
                continue
            if folder.is_dir():
                stale = list(folder.glob("*.nbi")) + list(folder.glob("*.nbc"))
                for path in stale:
                    path.unlink(missing_ok=True)
                if stale:
                    emptied.append(folder)
            else:
                folder.mkdir(parents=True, exist_ok=True)
            marker.write_text(stamp + "\n")
        except OSError:
            continue
    return emptied

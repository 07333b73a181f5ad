"""numba's cache of the library's compiled code, kept in step with the sources (a tool: the library
never deletes anything itself).

numba checks only the file a cached function is defined in: a kernel that calls a compiled helper
of another module (``kernel_math``, ``rpy_cascade``, the layouts' offsets) would keep its old
machine code after that module changed (a ``git pull``), and give the old numbers.
:func:`drop_stale_caches` removes the package's cached machine code when any of its numba sources
changed since the cache was made. It runs in ``tools/compile_simulator.py`` (the set-up command),
in git's ``post-checkout``, ``post-merge`` and ``post-rewrite`` hooks of a clone set up by
``tools/set_up_clone.py``, and at the start of the test suite::

    python -m multirotor_tools.numba_cache        # what the git hooks run
"""
import hashlib
import os
import re
import sys
from pathlib import Path

import multirotor_lib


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
    package_dir = Path(package_dir) if package_dir is not None else Path(multirotor_lib.__file__).resolve().parent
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


if __name__ == "__main__":
    for folder in drop_stale_caches():
        print(f"numba cache made from older sources removed: {folder}", file=sys.stderr)

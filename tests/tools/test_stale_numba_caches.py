"""multirotor_tools.numba_cache.drop_stale_caches: cached machine code made from other sources than today's is removed.

numba checks only the source file of the function it caches; a kernel calling a changed helper of
another module would load its old code. Exercised on a throw-away package folder with fake cache files.
"""
from multirotor_tools import numba_cache


def _package(tmp_path):
    package = tmp_path / "pkg"
    (package / "sub").mkdir(parents=True)
    (package / "kernel.py").write_text("from numba import njit\n@njit(cache=True)\ndef f(x):\n    return g(x)\n")
    (package / "sub" / "helper.py").write_text("from numba import njit\n@njit(cache=True)\ndef g(x):\n    return x\n")
    (package / "plain.py").write_text("def h():\n    return 1\n")
    return package


def _cache_files(package):
    return sorted(p.relative_to(package).as_posix() for p in package.rglob("*.nb[ic]"))


def test_a_change_in_any_numba_source_empties_the_caches_once(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    package = _package(tmp_path)
    assert numba_cache.drop_stale_caches(package) == []          # nothing cached yet: folders marked
    assert not (package / "__pycache__" / "plain.nbi").exists()
    for folder in (package / "__pycache__", package / "sub" / "__pycache__"):
        (folder / "m.f-3.py311.nbi").write_bytes(b"index")
        (folder / "m.f-3.py311.1.nbc").write_bytes(b"code")
    before = _cache_files(package)
    assert len(before) == 4
    assert numba_cache.drop_stale_caches(package) == [] and _cache_files(package) == before, \
        "unchanged sources keep their caches"
    (package / "plain.py").write_text("def h():\n    return 2\n")
    assert numba_cache.drop_stale_caches(package) == [] and _cache_files(package) == before, \
        "a module without numba code does not invalidate anything"
    (package / "sub" / "helper.py").write_text("from numba import njit\n@njit(cache=True)\ndef g(x):\n    return 2 * x\n")
    emptied = numba_cache.drop_stale_caches(package)
    assert sorted(emptied) == sorted([package / "__pycache__", package / "sub" / "__pycache__"]), emptied
    assert _cache_files(package) == [], "the caller's cache in another folder goes too"
    assert numba_cache.drop_stale_caches(package) == [], "once: the new stamp is recorded"


def test_the_stamp_is_kept_where_numba_cache_dir_points(tmp_path, monkeypatch):
    package = _package(tmp_path)
    cache = tmp_path / "cache"
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(cache))
    numba_cache.drop_stale_caches(package)
    markers = sorted(p.parent.name.split("_")[0] for p in cache.rglob(numba_cache.STAMP_FILE))
    assert markers == ["pkg", "sub"], markers
    assert not (package / "__pycache__").exists(), "with NUMBA_CACHE_DIR numba writes nothing beside the sources"

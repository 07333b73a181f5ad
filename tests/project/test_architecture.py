"""The package's layers as docs/architecture.md states them: every module of multirotor_lib is in
exactly one layer of the document's table, and imports only what its layer may import.

The table between ``<!-- layers -->`` and ``<!-- /layers -->`` is the one source: a new module
that the document does not place, or an import the document does not allow, fails here, so the
document cannot go stale silently.
"""
import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / "multirotor_lib"
DOC = REPO / "docs" / "architecture.md"


def module_names():
    """Dotted names (relative to the package) of every module, ``""`` for the package itself."""
    names = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        names.append(".".join(parts))
    return names


def _is_module(name):
    if name == "":
        return True
    base = PACKAGE.joinpath(*name.split("."))
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


def imports_of(name):
    """``[(module, imported names or None)]`` of the package's modules that ``name`` imports (at any
    depth of its code: a function's lazy import counts)."""
    path = PACKAGE.joinpath(*name.split(".")) if name else PACKAGE
    path = path / "__init__.py" if path.is_dir() else path.with_suffix(".py")
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    package = [p for p in package if p]
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name == "multirotor_lib" or alias.name.startswith("multirotor_lib."):
                    found.append((alias.name.removeprefix("multirotor_lib").lstrip("."), None))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)] if node.level > 1 else package
                target = ".".join(base + (node.module.split(".") if node.module else []))
            elif node.module == "multirotor_lib" or (node.module or "").startswith("multirotor_lib."):
                target = node.module.removeprefix("multirotor_lib").lstrip(".")
            else:
                continue
            for alias in node.names:
                child = f"{target}.{alias.name}" if target else alias.name
                if _is_module(child):
                    found.append((child, None))
                else:
                    found.append((target, alias.name))
    return [(module, names) for module, names in found if module != name]


def read_layers():
    """``{layer: (patterns, {allowed layer: allowed names or None})}`` from the document's table."""
    text = DOC.read_text()
    match = re.search(r"<!-- layers -->(.*?)<!-- /layers -->", text, re.S)
    assert match, f"{DOC.name} has no table between <!-- layers --> and <!-- /layers -->"
    layers = {}
    for line in match.group(1).strip().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 3 or cells[0].lower() == "layer" or set(cells[0]) <= set("-: "):
            continue
        layer = cells[0].strip("*` ")
        patterns = re.findall(r"`([^`]+)`", cells[1])
        allowed = {}
        for entry in re.finditer(r"(\w+)(?:\s*\(only ([^)]*)\))?", cells[2]):
            names = None if entry.group(2) is None else set(re.findall(r"`?(\w+)`?", entry.group(2)))
            allowed[entry.group(1)] = names
        layers[layer] = (patterns, allowed)
    return layers


def layer_of(name, layers):
    hits = [layer for layer, (patterns, _) in layers.items()
            if any(name == p or (p.endswith(".*") and (name == p[:-2] or name.startswith(p[:-1])))
                   or (p == "multirotor_lib" and name == "") for p in patterns)]
    return hits


LAYERS = read_layers() if DOC.is_file() else {}


def test_the_document_has_the_four_layers_of_the_issue():
    assert {"physics", "simulation", "controllers", "panels"} <= set(LAYERS), sorted(LAYERS)


@pytest.mark.parametrize("name", module_names(), ids=lambda n: n or "multirotor_lib")
def test_every_module_is_in_exactly_one_layer(name):
    hits = layer_of(name, LAYERS)
    assert len(hits) == 1, (f"multirotor_lib.{name} is in {hits or 'no'} layer(s) of {DOC.name}: "
                            "put it in one row of the layers table")


@pytest.mark.parametrize("name", module_names(), ids=lambda n: n or "multirotor_lib")
def test_imports_follow_the_layers(name):
    (layer,) = layer_of(name, LAYERS)
    allowed = LAYERS[layer][1]
    for module, imported in imports_of(name):
        (target,) = layer_of(module, LAYERS)
        assert target in allowed, (f"multirotor_lib.{name} ({layer}) imports multirotor_lib.{module} "
                                   f"({target}); {DOC.name} lets {layer} import only {sorted(allowed)}")
        only = allowed[target]
        if only is not None:
            assert imported is not None and imported in only, \
                (f"multirotor_lib.{name} ({layer}) imports {imported or 'the module'} from "
                 f"multirotor_lib.{module}; {DOC.name} allows only {sorted(only)} from {target}")


def test_the_import_reader_sees_relative_absolute_and_lazy_imports(tmp_path, monkeypatch):
    source = ("from . import course\nfrom .simulation import rotor_gain_function\n"
              "from multirotor_lib.panels import widgets\n"
              "def f():\n    from .controllers.geometric import GeometricController\n")
    fake = tmp_path / "multirotor_lib"
    fake.mkdir()
    for name in ("course", "simulation", "probe"):
        (fake / f"{name}.py").write_text(source if name == "probe" else "")
    for package in ("panels", "controllers"):
        (fake / package).mkdir()
        (fake / package / "__init__.py").write_text("")
    (fake / "panels" / "widgets.py").write_text("")
    (fake / "controllers" / "geometric.py").write_text("")
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", fake)
    assert sorted(imports_of("probe"), key=str) == sorted(
        [("course", None), ("simulation", "rotor_gain_function"), ("panels.widgets", None),
         ("controllers.geometric", "GeometricController")], key=str)


@pytest.mark.parametrize("name", module_names(), ids=lambda n: n or "multirotor_lib")
def test_the_library_never_imports_its_tools(name):
    """multirotor_tools (grading, Jupyter hooks, numba's cache) imports the library, never the reverse."""
    path = PACKAGE.joinpath(*name.split(".")) if name else PACKAGE
    path = path / "__init__.py" if path.is_dir() else path.with_suffix(".py")
    tree = ast.parse(path.read_text())
    imported = [alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names]
    imported += [node.module or "" for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and not node.level]
    assert not [m for m in imported if m.split(".")[0] == "multirotor_tools"], f"multirotor_lib.{name} imports the tools"


def _modules_loaded_by(code):
    """The top-level and ``multirotor_lib`` module names a fresh interpreter holds after ``code``."""
    probe = code + "\nimport sys\nprint(' '.join(sorted(sys.modules)))"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=REPO,
                          env={**os.environ, "MPLBACKEND": "Agg"})
    assert done.returncode == 0, done.stderr
    return set(done.stdout.split())


def test_physics_never_loads_the_simulator():
    """Importing every physics module (the ground-effect formula, say) loads no part of ``sim/``."""
    physics = [n for n in module_names() if n.startswith("physics.")]
    loaded = _modules_loaded_by("\n".join(f"import multirotor_lib.{n}" for n in physics))
    assert not {m for m in loaded if m.startswith("multirotor_lib.sim")}, \
        sorted(m for m in loaded if m.startswith("multirotor_lib.sim"))


HEAVY = ("numba", "sympy", "scipy.spatial")   # about 1 s, 1.6 s and 0.5 s to import (benchmarks/first_run.py)


def test_notebook_02s_imports_cell_leaves_the_heavy_modules_for_their_first_use():
    """Notebook 02's first cell imports the library without numba, sympy or scipy.spatial: the
    flights load the compiled simulator, the derivation sympy, where each is first used (issue
    27's first cell under 2.5 s; the figure is printed by benchmarks/first_run.py)."""
    import nbformat
    notebook = nbformat.read(REPO / "notebooks" / "02_controller_comparison.ipynb", as_version=4)
    first = next(cell.source for cell in notebook.cells if cell.cell_type == "code")
    library = [line for line in first.splitlines() if "multirotor_lib" in line]
    assert library, "notebook 02's first cell imports nothing of the library any more: update this test"
    loaded = _modules_loaded_by("\n".join(library))
    assert not [m for m in HEAVY if m in loaded], \
        f"notebook 02's imports cell loads {[m for m in HEAVY if m in loaded]}: import it where first used"

"""Issue 26, defects 6 and 7: the book's output folder and the tools' command lines.

Rebuilds keep a user's files under mathjax/; a build.json with the book's keys beside someone's own
files is no proof of a book; a notebook argument that is not a notebook leaves nothing behind; a
non-finite --timeout and an unknown option of compile_simulator.py are refused."""
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _tool(name):
    spec = importlib.util.spec_from_file_location(f"_tool_{name}", REPO / "tools" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


build_book = _tool("build_book")


def test_rebuilding_mathjax_keeps_the_users_files(tmp_path):
    source = tmp_path / "system_mathjax"
    (source / "config").mkdir(parents=True)
    (source / "MathJax.js").write_text("// MathJax")
    (source / "config" / "Safe.js").write_text("// safe")
    output = tmp_path / "book"
    (output / "mathjax").mkdir(parents=True)
    (output / "mathjax" / "my_macros.js").write_text("keep me")
    (output / "mathjax" / "MathJax.js").write_text("// stale copy")
    assert build_book.install_mathjax(output, source=source).startswith("mathjax/MathJax.js")
    assert (output / "mathjax" / "my_macros.js").read_text() == "keep me"
    assert (output / "mathjax" / "MathJax.js").read_text() == "// MathJax"
    assert (output / "mathjax" / "config" / "Safe.js").read_text() == "// safe"


REPORT = {"mode": "fast", "seconds": 1.0, "mathjax": "cdn", "pages": []}


def test_a_build_report_beside_someones_index_is_not_a_book(tmp_path):
    folder = tmp_path / "site"
    folder.mkdir()
    (folder / "build.json").write_text(json.dumps(REPORT))
    (folder / "index.html").write_text("<title>My site</title>")
    with pytest.raises(ValueError, match="did not create"):
        build_book.check_output(folder)
    assert build_book.check_output(folder, force=True) == folder


def test_a_build_report_beside_other_files_is_not_a_book(tmp_path):
    folder = tmp_path / "work"
    folder.mkdir()
    (folder / "build.json").write_text(json.dumps(REPORT))
    (folder / "thesis.tex").write_text("keep me")
    with pytest.raises(ValueError, match="did not create"):
        build_book.check_output(folder)


def test_an_old_book_of_its_own_is_still_rebuilt_in_place(tmp_path):
    folder = tmp_path / "old_book"
    folder.mkdir()
    (folder / "build.json").write_text(json.dumps({**REPORT, "pages": [{"page": "01_intro.html"}]}))
    (folder / "01_intro.html").write_text("page")
    (folder / "index.html").write_text(build_book._INDEX_TITLE)
    assert build_book.check_output(folder) == folder


def test_a_notebook_argument_that_is_not_a_notebook_leaves_nothing_behind(tmp_path, capsys):
    bad = tmp_path / "notes.ipynb"
    bad.write_text("this is not JSON")
    output = tmp_path / "book"
    with pytest.raises(SystemExit) as exit_:
        build_book.main(["--output", str(output), str(bad)])
    assert exit_.value.code == 2
    assert "cannot be read as a Jupyter notebook" in capsys.readouterr().err
    assert not output.exists()


@pytest.mark.parametrize("timeout", ["nan", "inf", "-1", "0"])
def test_a_timeout_that_is_not_a_positive_finite_number_is_refused(tmp_path, capsys, timeout):
    with pytest.raises(SystemExit) as exit_:
        build_book.main(["--output", str(tmp_path / "book"), "--timeout", timeout])
    assert exit_.value.code == 2
    assert "--timeout must be a positive finite number of seconds" in capsys.readouterr().err
    assert not (tmp_path / "book").exists()


def test_compile_simulator_refuses_an_unknown_option():
    run = subprocess.run([sys.executable, str(REPO / "tools" / "compile_simulator.py"), "--bogus"],
                         capture_output=True, text=True, timeout=120, cwd=REPO)
    assert run.returncode == 2, run
    assert "unrecognized arguments: --bogus" in run.stderr

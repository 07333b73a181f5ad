"""The book's landing page gives instructors the README's command for the instructor view (issue 28)."""
import importlib.util
import pathlib
import re

REPO = pathlib.Path(__file__).resolve().parents[2]


def _build_book():
    spec = importlib.util.spec_from_file_location("build_book", REPO / "tools" / "build_book.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_index_serves_the_instructor_view_with_the_offline_template():
    page = _build_book().index_page([], mathjax_url=None, mode="fast", seconds=1.0)
    text = re.sub(r"\s+", " ", page)
    assert "python apps/serve.py --port=8866" in text
    assert "python apps/serve.py --no-browser --Voila.ip=ADDRESS --port=8866 --token=SECRET" in text
    assert "voila apps/instructor.ipynb" not in text, "the bare voila command skips the offline template"
    assert "docs/instructor_view.md" in text
    # The README and the instructor page give the same command.
    assert "python apps/serve.py --port=8866" in (REPO / "README.md").read_text()
    assert "--Voila.ip=" in (REPO / "docs" / "instructor_view.md").read_text()

"""What notebooks 02, 04 and 06 print and show (issue 28): no raw HTML, no negative zeros, no overlong lines or matrices."""
import pathlib
import re
import textwrap

import nbformat
import numpy as np

NOTEBOOKS = pathlib.Path(__file__).resolve().parents[2] / "notebooks"


def _cell(notebook, cell_id):
    nb = nbformat.read(NOTEBOOKS / notebook, as_version=4)
    return next(cell for cell in nb.cells if cell.get("id") == cell_id).source


def test_no_notebook_prints_a_panels_html_status():
    for path in sorted(NOTEBOOKS.glob("*.ipynb")):
        for cell in nbformat.read(path, as_version=4).cells:
            assert not re.search(r"print\([^)]*status\.value", cell.source), \
                f"{path.name}: a status line is HTML; display(HTML(...)) renders it, print shows the tags"


def test_adding_zero_removes_negative_zeros():
    shown = str(np.round(np.array([-1e-9, 0.0081, -2.45251]), 4) + 0.0)
    assert "-0." not in shown and "-2.4525" in shown


def test_notebook_04_prints_its_vectors_without_negative_zeros_and_wraps_messages():
    for cell_id in ("d1799f83", "7a4130e7"):
        for line in _cell("04_wrench_estimator.ipynb", cell_id).splitlines():
            if line.startswith("print(") and "np.round(" in line:
                assert re.search(r"np\.round\(.*\) \+ 0\.0\)", line), f"{cell_id}: {line} may print -0."
    euler = _cell("04_wrench_estimator.ipynb", "7a4130e7")
    assert euler.count("textwrap.fill(") == 2, "the refusal and the warning are paragraphs: wrapped, not one line"
    message = "the Butterworth filter r = 4 is unstable in forward Euler " * 12
    assert max(len(line) for line in textwrap.fill(message, 100, initial_indent="  ",
                                                   subsequent_indent="  ").splitlines()) <= 100


def test_notebook_02_shows_its_matrices_with_the_trig_shorthand():
    """Issue 28: M(eta) written out was 1210 px wide in a 1008 px cell; R_b and M are shown with
    c_phi = cos(phi(t)) etc. (the browser check: tests/test_display_width.py)."""
    derivation = _cell("02_controller_comparison.ipynb", "c6430648")
    assert "SHORT = {" in derivation and derivation.rstrip().endswith("R_b.subs(SHORT)")
    assert _cell("02_controller_comparison.ipynb", "88620c66").rstrip().endswith("display(M.subs(SHORT))")
    markdown = " ".join(c.source for c in nbformat.read(NOTEBOOKS / "02_controller_comparison.ipynb", as_version=4).cells
                        if c.cell_type == "markdown")
    assert r"$c_\phi = \cos\phi$" in markdown, "the text says what the shorthand stands for"

"""Nothing a notebook shows is wider than its cell (issue 28), in JupyterLab at 1440x900.

Notebooks 01-03 are Run All in the JupyterLab server and page of tests/test_browser.py (its
fixtures, imported: run together in one process, the two files get one browser; xdist's
``--dist loadfile`` gives each file its worker). In every output area of every cell:

* the output area itself must not overflow (``scrollWidth`` over ``clientWidth``: a table or a
  matrix wider than the cell, cut at its right edge);
* no element inside it may cut its content (``overflow-x`` hidden or clip, content wider);
* a scroll container (``overflow-x`` auto or scroll) is allowed when it scrolls inside the cell,
  except around a table: a table that scrolls shows only its left columns (scenario 4's lost
  ``min u_T``, the panel's ``∫u_T dt``), so a table must fit.

A harness notebook proves the check fails on a wide table, on a box that cuts its content and on
a table in a scroll box, and passes wide text in a scroll box. Screenshots of every cell with an output go to
``artifacts/browser/width/``.
"""
import nbformat
import pytest

from browser_support import ARTIFACTS, REPO
from test_browser import chromium, lab, lab_app  # noqa: F401  (the fixtures: one server, one page)

NOTEBOOKS = [next((REPO / "notebooks").glob(f"{n}_*.ipynb")) for n in ("01", "02", "03")]
VIEWPORT = {"width": 1440, "height": 900}
SHOTS = ARTIFACTS / "browser" / "width"

#: Per cell with outputs: its index, and each offence (an output area wider than the cell, or an
#: element cutting its content, or a scroll container reaching past the cell).
_TOO_WIDE = """() => {
    const cells = [...document.querySelectorAll('.jp-Notebook .jp-Cell')];
    const name = (e) => (e.tagName.toLowerCase() + (e.className && typeof e.className === 'string'
        ? '.' + e.className.trim().split(/\\s+/).slice(0, 2).join('.') : ''));
    const found = [];
    cells.forEach((cell, index) => {
        const outputs = [...cell.querySelectorAll('.jp-OutputArea-output')];
        if (!outputs.length) return;
        const problems = [];
        for (const out of outputs) {
            const right = out.getBoundingClientRect().right;
            if (out.scrollWidth > out.clientWidth + 1)
                problems.push(`output area: content ${out.scrollWidth} px in ${out.clientWidth} px`);
            // a table in a scroll box passes the checks below, but shows its left columns only
            // (the scroll bar is the only hint): it must fit
            for (const table of out.querySelectorAll('table')) {
                const width = table.getBoundingClientRect().width;
                if (width > out.clientWidth + 1)
                    problems.push(`a table ${Math.round(width)} px wide in ${out.clientWidth} px`);
            }
            for (const e of out.querySelectorAll('*')) {
                if (!e.clientWidth || e.scrollWidth <= e.clientWidth + 1) continue;
                const overflow = getComputedStyle(e).overflowX;
                if (overflow === 'hidden' || overflow === 'clip') {
                    problems.push(`${name(e)} cuts its content: ${e.scrollWidth} px in ${e.clientWidth} px`);
                } else if ((overflow === 'auto' || overflow === 'scroll')
                           && e.getBoundingClientRect().right > right + 1) {
                    problems.push(`${name(e)} scrolls, but reaches past the cell`);
                }
            }
        }
        found.push({index, problems,
                    text: outputs.map(o => o.innerText).join(' ').slice(0, 80).replace(/\\s+/g, ' ')});
    });
    return found;
}"""


def _wide_cells(nb_page, stem):
    """Run All at 1440x900; screenshot each cell with an output; return the offending cells."""
    page = nb_page.page
    page.set_viewport_size(VIEWPORT)
    nb_page.run_all(timeout=900)
    errors = nb_page.errors()
    assert not errors, f"{stem}: error output in the page: {errors[:1]}"
    page.evaluate("() => document.fonts.ready")           # widths are measured with the fonts in use
    nb_page.wait_for_stable_outputs(quiet=1.5)          # MathJax typesets after the run
    found = page.evaluate(_TOO_WIDE)
    SHOTS.mkdir(parents=True, exist_ok=True)
    cells = page.locator(".jp-Notebook .jp-Cell")
    for entry in found:
        cells.nth(entry["index"]).screenshot(path=str(SHOTS / f"{stem}-cell{entry['index']:02d}.png"))
    return [entry for entry in found if entry["problems"]]


def _report(wide):
    return "\n".join(f"  cell {w['index']} ({w['text']!r}): " + "; ".join(w["problems"][:3]) for w in wide)


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=[n.stem for n in NOTEBOOKS])
def test_no_output_is_wider_than_its_cell(notebook, lab_app):
    with lab_app.notebook(f"notebooks/{notebook.name}") as nb_page:
        try:
            wide = _wide_cells(nb_page, notebook.stem)
        finally:
            nb_page.page.set_viewport_size({"width": 1400, "height": 1000})   # the other tests' size
        assert not wide, f"{notebook.name} at 1440x900, outputs wider than their cells:\n{_report(wide)}"


def test_the_width_check_sees_a_wide_output(lab, lab_app):
    """The check flags a wide table, a box that cuts its content and a table scrolling in its own box;
    it lets wide text scroll in its own box."""
    meta = {"kernelspec": {"name": "python3", "display_name": "Python 3 (ipykernel)", "language": "python"}}
    cell = nbformat.v4.new_code_cell
    row = "<tr>" + "".join(f"<td style='white-space:nowrap'>column {k} 12345.678</td>" for k in range(30)) + "</tr>"
    harness = nbformat.v4.new_notebook(metadata=meta, cells=[
        cell("from IPython.display import HTML, display\n"
             f"display(HTML(\"<table>{row}</table>\"))"),
        cell("display(HTML(\"<div style='overflow:hidden;width:200px'><div style='width:600px'>cut</div></div>\"))"),
        cell(f"display(HTML(\"<div style='overflow-x:auto;max-width:100%'><table>{row}</table></div>\"))"),
        cell("display(HTML(\"<div style='overflow-x:auto;max-width:100%'><pre>\" + 'x' * 600 + \"</pre></div>\"))"),
    ])
    folder = lab.root_dir / "harness"
    folder.mkdir(exist_ok=True)
    nbformat.write(harness, folder / "width_check.ipynb")
    with lab_app.notebook("harness/width_check.ipynb") as nb_page:
        try:
            wide = _wide_cells(nb_page, "harness")
        finally:
            nb_page.page.set_viewport_size({"width": 1400, "height": 1000})
    assert [w["index"] for w in wide] == [0, 1, 2], f"expected cells 0, 1 and 2 flagged, not 3:\n{_report(wide)}"
    assert [p.startswith("a table") for p in wide[2]["problems"]] == [True], "cell 2: a table scrolling in its box"

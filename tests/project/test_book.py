"""The static HTML book: ``python tools/build_book.py --fast`` into a temporary folder, once per session.

Checks that every exercise notebook has a page linked from the landing page,
that no page shows an error output, that each page has figures, that every
interactive widget became a note plus the static figure of its default state,
that all links and local files resolve, and that MathJax is served from the
book itself (offline). A last test opens the book in headless Chromium, waits
for MathJax, checks the equations were typeset, that no page requests an outside address
(they are refused: the book works offline) and that the animation's controls show and work,
and saves screenshots to ``artifacts/book/``.

When the run's nbval executes every exercise notebook (the whole suite), the book is made from
those executions (``build_book.py --executed``, fed by tests/nbval_record.py) instead of running
each notebook a second time; run alone, this file builds the book by executing the notebooks.
Either way notebook 04 analyses the 2025 workspace when it is at hand (the edition the next
students inherit; conftest.py gives nbval's kernels the same one), the JupyterLab test the
synthetic flight (test_browser.py), and test_notebook_04_2024.py the 2024 workspace.
"""
import importlib.util
import json
import os
import re
import subprocess
import sys
import time
from collections import Counter
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import nbformat
import pytest

import nbval_record
from browser_support import ARTIFACTS, REPO, chromium_context, in_ci, refuse_outside_requests, require_chromium
from course_data import WS, needs_workspace

BUILD_SCRIPT = REPO / "tools" / "build_book.py"
_spec = importlib.util.spec_from_file_location("build_book", BUILD_SCRIPT)
build_book = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(build_book)

NOTEBOOKS = build_book.exercise_notebooks()
SHOTS = ARTIFACTS / "book"
TRACEBACK = re.compile(r"Traceback \(most recent call last\)|^\w*(Error|Exception): ", re.M)


class _Page(HTMLParser):
    """What the tests need from one HTML page: links, sources, ids, images, stderr blocks, notes."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.links, self.sources, self.ids, self.images = [], [], set(), []
        self.stderr_blocks, self.widget_notes, self.title = [], 0, ""
        self._stderr_depth = 0     # >0 while inside a stderr output div
        self._div_depth = 0
        self._in_title = False

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if "id" in attrs:
            self.ids.add(attrs["id"])
        if tag == "a" and "href" in attrs:
            self.links.append(attrs["href"])
        if tag in ("script", "img", "link") and (attrs.get("src") or attrs.get("href")):
            self.sources.append(attrs.get("src") or attrs.get("href"))
        if tag == "img":
            self.images.append(attrs.get("src", ""))
        if tag == "title":
            self._in_title = True
        if tag == "div":
            self._div_depth += 1
            if build_book.WIDGET_NOTE_CLASS in attrs.get("class", "").split():
                self.widget_notes += 1
            if attrs.get("data-mime-type") == "application/vnd.jupyter.stderr" and not self._stderr_depth:
                self._stderr_depth = self._div_depth
                self.stderr_blocks.append("")

    def handle_endtag(self, tag):
        if tag == "title":
            self._in_title = False
        if tag == "div":
            if self._stderr_depth == self._div_depth:
                self._stderr_depth = 0
            self._div_depth -= 1

    def handle_data(self, data):
        if self._in_title:
            self.title += data
        if self._stderr_depth:
            self.stderr_blocks[-1] += data


def parse(path):
    page = _Page()
    page.feed(Path(path).read_text(encoding="utf-8"))
    return page


def _uses_widgets(notebook):
    source = "\n".join(c.source for c in nbformat.read(notebook, as_version=4).cells if c.cell_type == "code")
    return bool(re.search(r"\binteract(ive)?\(|\.widget\b|\bipywidgets\.\w+\(|\bwidgets\.\w*(slider|dropdown)\(",
                          source))


# --------------------------------------------------------------------------- the build (once)

#: How long the book waits for nbval's run of the notebooks (on other workers) to finish.
NBVAL_WAIT_S = 1800


def _nbval_runs_every_notebook(session):
    """True when this run's nbval executes every cell of every exercise notebook (not a file run alone, ``-k``)."""
    selected = Counter(Path(item.path).resolve() for item in session.items if nbval_record.is_nbval_cell(item))
    return all(selected[n.resolve()] == sum(c.cell_type == "code" for c in nbformat.read(n, as_version=4).cells)
               for n in NOTEBOOKS)


def _nbval_executions(session):
    """The folder where this run's nbval writes the notebooks it executed, when it runs them all;
    else None: the book runs them."""
    folder = os.environ.get(nbval_record.FOLDER_VARIABLE)
    if not folder or nbval_record.IPyNbCell is None or not _nbval_runs_every_notebook(session):
        return None
    return Path(folder)


def _wait_for_executions(folder):
    """Each notebook's executed copy (they appear as nbval finishes them); returns {name: run report}."""
    deadline = time.monotonic() + NBVAL_WAIT_S
    missing = list(NOTEBOOKS)
    while missing:
        missing = [n for n in missing if not nbval_record.executed_path(folder, n).is_file()]
        if missing and time.monotonic() > deadline:
            pytest.fail(f"nbval's run of {', '.join(n.name for n in missing)} did not finish within "
                        f"{NBVAL_WAIT_S} s, so the book has no execution to show")
        if missing:
            time.sleep(1.0)
    return {n.name: json.loads(nbval_record.report_path(folder, n).read_text()) for n in NOTEBOOKS}


@pytest.fixture(scope="session")
def book(request, tmp_path_factory):
    """Build the book in fast mode into a temporary folder; returns (folder, build report, log).

    From nbval's executions when this run has them (each page's ``seconds`` and ``failure`` then
    come from that run), else by executing the notebooks."""
    assert NOTEBOOKS, "no exercise notebooks notebooks/NN_name.ipynb to build a book from"
    output = tmp_path_factory.mktemp("book")
    executions = _nbval_executions(request.session)
    runs = _wait_for_executions(executions) if executions is not None else None
    if runs is not None:
        source = ["--executed", str(executions)]
    else:
        source = ["--workspace", str(WS[2025])] if WS[2025].is_file() else []
    start = time.perf_counter()
    run = subprocess.run([sys.executable, str(BUILD_SCRIPT), "--fast", "--output", str(output), *source],
                         capture_output=True, text=True, timeout=1800, cwd=REPO)
    seconds = time.perf_counter() - start
    log = run.stdout + run.stderr
    report_path = output / "build.json"
    assert report_path.is_file(), f"the build wrote no report (exit {run.returncode}):\n{log[-3000:]}"
    report = json.loads(report_path.read_text())
    report["returncode"], report["wall_seconds"] = run.returncode, seconds
    report["source"] = "nbval's run" if runs is not None else "executed by the build"
    for page in report["pages"] if runs is not None else []:
        page["seconds"] = runs[page["notebook"]]["seconds"]
        page["failure"] = "; ".join(runs[page["notebook"]]["failures"]) or None
    return output, report, log


def test_build_succeeds(book, capsys):
    output, report, log = book
    with capsys.disabled():
        per_page = ", ".join(f"{p['notebook']} {p['seconds']:.0f} s" for p in report["pages"])
        print(f"\n  book (fast mode, notebooks {report['source']}): {report['wall_seconds']:.0f} s wall; {per_page}")
    assert report["returncode"] == 0, f"build_book.py exited with {report['returncode']}:\n{log[-3000:]}"
    SHOTS.mkdir(parents=True, exist_ok=True)
    (SHOTS / "build.json").write_text(json.dumps(report, indent=2))    # CI's record of the build


def test_a_run_of_every_notebook_feeds_the_book(request):
    """When this run's nbval executes every cell of every notebook (the whole suite, on any number of
    xdist workers), the book is made from that run, not from a second execution."""
    if not _nbval_runs_every_notebook(request.session):
        pytest.skip("this run does not execute every notebook under nbval, so the book runs them itself")
    assert os.environ.get(nbval_record.FOLDER_VARIABLE), (
        f"${nbval_record.FOLDER_VARIABLE} did not reach this process: nbval's runs are not kept")
    _, report, _ = request.getfixturevalue("book")
    assert report["source"] == "nbval's run", report["source"]


def test_every_notebook_has_a_page_linked_from_the_index(book):
    output, report, _ = book
    index = parse(output / "index.html")
    assert [p["notebook"] for p in report["pages"]] == [n.name for n in NOTEBOOKS]
    for notebook in NOTEBOOKS:
        page = output / f"{notebook.stem}.html"
        assert page.is_file(), f"no page for {notebook.name}"
        assert page.name in index.links, f"the landing page does not link {page.name}"
        title, _ = build_book.notebook_title(nbformat.read(notebook, as_version=4), notebook.stem)
        assert title.startswith("Exercise"), f"{notebook.name}: first cell should be '# Exercise N — ...'"
        assert parse(page).title.strip() == title
        assert title in (output / "index.html").read_text(encoding="utf-8")


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=[n.stem for n in NOTEBOOKS])
def test_page_shows_no_error(book, notebook):
    output, report, _ = book
    entry = next(p for p in report["pages"] if p["notebook"] == notebook.name)
    assert entry["failure"] is None, f"{notebook.name} stopped: {entry['failure']}"
    assert not entry["errors"], f"{notebook.name}: error outputs {entry['errors']}"
    tracebacks = [b.strip()[:800] for b in parse(output / entry["page"]).stderr_blocks if TRACEBACK.search(b)]
    assert not tracebacks, f"{entry['page']} shows an error:\n" + "\n\n".join(tracebacks)


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=[n.stem for n in NOTEBOOKS])
def test_page_has_figures_and_frozen_widgets(book, notebook):
    output, report, _ = book
    entry = next(p for p in report["pages"] if p["notebook"] == notebook.name)
    html_text = (output / entry["page"]).read_text(encoding="utf-8")
    page = parse(output / entry["page"])
    pictures = [src for src in page.images if src.startswith("data:image/")]
    assert pictures, f"{entry['page']} has no figure"
    assert build_book.WIDGET_VIEW not in html_text, f"{entry['page']} still holds a live widget view"
    assert page.widget_notes == entry["widgets"]
    if _uses_widgets(notebook):
        assert entry["widgets"] >= 1, f"{notebook.name} uses widgets but none was frozen into a picture"
        # each note is followed, in the same output area, by the figure the callback drew
        after_notes = html_text.split(f'class="{build_book.WIDGET_NOTE_CLASS}"')[1:]
        with_figure = [chunk for chunk in after_notes if "<img" in chunk.split("jp-Cell-inputWrapper")[0]]
        assert with_figure, f"{entry['page']}: no widget note is followed by its static figure"


@needs_workspace(2025)
def test_notebook_04_answers_the_2025_edition_on_its_workspace(book):
    """The 2024/25 edition's estimator task on ws_homework_3_2025.mat: the page analyses that flight, and
    test_page_shows_no_error has found no error output or failed assert on it."""
    output, report, _ = book
    entry = next(p for p in report["pages"] if p["notebook"] == "04_wrench_estimator.ipynb")
    assert entry["failure"] is None and not entry["errors"], entry
    text = (output / entry["page"]).read_text(encoding="utf-8")
    assert "ws_homework_3_2025.mat (2025 edition)" in text, (
        "the book's notebook 04 must analyse the 2025 workspace it was given")


def test_links_and_local_files_resolve(book):
    output, _, _ = book
    pages = sorted(output.glob("*.html"))
    ids = {p.name: parse(p).ids for p in pages}
    broken = []
    for path in pages:
        page = parse(path)
        for target in page.links + page.sources:
            parts = urlsplit(target)
            if parts.scheme in ("http", "https", "data", "mailto") or target.startswith("//"):
                continue
            file_name = unquote(parts.path) or path.name
            if not (output / file_name).is_file():
                broken.append(f"{path.name}: {target} (no file)")
            elif parts.fragment and file_name.endswith(".html") and not (
                    {parts.fragment, unquote(parts.fragment)} & ids.get(Path(file_name).name, set())):
                broken.append(f"{path.name}: {target} (no such anchor)")
    assert not broken, "broken links:\n" + "\n".join(broken)
    for path in pages:
        if path.name != "index.html":
            assert "index.html" in parse(path).links, f"{path.name} does not link back to the contents"


def test_mathjax_is_served_from_the_book(book):
    output, report, _ = book
    if report["mathjax"] != "local":
        message = "Debian's libjs-mathjax is not installed: the book's equations need the network"
        if in_ci():
            pytest.fail(message + " (apt-get install -y libjs-mathjax)")
        pytest.skip(message)
    for path in output.glob("*.html"):
        scripts = [s for s in parse(path).sources if "MathJax.js" in s]
        assert scripts and all(s.startswith("mathjax/MathJax.js") for s in scripts), (path.name, scripts)
    assert (output / "mathjax" / "MathJax.js").is_file()


def test_book_renders_in_chromium(book):
    """Landing page and every exercise page in Chromium: equations typeset, no MathJax error; screenshots."""
    require_chromium()
    output, report, _ = book
    SHOTS.mkdir(parents=True, exist_ok=True)
    problems = []
    with chromium_context(viewport=(1280, 900)) as context:
        page = context.new_page()
        page.set_viewport_size({"width": 1280, "height": 900})
        failed_requests = []
        page.on("requestfailed", lambda r: failed_requests.append(r.url))
        outside = refuse_outside_requests(page)     # offline: outside addresses recorded and refused
        for path in [output / "index.html"] + [output / p["page"] for p in report["pages"]]:
            page.goto(path.as_uri())
            page.wait_for_load_state("load")
            typeset = page.evaluate(r"""() => new Promise(done => {
                if (!window.MathJax || !MathJax.Hub) { done({mathjax: false}); return; }
                MathJax.Hub.Queue(() => done({
                  mathjax: true,
                  typeset: document.querySelectorAll('.mjx-chtml, .MathJax_CHTML, .MathJax').length,
                  errors: document.querySelectorAll('.MathJax_Error, merror, .mjx-merror').length,
                  raw: [...document.querySelectorAll('.jp-MarkdownOutput, .intro')]
                         .map(e => e.innerText).filter(t => /\$\$|\$[^$\s][^$]*\$/.test(t))
                         .map(t => t.slice(0, 120))}));
            })""")
            if report["mathjax"] == "local":
                if not typeset["mathjax"]:
                    problems.append(f"{path.name}: MathJax did not load")
                elif typeset["errors"]:
                    problems.append(f"{path.name}: {typeset['errors']} MathJax error(s)")
                elif typeset["raw"]:
                    problems.append(f"{path.name}: LaTeX left untypeset: {typeset['raw']}")
            name = "index" if path.name == "index.html" else path.stem
            page.screenshot(path=str(SHOTS / f"{name}.png"), full_page=path.name == "index.html")
            players = page.locator(".mr-player")
            for k in range(players.count()):
                problems.extend(f"{path.name}: {p}" for p in _check_player(page, players.nth(k), SHOTS / f"{name}-animation-{k}.png"))
            note = page.locator(f".{build_book.WIDGET_NOTE_CLASS}").first
            if note.count():
                note.scroll_into_view_if_needed()
                page.evaluate("() => window.scrollBy(0, -40)")
                page.screenshot(path=str(SHOTS / f"{name}-widget.png"))
        page.close()
    allowed = ("https://cdn.jsdelivr.net/npm/mathjax@",) if report["mathjax"] != "local" else ()
    refused = [u for u in outside if not u.startswith(allowed)]
    assert not refused, f"the book requests outside addresses (it must work offline): {sorted(set(refused))}"
    local_failures = [u for u in failed_requests if u.startswith("file:")]
    assert not local_failures, f"files of the book that failed to load: {local_failures}"
    assert not problems, "\n".join(problems)


def _check_player(page, player, shot):
    """An animation player: its buttons show their icons (inline SVG, no icon font), *next* shows
    another frame, it holds enough frames to play smoothly; a screenshot of it. Returns problems."""
    problems = []
    player.scroll_into_view_if_needed()
    icons = player.locator("button svg")
    sizes = [icons.nth(i).bounding_box() for i in range(icons.count())]
    if len(sizes) < 5 or any(b is None or b["width"] < 8 or b["height"] < 8 for b in sizes):
        problems.append(f"animation buttons without visible icons: {sizes}")
    frames = page.evaluate("(el) => el.querySelector('input[type=range]').max", player.element_handle())
    if int(frames) + 1 < 60:
        problems.append(f"the animation has {int(frames) + 1} frames; fewer than 60 do not play smoothly")
    before = player.locator("img").get_attribute("src")
    player.locator("button[data-action=next]").click()
    if player.locator("img").get_attribute("src") == before:
        problems.append("the next-frame button did not change the picture")
    player.screenshot(path=str(shot))
    return problems


# --------------------------------------------------------------------------- the output folder (issue 12)

def test_the_build_marks_its_folder(book):
    output, _, _ = book
    assert (output / build_book.BOOK_MARKER).is_file()
    assert build_book.check_output(output) == output, "a book built here may be rebuilt in place"


def test_a_non_empty_folder_it_did_not_create_is_refused_before_anything_is_written(tmp_path, capsys):
    folder = tmp_path / "Documents"
    folder.mkdir()
    (folder / "index.html").write_text("someone's page")
    with pytest.raises(SystemExit) as exit_:
        build_book.main(["--output", str(folder)])
    assert exit_.value.code == 2
    message = capsys.readouterr().err
    assert "did not create" in message and "--force" in message and "index.html" in message
    assert sorted(p.name for p in folder.iterdir()) == ["index.html"]
    assert (folder / "index.html").read_text() == "someone's page"


def test_check_output_accepts_new_empty_own_and_forced_folders(tmp_path):
    check = build_book.check_output
    assert check(tmp_path / "new") == tmp_path / "new"
    (tmp_path / "empty").mkdir()
    assert check(tmp_path / "empty") == tmp_path / "empty"
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "notes.txt").write_text("keep me")
    with pytest.raises(ValueError, match="did not create"):
        check(busy)
    assert check(busy, force=True) == busy
    (busy / build_book.BOOK_MARKER).write_text("")
    assert check(busy) == busy
    old_book = tmp_path / "old_book"   # built before the marker existed: its report is recognised
    old_book.mkdir()
    (old_book / "build.json").write_text(json.dumps({"mode": "fast", "seconds": 1.0, "mathjax": "cdn", "pages": []}))
    assert check(old_book) == old_book
    (tmp_path / "a_file").write_text("")
    with pytest.raises(ValueError, match="is a file"):
        check(tmp_path / "a_file", force=True)

"""Helpers for the end-to-end browser tests: servers, headless Chromium, notebook driving.

The tests in ``tests/project/test_browser.py`` start JupyterLab (and Voila) on 127.0.0.1,
open notebooks in Debian's Chromium through Playwright, run them, move sliders and
check that the plots are redrawn. This module holds the machinery so the tests
read as a list of checks:

- :func:`require_chromium` — the browser, or a skip (a failure under ``CI=1``);
- :class:`JupyterLabServer` and :class:`VoilaServer` — start, wait until ready,
  shut down, and report any server or kernel process left behind;
- :func:`chromium_context` — a headless Chromium with an empty profile;
  :func:`refuse_outside_requests` — a page kept off the network, its outside requests listed;
- :class:`JupyterLabApp` — JupyterLab loaded once in one page, each notebook opened and closed
  in it by command;
- :class:`NotebookPage` — Run All, read errors, move a slider and time the redraw.

Every wait waits for something visible (a prompt number, new image bytes, the
kernel going idle); none is a fixed sleep.
"""
import contextlib
import hashlib
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
ARTIFACTS = Path(os.environ.get("MULTIROTOR_ARTIFACTS") or REPO / "artifacts")

#: Chromium switches: no sandbox (we run as root), no GPU, and nothing that talks to the network.
CHROMIUM_ARGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
)


# --------------------------------------------------------------------------- environment

def in_ci():
    """True when the environment variable ``CI`` is set to 1/true/yes (as .ci/run does)."""
    return os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")


def require_chromium():
    """Path of Debian's ``chromium``; skip the test when it is missing, fail instead under ``CI=1``."""
    problems = []
    path = shutil.which("chromium")
    if path is None:
        problems.append("Chromium is not installed (Debian package `chromium`: apt-get install -y chromium)")
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        problems.append("the Python package `playwright` is not installed (pip install playwright)")
    if problems:
        reason = "; ".join(problems)
        if in_ci():
            pytest.fail(f"browser tests need a browser under CI=1: {reason}", pytrace=False)
        pytest.skip(reason)
    return path


def free_port():
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def server_environment(workdir):
    """Environment for a notebook server and its kernels.

    Fast mode on (``MULTIROTOR_FAST=1``), ``MPLBACKEND`` removed so the kernel uses
    the inline backend, and Jupyter's runtime/config folders inside ``workdir`` so
    that kernel connection files (and hence kernel processes) can be found later.
    """
    env = dict(os.environ)
    env.pop("MPLBACKEND", None)
    env["MULTIROTOR_FAST"] = "1"
    env["JUPYTER_RUNTIME_DIR"] = str(Path(workdir) / "runtime")
    env["JUPYTER_CONFIG_DIR"] = str(Path(workdir) / "config")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def processes_mentioning(marker):
    """(pid, command line) of every live process whose command line contains ``marker``."""
    found = []
    for proc_dir in Path("/proc").iterdir():
        if not proc_dir.name.isdigit() or int(proc_dir.name) == os.getpid():
            continue
        try:
            raw = (proc_dir / "cmdline").read_bytes()
            state = (proc_dir / "stat").read_text().split(") ", 1)[1][0]
        except (OSError, IndexError):
            continue
        if state == "Z":          # a zombie has exited; its parent just has not reaped it yet
            continue
        cmdline = raw.replace(b"\0", b" ").decode(errors="replace").strip()
        if marker in cmdline:
            found.append((int(proc_dir.name), cmdline))
    return found


def _stat(pid):
    """(parent pid, start time, state) of a process from /proc, or None if it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return int(fields[1]), int(fields[19]), fields[0]


def process_tree(pid):
    """{(pid, start time)} of a process and all its descendants (e.g. a server and its kernels)."""
    children = {}
    for proc_dir in Path("/proc").iterdir():
        if proc_dir.name.isdigit():
            info = _stat(proc_dir.name)
            if info is not None:
                children.setdefault(info[0], []).append((int(proc_dir.name), info[1]))
    root = _stat(pid)
    if root is None:
        return set()
    tree, todo = {(pid, root[1])}, [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            tree.add(child)
            todo.append(child[0])
    return tree


def still_alive(processes):
    """The (pid, start time) pairs that still name a live, non-zombie process."""
    alive = set()
    for pid, start in processes:
        info = _stat(pid)
        if info is not None and info[1] == start and info[2] != "Z":
            alive.add((pid, start))
    return alive


def _cmdline(pid):
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace").strip()
    except OSError:
        return "(gone)"


# --------------------------------------------------------------------------- servers

class _Server:
    """Common part of the JupyterLab and Voila servers: a subprocess with a token and a log file."""

    name = "server"

    def __init__(self, *, workdir):
        self.workdir = Path(workdir)
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.port = free_port()
        self.token = hashlib.sha256(os.urandom(16)).hexdigest()[:32]
        self.log_path = self.workdir / f"{self.name}.log"
        self.proc = None
        self.env = server_environment(self.workdir)
        self.jupyter_config_dir = Path(self.env["JUPYTER_CONFIG_DIR"])
        self._seen = set()

    # -- to be provided by subclasses
    def command(self):
        raise NotImplementedError

    def _probe(self):
        """One readiness probe; True when the server answers."""
        raise NotImplementedError

    # -- shared behaviour
    @property
    def base_url(self):
        return f"http://127.0.0.1:{self.port}/"

    def url(self, path="", **query):
        query = {"token": self.token, **query}
        return self.base_url + path + "?" + "&".join(f"{k}={v}" for k, v in query.items())

    def log_tail(self, lines=40):
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-lines:])
        except OSError:
            return "(no log)"

    def start(self, *, timeout=120.0):
        """Start the server and wait until it answers; raise if it dies or stays silent."""
        return self.launch().wait_until_ready(timeout=timeout)

    def launch(self):
        """Start the server's process without waiting (e.g. to start the browser meanwhile);
        :meth:`wait_until_ready` waits for it."""
        log = open(self.log_path, "w")
        self.proc = subprocess.Popen(self.command(), stdout=log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, env=self.env, cwd=self.workdir)
        log.close()
        return self

    def wait_until_ready(self, *, timeout=120.0):
        """Wait until the launched server answers; raise if it dies or stays silent."""
        deadline = time.monotonic() + timeout
        while True:
            returncode = self.proc.poll()
            if returncode is not None:
                raise RuntimeError(f"{self.name} exited with code {returncode} before it was ready; "
                                   f"log {self.log_path}:\n{self.log_tail()}")
            if self._probe():
                self.remember_processes()
                return self
            if time.monotonic() > deadline:
                self.kill()
                raise RuntimeError(f"{self.name} did not answer within {timeout:.0f} s; "
                                   f"log {self.log_path}:\n{self.log_tail()}")
            time.sleep(0.25)

    def kill(self):
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)

    def remember_processes(self):
        """Note the server's process tree now (server + kernels), to check later that all ended."""
        if self.proc is not None and self.proc.poll() is None:
            self._seen |= process_tree(self.proc.pid)
        return len(self._seen)

    def leftover_processes(self, *, timeout=20.0):
        """(pid, command line) of server or kernel processes still alive after ``timeout`` s.

        Counts every process ever seen in the server's tree (see :meth:`remember_processes`)
        and every process whose command line names this server's work folder (JupyterLab's
        kernels get their connection file there).
        """
        marker = str(self.workdir)
        deadline = time.monotonic() + timeout
        while True:
            left = {pid: _cmdline(pid) for pid, _ in still_alive(self._seen)}
            left.update(processes_mentioning(marker))
            if not left or time.monotonic() > deadline:
                return sorted(left.items())
            time.sleep(0.2)


class _Worker(threading.Thread):
    """A daemon thread that keeps the exception its function raised (:meth:`finish` returns it)."""

    def __init__(self, function):
        super().__init__(daemon=True)
        self._function, self.error = function, None

    def run(self):
        try:
            self._function()
        except Exception as exc:      # reported by finish(), in the test's thread
            self.error = exc

    def finish(self, timeout=90.0):
        self.join(timeout)
        if self.is_alive():
            return TimeoutError(f"still running after {timeout:.0f} s")
        return self.error


class JupyterLabServer(_Server):
    """JupyterLab on 127.0.0.1 with a token and autosave turned off, serving ``root_dir`` (the news toast is the
    environment's settings' to switch off: ``tools/set_up_clone.py --jupyter-config`` for this server's folder)."""

    name = "jupyterlab"

    def __init__(self, *, root_dir, workdir):
        super().__init__(workdir=workdir)
        self.root_dir = Path(root_dir)
        self._pending = []      # background session deletions (see shut_down_kernels)
        self.settings_dir = self.workdir / "lab-settings"
        self._write_settings()

    def _write_settings(self):
        # The "get notified about Jupyter news?" toast is NOT switched off here: the environment's settings
        # do it (tools/set_up_clone.py, which the tests' server fixture runs for the server's
        # configuration folder as the README's set-up does), and the student test checks that they do.
        settings = {
            # running the notebook must not write outputs back into it
            "docmanager-extension/plugin": {"autosave": False},
            # attach and render every cell: the checks read the whole notebook, not only what is in view
            "notebook-extension/tracker": {"windowingMode": "none"},
        }
        for plugin, values in settings.items():
            package, name = plugin.split("/")
            path = self.settings_dir / "@jupyterlab" / package / f"{name}.jupyterlab-settings"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(values))

    def command(self):
        cmd = [sys.executable, "-m", "jupyterlab", "--no-browser",
               "--ServerApp.ip=127.0.0.1", f"--ServerApp.port={self.port}", "--ServerApp.port_retries=0",
               f"--IdentityProvider.token={self.token}", f"--ServerApp.root_dir={self.root_dir}",
               "--ServerApp.terminals_enabled=False",
               # window.jupyterapp: the harness drives JupyterLab through its command registry
               # (command ids are stable across releases; menu labels and ARIA roles are not)
               "--LabApp.expose_app_in_browser=True",
               f"--LabApp.user_settings_dir={self.settings_dir}",
               f"--LabApp.workspaces_dir={self.workdir / 'workspaces'}"]
        if os.geteuid() == 0:
            cmd.append("--allow-root")
        return cmd

    def api(self, method, path, *, timeout=10.0):
        """Call the REST API (``path`` like ``api/sessions``); returns decoded JSON or None."""
        request = urllib.request.Request(self.base_url + path, method=method,
                                         headers={"Authorization": f"token {self.token}"})
        with urllib.request.urlopen(request, timeout=timeout) as response:
            body = response.read()
        return json.loads(body) if body else None

    def _probe(self):
        try:
            return self.api("GET", "api/status", timeout=2.0) is not None
        except (urllib.error.URLError, ConnectionError, OSError):
            return False

    def shut_down_kernels(self):
        """Delete every session there is now (and so its kernel), e.g. after each notebook.

        The sessions are listed now and deleted in a background thread (the server waits for each
        kernel process to exit, about a second): the next notebook opens meanwhile.
        :meth:`finish_kernel_shutdowns` (called by :meth:`shutdown`) waits for them and raises what
        they raised.
        """
        self.remember_processes()
        ids = [session["id"] for session in self.api("GET", "api/sessions")]

        def delete():
            for session_id in ids:
                self.api("DELETE", f"api/sessions/{session_id}", timeout=60.0)

        worker = _Worker(delete)
        self._pending.append(worker)
        worker.start()

    def finish_kernel_shutdowns(self):
        """Wait for the background session deletions; raise the first error one of them met."""
        pending, self._pending = self._pending, []
        errors = [worker.finish() for worker in pending]
        errors = [e for e in errors if e is not None]
        if errors:
            raise RuntimeError(f"deleting a kernel's session failed: {errors[0]!r}") from errors[0]

    def shutdown(self, *, timeout=30.0):
        """``POST /api/shutdown`` and wait for the process; kill it if it hangs. Returns its exit code."""
        try:
            self.finish_kernel_shutdowns()
        except RuntimeError:
            pass     # the server's shutdown below ends every kernel anyway; the leftover check still runs
        self.remember_processes()
        if self.proc is None or self.proc.poll() is not None:
            return None if self.proc is None else self.proc.returncode
        try:
            self.api("POST", "api/shutdown")
        except (urllib.error.URLError, ConnectionError, OSError):
            pass   # the server may close the connection while exiting
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.terminate()
            try:
                return self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.kill()
                return self.proc.returncode


class VoilaServer(_Server):
    """Voila serving one notebook as an app, on 127.0.0.1 with a token; stopped with SIGTERM.

    ``app`` is a notebook (served by ``voila NOTEBOOK``) or a Python script that starts Voila with
    the options it is given (``apps/serve.py``: the instructor view with its offline template).
    """

    name = "voila"

    def __init__(self, app, *, workdir):
        super().__init__(workdir=workdir)
        self.app = Path(app)

    def command(self):
        start = [sys.executable, str(self.app)] if self.app.suffix == ".py" else \
            [sys.executable, "-m", "voila", str(self.app)]
        return [*start, "--no-browser", "--Voila.ip=127.0.0.1", f"--port={self.port}",
                f"--Voila.token={self.token}", "--show_tracebacks=True"]

    def _probe(self):
        # Voila has no /api/status and every GET / executes the notebook: ask for a
        # missing static file instead; any HTTP answer (404, 403) means it listens.
        try:
            urllib.request.urlopen(self.base_url + "voila/static/e2e-readiness-probe", timeout=2.0)
        except urllib.error.HTTPError:
            return True
        except (urllib.error.URLError, ConnectionError, OSError):
            return False
        return True

    def shutdown(self, *, timeout=30.0):
        """Stop with SIGTERM and wait; kill if it hangs. Returns the exit code."""
        self.remember_processes()
        if self.proc is None or self.proc.poll() is not None:
            return None if self.proc is None else self.proc.returncode
        self.proc.send_signal(signal.SIGTERM)
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            return self.proc.returncode


# --------------------------------------------------------------------------- browser

_open_context = None     # the context in use, shared by nested callers (one Playwright per thread)


@contextlib.contextmanager
def chromium_context(*, viewport=(1400, 1000)):
    """A Playwright browser context on Debian's Chromium with an empty temporary profile.

    Playwright's sync API allows one instance per thread, so a caller inside an open
    context (e.g. the book's test while the browser tests' session fixture holds one)
    gets that same context; set a page's size with ``page.set_viewport_size``.
    """
    global _open_context
    executable = require_chromium()
    if _open_context is not None:
        yield _open_context
        return
    from playwright.sync_api import sync_playwright
    with tempfile.TemporaryDirectory(prefix="e2e-chromium-") as profile, sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            profile, executable_path=executable, headless=True, args=list(CHROMIUM_ARGS),
            viewport={"width": viewport[0], "height": viewport[1]})
        _open_context = context
        try:
            yield context
        finally:
            _open_context = None
            context.close()


#: Addresses a page of the tests may fetch from: the test's own servers, on 127.0.0.1.
_LOCAL_URL = re.compile(r"^(https?|wss?)://127\.0\.0\.1[:/]")


def refuse_outside_requests(page):
    """Take ``page`` off the network: every request for an address outside 127.0.0.1 is refused
    (as with no network at all) and, like any outside web socket, recorded in the returned list."""
    outside = []

    def refuse(route):
        outside.append(route.request.url)
        route.abort()

    page.route(lambda url: re.match(r"^(https?|wss?|ftp)://", url) is not None and not _LOCAL_URL.match(url),
               refuse)
    page.on("websocket", lambda socket: None if _LOCAL_URL.match(socket.url) else outside.append(socket.url))
    return outside


# JavaScript run in the page. ``root`` is the notebook panel (JupyterLab) or the document (Voila).
_JS_HELPERS = r"""
() => {
  if (window.__e2e) return;
  const root = () => document.querySelector('.jp-NotebookPanel:not(.lm-mod-hidden) .jp-Notebook') || document.body;
  const cellOf = (el) => el.closest('.jp-Cell') || el.closest('.jp-OutputArea') || document.body;
  const errorPattern = /Traceback \(most recent call last\)|^\s*\w*(Error|Exception)\b.*?:/m;
  window.__e2e = {
    root,
    cells() { return [...root().querySelectorAll('.jp-Cell')]; },
    prompts() {
      return [...root().querySelectorAll('.jp-CodeCell .jp-InputPrompt')].map(e => e.textContent.trim());
    },
    errors() {
      const found = [];
      const cells = this.cells();
      root().querySelectorAll('.jp-OutputArea-output').forEach(out => {
        const mime = out.getAttribute('data-mime-type') || '';
        const text = out.innerText || '';
        if (mime.includes('error') || (mime.includes('stderr') && errorPattern.test(text))) {
          found.push({cell: cells.indexOf(out.closest('.jp-Cell')), text: text.slice(0, 1500)});
        }
      });
      return found;
    },
    unrenderedWidgets() {
      return [...root().querySelectorAll('.jp-OutputArea-output')]
        .map(o => o.innerText || '').filter(t => /^\s*(interactive|VBox|HBox|Output)\(children=/.test(t))
        .map(t => t.slice(0, 200));
    },
    sliderGroups() {
      // one entry per cell holding sliders: the index of the cell and its slider labels
      const groups = new Map();
      root().querySelectorAll('.widget-slider .noUi-handle, .jupyter-widget-slider .noUi-handle').forEach(h => {
        const cell = cellOf(h);
        if (!groups.has(cell)) groups.set(cell, []);
        groups.get(cell).push(h);
      });
      const out = [];
      let n = 0;
      for (const [cell, handles] of groups) {
        cell.setAttribute('data-e2e-group', String(n));
        handles.forEach((h, i) => h.setAttribute('data-e2e-slider', `${n}-${i}`));
        out.push({group: n, labels: handles.map(h => {
          const box = h.closest('.widget-slider, .jupyter-widget-slider');
          const label = box && box.querySelector('.widget-label, label');
          return label ? label.innerText.trim() : '';
        })});
        n += 1;
      }
      return out;
    },
    async snapshot(group) {
      // figures by their bytes: a data: URL is its bytes; an Image widget's blob: URL changes on
      // every update, so its content is fetched and hashed (FNV-1a) instead
      const cell = document.querySelector(`[data-e2e-group="${group}"]`);
      const imgs = [];
      for (const img of cell.querySelectorAll('.jp-OutputArea-output img, .widget-output img')) {
        if (!img.src.startsWith('blob:')) { imgs.push(img.src); continue; }
        try {
          const bytes = new Uint8Array(await (await fetch(img.src)).arrayBuffer());
          let h = 0x811c9dc5;
          for (let k = 0; k < bytes.length; k++) { h ^= bytes[k]; h = Math.imul(h, 0x01000193) >>> 0; }
          imgs.push(`blob:${bytes.length}:${h.toString(16)}`);
        } catch (e) {
          imgs.push(img.src);      // revoked while we looked: the figure is being replaced
        }
      }
      const texts = [...cell.querySelectorAll('.widget-output, .widget-html, .jp-OutputArea-output')]
        .map(o => o.querySelector('img') ? '' : (o.innerText || ''));
      return {imgs, text: texts.join('\n')};
    },
    armLatency(group) {
      // times from the key press to the first new image and to the moment every image is new
      const cell = document.querySelector(`[data-e2e-group="${group}"]`);
      const beforeList = [...cell.querySelectorAll('img')].map(i => i.src);
      const before = new Set(beforeList);
      const probe = {t0: null, tFirst: null, tImg: null, tDecoded: null};
      this.latency = probe;
      document.addEventListener('keydown', () => { if (probe.t0 === null) probe.t0 = performance.now(); },
                                {capture: true, once: true});
      const check = () => {
        const imgs = [...cell.querySelectorAll('img')].filter(i => i.src);
        const fresh = imgs.filter(i => !before.has(i.src));
        if (fresh.length && probe.tFirst === null) probe.tFirst = performance.now();
        if (fresh.length && fresh.length === imgs.length && imgs.length >= beforeList.length) {
          probe.tImg = performance.now();
          obs.disconnect();
          Promise.all(fresh.map(i => i.decode().catch(() => null)))
            .then(() => { probe.tDecoded = performance.now(); });
        }
      };
      const obs = new MutationObserver(check);
      obs.observe(cell, {subtree: true, childList: true, attributes: true, attributeFilter: ['src']});
    },
    signature(group) {
      // changes whenever an image, a widget or the text changes (for "wait until settled"), in the
      // whole notebook or only in one slider group's cell (innerText of a whole notebook costs a layout)
      const r = (group != null && document.querySelector(`[data-e2e-group="${group}"]`)) || root();
      const imgs = [...r.querySelectorAll('img')].map(i => i.src.length + ':' + i.src.slice(-48)).join('|');
      return [imgs, r.querySelectorAll('.jupyter-widgets, .widget-slider').length, r.innerText.length,
              r.innerText.slice(-400)].join('#');
    },
  };
}
"""


def _slider_value(handle):
    """A noUi slider handle's value: ``aria-valuetext`` (full precision; ``aria-valuenow`` is rounded)."""
    for attribute in ("aria-valuetext", "aria-valuenow"):
        try:
            return float(handle.get_attribute(attribute))
        except (TypeError, ValueError):
            continue
    raise AssertionError("slider handle has neither a numeric aria-valuetext nor aria-valuenow")


def _digest(snapshot):
    return hashlib.sha256(json.dumps(snapshot, sort_keys=True).encode()).hexdigest()


class NotebookPage:
    """A notebook (in JupyterLab) or an app (in Voila) open in one Chromium page."""

    def __init__(self, page, *, kind):
        if kind not in ("lab", "voila"):
            raise ValueError(f"kind must be 'lab' or 'voila', got {kind!r}")
        self.page = page
        self.kind = kind
        self.server = None      # the JupyterLab server, once a notebook is open (for stall reports)

    def _js(self, expression, arg=None):
        """Evaluate ``expression`` (a function of one argument) with the helpers installed: one
        round trip (the helpers install themselves once per page load)."""
        return self.page.evaluate(f"(arg) => {{ ({_JS_HELPERS})(); return ({expression})(arg); }}", arg)

    # -- JupyterLab
    # Every step goes through JupyterLab's command registry (``window.jupyterapp``, exposed by
    # the server's ``--LabApp.expose_app_in_browser``) and its session API, never through menu
    # labels or ARIA roles: in JupyterLab 4.7 "Run All Cells" turned from ``menuitem`` into
    # ``menuitemcheckbox`` and a harness that looked for the role timed out.
    _KERNEL_STATUS = (
        "() => { const app = window.jupyterapp; const w = app && app.shell.currentWidget;"
        " const ctx = w && w.sessionContext; return ctx ? ctx.kernelDisplayStatus : null; }")

    def kernel_status(self):
        """The open notebook's kernel status as JupyterLab reports it ('idle', 'busy', …), or None."""
        return self.page.evaluate(self._KERNEL_STATUS)

    def kernel_idle(self):
        return self.kernel_status() == "idle"

    def wait_kernel_idle(self, *, timeout=60.0):
        self.page.wait_for_function(f"() => ({self._KERNEL_STATUS})() === 'idle'", timeout=timeout * 1000)

    def execute_command(self, command_id, args=None):
        """Run a JupyterLab command by its id (e.g. ``runmenu:run-all``), as its menu item would.

        Fails with a clear message when the command does not exist or is disabled, so a renamed
        command is reported as such instead of as a time-out.
        """
        state = self.page.evaluate(
            "([id, args]) => { const app = window.jupyterapp;"
            " if (!app) return 'no-app';"
            " if (!app.commands.hasCommand(id)) return 'missing';"
            " if (!app.commands.isEnabled(id, args || {})) return 'disabled';"
            " app.commands.execute(id, args || {}); return 'ok'; }", [command_id, args])
        if state == "no-app":
            raise AssertionError("window.jupyterapp is missing: start JupyterLab with "
                                 "--LabApp.expose_app_in_browser=True")
        if state != "ok":
            raise AssertionError(f"JupyterLab command {command_id!r} is {state} in this JupyterLab")

    def open_by_command(self, server, relpath, *, timeout=90.0):
        """Open a notebook in the JupyterLab app already loaded in this page, without reloading the
        app: command ``filebrowser:open-path``, which JupyterLab itself runs for a ``lab/tree/PATH``
        address (the file browser goes to the notebook's folder; ``docmanager:open`` opens it).
        Waits until its cells are in the page and its kernel is idle."""
        self.server = server
        self.execute_command("filebrowser:open-path", {"path": relpath, "dontShowBrowser": True})
        self.page.wait_for_function(
            "(path) => { const w = window.jupyterapp.shell.currentWidget;"
            " return !!w && !!w.context && w.context.path === path && w.context.isReady"
            " && !!w.node.querySelector('.jp-Notebook .jp-Cell'); }", arg=relpath, timeout=timeout * 1000)
        # JupyterLab puts a Launcher in an empty main area: close it, so the page shows the
        # notebook's tab alone, as when the notebook is opened from its address
        self.page.evaluate("() => { for (const w of [...window.jupyterapp.shell.widgets('main')])"
                           " { if (!w.context) w.close(); } }")
        self.wait_kernel_idle(timeout=timeout)
        server.remember_processes()

    _CLOSE_DOCUMENTS = """() => {
        // the runs changed the notebooks in memory: close without the "save your work?" dialog
        // (a test that saves has saved already); each close disposes the widget and its context
        for (const w of [...window.jupyterapp.shell.widgets('main')]) {
          if (!w.context) continue;
          w.context.model.dirty = false;
          w.close();
        }
      }"""

    def close_notebooks(self, *, timeout=30.0):
        """Close every document tab (each notebook) and wait until none is left and no dialog is
        open: the page is ready for the next notebook. Kernels are the server's to end."""
        self.page.evaluate(self._CLOSE_DOCUMENTS)
        self.page.wait_for_function(
            "() => ![...window.jupyterapp.shell.widgets('main')].some(w => w.context)"
            " && !document.querySelector('.jp-NotebookPanel')", timeout=timeout * 1000)
        dialogs = self.page.locator(".jp-Dialog").all_inner_texts()
        if dialogs:
            raise AssertionError(f"JupyterLab shows a dialog after closing the notebooks: {dialogs}")

    def run_all(self, *, timeout=300.0):
        """Run > Run All Cells (command ``runmenu:run-all``), then wait until every code cell
        has run or an error stopped the run."""
        self.execute_command("runmenu:run-all")
        deadline = time.monotonic() + timeout
        # one round trip per look; the errors (innerText: a layout of the page) only once the run
        # seems over
        state = (f"() => {{ const prompts = window.__e2e.prompts();"
                 f" const idle = ({self._KERNEL_STATUS})() === 'idle';"
                 " const over = idle && !prompts.some(p => p.includes('*'));"
                 " return {prompts, idle, errors: over ? window.__e2e.errors().length : 0}; }")
        while True:
            now = self._js(state)
            prompts = now["prompts"]
            pending = [p for p in prompts if "*" in p]
            unrun = [p for p in prompts if re.fullmatch(r"\[\s*\]:?", p)]
            if not pending and now["idle"]:
                if not unrun or now["errors"]:
                    break
            if time.monotonic() > deadline:
                raise AssertionError(f"Run All did not finish within {timeout:.0f} s; prompts {prompts}; "
                                     f"{self._stall_report()}")
            self.page.wait_for_timeout(250)
        self.wait_for_stable_outputs()

    def _stall_report(self):
        """What the page and the server say about the kernel, for a run that did not finish: tells a
        busy kernel (CPU time growing) from one that stopped reading requests (idle, no CPU)."""
        parts = [f"page's kernel status {self.kernel_status()!r}"]
        server = self.server
        if server is not None:
            try:
                kernels = server.api("GET", "api/kernels")
                parts.append("server's kernels " + ", ".join(
                    f"{k['id'][:8]} {k.get('execution_state')} (last activity {k.get('last_activity')})"
                    for k in kernels))
            except (urllib.error.URLError, ConnectionError, OSError) as exc:
                parts.append(f"server's kernels: no answer ({exc})")
            for pid, _ in sorted(process_tree(server.proc.pid)) if server.proc else []:
                try:
                    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
                    cpu = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
                except (OSError, IndexError, ValueError):
                    continue
                parts.append(f"pid {pid} state {fields[0]} cpu {cpu:.1f} s: {_cmdline(pid)[:80]}")
            parts.append(f"server log (tail):\n{server.log_tail(15)}")
        return "; ".join(parts)

    # -- both
    def wait_for_stable_outputs(self, *, quiet=0.6, timeout=60.0, group=None):
        """Wait until the page's outputs (images, widgets, text) stop changing for ``quiet`` seconds;
        with ``group``, only that slider group's cell is watched."""
        expression = "(g) => window.__e2e.signature(g)"
        deadline = time.monotonic() + timeout
        last, since = self._js(expression, group), time.monotonic()
        while time.monotonic() - since < quiet:
            if time.monotonic() > deadline:
                break
            self.page.wait_for_timeout(100)
            now = self._js(expression, group)
            if now != last:
                last, since = now, time.monotonic()

    def errors(self):
        """Error outputs shown anywhere (cells and widget outputs): list of {cell, text}."""
        return self._js("() => window.__e2e.errors()")

    def unrendered_widgets(self):
        """Outputs that show a widget's text repr — the widget manager did not load."""
        return self._js("() => window.__e2e.unrenderedWidgets()")

    def slider_groups(self):
        """One entry per cell (or app output) holding sliders: ``{group, labels}``."""
        return self._js("() => window.__e2e.sliderGroups()")

    def snapshot(self, group):
        """Images (data URLs) and output text of a slider group."""
        return self._js("(g) => window.__e2e.snapshot(g)", group)

    def move_slider(self, group, *, index=0, timeout=120.0):
        """Press one arrow key on a slider and wait until its outputs changed and settled.

        Returns a dict with the key pressed, the slider value before/after, snapshots
        before/after, and the times from the key press (in the page, ``performance.now``):
        ``latency_ms`` until every figure of the widget is new, ``first_image_ms`` until the
        first new figure, ``decoded_ms`` until the new figures are decoded (None: no new figure).
        """
        handle = self.page.locator(f'[data-e2e-slider="{group}-{index}"]')
        handle.scroll_into_view_if_needed()
        value = _slider_value(handle)
        top = float(handle.get_attribute("aria-valuemax"))
        key = "ArrowLeft" if value >= top else "ArrowRight"
        before = self.snapshot(group)
        self._js("(g) => window.__e2e.armLatency(g)", group)
        handle.focus()
        handle.press(key)
        deadline = time.monotonic() + timeout
        while _digest(self.snapshot(group)) == _digest(before):
            if time.monotonic() > deadline:
                raise AssertionError(f"moving slider {group}-{index} ({key}) changed nothing within "
                                     f"{timeout:.0f} s")
            self.page.wait_for_timeout(20)
        if before["imgs"]:
            # the text may arrive before the figures: wait until every figure is new and decoded,
            # or (JupyterLab) the kernel is idle again — the callback may draw fewer figures than before
            figure_deadline = min(deadline, time.monotonic() + (timeout if self.kind == "lab" else 30.0))
            while self._js("() => window.__e2e.latency.tDecoded") is None:
                if time.monotonic() > figure_deadline or (self.kind == "lab" and self.kernel_idle()):
                    break
                self.page.wait_for_timeout(20)
        if self.kind == "lab":
            self.wait_kernel_idle(timeout=timeout)
        # JupyterLab: the kernel is idle, so every output message has arrived; a short quiet window
        # lets the widget manager finish rendering them. Voila gives no kernel status: a longer one.
        self.wait_for_stable_outputs(quiet=0.3 if self.kind == "lab" else 0.5, group=group)
        probe = self._js("() => window.__e2e.latency")

        def since_key(name):
            if probe["t0"] is None or probe[name] is None:
                return None
            return probe[name] - probe["t0"]

        return {"key": key, "value_before": value, "value_after": _slider_value(handle),
                "before": before, "after": self.snapshot(group),
                "latency_ms": since_key("tImg"), "first_image_ms": since_key("tFirst"),
                "decoded_ms": since_key("tDecoded")}

    def screenshot_group(self, group, path):
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        self.page.locator(f'[data-e2e-group="{group}"]').scroll_into_view_if_needed()
        self.page.screenshot(path=str(path))


class JupyterLabApp:
    """The JupyterLab app loaded once in one Chromium page, for every notebook of the tests.

    :meth:`notebook` opens a notebook by command (``filebrowser:open-path``), hands it to the test as a
    :class:`NotebookPage`, then closes it and has the server end its kernel. Loading the app costs
    about 5 s and 5 s of CPU in Chromium on these machines; opening a notebook in the loaded app
    costs only the notebook's own rendering. After a failed test the page is thrown away and the
    next notebook gets a fresh one, so one failure cannot leave the others a broken page.
    """

    def __init__(self, context, server):
        self.context, self.server = context, server
        self.page = None
        self.loads = 0          # how many times the app was loaded (1 unless a test failed)

    def _load(self, *, timeout=90.0):
        page = self.context.new_page()
        try:
            # ``reset``: an empty workspace, so no notebook of an earlier run is reopened (each
            # reopened tab would start a kernel)
            page.goto(self.server.url("lab", reset=""), timeout=timeout * 1000)
            page.wait_for_function("() => !!window.jupyterapp", timeout=timeout * 1000)
            page.evaluate("() => window.jupyterapp.restored")        # a promise: waits for it
        except BaseException:
            page.close()
            raise
        self.page = page
        self.loads += 1

    def discard(self):
        """Close the page (the next notebook loads the app in a fresh one)."""
        page, self.page = self.page, None
        if page is not None:
            with contextlib.suppress(Exception):
                page.close()

    @contextlib.contextmanager
    def notebook(self, relpath, *, timeout=90.0):
        """Open ``relpath`` (relative to the server's root) and yield its :class:`NotebookPage`;
        afterwards close it and end its kernel (in the background: the next notebook opens meanwhile)."""
        if self.page is None:
            self._load(timeout=timeout)
        nb_page = NotebookPage(self.page, kind="lab")
        try:
            nb_page.open_by_command(self.server, relpath, timeout=timeout)
            yield nb_page
        except BaseException:
            self.discard()           # the page's state is unknown; the test's own error is reported
            with contextlib.suppress(Exception):
                self.server.shut_down_kernels()
            raise
        try:
            nb_page.close_notebooks()
        except Exception:
            self.discard()
            raise
        finally:
            self.server.shut_down_kernels()

    def close(self):
        self.discard()


def image_digests(snapshot):
    """SHA-256 of each image's data in a snapshot (to compare plots by their bytes)."""
    return [hashlib.sha256(src.encode()).hexdigest()[:16] for src in snapshot["imgs"]]

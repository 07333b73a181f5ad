"""A pytest plugin that keeps what nbval's run of each notebook showed, so the book is built from it.

nbval runs every cell of every exercise notebook in a fresh kernel and checks that none fails; the
book's test (``test_book.py``) needs the same execution with its outputs and its widgets' state.
Rather than execute each notebook a second time, this plugin records, for every notebook nbval
runs whole, the outputs of each cell (nbval's own ``test_outputs``) and the widgets' state (the
kernel's ``comm`` messages, which nbval reads and skips), and writes the executed notebook to the
folder named by :data:`FOLDER_VARIABLE` (one folder per pytest run, shared by its xdist workers).

The widget state follows the ``application/vnd.jupyter.widget-state+json`` schema of
@jupyter-widgets (what Jupyter front ends save): per model its name, module, state, and binary
buffers as base64 at their paths. nbval's kernels get matplotlib's inline backend (the
notebook's own default, as in JupyterLab), so figures are outputs.
"""
import base64
import copy
import json
import os
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import nbformat
import pytest

try:
    from nbval.plugin import IPyNbCell
except ImportError:          # nbval absent: nothing to record
    IPyNbCell = None

#: Names the folder the executed notebooks go to (set by the run's first process for its workers).
FOLDER_VARIABLE = "MULTIROTOR_NBVAL_EXECUTED"
WIDGET_STATE = "application/vnd.jupyter.widget-state+json"
WIDGET_TARGET = "jupyter.widget"


def is_nbval_cell(item):
    return IPyNbCell is not None and isinstance(item, IPyNbCell)


def executed_path(folder, notebook):
    """Where the executed copy of ``notebook`` (a path) is written in ``folder``."""
    return Path(folder) / Path(notebook).name


def report_path(folder, notebook):
    """The run's account of ``notebook``: seconds, and the cells that failed without an error output."""
    return Path(folder) / (Path(notebook).stem + ".run.json")


class WidgetStates:
    """Widget models as the kernel's comm messages leave them: ``{comm_id: (state, {path: bytes})}``."""

    def __init__(self):
        self.models = {}

    def observe(self, msg):
        kind, content = msg.get("msg_type"), msg.get("content", {})
        comm_id = content.get("comm_id")
        if kind == "comm_open" and content.get("target_name") == WIDGET_TARGET:
            self.models[comm_id] = ({}, {})
        elif kind == "comm_close":
            self.models.pop(comm_id, None)
            return
        if kind not in ("comm_open", "comm_msg") or comm_id not in self.models:
            return
        data = content.get("data", {})
        if kind == "comm_msg" and data.get("method") not in ("update", "echo_update"):
            return                                   # custom messages carry no state
        state, buffers = self.models[comm_id]
        state.update(data.get("state", {}))
        for path, buffer in zip(data.get("buffer_paths", []), msg.get("buffers", [])):
            buffers[tuple(path)] = bytes(buffer)

    def metadata(self):
        """The notebook metadata entry Jupyter front ends save widget state in."""
        state = {}
        for comm_id, (model, buffers) in self.models.items():
            if "_model_name" not in model:
                continue
            entry = {"model_name": model["_model_name"], "model_module": model.get("_model_module"),
                     "model_module_version": model.get("_model_module_version"),
                     "state": {k: v for k, v in model.items() if (k,) not in buffers}}
            if buffers:
                entry["buffers"] = [{"path": list(path), "encoding": "base64",
                                     "data": base64.b64encode(data).decode("ascii")}
                                    for path, data in buffers.items()]
            state[comm_id] = entry
        return {WIDGET_STATE: {"state": state, "version_major": 2, "version_minor": 0}}


class NotebookRecord:
    """One notebook's run: its cells' outputs and execution counts, its widgets, its failures."""

    def __init__(self, collector):
        self.path = Path(collector.path)
        self.nb = copy.deepcopy(collector.nb)
        self.code_cells = [c for c in self.nb.cells if c.cell_type == "code"]
        self.widgets = WidgetStates()
        self.started = time.perf_counter()
        self.failures = []       # cells that failed with no error output (time-outs, a dead kernel)
        self.count = 0
        get_message = collector.get_kernel_message

        def observed(*args, **kwargs):
            msg = get_message(*args, **kwargs)
            self.widgets.observe(msg)
            return msg
        collector.get_kernel_message = observed

    def setup_failed(self, item, report):
        self.failures.append(f"cell {item.cell_num} did not start: {_last_line(report)}")

    def cell_done(self, item, report):
        cell = self.code_cells[item.cell_num]
        outputs = getattr(item, "test_outputs", None)      # None: nbval did not run the cell
        cell.outputs = [nbformat.from_dict(dict(o)) for o in outputs or []]
        if outputs is not None:
            self.count += 1
            cell.execution_count = self.count
            for output in cell.outputs:
                if output.output_type == "execute_result":
                    output.execution_count = self.count
        if report.failed and not any(o.output_type == "error" for o in cell.outputs):
            self.failures.append(f"cell {item.cell_num}: {_last_line(report)}")

    def write(self, folder):
        self.nb.metadata["widgets"] = self.widgets.metadata()
        seconds = time.perf_counter() - self.started
        _write_atomically(report_path(folder, self.path),
                          json.dumps({"seconds": round(seconds, 2), "failures": self.failures}))
        # the notebook last: its presence says the run is complete
        _write_atomically(executed_path(folder, self.path), nbformat.writes(self.nb))


def _last_line(report):
    lines = str(report.longrepr).strip().splitlines()
    return lines[-1] if lines else "failed"


def _write_atomically(path, text):
    tmp = path.with_suffix(path.suffix + ".part")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


@contextmanager
def _without(variable):
    saved = os.environ.pop(variable, None)
    try:
        yield
    finally:
        if saved is not None:
            os.environ[variable] = saved


_records = {}        # collector nodeid -> NotebookRecord, in this process


def pytest_configure(config):
    """The run's first process (not an xdist worker) makes the folder; its workers inherit the name."""
    if hasattr(config, "workerinput") or os.environ.get(FOLDER_VARIABLE):
        return
    folder = tempfile.mkdtemp(prefix="nbval-executed-")
    os.environ[FOLDER_VARIABLE] = folder
    config._nbval_record_folder = folder


def pytest_unconfigure(config):
    folder = getattr(config, "_nbval_record_folder", None)
    if folder:
        import shutil
        shutil.rmtree(folder, ignore_errors=True)
        os.environ.pop(FOLDER_VARIABLE, None)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_setup(item):
    if not is_nbval_cell(item) or item.parent.nodeid in _records:
        yield
        return
    # the notebook's first cell: its kernel starts now, with the inline backend (figures become
    # outputs), as in JupyterLab
    _records[item.parent.nodeid] = NotebookRecord(item.parent)
    with _without("MPLBACKEND"):
        yield
    _execute_as_a_notebook_does(item.parent.kernel)


def _execute_as_a_notebook_does(kernel):
    """Run each cell with ``store_history=True``, as JupyterLab and nbclient do.

    nbval sends its cells with ``store_history=False``; IPython then does not see a cell's trailing
    ``;`` and shows the value it should hide (a check's report, say), which the notebook's reader
    never sees. With history stored, the run shows what JupyterLab shows.
    """
    client = getattr(kernel, "kc", None)
    if client is None or not hasattr(kernel, "execute_cell_input"):
        return

    def execute_cell_input(cell_input, allow_stdin=None):
        return client.execute(cell_input, store_history=True, allow_stdin=allow_stdin, stop_on_error=False)
    kernel.execute_cell_input = execute_cell_input


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    record = _records.get(item.parent.nodeid) if is_nbval_cell(item) else None
    if record is None:
        return
    report = outcome.get_result()
    if call.when == "setup" and report.failed:
        record.setup_failed(item, report)
    elif call.when == "call":
        record.cell_done(item, report)


def pytest_runtest_teardown(item, nextitem):
    if not is_nbval_cell(item) or (nextitem is not None and nextitem.parent is item.parent):
        return
    record = _records.pop(item.parent.nodeid, None)
    folder = os.environ.get(FOLDER_VARIABLE)
    if record is not None and folder:
        record.write(folder)

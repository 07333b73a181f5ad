"""tests/nbval_record.py, the plugin that keeps nbval's run of each notebook for the book.

The widget-state part against hand-made comm messages (the @jupyter-widgets state schema); the whole
plugin on a small notebook run by nbval in a pytest of its own: outputs kept, a trailing ``;`` hides
a value as in JupyterLab, figures inline, a widget's state recorded, and a failing cell reported.
"""
import base64
import json
import os
import subprocess
import sys
from pathlib import Path

import nbformat

import nbval_record

TESTS = Path(__file__).resolve().parents[1]


def _comm(kind, comm_id, data, buffers=(), target=None):
    content = {"comm_id": comm_id, "data": data}
    if target:
        content["target_name"] = target
    return {"msg_type": kind, "content": content, "buffers": list(buffers)}


def test_widget_state_follows_the_comm_messages():
    states = nbval_record.WidgetStates()
    states.observe(_comm("comm_open", "a", {"state": {"_model_name": "ImageModel", "_model_module": "@jupyter-widgets/controls",
                                                      "_model_module_version": "2.0.0", "format": "png"},
                                            "buffer_paths": [["value"]]}, [memoryview(b"first")], nbval_record.WIDGET_TARGET))
    states.observe(_comm("comm_msg", "a", {"method": "update", "state": {"width": "300"}, "buffer_paths": [["value"]]},
                         [b"second"]))
    states.observe(_comm("comm_msg", "a", {"method": "custom", "content": {"state": {"width": "1"}}}))
    states.observe(_comm("comm_open", "b", {"state": {"_model_name": "IntSliderModel", "value": 3}, "buffer_paths": []},
                         target=nbval_record.WIDGET_TARGET))
    states.observe(_comm("comm_close", "b", {}))
    states.observe(_comm("comm_open", "c", {"state": {"x": 1}}, target="another.target"))
    saved = states.metadata()[nbval_record.WIDGET_STATE]
    assert saved["version_major"] == 2 and set(saved["state"]) == {"a"}
    image = saved["state"]["a"]
    assert image["model_name"] == "ImageModel" and image["model_module_version"] == "2.0.0"
    assert image["state"]["width"] == "300" and "value" not in image["state"]
    assert image["buffers"] == [{"path": ["value"], "encoding": "base64",
                                 "data": base64.b64encode(b"second").decode()}]


def _notebook(path, sources):
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_markdown_cell("# A small notebook")] + [nbformat.v4.new_code_cell(s) for s in sources]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3 (ipykernel)", "language": "python"}
    nbformat.write(nb, path)


def test_a_notebook_run_by_nbval_is_kept_as_jupyterlab_shows_it(tmp_path):
    notebook = tmp_path / "small.ipynb"
    _notebook(notebook, [
        "print('hello')\n6 * 7",
        "6 * 9;",
        "%matplotlib inline\nimport matplotlib.pyplot as plt\nplt.plot([0, 1]); plt.show()",
        "import ipywidgets\nslider = ipywidgets.IntSlider(value=3, description='n')\nslider",
        "slider.value = 5",
        "1 / 0",
    ])
    out = tmp_path / "executed"
    out.mkdir()
    env = dict(os.environ, **{nbval_record.FOLDER_VARIABLE: str(out), "MPLBACKEND": "Agg",
                              "PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])})
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "nbval_record", "-p", "no:cacheprovider",
                          "--nbval-lax", "--nbval-current-env", "-n", "0", str(notebook)],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert "1 failed, 5 passed" in run.stdout, run.stdout[-3000:]
    kept = nbformat.read(nbval_record.executed_path(out, notebook), as_version=4)
    cells = [c for c in kept.cells if c.cell_type == "code"]
    assert [c.execution_count for c in cells] == [1, 2, 3, 4, 5, 6]
    first = cells[0].outputs
    assert first[0].output_type == "stream" and first[0].text == "hello\n"
    assert first[1].output_type == "execute_result" and first[1].data["text/plain"] == "42"
    assert cells[1].outputs == [], "a trailing ';' hides the value, as in JupyterLab"
    assert any("image/png" in o.get("data", {}) for o in cells[2].outputs), "the figure is an inline output"
    view = next(o for o in cells[3].outputs if "application/vnd.jupyter.widget-view+json" in o.get("data", {}))
    model_id = view.data["application/vnd.jupyter.widget-view+json"]["model_id"]
    state = kept.metadata["widgets"][nbval_record.WIDGET_STATE]["state"][model_id]
    assert state["model_name"] == "IntSliderModel" and state["state"]["value"] == 5
    assert state["state"]["description"] == "n"
    assert cells[5].outputs[0].output_type == "error" and cells[5].outputs[0].ename == "ZeroDivisionError"
    report = json.loads(nbval_record.report_path(out, notebook).read_text())
    assert report["failures"] == [], "a cell's exception is an error output, not a failure without one"

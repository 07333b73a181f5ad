"""What Jupyter does when it saves one of the course's notebooks: store it without outputs.

A notebook run in JupyterLab is saved with its outputs. For the notebooks that this
repository tracks, that makes a student's clone "modified" at once, and a later
``git pull`` refuses to overwrite them. nbstripout's git filter (``tools/set_up_clone.py``)
keeps outputs out of commits, but git still lists the file as modified: when a file's
size has changed, git does not run the filter before saying so.

:func:`strip_tracked_notebook` is a Jupyter server ``pre_save_hook``: when the notebook
being saved is tracked by git and routed through the ``nbstripout`` filter, the file is
written in the filter's form (no outputs, no execution counts, cell ids and sources kept),
so after a Run All and a save the file is byte for byte what git has. The page keeps
showing the outputs; only the file on disk is stripped. Any other notebook (a student's
own copy, one outside a git checkout) is saved untouched. ``tools/set_up_clone.py``
enables the hook for the virtual environment's Jupyter.
"""
import json
import subprocess
import sys
from pathlib import Path

#: the import string Jupyter's configuration names
HOOK = "multirotor_tools.jupyter_hooks.strip_tracked_notebook"
#: notebook metadata stripped in addition to nbstripout's defaults: JupyterLab writes the
#: kernel's full language_info (Python version included) on every save. (It also writes the
#: kernel's display name, which nbformat requires: the notebooks are stored with ipykernel's,
#: "Python 3 (ipykernel)", and tests/project/test_policy.py checks it.)
EXTRA_KEYS = ("metadata.language_info",)


def nbstripout_command(python=sys.executable):
    """The output filter's command line (stdin to stdout): git's clean filter, git diff's textconv
    (with ``-t``), this hook and the policy test all run exactly this. Cell ids are kept
    (nbstripout would otherwise renumber every cell after an inserted one)."""
    return [python, "-m", "nbstripout", "--keep-id", "--extra-keys", " ".join(EXTRA_KEYS)]


def filtered(notebook_json, *, python=sys.executable):
    """``notebook_json`` (str or bytes) as the output filter writes it (bytes)."""
    if isinstance(notebook_json, str):
        notebook_json = notebook_json.encode("utf-8")
    return subprocess.run(nbstripout_command(python), input=notebook_json, capture_output=True,
                          check=True, timeout=120).stdout


def is_filtered_by_git(os_path):
    """True when ``os_path`` is tracked by git and its ``filter`` attribute is ``nbstripout``."""
    os_path = Path(os_path)
    folder, name = str(os_path.parent), os_path.name
    try:
        tracked = subprocess.run(["git", "-C", folder, "ls-files", "--error-unmatch", "--", name],
                                 capture_output=True, timeout=10)
        if tracked.returncode != 0:
            return False
        attribute = subprocess.run(["git", "-C", folder, "check-attr", "filter", "--", name],
                                   capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return attribute.returncode == 0 and attribute.stdout.strip().endswith(": filter: nbstripout")


def strip_tracked_notebook(model, path, contents_manager, **kwargs):
    """Jupyter ``pre_save_hook``: a tracked, filtered notebook is saved as git stores it."""
    if model.get("type") != "notebook" or not isinstance(model.get("content"), dict):
        return
    if not is_filtered_by_git(contents_manager._get_os_path(path)):
        return
    model["content"] = json.loads(filtered(json.dumps(model["content"])))

"""Prepare a clone for working in JupyterLab: notebook outputs never reach git, no instructor UI.

    python tools/set_up_clone.py            # this clone and this venv (the README's set-up command)
    python tools/set_up_clone.py --repo DIR --jupyter-config FILE   # elsewhere (the browser tests)

Running a notebook in JupyterLab saves its outputs into the file (notebook 02
grows from about 26 KB to 700 KB after one Run All), so a student's clone is
dirty at once and a later ``git pull`` refuses to overwrite the notebooks. Two
pieces keep it clean:

- nbstripout's git filter: the committed ``.gitattributes`` maps ``*.ipynb`` to
  the filter ``nbstripout``, and this script defines it in the clone's
  ``.git/config`` (git keeps filter definitions out of the repository on
  purpose), with the options of :func:`multirotor_tools.jupyter_hooks.nbstripout_command`.
  Commits and ``git diff`` then carry only source changes, whatever saved the file.
- a Jupyter save hook (:mod:`multirotor_tools.jupyter_hooks`), enabled for this
  virtual environment's Jupyter: JupyterLab writes the clone's tracked notebooks
  in the filter's form, outputs stripped (the page keeps showing them). Without
  it git would still list a run notebook as modified: when a file's size
  changed, git does not run the filter before saying so.

It also adds git hooks (``post-checkout``, ``post-merge``, ``post-rewrite``) that remove numba's
cached machine code made from older sources after a pull (:mod:`multirotor_tools.numba_cache`),
and installs this environment's JupyterLab settings for students, from
``share/jupyter/`` (merged into what is there, so a second run changes nothing):

- ``labconfig/default_setting_overrides.json``: JupyterLab's "Would you like to
  get notified about official Jupyter news?" pop-up, which covers the bottom
  right of every page, is switched off, and so is its check for new releases
  (the lock pins JupyterLab);
- ``labconfig/page_config.json``: nbgrader's instructor UI is switched off in
  JupyterLab (the Nbgrader menu, the Create Assignment sidebar, formgrader, the
  course and assignment lists); its Validate button stays, so a student can run
  every cell and see which checks fail;
- ``jupyter_server_config.json``: nbgrader's formgrader, course-list and
  assignment-list server extensions are off (the grader is
  ``tools/grade_workbook.py``, which needs none of them).

An instructor who wants nbgrader's UI back: ``jupyter labextension enable
@jupyter/nbgrader:create-assignment`` (and the other plugin names in that file).

The committed notebooks are stored in exactly the form the filter writes
(``tests/project/test_policy.py`` checks it). Outside a git checkout (a downloaded
archive) there is nothing to protect: the script says so. ``nbstripout
--uninstall`` and removing ``pre_save_hook`` from the JSON file it names undo it.
"""
import argparse
import json
import shlex
import subprocess
import sys
from pathlib import Path

from multirotor_tools.jupyter_hooks import HOOK, nbstripout_command

REPO = Path(__file__).resolve().parents[1]
#: the environment's Jupyter settings for students (see the module docstring)
SETTINGS = REPO / "share" / "jupyter"

#: where a virtual environment's Jupyter server reads configuration that comes with the environment
#: (the server reads its ``jupyter_server_config.d`` folders only for extensions)
JUPYTER_CONFIG = Path(sys.prefix) / "etc" / "jupyter" / "jupyter_server_config.json"


def is_git_checkout(repo):
    done = subprocess.run(["git", "-C", str(repo), "rev-parse", "--is-inside-work-tree"],
                          capture_output=True, text=True)
    return done.returncode == 0 and done.stdout.strip() == "true"


def install_output_filter(repo, *, python=sys.executable):
    """Define the ``nbstripout`` filter in ``repo``'s git config; True when installed."""
    repo = Path(repo)
    if not is_git_checkout(repo):
        print(f"{repo} is not a git checkout: no output filter needed.")
        return False
    attributes = repo / ".gitattributes"
    if "filter=nbstripout" not in (attributes.read_text() if attributes.exists() else ""):
        raise SystemExit(f"{attributes} does not map *.ipynb to the nbstripout filter; "
                         "restore it from the repository")
    subprocess.run([python, "-m", "nbstripout", "--install", "--attributes", str(attributes)],
                   cwd=repo, check=True)
    # nbstripout --install writes a bare `python -m nbstripout`: the filter, and the textconv that
    # `git diff` shows notebooks through, get the options above
    clean = " ".join(shlex.quote(part) for part in nbstripout_command(python))
    for key, command in (("filter.nbstripout.clean", clean), ("diff.ipynb.textconv", clean + " -t")):
        subprocess.run(["git", "-C", str(repo), "config", key, command], check=True)
    print(f"notebook output filter installed in {repo} (nbstripout; undo with `nbstripout --uninstall`)")
    return True


#: git hooks that run after a ``git pull``, ``checkout`` or ``rebase`` changed the sources
CACHE_HOOKS = ("post-checkout", "post-merge", "post-rewrite")
_HOOK_MARK = "# multirotor: numba cache"


def install_cache_hooks(repo, *, python=sys.executable):
    """git hooks in ``repo`` that drop numba's cached code made from older sources after a pull,
    checkout or rebase (:mod:`multirotor_tools.numba_cache`); a hook of the user's own is kept."""
    repo = Path(repo)
    if not is_git_checkout(repo):
        return []
    done = subprocess.run(["git", "-C", str(repo), "rev-parse", "--git-path", "hooks"],
                          capture_output=True, text=True, check=True)
    hooks = Path(done.stdout.strip())
    hooks = hooks if hooks.is_absolute() else repo / hooks
    hooks.mkdir(parents=True, exist_ok=True)
    line = f"{shlex.quote(python)} -m multirotor_tools.numba_cache || true  {_HOOK_MARK}\n"
    written = []
    for name in CACHE_HOOKS:
        hook = hooks / name
        text = hook.read_text() if hook.exists() else "#!/bin/sh\n"
        if _HOOK_MARK not in text:
            hook.write_text(text.rstrip("\n") + "\n" + line)
            hook.chmod(0o755)
            written.append(hook)
    return written


def _merge(into, new):
    """``into`` updated by ``new``, key by key in nested dicts (other keys kept)."""
    for key, value in new.items():
        if isinstance(value, dict) and isinstance(into.get(key), dict):
            _merge(into[key], value)
        else:
            into[key] = value
    return into


def _merge_json(path, new):
    path = Path(path)
    current = json.loads(path.read_text()) if path.exists() else {}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_merge(current, new), indent=2) + "\n")
    return path


def install_student_settings(config_file=JUPYTER_CONFIG, *, settings=SETTINGS):
    """This environment's JupyterLab for students (module docstring): no news pop-up, no nbgrader
    instructor UI. ``config_file`` is the server's configuration file; JupyterLab reads its
    ``labconfig`` folder beside it."""
    config_file = Path(config_file)
    _merge_json(config_file, json.loads((settings / "jupyter_server_config.json").read_text()))
    for name in ("default_setting_overrides.json", "page_config.json"):
        _merge_json(config_file.parent / "labconfig" / name,
                    json.loads((settings / "labconfig" / name).read_text()))
    print(f"JupyterLab for students: no news pop-up, no nbgrader instructor UI ({config_file.parent / 'labconfig'})")


def enable_save_hook(config_file=JUPYTER_CONFIG):
    """Let this environment's Jupyter save tracked notebooks without outputs
    (:mod:`multirotor_tools.jupyter_hooks`): git's filter alone leaves them listed as modified."""
    config_file = _merge_json(config_file, {"ContentsManager": {"pre_save_hook": HOOK}})
    print(f"Jupyter saves the clone's tracked notebooks without outputs ({config_file})")
    return config_file


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repo", type=Path, default=REPO, help="the checkout to prepare (default: this one)")
    parser.add_argument("--jupyter-config", type=Path, default=JUPYTER_CONFIG,
                        help=f"the Jupyter configuration file to write (default: {JUPYTER_CONFIG})")
    args = parser.parse_args(argv)
    install_output_filter(args.repo)
    install_cache_hooks(args.repo)
    enable_save_hook(args.jupyter_config)
    install_student_settings(args.jupyter_config)
    return 0


if __name__ == "__main__":
    sys.exit(main())

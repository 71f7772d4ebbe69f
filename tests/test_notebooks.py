"""Every notebook runs top to bottom in a fresh kernel (fast mode) and leaves no server behind."""

import json
import shutil
import time
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).parent.parent / "notebooks").glob("*.ipynb"))


def _meshcat_servers():
    import psutil

    return [p for p in psutil.process_iter(["cmdline"]) if "workbench.viz._meshcat_main" in " ".join(p.info["cmdline"] or [])]


def _orphaned_servers():
    """pids of meshcat servers whose parent (the ``--parent-pid`` that started them) is gone.
    Servers of live processes (another test worker's kernel, say) are not this test's business."""
    import psutil

    orphans = set()
    for p in _meshcat_servers():
        args = p.info["cmdline"] or []
        parent = int(args[args.index("--parent-pid") + 1]) if "--parent-pid" in args else -1
        if not psutil.pid_exists(parent):
            orphans.add(p.pid)
    return orphans


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_committed_without_outputs(path):
    nb = json.loads(path.read_text())
    for cell in nb["cells"]:
        if cell["cell_type"] == "code":
            assert cell["outputs"] == [] and cell["execution_count"] is None, f"{path.name}: clear outputs before committing"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs_in_fast_mode(path, tmp_path, monkeypatch):
    import nbformat
    from nbclient import NotebookClient

    before = _orphaned_servers()
    work = tmp_path / path.name
    shutil.copy(path, work)
    monkeypatch.setenv("WORKBENCH_FAST", "1")
    monkeypatch.chdir(tmp_path)
    nb = nbformat.read(work, as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors, errors
    # The kernel is gone: its meshcat server must follow it (other workers' servers, whose
    # parents live, may come and go meanwhile).
    deadline = time.monotonic() + 15
    while _orphaned_servers() - before and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not (_orphaned_servers() - before), "a meshcat server outlived its kernel"

"""Every notebook runs top to bottom in a fresh kernel (fast mode) and leaves no server behind."""

import json
import queue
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


CELL_TIMEOUT_S = 300  # the slowest fast-mode cell takes about 30 s
POLL_SLICE_S = 1.0


def _poll_in_slices(channel, slice_s=POLL_SLICE_S):
    """Make ``channel.get_msg(timeout)`` wait in polls of at most ``slice_s`` seconds.

    nbclient waits for a cell's reply with one asyncio poll as long as the cell's timeout. pyzmq's
    asyncio poller can miss the wake-up of a socket that already holds a message (zeromq/pyzmq
    #1558); the poll then finds the message only when its timeout fires. That is the "idle for ten
    minutes, then passes" stall of the 04_explore test: 600 s was the cell timeout. A fresh poll
    every ``slice_s`` re-reads the socket's state, so a lost wake-up costs at most one slice.
    """
    get_msg = channel.get_msg

    async def get_msg_sliced(timeout=None):
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            left = slice_s if deadline is None else min(slice_s, max(0.0, deadline - time.monotonic()))
            try:
                return await get_msg(timeout=left)
            except queue.Empty:
                if deadline is not None and time.monotonic() >= deadline:
                    raise

    channel.get_msg = get_msg_sliced


def _notebook_client(nb, **kwargs):
    from nbclient import NotebookClient

    class SlicedPollClient(NotebookClient):
        async def async_start_new_kernel_client(self):
            kc = await super().async_start_new_kernel_client()
            for channel in (kc.shell_channel, kc.iopub_channel):
                _poll_in_slices(channel)
            return kc

    return SlicedPollClient(nb, **kwargs)


def test_a_lost_wake_up_costs_one_slice_not_the_timeout():
    """A channel that, like a poll whose wake-up was lost, hands over its waiting message only when
    a poll's timeout ends: sliced, the message arrives after one slice, not after the cell timeout."""
    import asyncio

    class LostWakeUpChannel:
        def __init__(self):
            self.waits_s = []

        async def get_msg(self, timeout=None):
            self.waits_s.append(timeout)
            await asyncio.sleep(timeout)
            return {"msg": "reply"}

    channel = LostWakeUpChannel()
    _poll_in_slices(channel, slice_s=0.05)
    t0 = time.monotonic()
    assert asyncio.run(channel.get_msg(timeout=CELL_TIMEOUT_S)) == {"msg": "reply"}
    assert channel.waits_s == [0.05]
    assert time.monotonic() - t0 < CELL_TIMEOUT_S / 10


def test_a_sliced_poll_still_times_out_at_its_deadline():
    import asyncio

    class SilentChannel:
        async def get_msg(self, timeout=None):
            await asyncio.sleep(timeout)
            raise queue.Empty

    channel = SilentChannel()
    _poll_in_slices(channel, slice_s=0.02)
    t0 = time.monotonic()
    with pytest.raises(queue.Empty):
        asyncio.run(channel.get_msg(timeout=0.1))
    assert time.monotonic() - t0 >= 0.1


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_committed_without_outputs(path):
    nb = json.loads(path.read_text())
    for cell in nb["cells"]:
        if cell["cell_type"] == "code":
            assert cell["outputs"] == [] and cell["execution_count"] is None, f"{path.name}: clear outputs before committing"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs_in_fast_mode(path, tmp_path, monkeypatch):
    import nbformat

    before = _orphaned_servers()
    work = tmp_path / path.name
    shutil.copy(path, work)
    monkeypatch.setenv("WORKBENCH_FAST", "1")
    monkeypatch.chdir(tmp_path)
    nb = nbformat.read(work, as_version=4)
    _notebook_client(nb, timeout=CELL_TIMEOUT_S, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors, errors
    # A notebook shows stderr in red, as if something had failed: nothing goes there.
    stderr = [o.text for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.get("name") == "stderr"]
    assert not stderr, stderr
    # The kernel is gone: its meshcat server must follow it (other workers' servers, whose
    # parents live, may come and go meanwhile).
    deadline = time.monotonic() + 15
    while _orphaned_servers() - before and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not (_orphaned_servers() - before), "a meshcat server outlived its kernel"

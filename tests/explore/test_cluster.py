"""Studies on a real cluster (a ``dask scheduler`` and two ``dask worker`` processes): the same
rows as in one process, resume after the client is killed, a worker killed mid-task."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from workbench.design import preset
from workbench.explore import Space, StageSettings, Study, load_study, parse_axis, run_study
from workbench.explore.stages import MEASUREMENTS
from workbench.explore.store import ResultStore

from .conftest import REPO, worker_env

pytestmark = pytest.mark.filterwarnings("ignore::ResourceWarning")


def study(phis: int = 4) -> Study:
    # The buildable stage on the first three bricks: about a second per variant.
    space = Space((parse_axis(f"phi_deg=0:9:{phis}"), parse_axis("layers=2:3:2"), parse_axis("sides=3,4")))
    return Study(preset("square"), space, stages=("geometry", "buildable"), settings=StageSettings(max_bricks=3))


def comparable(results) -> dict:
    """Rows by key without the timings; NaN as None (NaN != NaN would hide equal rows)."""
    rows = {}
    for row in results.rows():
        rows[row["key"]] = {k: None if isinstance(v, float) and np.isnan(v) else v
                            for k, v in row.items() if k not in MEASUREMENTS and k != "worker"}
    return rows


def test_the_cluster_gives_the_rows_of_a_serial_run(dask_cluster, tmp_path):
    s = study(3)
    on_cluster = run_study(s, tmp_path / "cluster", client=dask_cluster.client, progress=False)
    serial = run_study(s, tmp_path / "serial", serial=True, progress=False)
    assert len(on_cluster) == len(s.variants()) == 12
    assert comparable(on_cluster) == comparable(serial)
    workers = set(on_cluster.column("worker"))
    assert len(workers) == 2 and all(w.startswith("tcp://127.0.0.1:") for w in workers)
    assert np.all(on_cluster.column("buildable") == 1)


def test_resume_after_the_client_is_killed_writes_every_variant_once(dask_cluster, tmp_path):
    s = study(6)
    out = tmp_path / "study"
    cmd = [sys.executable, "-m", "workbench.cli", "explore", "square", "--vary", "phi_deg=0:9:6", "--vary",
           "layers=2:3:2", "--vary", "sides=3,4", "--stages", "geometry,buildable", "--max-bricks", "3", "--out", str(out),
           "--scheduler", dask_cluster.address, "--no-progress"]
    proc = subprocess.Popen(cmd, env=worker_env(), cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    store = ResultStore(out)
    deadline = time.monotonic() + 120
    while not store.part_files() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.kill()  # SIGKILL: no clean-up of any kind
    proc.wait()
    before = load_study(out)
    assert 0 < len(before) < len(s.variants()), "the client was killed before or after the whole study"
    again = subprocess.run(cmd, env=worker_env(), cwd=REPO, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    after = load_study(out)
    keys = after.keys
    assert len(keys) == len(set(keys)) == len(s.variants())
    assert set(keys) == {v.key for v in s.variants()}
    # the rows written before the kill are untouched
    assert comparable(before).items() <= comparable(after).items()
    assert "24 variants" in again.stdout


def test_a_worker_killed_mid_task_loses_no_variant(dask_cluster, tmp_path):
    s = study(5)
    client = dask_cluster.client
    pids = dask_cluster.worker_pids()
    killed = {}

    def kill_a_busy_worker(row):
        if killed:
            return
        busy = [w for w, keys in client.processing().items() if keys]
        if busy:
            killed[busy[0]] = list(client.processing()[busy[0]])
            os.kill(pids[busy[0]], signal.SIGKILL)

    results = run_study(s, tmp_path, client=client, progress=False, on_row=kill_a_busy_worker)
    assert killed, "no worker was busy to kill"
    (victim, tasks), = killed.items()
    assert tasks  # it died with a task on it
    keys = results.keys
    assert len(keys) == len(set(keys)) == len(s.variants())
    status = dict(zip(keys, results.column("status")))
    stage = dict(zip(keys, results.column("failed_stage")))
    for task in tasks:  # retried on the other worker, or recorded as failed by the worker stage
        key = task.removeprefix("variant-")
        assert status[key] == "ok" or stage[key] == "worker"
    assert len(client.nthreads()) == 1


def test_ctrl_c_on_the_cluster_keeps_what_finished(dask_cluster, tmp_path):
    s = study(4)
    seen = []

    def interrupt(row):
        seen.append(row["key"])
        if len(seen) == 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_study(s, tmp_path, client=dask_cluster.client, progress=False, on_row=interrupt)
    assert set(seen) <= set(load_study(tmp_path).keys)
    results = run_study(s, tmp_path, client=dask_cluster.client, progress=False)
    assert sorted(results.keys) == sorted(v.key for v in s.variants())


def test_builds_come_back_in_the_designs_order(dask_cluster, tmp_path):
    from workbench.pipeline import build_columns

    designs = [preset("triangle", layers=1), preset("concave-decagon", layers=2)]  # the second is bigger: first out
    outs = [tmp_path / d.name for d in designs]
    results = build_columns(designs, outs, seeds=[0, 1], max_bricks=1, client=dask_cluster.client, progress=False)
    for design, out, result, seed in zip(designs, outs, results, (0, 1)):
        assert result.files["metrics"].startswith(str(out)) and (out / "dashboard.html").exists()
        assert result.summary["seed"] == seed and result.summary["bricks"] == 1


def test_the_builds_bar_counts_every_brick_the_workers_place(dask_cluster, tmp_path, monkeypatch):
    """Progress per brick, not per column: the paper's six columns sat at 0 of 6 for minutes."""
    import workbench.pipeline as pipeline

    seen = []

    class Recorder(pipeline._Bar):
        def __init__(self, bricks, columns, enabled):
            self.columns, self.built, self.bar, self.total, self.bricks = columns, 0, True, bricks, 0
            seen.append(self)

        def _words(self, last):
            pass

        def brick(self, name):
            self.bricks += 1

        def close(self):
            pass

    monkeypatch.setattr(pipeline, "_Bar", Recorder)
    designs = [preset("triangle", layers=1), preset("square", layers=1)]
    pipeline.build_columns(designs, [tmp_path / d.name for d in designs], max_bricks=2, client=dask_cluster.client)
    bar = seen[0]
    deadline = time.monotonic() + 10  # the events come on the client's event loop
    while bar.bricks < 4 and time.monotonic() < deadline:
        time.sleep(0.1)
    assert (bar.total, bar.bricks, bar.built, bar.columns) == (4, 4, 2, 2)

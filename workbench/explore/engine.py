"""Running work on Dask distributed: the client (a LocalCluster here, or an existing cluster),
tasks streamed back as they finish, and a study run into its Parquet dataset.

Parallelism is Dask's: one single-threaded worker process per core (PyBullet and BLAS are one
thread each, so a thread per core would only fight over the interpreter lock). Every variant is
one task keyed by its design hash; a worker that dies mid-task has its task rescheduled by the
scheduler (``distributed.scheduler.allowed-failures`` times, 3 by default) and a variant still
unfinished after that is recorded as failed in stage ``worker``.
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import socket
import sys
import time
from pathlib import Path

from workbench.design import DesignError
from workbench.explore.stages import StageSettings, evaluate, invalid_outcome
from workbench.design.errors import check_path, check_type
from workbench.explore.lock import study_folder_lock
from workbench.explore.store import ResultStore, full_row
from workbench.explore.study import Study, load_study, read_saved_study, write_study

#: Pinned in every worker we start, before numpy loads (Dask sets the same by default; stated
#: here because the rule is ours).
ONE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
#: The LocalCluster's workers run long compute-bound tasks on small data, and every wake-up of
#: a worker's event loop or profiler thread takes the interpreter lock from the task. Measured on
#: two cores with two workers (docs/explore.md): Dask's defaults make each variant's stages 8 to
#: 15 % slower than in a plain process; these settings bring it within a few per cent. What they
#: cost: the dashboard's profile page stays empty, its system and memory figures update every
#: second or five, and glibc keeps freed memory for reuse instead of trimming it back to the
#: system (Dask trims at 64 KiB by default, which also fixes glibc's mmap threshold, so every
#: array over 128 KiB is a fresh mapping whose pages fault in anew).
WORKER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
}
#: Finished rows are written at most this long after the previous write: a killed client loses
#: at most this much work (re-run on resume), and fast studies do not make a file per row.
FLUSH_INTERVAL_S = 0.25
DASHBOARD_PORT = 8787
SCHEDULER_ENV = "DASK_SCHEDULER_ADDRESS"


def local_cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _dashboard_address() -> str:
    """127.0.0.1:8787 when free, else any free port on 127.0.0.1 (a second study, another
    user's cluster)."""
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", DASHBOARD_PORT))
            return f"127.0.0.1:{DASHBOARD_PORT}"
        except OSError:
            return "127.0.0.1:0"


def scheduler_address(scheduler: str | None = None) -> str | None:
    """The cluster to use: ``scheduler``, else ``$DASK_SCHEDULER_ADDRESS``, else None (start a
    LocalCluster)."""
    address = scheduler or os.environ.get(SCHEDULER_ENV) or None
    if address is None:
        return None
    problem = _address_problem(address)
    if problem is not None:
        given = "--scheduler" if scheduler else f"${SCHEDULER_ENV}"
        raise DesignError(f"{given} must be a Dask scheduler's address, tcp://HOST:PORT (PORT in [1, 65535]): "
                          f"{problem}, got {address!r}")
    return address if "://" in address else f"tcp://{address}"


_ADDRESS = re.compile(r"^(?:(?P<protocol>[A-Za-z][A-Za-z0-9+.-]*)://)?(?:\[(?P<ipv6>[^\]]*)\]|(?P<host>[^:/\[\]]+))"
                      r":(?P<port>\d{1,5})$")


def _address_problem(address: str) -> str | None:
    """What is wrong with a scheduler address, in words, or None: only plain TCP is spoken
    (a TLS cluster needs certificates the workbench does not pass), the host must be a name or a
    valid IP address and the port in range, so that a typo is refused at once instead of being
    retried until the connection times out."""
    import ipaddress

    m = _ADDRESS.match(address.strip())
    if m is None:
        return "it is not HOST:PORT"
    if (m["protocol"] or "tcp").lower() != "tcp":
        return f"the protocol {m['protocol']}:// is not supported (only tcp://)"
    if not 1 <= int(m["port"]) <= 65535:
        return f"port {m['port']} is out of range"
    host = m["ipv6"] if m["ipv6"] is not None else m["host"]
    try:
        ipaddress.ip_address(host)
        return None
    except ValueError:
        pass
    if m["ipv6"] is not None or re.fullmatch(r"[\d.]+", host) or not re.fullmatch(r"[A-Za-z0-9.-]+", host):
        return f"{host!r} is not a host name or an IP address"
    return None


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None, dashboard: bool = True):
    """A ``distributed.Client``: on the cluster at ``scheduler`` (or ``$DASK_SCHEDULER_ADDRESS``),
    else on a LocalCluster of ``workers`` (default: one per core) single-threaded worker
    processes, scheduler and dashboard on 127.0.0.1, with ``WORKER_CONFIG``. The cluster we start
    we also stop. An existing cluster runs with its own configuration."""
    from distributed import Client, LocalCluster

    address = scheduler_address(scheduler)
    if address is not None:
        client = Client(address, timeout="20s")
        try:
            yield client
        finally:
            client.close()
        return
    if workers is not None and not 1 <= workers <= 1024:
        raise DesignError(f"--workers must be an integer in [1, 1024], got {workers}")
    import dask

    # The nannies read the configuration when they are made and keep it for their restarts.
    with dask.config.set(WORKER_CONFIG), _without_env("MALLOC_TRIM_THRESHOLD_"):
        cluster = LocalCluster(n_workers=workers or local_cores(), threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=_dashboard_address() if dashboard else None,
                               env=dict(ONE_THREAD_ENV), silence_logs=logging.ERROR)
    try:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


@contextlib.contextmanager
def _without_env(name: str):
    """``name`` out of this process' environment for the block: a nanny copies its pre-spawn
    variables into our environment, where a variable we asked it not to set would reach the
    next cluster's workers."""
    saved = os.environ.pop(name, None)
    try:
        yield
    finally:
        if saved is not None:
            os.environ[name] = saved


def map_unordered(client, fn, items, keys=None, **kwargs):
    """Submit ``fn(item, **kwargs)`` for every item and yield ``(index, result, error)`` as the
    tasks finish (error: the exception of a task that could not finish, e.g. ``KilledWorker``).
    Futures are released as they are consumed, so workers do not hold finished results."""
    from distributed import as_completed

    items = list(items)
    futures = client.map(fn, items, key=keys, pure=False, **kwargs) if keys is not None else \
        client.map(fn, items, pure=False, **kwargs)
    index = {f.key: i for i, f in enumerate(futures)}
    try:
        for future in as_completed(futures):
            i = index[future.key]
            if future.status == "finished":
                yield i, future.result(), None
            else:
                yield i, None, future.exception()
            future.release()
    finally:  # an interrupted consumer: nothing left for the cluster to do for us
        client.cancel([f for f in futures if f.status == "pending"])


def running_count(client, keys: set) -> int:
    """How many of ``keys`` are on a worker right now."""
    try:
        return sum(1 for ks in client.processing().values() for k in ks if k in keys)
    except Exception:  # progress is a courtesy: a busy scheduler must not end the study
        return 0


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return "in-process"


def evaluate_task(design_json: str, stages, settings: StageSettings) -> dict:
    """What one task does: the variant's row and the worker that made it."""
    row = evaluate(design_json, stages, settings)
    row["worker"] = _worker_name()
    return row


def _notes_stream():
    """Where a run's notes go: stderr in a terminal (stdout may be a pipe of data), stdout in a
    notebook, which shows stderr in red as if something had failed."""
    return sys.stdout if "ipykernel" in sys.modules else sys.stderr


class _Progress:
    """done / failed / running over a study's variants, as a tqdm bar (or nothing)."""

    def __init__(self, total: int, initial_done: int, initial_failed: int, enabled: bool):
        self.done, self.failed, self.running = initial_done, initial_failed, 0
        self.bar = None
        if enabled:
            try:
                from tqdm.auto import tqdm
            except ImportError:
                tqdm = None
            if tqdm is not None:
                self.bar = tqdm(total=total, initial=initial_done + initial_failed, desc="variants", unit="variant",
                                file=sys.stderr)
                self._show()

    def _show(self):
        self.bar.set_postfix_str(f"done {self.done}, failed {self.failed}, running {self.running}")

    def update(self, row: dict, running: int):
        if row["status"] == "ok":
            self.done += 1
        else:
            self.failed += 1
        self.running = running
        if self.bar is not None:
            self.bar.update(1)
            self._show()

    def close(self):
        self.running = 0
        if self.bar is not None:
            self._show()
            self.bar.close()


class _Writer:
    """Rows buffered and written as part files at most ``FLUSH_INTERVAL_S`` after the last."""

    def __init__(self, store: ResultStore):
        self.store, self.rows, self.last = store, [], time.monotonic()
        self.written = 0

    def add(self, row: dict):
        self.rows.append(row)
        if time.monotonic() - self.last >= FLUSH_INTERVAL_S:
            self.flush()

    def flush(self):
        if self.rows:
            self.store.append(self.rows)
            self.written += len(self.rows)
            self.rows = []
        self.last = time.monotonic()


def _check_resume(out_dir: Path, study: Study) -> None:
    saved = read_saved_study(out_dir)
    if saved is None:
        return
    if saved.base.to_dict() != study.base.to_dict():  # a folder holds one study
        raise DesignError(f"--out {str(out_dir)!r} holds a study of another base design ({saved.base.name!r}, "
                          f"family {saved.base.family}); give another folder, or the same base (and --set) to resume")
    if saved.stages != study.stages or saved.settings != study.settings:
        raise DesignError(f"--out {str(out_dir)!r} holds a study with stages {','.join(saved.stages)} and settings "
                          f"{saved.settings.to_dict()}; give another folder, or the same stages and settings to resume")


def run_study(study: Study, out_dir, *, client=None, scheduler: str | None = None, workers: int | None = None,
              serial: bool = False, progress: bool = True, on_row=None):
    """Evaluate every variant of ``study`` not yet in ``out_dir`` and stream the rows into its
    dataset; returns the whole study read back (``load_study``).

    client: an open ``distributed.Client`` to use; else one is opened (``dask_client`` with
    ``scheduler`` / ``workers``) and closed at the end. serial: evaluate in this process, one
    variant after another, without Dask (the baseline the benchmarks compare against).
    on_row(row): called with every finished row, after it is buffered.
    """
    check_type("study", study, Study, "a Study, e.g. Study(preset('square'), Space(...))")
    check_path("out_dir", out_dir, "a folder path")
    out_dir = Path(out_dir)
    with study_folder_lock(out_dir):
        _check_resume(out_dir, study)
        store = ResultStore(out_dir)
        store.remove_stale_parts()
        return _run_locked(study, out_dir, store, client, scheduler, workers, serial, progress, on_row)


def _run_locked(study: Study, out_dir: Path, store: ResultStore, client, scheduler, workers, serial, progress, on_row):
    """``run_study`` while it holds the folder's lock."""
    variants = study.variants()
    existing = store.read(["key", "status"])
    have = dict(zip(existing.column("key").to_pylist(), existing.column("status").to_pylist()))
    write_study(out_dir, study)
    todo = [v for v in variants if v.key not in have]
    have_in_space = [have[v.key] for v in variants if v.key in have]
    bar = _Progress(len(variants), sum(s == "ok" for s in have_in_space), sum(s != "ok" for s in have_in_space),
                    progress)
    writer = _Writer(store)

    def finish(variant, outcome, worker):
        row = full_row(variant.key, variant.design_json, outcome, worker)
        writer.add(row)
        return row

    try:
        valid = []
        for v in todo:
            if v.error is not None:  # no design to evaluate: a failed row at once
                bar.update(finish(v, invalid_outcome(study.stages, v.error), None), 0)
            else:
                valid.append(v)
        if serial:
            for v in valid:
                row = finish(v, evaluate(v.design_json, study.stages, study.settings), "in-process")
                bar.update(row, 1)
                if on_row is not None:
                    on_row(row)
        elif valid:
            with contextlib.ExitStack() as stack:
                if client is None:
                    client = stack.enter_context(dask_client(scheduler, workers))
                    if progress:
                        print(f"dask: {len(client.nthreads())} workers at {client.scheduler.address}, "
                              f"dashboard {client.dashboard_link}", file=_notes_stream(), flush=True)
                _run_on(client, valid, study, finish, bar, on_row)
    finally:
        writer.flush()
        bar.close()
    return load_study(out_dir)


def _run_on(client, variants, study: Study, finish, bar: _Progress, on_row) -> None:
    keys = [f"variant-{v.key}" for v in variants]
    pending = set(keys)
    last_poll, running = 0.0, 0
    for i, outcome, error in map_unordered(client, evaluate_task, [v.design_json for v in variants], keys=keys,
                                           stages=study.stages, settings=study.settings):
        pending.discard(keys[i])
        if error is not None:
            outcome = invalid_outcome(study.stages, "")
            outcome.update(failed_stage="worker",
                           reason=f"{type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''}".strip())
            worker = None
        else:
            worker = outcome.pop("worker", None)
        if time.monotonic() - last_poll > 1.0:  # asking the scheduler is a round trip: once a second
            running, last_poll = running_count(client, pending), time.monotonic()
        row = finish(variants[i], outcome, worker)
        bar.update(row, running)
        if on_row is not None:
            on_row(row)

"""A real Dask cluster for the tests: ``dask scheduler`` and ``dask worker`` processes on
127.0.0.1, started by the test that needs them and stopped in its finaliser."""

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
DASK = Path(sys.executable).with_name("dask")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def worker_env() -> dict:
    """The workers import this tree's ``workbench`` (PYTHONPATH first), one BLAS thread each."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), *filter(None, [env.get("PYTHONPATH")])])
    env.update(OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    return env


class Cluster:
    def __init__(self, n_workers: int, tmp: Path):
        self.port = free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.procs = []
        log = open(tmp / "dask.log", "ab")
        self.procs.append(subprocess.Popen(
            [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(self.port), "--no-dashboard"],
            env=worker_env(), stdout=log, stderr=log, start_new_session=True))
        # No nanny: the worker is the process, so a test can kill it and it stays dead.
        self.workers = [subprocess.Popen(
            [str(DASK), "worker", self.address, "--host", "127.0.0.1", "--nthreads", "1", "--no-nanny",
             "--no-dashboard", "--name", f"w{i}", "--death-timeout", "60", "--local-directory", str(tmp)],
            env=worker_env(), stdout=log, stderr=log, start_new_session=True) for i in range(n_workers)]
        self.procs += self.workers
        from distributed import Client

        deadline = time.monotonic() + 60
        while True:
            try:
                self.client = Client(self.address, timeout="5s")
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.3)
        self.client.wait_for_workers(n_workers, timeout=60)

    def worker_pids(self) -> dict:
        return self.client.run(os.getpid)

    def close(self):
        try:
            self.client.close()
        except Exception:
            pass
        for p in self.procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in self.procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


@pytest.fixture
def dask_cluster(tmp_path):
    cluster = Cluster(2, tmp_path)
    yield cluster
    cluster.close()

"""Work handed to a forked child process: the analysis' second core.

The analysis' solvers run on one core each (their bands are too narrow for threads to pay, and
part of their time holds the interpreter's lock). The later build states can be swept beside
the earlier ones (:mod:`~workbench.design.stability.parallel_sweep`). A fork inherits the system
as it stands (its programmes, its solutions so far), so the child starts at once, and its
answer comes back pickled through a pipe.

What can go wrong is bounded. A child that dies, raises, or shows no progress for ``stall_s``
seconds (a fork can inherit a lock that another thread held: it would never finish) is killed
and ``None`` is returned, so the caller does the work itself: the answer is the same, later; a
log warning says why. A cancelled wait kills the child, and a child dies with its parent (a
designer's worker stopped by its process id leaves nothing running). Forking is used on Linux
only: macOS' system libraries are not safe to use in a forked child of a process with threads,
and Windows cannot fork.
"""

from __future__ import annotations

import gc
import logging
import mmap
import os
import pickle
import select
import signal
import sys
import time

import numpy as np

from workbench.design.stability.model import AnalysisCancelled

log = logging.getLogger(__name__)

#: How often the parent looks at a child while it waits for it, s.
_POLL_S = 0.05


def can_fork() -> bool:
    """Whether this platform forks safely enough for the analysis' children (Linux)."""
    return sys.platform.startswith("linux") and hasattr(os, "fork")


class Forked:
    """``work(progress)`` run by a forked child: ``progress`` is a shared (2,) int64 array, zeros
    at the start: the child may count its steps in ``progress[0]`` (the parent's sign of life),
    and ``progress[1]`` is the caller's, to tell the child something as it works. The value
    ``work`` returns comes back through :meth:`result`. ``what`` names the work in log messages.
    Use :meth:`start`."""

    def __init__(self, pid: int, read_fd: int, progress, what: str):
        self.pid, self.read_fd, self.progress, self.what = pid, read_fd, progress, what
        self.alive, self.status = True, None

    @classmethod
    def start(cls, work, what: str) -> Forked | None:
        """The child doing ``work``, forked; None (logged) where it cannot be."""
        progress = np.frombuffer(mmap.mmap(-1, 16), dtype=np.int64)  # shared with the child, zeros
        read_fd, write_fd = os.pipe()
        parent = os.getpid()
        gc.freeze()  # the child's collections then leave the pages it shares with this process unwritten
        try:
            pid = os.fork()
        except OSError as e:  # no memory or processes left for it
            gc.unfreeze()
            os.close(read_fd), os.close(write_fd)
            log.warning("%s could not be forked to a second process (%s): done in this one", what, e)
            return None
        if pid == 0:  # the child: never returns into the caller's frames
            os.close(read_fd)
            _child(write_fd, progress, work, parent)
        gc.unfreeze()
        os.close(write_fd)
        return cls(pid, read_fd, progress, what)

    def ready(self) -> bool:
        """Whether the child has ended its work: its answer (or its end) waits in the pipe."""
        return not self.alive or bool(select.select([self.read_fd], [], [], 0)[0])

    def result(self, cancelled=None, stall_s: float = 60.0):
        """The child's answer, or None (logged) where it failed, or made no progress (its count
        unchanged) for ``stall_s`` s. ``cancelled``: checked while waiting; when it returns True
        the child is killed and AnalysisCancelled raised."""
        try:
            seen, since = int(self.progress[0]), time.perf_counter()
            while not select.select([self.read_fd], [], [], _POLL_S)[0]:
                if cancelled is not None and cancelled():
                    raise AnalysisCancelled()
                if int(self.progress[0]) != seen:
                    seen, since = int(self.progress[0]), time.perf_counter()
                elif time.perf_counter() - since > stall_s:
                    return self._failed(f"no progress in {stall_s:.0f} s")
            chunks = []
            while chunk := os.read(self.read_fd, 1 << 20):
                chunks.append(chunk)
        finally:
            self.stop()
        try:
            kind, out = pickle.loads(b"".join(chunks))
        except Exception:  # noqa: BLE001 - it died before it answered (killed, out of memory)
            return self._failed(f"it ended with status {self.status} before it answered")
        return out if kind == "done" else self._failed(out)

    def _failed(self, why: str):
        log.warning("%s in a second process failed (%s): done in this one", self.what, why)
        return None

    def stop(self) -> None:
        """Kill the child if it still runs, reap it and close the pipe (idempotent)."""
        if not self.alive:
            return
        self.alive = False
        try:
            pid, self.status = os.waitpid(self.pid, os.WNOHANG)
            if pid == 0:
                os.kill(self.pid, signal.SIGKILL)
                _, self.status = os.waitpid(self.pid, 0)
        except ChildProcessError:  # reaped elsewhere
            self.status = None
        os.close(self.read_fd)


def _child(write_fd: int, progress, work, parent: int):
    """The child's whole life: do the work, send its value (or why not) and exit without running
    the parent's exit handlers or flushing its buffers. It dies with its ``parent``."""
    code = 1
    try:
        signal.signal(signal.SIGINT, signal.SIG_DFL)  # the parent's handler (a kernel's) is not ours
        _die_with_parent()
        if os.getppid() != parent:  # it died before the line above
            return
        try:
            out = ("done", work(progress))
        except BaseException as e:  # noqa: BLE001 - any failure is the parent's to handle
            out = ("error", f"{type(e).__name__}: {e}")
        with os.fdopen(write_fd, "wb") as f:
            pickle.dump(out, f, protocol=pickle.HIGHEST_PROTOCOL)
        code = 0
    finally:
        os._exit(code)


def _die_with_parent() -> None:
    """Ask Linux to kill this process when its parent dies (``prctl(PR_SET_PDEATHSIG)``)."""
    import ctypes

    pr_set_pdeathsig = 1
    ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGKILL, 0, 0, 0)

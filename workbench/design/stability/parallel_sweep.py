"""The build-state sweep on two cores: the later states swept by a forked process.

The sweep (:mod:`~workbench.design.stability.build_states`) decides one state after the other on
one core. With two cores to use and from :data:`SPLIT_FROM_STATES` states on, the states from
:data:`SPLIT_FRACTION` of them on are swept by a child process, forked from this one once its
first :data:`FORK_AFTER_STATES` states stand, from that state's own programme, while this
process sweeps the states before it. The child inherits the
system as it stands: its programmes, and the complete column's solutions that the verdict
solved and the continuations weight towards, so it starts at once. Each range is decided by the
same proofs as one sweep (every "stands" a checked certificate, every "falls" a programme's),
and the first state that falls is the first of this process' range, else of the child's.

The later states cost more (their chains are longer) and the child starts with a programme, so
the split lies past the middle. Measured on this 2-core machine, each run side by side with
one process: see ``docs/stability.md``.

What can go wrong is bounded. A child that dies, raises, or has not finished a state in
:data:`STALL_S` seconds (a fork can inherit a lock that another thread held: it would never
finish) is killed and its states are swept here, so the answer is the one process' answer,
later; a log warning names why. A cancelled sweep kills the child. Forking is used on Linux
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
from dataclasses import replace

import numpy as np

from workbench.design.stability.model import AnalysisCancelled

log = logging.getLogger(__name__)

#: From this many states on, a dry column's sweep is split between two processes (fewer: the
#: child's first programme and the fork cost about what they save; measured, 1,000 states of
#: `square` and `concave-decagon` 1.02 to 1.04 times faster, 2,000 of them 1.07 to 1.12).
SPLIT_FROM_STATES = 1500
#: The share of the states this process sweeps; the child sweeps the rest.
SPLIT_FRACTION = 0.65
#: The child is forked once this process has decided this many states: a column that falls
#: before, as the stack bonds and `triangle` do (at 28 to 163 states), pays neither the fork
#: nor a child solving large programmes beside it (measured: a 10,002-brick `triangle`'s
#: states 3.38 -> 4.24 s with the child forked at the start).
FORK_AFTER_STATES = 250
#: A child whose count of states decided has not moved for this long (or for as long as this
#: process took for its own range, if longer) is taken to hang, killed, and its states swept here.
STALL_S = 60.0
#: How often this process looks at the child while it waits for it, s.
_POLL_S = 0.05


def can_fork() -> bool:
    """Whether this platform forks safely enough for the sweep's child (Linux)."""
    return sys.platform.startswith("linux") and hasattr(os, "fork")


def split_state(start: int, n_states: int, workers: int, dry: bool) -> int | None:
    """The first state the child sweeps, of the states ``start`` to ``n_states``, or None where
    one process sweeps them all: fewer than 2 ``workers``, joints not dry (their grown
    programmes start cold at any state but the first), fewer than :data:`SPLIT_FROM_STATES`
    states, or no fork."""
    count = n_states - start + 1
    if workers < 2 or not dry or count < SPLIT_FROM_STATES or not can_fork():
        return None
    return start + int(round(SPLIT_FRACTION * count))


def sweep_in_two(sweep_range, system, cancelled, start: int, split: int, last: int, friction_column: bool):
    """The states ``start`` to ``last`` of ``system``, those from ``split`` on swept by a child
    process: ``sweep_range(system, cancelled, first, last, friction_column) -> Sweep`` sweeps
    one range (in either process). The child is forked once this process has decided
    :data:`FORK_AFTER_STATES` states. Returns the whole range's Sweep, with the ``split_at`` the
    child's answer starts from (None where every answer is this process' own: a state before
    the split fell, or the child failed and its states were swept here, see the module
    docstring)."""
    t0 = time.perf_counter()
    forked: list[_Child] = []
    asked = 0

    def head_cancelled():
        nonlocal asked
        asked += 1
        if asked == FORK_AFTER_STATES:
            forked.extend(_fork(sweep_range, system, split, last, friction_column))
        return cancelled is not None and cancelled()

    try:
        head = sweep_range(system, head_cancelled, start, split - 1, friction_column)
        if head.failing is not None:
            return replace(head, time_s=time.perf_counter() - t0)
        tail = forked[0].result(cancelled, max(STALL_S, time.perf_counter() - t0)) if forked else None
        split_at = split if tail is not None else None
        if tail is None:
            tail = sweep_range(system, cancelled, split, last, friction_column)
        return replace(tail, by_load_paths=head.by_load_paths + tail.by_load_paths,
                       by_programme=head.by_programme + tail.by_programme, time_s=time.perf_counter() - t0,
                       split_at=split_at)
    finally:
        for child in forked:
            child.stop()


def _fork(sweep_range, system, first: int, last: int, friction_column: bool) -> list[_Child]:
    """The child that sweeps the states ``first`` to ``last``, forked (none where it cannot be)."""
    progress = np.frombuffer(mmap.mmap(-1, 8), dtype=np.int64)  # shared with the child: its states decided
    read_fd, write_fd = os.pipe()
    parent = os.getpid()
    gc.freeze()  # the child's collections then leave the pages it shares with this process unwritten
    try:
        pid = os.fork()
    except OSError as e:  # no memory or processes left for it: one process sweeps them all
        gc.unfreeze()
        os.close(read_fd), os.close(write_fd)
        log.warning("the build-state sweep could not fork its second process (%s): one process sweeps", e)
        return []
    if pid == 0:  # the child: never returns into the caller's frames
        os.close(read_fd)
        _child(write_fd, progress, sweep_range, system, first, last, friction_column, parent)
    gc.unfreeze()
    os.close(write_fd)
    return [_Child(pid, read_fd, progress)]


def _child(write_fd: int, progress, sweep_range, system, first: int, last: int, friction_column: bool,
           parent: int):
    """The child's whole life: sweep its range, send the Sweep (or why not) and exit without
    running the parent's exit handlers or flushing its buffers. It dies with its ``parent``
    (a designer's worker stopped by its process id leaves no sweep running)."""
    code = 1
    try:
        signal.signal(signal.SIGINT, signal.SIG_DFL)  # the parent's handler (a kernel's) is not ours
        _die_with_parent()
        if os.getppid() != parent:  # it died before the line above
            return

        def decided():
            progress[0] += 1
            return False

        try:
            out = ("sweep", sweep_range(system, decided, first, last, friction_column))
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


class _Child:
    """The parent's hold on the child process ``pid``: the pipe its answer comes through and
    its shared count of states decided."""

    def __init__(self, pid: int, read_fd: int, progress):
        self.pid, self.read_fd, self.progress = pid, read_fd, progress
        self.alive, self.status = True, None

    def result(self, cancelled, stall_s: float):
        """The child's Sweep, or None (logged) where it failed or hung. ``cancelled``: checked
        while waiting; when it returns True the child is killed and AnalysisCancelled raised."""
        seen, since = int(self.progress[0]), time.perf_counter()
        while not select.select([self.read_fd], [], [], _POLL_S)[0]:
            if cancelled is not None and cancelled():
                raise AnalysisCancelled()
            if int(self.progress[0]) != seen:
                seen, since = int(self.progress[0]), time.perf_counter()
            elif time.perf_counter() - since > stall_s:
                return self._failed(f"no state decided in {stall_s:.0f} s")
        chunks = []
        while chunk := os.read(self.read_fd, 1 << 20):
            chunks.append(chunk)
        self.stop()
        try:
            kind, out = pickle.loads(b"".join(chunks))
        except Exception:  # noqa: BLE001 - it died before it answered (killed, out of memory)
            return self._failed(f"it ended with status {self.status} before it answered")
        return out if kind == "sweep" else self._failed(out)

    def _failed(self, why: str):
        log.warning("the build-state sweep's second process failed (%s): its states are swept in this one", why)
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

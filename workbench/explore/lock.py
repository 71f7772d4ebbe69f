"""One study per folder at a time: the study folder's lock.

Two runs streaming rows into one dataset would each evaluate the variants the other has not yet
written and write them twice. ``run_study`` holds ``DIR/.study.lock`` (an exclusive ``flock``)
while it runs; a second run into the same folder is refused, the message naming the running
one (its process, host and start, written into the lock file). The operating system drops the
lock when the holder ends, however it ends (SIGKILL included), so a killed run never leaves a
folder locked; what it may leave, a part file it had not yet renamed into place, the next run
removes (``ResultStore.remove_stale_parts``).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import socket
import time
from pathlib import Path

from workbench.design.errors import DesignError

__all__ = ["LOCK_FILE", "StudyFolderBusy", "study_folder_lock"]

LOCK_FILE = ".study.lock"


class StudyFolderBusy(DesignError):
    """Another study is running into the folder."""


@contextlib.contextmanager
def study_folder_lock(out_dir):
    """Hold ``out_dir``'s study lock for the block (the folder is made if missing); raises
    :class:`StudyFolderBusy`, naming the holder, when another run holds it."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fd = os.open(out_dir / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 4096, 0).decode("utf-8", "replace").strip() or "another process"
            raise StudyFolderBusy(f"--out {str(out_dir)!r} is in use by a study still running ({holder}); wait for "
                                  "it to finish, or give another folder") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"process {os.getpid()} on {socket.gethostname()}, started "
                      f"{time.strftime('%Y-%m-%d %H:%M:%S')}\n".encode(), 0)
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the lock

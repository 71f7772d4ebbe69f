"""PyBullet, imported once and quietly: the one place ``workbench.sim`` imports it from.

PyBullet's C code prints a build banner when imported and renderer chatter when the EGL plugin
loads ("EGL device choice", "ven = Mesa/X.org"), straight to file descriptors 1 and 2, past
Python's streams: in JupyterLab every line lands in the notebook as stderr. ``quiet_c_output``
points both descriptors at /dev/null for the duration of such a call. Python-level output and
exceptions are untouched; the C messages silenced carry nothing a user acts on.
"""

from __future__ import annotations

import contextlib
import os
import sys

__all__ = ["p", "pybullet_data", "quiet_c_output"]


@contextlib.contextmanager
def quiet_c_output():
    """Silence what C code writes to file descriptors 1 and 2 inside the block."""
    saved = []
    try:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (AttributeError, ValueError, OSError):
                pass
        saved = [(fd, os.dup(fd)) for fd in (1, 2)]
    except OSError:  # no real descriptors (some frontends): nothing to hide
        for _, copy in saved:
            os.close(copy)
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd, _ in saved:
            os.dup2(devnull, fd)
        yield
    finally:
        # C's stdio holds what the block printed in its own buffer (a pipe's stdout is fully
        # buffered): flush it into /dev/null, or it reaches the real stdout at the next flush
        # ("ven = Mesa/X.org" after the first EGL frame, in a notebook as stderr).
        _flush_c_stdio()
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


_LIBC = []


def _flush_c_stdio() -> None:
    if not _LIBC:
        try:
            import ctypes

            _LIBC.append(ctypes.CDLL(None).fflush)
        except (OSError, AttributeError):  # no C library to ask (not on this platform): nothing held
            _LIBC.append(None)
    if _LIBC[0] is not None:
        _LIBC[0](None)


with quiet_c_output():
    import pybullet as p
    import pybullet_data

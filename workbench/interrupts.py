"""SIGINT and SIGTERM while a build runs and its run folder is written: a flag, not a lost build.

Ctrl-C, a kernel interrupt or a kill would otherwise stop the process wherever it is: during
start-up (no folder at all), between two bricks, or half-way through the run folder (a summary
saying every brick was placed beside missing files). Inside :func:`signals_deferred` the first
signal only sets a flag that the build reads before each brick; what happens to later ones is
the innermost block's choice: ``stop_at_once`` (the build: the brick being placed is cut short
and recorded) or wait (the writes: every file is finished, then the caller stops). Nested blocks
share one flag, so a signal during start-up is seen by the build, and one during the build by
the writes that follow. Off the main thread, where Python cannot set signal handlers, signals
keep their usual effect.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading

__all__ = ["signals_deferred", "signal_received", "BEFORE_THE_FIRST_BRICK", "DURING_THE_BUILD", "WHILE_WRITING"]

#: What the first signal makes happen, at each moment of a simulated build (said on stderr).
BEFORE_THE_FIRST_BRICK = "stopping before the first brick and writing the run folder (every brick stopped)"
DURING_THE_BUILD = "stopping after the brick being placed and writing what was built (again to stop at once)"
WHILE_WRITING = "finishing the run folder's files, then stopping"

_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_received = [0]  # signals since the outermost block began
_modes: list[tuple[bool, str]] = []  # (stop_at_once, what the first signal makes happen), innermost last


def _handler(signum, frame):
    _received[0] += 1
    stop_at_once, next_step = _modes[-1]
    if _received[0] > 1:
        if stop_at_once:
            raise KeyboardInterrupt
        return
    print(f"\n{signal.Signals(signum).name}: {next_step}", file=sys.stderr, flush=True)


def signal_received() -> bool:
    """A SIGINT or SIGTERM came since the outermost :func:`signals_deferred` block began (and, once
    it has ended, until the next one begins)."""
    return _received[0] > 0


@contextlib.contextmanager
def signals_deferred(next_step: str, *, stop_at_once: bool = False):
    """Within the block, SIGINT and SIGTERM set a flag (:func:`signal_received`) instead of
    stopping the process.

    next_step : what the first signal makes happen, said on stderr ("stopping after the brick
        being placed ..."). stop_at_once : a second signal raises KeyboardInterrupt at once;
        otherwise every signal waits for the end of the block (and of any block around it).
    The handlers in place before the outermost block are put back when it ends.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    outermost = not _modes
    previous = {sig: signal.signal(sig, _handler) for sig in _SIGNALS} if outermost else {}
    if outermost:
        _received[0] = 0
    _modes.append((stop_at_once, next_step))
    try:
        yield
    finally:
        _modes.pop()
        for sig, old in previous.items():
            signal.signal(sig, old)

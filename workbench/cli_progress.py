"""What a long command is doing, and for how long, on a terminal's standard error.

`workbench check` of a 10,000-brick column that only friction holds up takes about 20 s, and of a
2,000-brick star column near its fall up to a minute, all of it before the first line of its
report: without a word on the terminal meanwhile, it looks hung.
"""

from __future__ import annotations

import sys
import threading
import time
from contextlib import contextmanager

#: Seconds before the line appears (a quick command shows nothing), and between its updates.
FIRST_S = 1.0
EVERY_S = 0.5

#: What each stability scope analyses, in the words of the line.
SCOPE_WORDS = {"full": "the complete column, every build state and its margin", "states": "every build state",
               "column": "the complete column", "screen": "the centre-of-mass screen"}


@contextmanager
def elapsed(what: str, stream=None, enabled: bool = True):
    """While the block runs, ``what: 12 s`` on ``stream`` (standard error), written over in place
    every :data:`EVERY_S` seconds from :data:`FIRST_S` on and cleared when the block ends, before
    anything it raises is printed; nothing where the stream is not a terminal (a pipe, a log
    file, a test) or not ``enabled``."""
    stream = sys.stderr if stream is None else stream
    if not enabled or not getattr(stream, "isatty", lambda: False)():
        yield
        return
    done, t0, width = threading.Event(), time.monotonic(), [0]

    def tick():
        wait_s = FIRST_S
        while not done.wait(wait_s):
            line = f"{what}: {time.monotonic() - t0:.0f} s"
            stream.write("\r" + line.ljust(width[0]))
            stream.flush()
            width[0], wait_s = max(width[0], len(line)), EVERY_S

    thread = threading.Thread(target=tick, name="workbench-progress", daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()
        if width[0]:
            stream.write("\r" + " " * width[0] + "\r")
            stream.flush()

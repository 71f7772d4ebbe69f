"""Files a user names as input (a design, a study): read as UTF-8 text, or refused by name.

A FIFO or a device named by mistake would hang ``open()`` or fill the memory, UTF-16 text (what
some editors save) or stray bytes would fail deep in a parser; each is refused here with the
file named and what was found.
"""

from __future__ import annotations

import codecs
import os
import stat
from pathlib import Path

from workbench.design.errors import DesignError, check_path

__all__ = ["MAX_INPUT_FILE_BYTES", "read_input_text"]

#: A design or a study is a few kB; reading stops here so that a mistaken video file is refused
#: at once instead of filling the memory.
MAX_INPUT_FILE_BYTES = 10_000_000

_UTF16_BOMS = (codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)
_UTF32_BOMS = (codecs.BOM_UTF32_LE, codecs.BOM_UTF32_BE)
_NOT_REGULAR = ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"))


def read_input_text(path, what: str, expected: str) -> str:
    """The text of the input file ``path``; DesignError naming it (``what``: "design file") and
    saying what was found otherwise. expected: what it should be ("a UTF-8 JSON design")."""
    check_path("path", path, f"the path of a {what}")
    path = Path(path)
    try:
        mode = os.stat(path).st_mode  # stat, unlike open, does not wait on a FIFO
    except OSError as exc:
        raise DesignError(f"{what} {str(path)!r} cannot be read: {exc.strerror}") from None
    kind = next((words for test, words in _NOT_REGULAR if test(mode)), None)
    if kind is not None:
        raise DesignError(f"{what} {str(path)!r} is {kind}, not a file; expected {expected}")
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_INPUT_FILE_BYTES + 1)
    except OSError as exc:
        raise DesignError(f"{what} {str(path)!r} cannot be read: {exc.strerror}") from None
    if len(raw) > MAX_INPUT_FILE_BYTES:
        raise DesignError(f"{what} {str(path)!r} is larger than {MAX_INPUT_FILE_BYTES // 1_000_000} MB; "
                          f"expected {expected} (a few kB)")
    if raw.startswith(_UTF32_BOMS):  # the UTF-32 marks begin with the UTF-16 ones: test first
        raise DesignError(f"{what} {str(path)!r} is UTF-32 text; expected {expected} (save it as UTF-8)")
    if raw.startswith(_UTF16_BOMS):
        raise DesignError(f"{what} {str(path)!r} is UTF-16 text; expected {expected} (save it as UTF-8)")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DesignError(f"{what} {str(path)!r} is not UTF-8 text (byte {raw[exc.start]:#04x} at offset "
                          f"{exc.start}); expected {expected}") from None

"""Design JSON files (the :class:`~workbench.design.spec.ColumnDesign` record)."""

from __future__ import annotations

import codecs
from pathlib import Path

from workbench.design.spec import ColumnDesign, DesignError
from workbench.io.atomic import atomic_write

#: A design is a few kB; reading stops here so that /dev/zero or a mistaken video file is
#: refused at once instead of filling the memory.
MAX_DESIGN_FILE_BYTES = 10_000_000

_UTF16_BOMS = (codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)
_UTF32_BOMS = (codecs.BOM_UTF32_LE, codecs.BOM_UTF32_BE)


def write_design_json(path, design: ColumnDesign) -> Path:
    return atomic_write(path, design.to_json() + "\n")


def _decode(path: Path, raw: bytes) -> str:
    """UTF-8 text (a UTF-8 byte-order mark is allowed), or DesignError saying what was found."""
    expected = "expected a UTF-8 JSON design"
    if raw.startswith(_UTF32_BOMS):  # the UTF-32 marks begin with the UTF-16 ones: test first
        raise DesignError(f"design file {str(path)!r} is UTF-32 text; {expected} (save it as UTF-8)")
    if raw.startswith(_UTF16_BOMS):
        raise DesignError(f"design file {str(path)!r} is UTF-16 text; {expected} (save it as UTF-8)")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DesignError(
            f"design file {str(path)!r} is not UTF-8 text (byte {raw[exc.start]:#04x} at offset {exc.start}); "
            f"{expected}"
        ) from None


def read_design_json(path) -> ColumnDesign:
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_DESIGN_FILE_BYTES + 1)
    except OSError as exc:
        raise DesignError(f"design file {str(path)!r} cannot be read: {exc.strerror}") from None
    if len(raw) > MAX_DESIGN_FILE_BYTES:
        raise DesignError(
            f"design file {str(path)!r} is larger than {MAX_DESIGN_FILE_BYTES // 1_000_000} MB; "
            "expected a UTF-8 JSON design (a few kB)"
        )
    text = _decode(path, raw)
    try:
        return ColumnDesign.from_json(text)
    except DesignError as exc:
        raise DesignError(f"{path.name}: {exc}") from None

"""Design JSON files (the :class:`~workbench.design.spec.ColumnDesign` record)."""

from __future__ import annotations

from pathlib import Path

from workbench.design.spec import ColumnDesign, DesignError
from workbench.io.atomic import atomic_write


def write_design_json(path, design: ColumnDesign) -> Path:
    return atomic_write(path, design.to_json() + "\n")


def read_design_json(path) -> ColumnDesign:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise DesignError(f"design file {str(path)!r} cannot be read: {exc.strerror}") from None
    try:
        return ColumnDesign.from_json(text)
    except DesignError as exc:
        raise DesignError(f"{path.name}: {exc}") from None

"""Design JSON files (the :class:`~workbench.design.spec.ColumnDesign` record)."""

from __future__ import annotations

from pathlib import Path

from workbench.design.errors import check_path, check_type
from workbench.design.spec import ColumnDesign, DesignError
from workbench.io.atomic import atomic_write
from workbench.io.input_file import read_input_text


def write_design_json(path, design: ColumnDesign) -> Path:
    check_path("path", path, "a file path")
    check_type("design", design, ColumnDesign, "a ColumnDesign, e.g. preset('square')")
    return atomic_write(path, design.to_json() + "\n")


def read_design_json(path) -> ColumnDesign:
    text = read_input_text(path, "design file", "a UTF-8 JSON design")
    path = Path(path)
    try:
        return ColumnDesign.from_json(text)
    except DesignError as exc:
        raise DesignError(f"{path.name}: {exc}") from None

"""Design JSON files (the :class:`~workbench.design.spec.ColumnDesign` record)."""

from __future__ import annotations

import json
from pathlib import Path

from workbench.design.errors import check_path, check_type
from workbench.design.spec import ColumnDesign, DesignError
from workbench.io.atomic import atomic_write
from workbench.io.input_file import read_input_text


def write_design_json(path, design: ColumnDesign) -> Path:
    check_path("path", path, "a file path")
    check_type("design", design, ColumnDesign, "a ColumnDesign, e.g. preset('square')")
    return atomic_write(path, design.to_json() + "\n")


def is_assembly_json(text: str) -> bool:
    """The JSON text is a COMPAS assembly (its top-level ``dtype``), not a design record."""
    try:
        data = json.loads(text)
    except (ValueError, RecursionError):  # the design reader names what is wrong
        return False
    return isinstance(data, dict) and str(data.get("dtype", "")).endswith("/Assembly")


def read_design_json(path) -> ColumnDesign:
    """The design of a design JSON file, or of a COMPAS assembly file the workbench wrote (its
    recorded design, checked against its blocks: :mod:`workbench.io.assembly_json`)."""
    text = read_input_text(path, "design file", "a UTF-8 JSON design")
    if is_assembly_json(text):
        from workbench.io.assembly_json import read_assembly_design

        return read_assembly_design(path)
    path = Path(path)
    try:
        return ColumnDesign.from_json(text)
    except DesignError as exc:
        raise DesignError(f"{path.name}: {exc}") from None

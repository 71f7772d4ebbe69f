"""A study's results on disk: a Parquet dataset of one row per variant, append-only.

``DIR/results/part-*.parquet`` holds the rows; each batch of finished variants is one new part
file, written under a dot-name and renamed into place, so a study killed at any moment leaves
only whole files (readers skip dot-files). Rows are never rewritten: a resumed study reads the
keys already there and evaluates only the others, which is what makes "a variant is never
written twice" hold. The schema is fixed (key, design JSON, the design's scalar parameters, the
outcomes of ``stages.OUTCOMES``), so part files of every run of a study read as one table; part
files written before a column was renamed (:data:`RENAMED_COLUMNS`) read under the new name.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path
from typing import Iterable

from workbench.design.errors import DesignError
from workbench.design.spec import FILE_ORDER, common_parameters
from workbench.explore.stages import OUTCOMES

_ARROW = {"f": "float64", "i": "int64", "b": "bool_", "s": "string"}


def _file_position(parameter) -> int:
    """Columns in the order design files list their keys (``spec.FILE_ORDER``), as datasets have
    always had them; parameters of later families after."""
    return FILE_ORDER.index(parameter.name) if parameter.name in FILE_ORDER else len(FILE_ORDER)


#: The scalar parameters every design holds, each a column (tuples, and the parameters of a
#: family not in every design, live in design_json only), so the schema stays fixed.
DESIGN_COLUMNS = {"family": "s", "name": "s", **{p.name: {"int": "i", "float": "f"}[p.kind]
                                                for p in sorted(common_parameters(), key=_file_position)
                                                if p.kind in ("int", "float")}}
COLUMNS: dict[str, str] = {"key": "s", "design_json": "s", **DESIGN_COLUMNS, **OUTCOMES, "worker": "s"}
#: Columns of older datasets, by their old name: the centre-of-mass screen's margin was called a
#: stability margin, which it is not.
RENAMED_COLUMNS = {"stability_margin_m": "com_screen_margin_m"}


def schema():
    import pyarrow as pa

    return pa.schema([(name, getattr(pa, _ARROW[kind])()) for name, kind in COLUMNS.items()])


def _cell(value, kind):
    """``value`` as the column's type, or None where it is missing or does not fit (the raw
    parameters of an invalid design, say)."""
    if value is None:
        return None
    try:
        if kind == "f":
            return float(value)
        if kind == "i":
            if isinstance(value, float) and not value.is_integer():
                return None
            return int(value)
        if kind == "b":
            return bool(value)
        return str(value)
    except (TypeError, ValueError, OverflowError):
        return None


def full_row(key: str, design_json: str, outcome: dict, worker: str | None = None) -> dict:
    """A dataset row: the key, the design (JSON and scalar columns) and the outcome."""
    design = json.loads(design_json)
    row = {"key": key, "design_json": design_json, "worker": worker}
    row.update({name: design.get(name) for name in DESIGN_COLUMNS})
    row.update({name: outcome.get(name) for name in OUTCOMES})
    return {name: _cell(row.get(name), kind) for name, kind in COLUMNS.items()}


class ResultsWriteError(OSError):
    """A part file could not be written; the message names the dataset's folder."""

    def __str__(self) -> str:
        return self.strerror


class ResultStore:
    """The Parquet dataset under ``DIR/results``."""

    def __init__(self, out_dir):
        self.dir = Path(out_dir) / "results"
        self._seq = 0

    def part_files(self) -> list[Path]:
        return sorted(p for p in self.dir.glob("part-*.parquet")) if self.dir.is_dir() else []

    def read(self, columns: list[str] | None = None):
        """Every row as a ``pyarrow.Table`` (empty, with the schema, before the first row), each
        key once: should a key stand in two part files (two runs that once shared the folder,
        before it was locked), its first row, in the order the parts were written."""
        parts = self.part_files()
        if not parts:
            table = schema().empty_table()
            return table.select(columns) if columns else table
        import numpy as np
        import pyarrow as pa

        wanted = columns if columns is None or "key" in columns else ["key", *columns]
        table = pa.concat_tables([_read_part(p, wanted) for p in parts])
        keys = table.column("key").to_pylist()
        first = dict(zip(reversed(keys), range(len(keys) - 1, -1, -1)))
        if len(first) < len(keys):
            table = table.take(pa.array(np.sort(np.fromiter(first.values(), dtype=np.int64))))
        return table if wanted is columns else table.select(columns)

    def remove_stale_parts(self) -> list[Path]:
        """Remove part files a killed run left under their dot-names (never renamed into place, so
        never read); call it only while holding the folder's lock. Returns what was removed."""
        stale = sorted(self.dir.glob(".part-*.tmp")) if self.dir.is_dir() else []
        for path in stale:
            path.unlink(missing_ok=True)
        return stale

    def keys(self) -> set[str]:
        return set(self.read(["key"]).column("key").to_pylist())

    def append(self, rows: Iterable[dict]) -> Path | None:
        """Write ``rows`` (from :func:`full_row`) as one new part file; returns its path."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        rows = list(rows)
        if not rows:
            return None
        self.dir.mkdir(parents=True, exist_ok=True)
        self._seq += 1
        name = f"part-{time.time_ns():020d}-{os.getpid()}-{self._seq:06d}.parquet"
        tmp = self.dir / f".{name}.tmp"
        try:
            pq.write_table(pa.Table.from_pylist(rows, schema=schema()), tmp)
            with open(tmp, "rb") as fh:  # on disk before it is visible: a crash leaves whole files only
                os.fsync(fh.fileno())
            os.replace(tmp, self.dir / name)
        except OSError as exc:  # a full disk, a folder gone read-only: say where, keep what was written
            tmp.unlink(missing_ok=True)
            raise ResultsWriteError(exc.errno, f"cannot write the study's rows into {str(self.dir)!r}: "
                                    f"{exc.strerror or exc}; the rows written before are kept (free the space "
                                    "and run the same command to resume)") from None
        return self.dir / name


def _read_part(path: Path, columns: list[str] | None):
    """One part file as a table of the schema (its ``columns``), old column names renamed;
    columns the file does not have are missing values, as ``read_table`` with a schema makes them."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        names = pq.read_schema(path).names
    except (OSError, pa.ArrowException) as exc:
        raise DesignError(f"{path} is not a Parquet file of this study ({str(exc).splitlines()[0]}); "
                          "move it out of results/") from None
    missing = sorted({"key", "design_json", "status"} - {RENAMED_COLUMNS.get(n, n) for n in names})
    if missing:  # another program's table would read as rows of nulls
        raise DesignError(f"{path} is not a part of a workbench study (it has no {', '.join(missing)} column); "
                          "move it out of results/")
    old = {o: n for o, n in RENAMED_COLUMNS.items() if o in names}
    if not old:
        return pq.read_table(path, columns=columns, schema=schema())
    table = pq.read_table(path).rename_columns([old.get(name, name) for name in names])
    target = schema()
    if columns:
        target = pa.schema([target.field(name) for name in columns])
    return pa.table([table.column(f.name).cast(f.type) if f.name in table.column_names else pa.nulls(len(table), f.type)
                     for f in target], schema=target)


def is_missing(value) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))

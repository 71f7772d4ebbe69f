"""Brick-pose CSV: one header row, one row per brick in build order (columns and conventions: docs/design.md, "Brick-pose CSV").

``brick_id,layer,index,x_m,y_m,z_m,qx,qy,qz,qw,yaw_deg,length_m,width_m,height_m``

``brick_id`` increases down the file: 0..N-1 for a design's poses; an as-built file lists the
placed bricks only, so its ids skip those that were not placed.

Floats are written with ``repr`` (the shortest text that parses back to the same double), so a
file read and written again is byte-identical. Extra columns are allowed and ignored on read.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from workbench.design.column import Column
from workbench.design.errors import check_path, check_type
from workbench.design.geometry import wrap_half_turn_rad, yaw_from_quaternion_xyzw
from workbench.io.atomic import atomic_write

POSE_COLUMNS = (
    "brick_id", "layer", "index", "x_m", "y_m", "z_m", "qx", "qy", "qz", "qw", "yaw_deg",
    "length_m", "width_m", "height_m",
)
_INT_COLUMNS = ("brick_id", "layer", "index")
#: A unit quaternion read from a file may be off by rounding, never by more.
_QUAT_NORM_TOLERANCE = 1e-6
_YAW_TOLERANCE_DEG = 1e-3


class CsvFormatError(ValueError):
    """A pose CSV is malformed; ``line`` is the 1-based line number of the first bad line."""

    def __init__(self, path, line: int, message: str):
        self.path, self.line = str(path), line
        super().__init__(f"{Path(path).name} line {line}: {message}")


@dataclass(frozen=True, eq=False)
class PoseTable:
    """The pose CSV's content as arrays, exactly as written.

    positions_m : (N, 3) float, world frame. quaternions_xyzw : (N, 4) float, scalar-last.
    yaw_deg : (N,) float, long-axis heading. dims_m : (N, 3) float, (length, width, height).
    """

    brick_id: np.ndarray
    layer: np.ndarray
    index: np.ndarray
    positions_m: np.ndarray
    quaternions_xyzw: np.ndarray
    yaw_deg: np.ndarray
    dims_m: np.ndarray

    def __len__(self) -> int:
        return len(self.brick_id)

    def to_column(self) -> Column:
        """A :class:`Column` of these poses: its whole brick the longest, every brick that wide
        and high (the half bricks of a running bond are only shorter)."""
        if not len(self):
            return Column(np.zeros((0, 3)), np.zeros(0), np.zeros(0, int), np.zeros(0, int), [0.1, 0.05, 0.025])
        longest = int(np.argmax(self.dims_m[:, 0]))
        dims = self.dims_m[longest]
        other = np.flatnonzero(np.any(self.dims_m[:, 1:] != dims[1:], axis=1))
        if len(other):
            raise ValueError(f"pose table: brick {int(self.brick_id[other[0]])} is {self.dims_m[other[0]].tolist()} m, "
                             f"brick {int(self.brick_id[longest])} {dims.tolist()} m; a column's bricks may differ "
                             "in length only (whole and half bricks), not in width or height")
        return Column(
            positions_m=self.positions_m,
            yaw_rad=np.deg2rad(self.yaw_deg),
            layer=self.layer,
            index=self.index,
            brick_dims_m=dims,
            lengths_m=self.dims_m[:, 0],
        )


def long_axis_yaw_deg(quaternions_xyzw) -> np.ndarray:
    """Heading of each brick's long (local x) axis, degrees in (-90, 90]."""
    return np.degrees(wrap_half_turn_rad(yaw_from_quaternion_xyzw(quaternions_xyzw)))


def pose_table(column: Column) -> PoseTable:
    n = len(column)
    return PoseTable(
        brick_id=np.arange(n),
        layer=column.layer,
        index=column.index,
        positions_m=column.positions_m,
        quaternions_xyzw=column.quaternions_xyzw(),
        yaw_deg=np.degrees(column.yaw_rad),
        dims_m=column.dims_m(),
    )


def format_poses_csv(table: PoseTable | Column) -> str:
    if isinstance(table, Column):
        table = pose_table(table)
    out = io.StringIO()
    out.write(",".join(POSE_COLUMNS) + "\n")
    r = repr
    for i in range(len(table)):
        p, q, d = table.positions_m[i].tolist(), table.quaternions_xyzw[i].tolist(), table.dims_m[i].tolist()
        out.write(
            f"{int(table.brick_id[i])},{int(table.layer[i])},{int(table.index[i])},"
            f"{r(p[0])},{r(p[1])},{r(p[2])},{r(q[0])},{r(q[1])},{r(q[2])},{r(q[3])},"
            f"{r(float(table.yaw_deg[i]))},{r(d[0])},{r(d[1])},{r(d[2])}\n"
        )
    return out.getvalue()


def _first_unreadable_row(table: PoseTable):
    """(row, message) of the first row that :func:`read_poses_csv` would refuse, or None.

    Same rules as the reader, checked on whole arrays, so that what is written reads back."""
    n = len(table)
    floats = {
        "x_m": table.positions_m[:, 0], "y_m": table.positions_m[:, 1], "z_m": table.positions_m[:, 2],
        "qx": table.quaternions_xyzw[:, 0], "qy": table.quaternions_xyzw[:, 1],
        "qz": table.quaternions_xyzw[:, 2], "qw": table.quaternions_xyzw[:, 3], "yaw_deg": table.yaw_deg,
        "length_m": table.dims_m[:, 0], "width_m": table.dims_m[:, 1], "height_m": table.dims_m[:, 2],
    }
    found = []  # (row, column order, message): the reader stops at the first row, then column

    def first(bad, order, message):
        rows = np.flatnonzero(bad)
        if len(rows):
            found.append((int(rows[0]), order, message(int(rows[0]))))

    ids, layer, index = (np.asarray(a) for a in (table.brick_id, table.layer, table.index))
    prev_id = np.concatenate([[-1], ids[:-1]]) if n else ids
    first(ids <= prev_id, 0, lambda i: f"brick_id {int(ids[i])} follows brick_id {int(prev_id[i])}; ids increase in build order")
    first(layer < 0, 1, lambda i: f"layer must be >= 0, got {int(layer[i])}")
    first(index < 0, 2, lambda i: f"index must be >= 0, got {int(index[i])}")
    for order, (name, values) in enumerate(floats.items(), start=3):
        values = np.asarray(values, dtype=float)
        first(~np.isfinite(values), order, lambda i, v=values, c=name: f"{c} must be finite, got {float(v[i])!r}")
    prev = np.concatenate([[0], layer[:-1]]) if n else layer
    first(layer < prev, 14, lambda i: f"layer {int(layer[i])} follows layer {int(prev[i])}; rows must be in build order")
    for order, name in enumerate(("length_m", "width_m", "height_m"), start=15):
        first(floats[name] <= 0, order, lambda i, c=name: f"{c} must be > 0, got {float(floats[c][i])!r}")
    if n:
        with np.errstate(invalid="ignore"):  # NaN rows are reported above
            norm = np.linalg.norm(table.quaternions_xyzw, axis=1)
            first(np.abs(norm - 1.0) > _QUAT_NORM_TOLERANCE, 18,
                  lambda i: f"quaternion (qx, qy, qz, qw) must have unit norm, has {norm[i]:.9g}")
            yaw_q = long_axis_yaw_deg(table.quaternions_xyzw)
            dyaw = (np.asarray(table.yaw_deg, dtype=float) - yaw_q + 90.0) % 180.0 - 90.0
            first(np.abs(dyaw) > _YAW_TOLERANCE_DEG, 19,
                  lambda i: f"yaw_deg {float(table.yaw_deg[i])!r} disagrees with the quaternion's yaw {yaw_q[i]:.6f}")
    return min(found)[::2] if found else None


def write_poses_csv(path, table: PoseTable | Column) -> Path:
    """Write a pose table (or a column) atomically.

    Raises :class:`CsvFormatError` (naming the line the row would take) for a row that
    :func:`read_poses_csv` would refuse, such as a NaN position: a pose file always reads back.
    """
    check_path("path", path, "a file path")
    check_type("table", table, (PoseTable, Column), "a Column (generate_column(design)) or a PoseTable")
    if isinstance(table, Column):
        table = pose_table(table)
    bad = _first_unreadable_row(table)
    if bad is not None:
        row, message = bad
        raise CsvFormatError(path, row + 2, f"cannot be written: {message}")
    return atomic_write(path, format_poses_csv(table))


def read_poses_csv(path) -> PoseTable:
    """Read and validate a pose CSV; raise :class:`CsvFormatError` at the first bad line."""
    check_path("path", path, "the path of a pose CSV")
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"pose file {str(path)!r} cannot be read: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"pose file {str(path)!r} is not UTF-8 text (byte {exc.object[exc.start]:#04x} at offset "
            f"{exc.start}); expected a UTF-8 CSV with the header {','.join(POSE_COLUMNS)}"
        ) from None
    rows = csv.reader(io.StringIO(text))
    try:
        header = next(rows)
    except StopIteration:
        raise CsvFormatError(path, 1, "file is empty; expected the header " + ",".join(POSE_COLUMNS)) from None
    missing = [c for c in POSE_COLUMNS if c not in header]
    if missing:
        raise CsvFormatError(path, 1, f"header lacks column {missing[0]!r}; expected {','.join(POSE_COLUMNS)}")
    col = {name: header.index(name) for name in POSE_COLUMNS}
    values: dict[str, list] = {name: [] for name in POSE_COLUMNS}
    prev_layer = 0
    for row in rows:
        line = rows.line_num
        if not row:
            continue
        if len(row) != len(header):
            raise CsvFormatError(path, line, f"has {len(row)} fields, the header has {len(header)}")
        parsed = {}
        for name in POSE_COLUMNS:
            raw = row[col[name]].strip()
            if name in _INT_COLUMNS:
                try:
                    v = int(raw, 10)
                except ValueError:
                    raise CsvFormatError(path, line, f"{name} must be an integer, got {raw!r}") from None
                if v < 0:
                    raise CsvFormatError(path, line, f"{name} must be >= 0, got {v}")
            else:
                try:
                    v = float(raw)
                except ValueError:
                    raise CsvFormatError(path, line, f"{name} must be a number, got {raw!r}") from None
                if not math.isfinite(v):
                    raise CsvFormatError(path, line, f"{name} must be finite, got {raw!r}")
            parsed[name] = v
        prev_id = values["brick_id"][-1] if values["brick_id"] else -1
        if parsed["brick_id"] <= prev_id:
            raise CsvFormatError(path, line, f"brick_id {parsed['brick_id']} follows brick_id {prev_id}; ids increase in build order")
        if parsed["layer"] < prev_layer:
            raise CsvFormatError(path, line, f"layer {parsed['layer']} follows layer {prev_layer}; rows must be in build order")
        prev_layer = parsed["layer"]
        for name in ("length_m", "width_m", "height_m"):
            if parsed[name] <= 0:
                raise CsvFormatError(path, line, f"{name} must be > 0, got {parsed[name]!r}")
        q = np.array([parsed["qx"], parsed["qy"], parsed["qz"], parsed["qw"]])
        if abs(np.linalg.norm(q) - 1.0) > _QUAT_NORM_TOLERANCE:
            raise CsvFormatError(path, line, f"quaternion (qx, qy, qz, qw) must have unit norm, has {np.linalg.norm(q):.9g}")
        yaw_q = float(long_axis_yaw_deg(q[None])[0])
        dyaw = (parsed["yaw_deg"] - yaw_q + 90.0) % 180.0 - 90.0
        if abs(dyaw) > _YAW_TOLERANCE_DEG:
            raise CsvFormatError(path, line, f"yaw_deg {parsed['yaw_deg']!r} disagrees with the quaternion's yaw {yaw_q:.6f}")
        for name, v in parsed.items():
            values[name].append(v)
    return PoseTable(
        brick_id=np.array(values["brick_id"], dtype=np.int64),
        layer=np.array(values["layer"], dtype=np.int64),
        index=np.array(values["index"], dtype=np.int64),
        positions_m=np.array([values["x_m"], values["y_m"], values["z_m"]], dtype=float).T.reshape(-1, 3),
        quaternions_xyzw=np.array([values["qx"], values["qy"], values["qz"], values["qw"]], dtype=float).T.reshape(-1, 4),
        yaw_deg=np.array(values["yaw_deg"], dtype=float),
        dims_m=np.array([values["length_m"], values["width_m"], values["height_m"]], dtype=float).T.reshape(-1, 3),
    )

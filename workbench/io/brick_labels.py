"""What every export calls a brick and a course, so one brick is the same object in GLB, OBJ, 3dm and IFC.

Scheme (docs/export.md): brick ``L{layer}_B{brick_id}``, e.g. ``L05_B042`` is brick 42 of the
pose CSV (build order) lying in layer 5. The layer number is zero-padded to at least two digits
and the brick id to at least three, wider when the column has more layers or bricks, so that
sorting by name in an outliner (Rhino, Blender, a BIM tree) is sorting in build order. A layer's
group node is ``L05``; its Rhino layer and glTF material are ``Course 05``.

Per-brick attributes are the pose CSV's keys with the CSV's values: ``brick_id`` (0..N-1),
``layer``, ``index`` (position within the layer) and ``yaw_deg`` (the long axis' heading about
+z in degrees, ``degrees(yaw_rad)``, exactly as the CSV writes it); a column with bricks of more
than one length (a running bond's half bricks) adds ``length_m``, the CSV's ``length_m``.
"""

from __future__ import annotations

import numpy as np

from workbench.design.column import Column

__all__ = ["brick_attributes", "brick_names", "course_names", "layer_names"]


def _digits(count: int, minimum: int) -> int:
    """Digits of the largest 0-based number below ``count``, at least ``minimum``."""
    return max(minimum, len(str(max(count - 1, 0))))


def layer_names(column: Column) -> tuple[str, ...]:
    """``("L00", "L01", ...)``: one per layer, 0 .. n_layers-1."""
    d = _digits(column.n_layers, 2)
    return tuple(f"L{k:0{d}d}" for k in range(column.n_layers))


def course_names(column: Column) -> tuple[str, ...]:
    """``("Course 00", ...)``: the human-readable layer names (Rhino layers, glTF materials)."""
    d = _digits(column.n_layers, 2)
    return tuple(f"Course {k:0{d}d}" for k in range(column.n_layers))


def brick_names(column: Column) -> tuple[str, ...]:
    """``L05_B042``-style names of all bricks, in build order (the CSV's row order)."""
    dl, db = _digits(column.n_layers, 2), _digits(len(column), 3)
    return tuple(f"L{k:0{dl}d}_B{i:0{db}d}" for i, k in enumerate(column.layer.tolist()))


def brick_attributes(column: Column) -> list[dict]:
    """One dict per brick (build order): brick_id, layer, index (int), yaw_deg (float), and
    length_m (float) when the column's bricks differ in length."""
    yaw_deg = np.degrees(column.yaw_rad).tolist()
    out = [
        {"brick_id": i, "layer": k, "index": j, "yaw_deg": y}
        for i, (k, j, y) in enumerate(zip(column.layer.tolist(), column.index.tolist(), yaw_deg))
    ]
    if not column.whole:
        for attrs, length in zip(out, column.lengths_m.tolist()):
            attrs["length_m"] = length
    return out

"""The whole column as one triangle mesh (GLB, STL, OBJ) for Rhino, Blender and Grasshopper."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from workbench.design.column import Column
from workbench.io.atomic import atomic_write

MESH_FORMATS = ("glb", "stl", "obj")

# Unit box: 8 corners (x, y, z in {-1/2, 1/2}) and 12 outward-facing triangles.
_BOX_CORNERS = np.array(
    [[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)], dtype=float
)
_BOX_FACES = np.array(
    [
        [0, 1, 3], [0, 3, 2],  # -x
        [4, 6, 7], [4, 7, 5],  # +x
        [0, 4, 5], [0, 5, 1],  # -y
        [2, 3, 7], [2, 7, 6],  # +y
        [0, 2, 6], [0, 6, 4],  # -z
        [1, 5, 7], [1, 7, 3],  # +z
    ],
    dtype=np.int64,
)


def layer_colors_rgba(layer, n_layers: int) -> np.ndarray:
    """(N, 4) uint8: a warm brick ramp from the bottom layer to the top one."""
    t = np.asarray(layer, dtype=float) / max(n_layers - 1, 1)
    low, high = np.array([150.0, 62.0, 38.0]), np.array([232.0, 170.0, 95.0])
    rgb = low[None, :] * (1 - t[:, None]) + high[None, :] * t[:, None]
    return np.concatenate([rgb, np.full((len(t), 1), 255.0)], axis=1).astype(np.uint8)


def column_box_arrays(column: Column):
    """Vertices (8N, 3) float metres, world frame, and faces (12N, 3) int of every brick."""
    n = len(column)
    local = _BOX_CORNERS * np.asarray(column.brick_dims_m)[None, :]
    c, s = np.cos(column.yaw_rad)[:, None], np.sin(column.yaw_rad)[:, None]
    v = np.empty((n, 8, 3))
    v[..., 0] = c * local[None, :, 0] - s * local[None, :, 1]
    v[..., 1] = s * local[None, :, 0] + c * local[None, :, 1]
    v[..., 2] = local[None, :, 2]
    v += column.positions_m[:, None, :]
    faces = _BOX_FACES[None, :, :] + 8 * np.arange(n)[:, None, None]
    return v.reshape(-1, 3), faces.reshape(-1, 3)


def column_mesh(column: Column, colors_rgba=None):
    """One ``trimesh.Trimesh`` of every brick, faces coloured by layer (or by ``colors_rgba``)."""
    import trimesh

    vertices, faces = column_box_arrays(column)
    if colors_rgba is None:
        colors_rgba = layer_colors_rgba(column.layer, column.n_layers)
    face_colors = np.repeat(np.asarray(colors_rgba, dtype=np.uint8), 12, axis=0)
    return trimesh.Trimesh(vertices=vertices, faces=faces, face_colors=face_colors, process=False)


def export_mesh(column: Column, path) -> Path:
    """Write the column mesh atomically; the format follows the suffix (.glb, .stl or .obj)."""
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in MESH_FORMATS:
        raise ValueError(f"mesh path must end in one of {', '.join('.' + f for f in MESH_FORMATS)}, got {path.name!r}")
    if len(column) == 0:
        raise ValueError("column has no bricks to export")
    data = column_mesh(column).export(file_type=fmt)
    return atomic_write(path, data)

"""The bricks as geometry, shared by every 3D export and the viewers: box corners and faces, each
brick's pose and the course colours.

A brick is a box centred on its brick frame: origin at the brick centre, x along the long axis,
z up; world frame z up, metres (the pose CSV's). The exports (:mod:`workbench.io.mesh`,
:mod:`workbench.io.rhino`, :mod:`workbench.io.ifc`) and the meshcat scene (``workbench.viz``)
draw the same boxes in the same colours from here.
"""

from __future__ import annotations

import numpy as np

from workbench.design.column import Column
from workbench.design.geometry import rotate_xy, yaw_to_pose_matrix

__all__ = ["BOX_FACES", "UNIT_BOX_CORNERS", "brick_transforms", "column_box_arrays", "layer_colors_rgba"]

#: (8, 3) float: the corners of the unit box, x, y, z in {-1/2, 1/2}.
UNIT_BOX_CORNERS = np.array(
    [[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)], dtype=float
)
#: (12, 3) int: the box's triangles, indices into :data:`UNIT_BOX_CORNERS`, facing outwards.
BOX_FACES = np.array(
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
    """(N, 4) uint8 sRGB: a warm brick ramp from the bottom layer to the top one."""
    t = np.asarray(layer, dtype=float) / max(n_layers - 1, 1)
    low, high = np.array([150.0, 62.0, 38.0]), np.array([232.0, 170.0, 95.0])
    rgb = low[None, :] * (1 - t[:, None]) + high[None, :] * t[:, None]
    return np.concatenate([rgb, np.full((len(t), 1), 255.0)], axis=1).astype(np.uint8)


def column_box_arrays(column: Column):
    """Vertices (8N, 3) float metres, world frame, and faces (12N, 3) int of every brick."""
    n = len(column)
    local = UNIT_BOX_CORNERS[None, :, :] * column.dims_m()[:, None, :]  # (N, 8, 3): half bricks are shorter
    v = np.empty((n, 8, 3))
    v[..., :2] = rotate_xy(local[..., :2], column.yaw_rad[:, None])
    v[..., 2] = local[..., 2]
    v += column.positions_m[:, None, :]
    faces = BOX_FACES[None, :, :] + 8 * np.arange(n)[:, None, None]
    return v.reshape(-1, 3), faces.reshape(-1, 3)


def brick_transforms(column: Column) -> np.ndarray:
    """(N, 4, 4) float: each brick's pose, brick frame -> world frame (z up, metres)."""
    return yaw_to_pose_matrix(column.positions_m, column.yaw_rad)

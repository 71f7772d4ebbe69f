"""A meshcat scene of a column: one merged mesh coloured by layer, flagged bricks in red.

The geometry is built with numpy (:func:`column_scene_arrays`, testable without meshcat) and sent
as a single ``TriangularMeshGeometry``: 300 separate boxes cost about 6x more to update than one
merged mesh (measured: docs/viz.md). Setting an object on the same path replaces it in place.
"""

from __future__ import annotations

import numpy as np

from workbench.design.column import Column
from workbench.io.brick_geometry import column_box_arrays, layer_colors_rgba

ROOT = "workbench"
BRICKS = f"{ROOT}/column/bricks"
GROUND = f"{ROOT}/ground"
ROBOT = f"{ROOT}/robot_site"
FLAGGED_RGB = (0.86, 0.08, 0.08)


def column_scene_arrays(column: Column, flagged=()):
    """Mesh arrays for meshcat.

    Returns vertices (8N, 3) float32 metres world frame, faces (12N, 3) uint32 and per-vertex
    colours (8N, 3) float32 in [0, 1]: a brick ramp by layer, ``flagged`` brick ids in red. Each
    box has one colour, so its 8 corners can be shared (flat shading draws the faces).
    """
    v, f = column_box_arrays(column)
    rgb = layer_colors_rgba(column.layer, column.n_layers)[:, :3].astype(np.float32) / 255.0
    flagged = np.asarray(list(flagged), dtype=np.int64)
    if flagged.size:
        rgb[flagged] = FLAGGED_RGB
    return v.astype(np.float32), f.astype(np.uint32), np.repeat(rgb, 8, axis=0)


def grid_segments(half_size_m: float = 1.0, spacing_m: float = 0.1) -> np.ndarray:
    """(3, 2k) float32 line-segment endpoints of a square ground grid on z = 0."""
    ticks = np.arange(-half_size_m, half_size_m + 1e-9, spacing_m)
    segs = []
    for t in ticks:
        segs += [(-half_size_m, t), (half_size_m, t), (t, -half_size_m), (t, half_size_m)]
    xy = np.asarray(segs, dtype=np.float32)
    return np.vstack([xy.T, np.zeros((1, len(xy)), np.float32)])


def circle_points(centre_xy, radius_m: float, n: int = 96, z_m: float = 0.001) -> np.ndarray:
    """(3, n) float32 points of a horizontal circle."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.vstack([centre_xy[0] + radius_m * np.cos(a), centre_xy[1] + radius_m * np.sin(a),
                      np.full(n, z_m)]).astype(np.float32)


class ColumnScene:
    """Draws and updates a column in a meshcat visualizer (anything with meshcat's path API)."""

    def __init__(self, vis):
        self.vis = vis
        self.n_bricks_shown = 0

    def setup(self, ground_half_size_m: float = 1.0, camera_distance_m: float = 0.9,
              target_height_m: float = 0.2) -> "ColumnScene":
        """Ground grid, no default grid, a camera looking at a column standing at the origin."""
        import meshcat.geometry as mg

        self.vis["/Grid"].set_property("visible", False)
        self.vis[GROUND].set_object(
            mg.LineSegments(mg.PointsGeometry(grid_segments(ground_half_size_m, 0.1)),
                            mg.LineBasicMaterial(color=0xB0B0B0))
        )
        import meshcat.transformations as tf

        d = camera_distance_m
        # The camera orbits /Cameras/default, lifted to the column's middle; its position is in
        # a y-up frame.
        self.vis["/Cameras/default"].set_transform(tf.translation_matrix([0.0, 0.0, target_height_m]))
        self.vis["/Cameras/default/rotated/<object>"].set_property("position", [0.8 * d, 0.5 * d, 0.8 * d])
        return self

    def show_column(self, column: Column, flagged=()) -> None:
        import meshcat.geometry as mg

        if len(column) == 0:
            self.vis[BRICKS].delete()
            self.n_bricks_shown = 0
            return
        v, f, c = column_scene_arrays(column, flagged)
        material = mg.MeshLambertMaterial(vertexColors=True, flatShading=True)
        self.vis[BRICKS].set_object(mg.TriangularMeshGeometry(v, f, color=c), material)
        self.n_bricks_shown = len(column)

    def show_robot_site(self, base_xy_m, reach_m: float, visible: bool = True) -> None:
        """The arm's base footprint (a disc) and its reach circle on the ground."""
        import meshcat.geometry as mg
        import meshcat.transformations as tf

        if not visible or base_xy_m is None:
            self.vis[ROBOT].delete()
            return
        base = self.vis[f"{ROBOT}/base"]
        base.set_object(mg.Cylinder(0.01, 0.1), mg.MeshLambertMaterial(color=0x4060A0, opacity=0.8))
        # meshcat cylinders stand along y: turn it upright.
        base.set_transform(tf.translation_matrix([base_xy_m[0], base_xy_m[1], 0.005]) @ tf.rotation_matrix(np.pi / 2, [1, 0, 0]))
        self.vis[f"{ROBOT}/reach"].set_object(
            mg.LineLoop(mg.PointsGeometry(circle_points(base_xy_m, reach_m)), mg.LineBasicMaterial(color=0x4060A0))
        )

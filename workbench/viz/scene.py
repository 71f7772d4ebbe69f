"""A meshcat scene of a column: one merged mesh coloured by layer, flagged bricks in red.

The geometry is built with numpy (:func:`column_scene_arrays`, testable without meshcat) and sent
as a single ``TriangularMeshGeometry``: 300 separate boxes cost about 6x more to update than one
merged mesh (measured: docs/viz.md). Setting an object on the same path replaces it in place.
"""

from __future__ import annotations

import functools
import threading

import numpy as np

from workbench.design.column import Column
from workbench.io.brick_geometry import column_box_arrays, layer_colors_rgba

ROOT = "workbench"
BRICKS = f"{ROOT}/column/bricks"
GROUND = f"{ROOT}/ground"
ROBOT = f"{ROOT}/robot_site"
JOINTS = f"{ROOT}/column/joints"
#: Thickness of a joint as drawn (m): the bed joint itself has none; this shows it between the
#: translucent bricks.
JOINT_THICKNESS_M = 0.003
#: The camera stands this many times the column's size (its height or plan, the larger) away:
#: the 17-layer presets (0.43 m) are seen from about 0.9 m, as before.
FRAME_DISTANCE_PER_SIZE = 2.1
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


def joint_scene_arrays(joints, rgb, thickness_m: float = JOINT_THICKNESS_M):
    """Mesh arrays of ``joints``, a list of (polygon (k, 2) float metres world frame, convex and
    counter-clockwise; z of its plane, metres), each a slab ``thickness_m`` thick around its
    plane in the colour of ``rgb`` (len(joints), 3): vertices (V, 3) float32, faces (F, 3)
    uint32, per-vertex colours (V, 3) float32."""
    verts, faces, colours = [], [], []
    base = 0
    for (poly, z), colour in zip(joints, rgb):
        poly = np.asarray(poly, float)
        k = len(poly)
        if k < 3:
            continue
        lo = np.column_stack([poly, np.full(k, z - thickness_m / 2)])
        hi = np.column_stack([poly, np.full(k, z + thickness_m / 2)])
        verts += [lo, hi]
        fan = np.array([[0, i, i + 1] for i in range(1, k - 1)])
        faces += [base + fan[:, ::-1], base + k + fan]  # bottom faces down, top faces up
        for i in range(k):  # the sides
            a, b = i, (i + 1) % k
            faces.append(base + np.array([[a, b, k + b], [a, k + b, k + a]]))
        colours.append(np.tile(np.asarray(colour, float), (2 * k, 1)))
        base += 2 * k
    if not verts:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32), np.zeros((0, 3), np.float32)
    return (np.vstack(verts).astype(np.float32), np.vstack(faces).astype(np.uint32),
            np.vstack(colours).astype(np.float32))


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


def _one_at_a_time(method):
    """Runs ``method`` under the scene's lock: meshcat talks over one ZeroMQ request socket,
    which two threads must not use at once (the designer draws from its widget callbacks and
    from the thread where its analysis lands; interleaved, the socket raises "Operation cannot
    be accomplished in current state")."""

    @functools.wraps(method)
    def locked(self, *args, **kwargs):
        with self._lock:
            return method(self, *args, **kwargs)

    return locked


class ColumnScene:
    """Draws and updates a column in a meshcat visualizer (anything with meshcat's path API).
    Safe to call from several threads: one drawing at a time."""

    def __init__(self, vis):
        self.vis = vis
        self.n_bricks_shown = 0
        self.framed_size_m = None  # the size the camera was last aimed for (None: not yet)
        self._lock = threading.RLock()

    @_one_at_a_time
    def setup(self, ground_half_size_m: float = 1.0, camera_distance_m: float = 0.9,
              target_height_m: float = 0.2) -> "ColumnScene":
        """Ground grid, no default grid, a camera looking at a column standing at the origin."""
        import meshcat.geometry as mg

        self.vis["/Grid"].set_property("visible", False)
        self.vis[GROUND].set_object(
            mg.LineSegments(mg.PointsGeometry(grid_segments(ground_half_size_m, 0.1)),
                            mg.LineBasicMaterial(color=0xB0B0B0))
        )
        self._aim(camera_distance_m, target_height_m)
        return self

    def _aim(self, distance_m: float, target_height_m: float, centre_xy=(0.0, 0.0)) -> None:
        import meshcat.transformations as tf

        d = distance_m
        # The camera orbits /Cameras/default, lifted to the column's middle; its position is in
        # a y-up frame.
        self.vis["/Cameras/default"].set_transform(tf.translation_matrix([centre_xy[0], centre_xy[1], target_height_m]))
        self.vis["/Cameras/default/rotated/<object>"].set_property("position", [0.8 * d, 0.5 * d, 0.8 * d])

    def _frame(self, column: Column) -> None:
        """Aim the camera at the whole column when it has outgrown the view (or shrunk far
        inside it): at its middle, from a distance proportional to its size."""
        lo, hi = column.positions_m.min(axis=0), column.positions_m.max(axis=0)
        size = max(float(hi[2] - lo[2]) + float(column.brick_dims_m[2]), float(np.max(hi[:2] - lo[:2])) +
                   float(column.brick_dims_m[0]), 0.2)
        framed = self.framed_size_m
        if framed is not None and 0.6 * framed <= size <= 1.25 * framed:
            return
        self.framed_size_m = size
        self._aim(FRAME_DISTANCE_PER_SIZE * size, 0.5 * (float(hi[2]) + float(lo[2])), 0.5 * (lo[:2] + hi[:2]))

    @_one_at_a_time
    def show_column(self, column: Column, flagged=()) -> None:
        import meshcat.geometry as mg

        self.vis[JOINTS].delete()
        if len(column) == 0:
            self.vis[BRICKS].delete()
            self.n_bricks_shown = 0
            return
        v, f, c = column_scene_arrays(column, flagged)
        material = mg.MeshLambertMaterial(vertexColors=True, flatShading=True)
        self.vis[BRICKS].set_object(mg.TriangularMeshGeometry(v, f, color=c), material)
        self.n_bricks_shown = len(column)
        self._frame(column)

    @_one_at_a_time
    def show_colours(self, column: Column, rgb, joints=(), joint_rgb=()) -> None:
        """The column in per-brick colours ``rgb`` (N, 3) in [0, 1]; with ``joints`` (see
        :func:`joint_scene_arrays`) the bricks turn translucent and the joints are drawn in
        ``joint_rgb``."""
        import meshcat.geometry as mg

        v, f, _ = column_scene_arrays(column)
        colours = np.repeat(np.asarray(rgb, np.float32), 8, axis=0)
        see_through = dict(transparent=True, opacity=0.45) if len(joints) else {}
        self.vis[BRICKS].set_object(mg.TriangularMeshGeometry(v, f, color=colours),
                                    mg.MeshLambertMaterial(vertexColors=True, flatShading=True, **see_through))
        self.show_joints(joints, joint_rgb)

    @_one_at_a_time
    def show_joints(self, joints=(), rgb=()) -> None:
        """Draw ``joints`` (:func:`joint_scene_arrays`) in ``rgb``, or remove them when empty."""
        import meshcat.geometry as mg

        v, f, c = joint_scene_arrays(joints, rgb)
        if not len(f):
            self.vis[JOINTS].delete()
            return
        self.vis[JOINTS].set_object(mg.TriangularMeshGeometry(v, f, color=c),
                                    mg.MeshLambertMaterial(vertexColors=True, flatShading=True))

    @_one_at_a_time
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

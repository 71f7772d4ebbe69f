"""A live meshcat view of a build: the robot from its URDF meshes, the bricks, a replayable recording.

The simulator feeds :meth:`BuildView.update` with plain poses (4x4 arrays, world frame): the URDF
frame of every robot link and the pose of every brick that moved. The view never talks to the
simulator, so the same view replays any recorded build. Live sends are throttled in wall time
(the simulation must not wait on the viewer); every frame is kept for the recording, which is
sent once at the end as a meshcat animation with play/scrub controls.
"""

from __future__ import annotations

import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from workbench.planning.kinematics import rpy_xyz_to_matrix

ROOT = "build"


@dataclass(frozen=True)
class LinkVisual:
    """One visual of a URDF link: mesh file, its pose in the link frame, scale and colour."""

    link: str
    mesh_path: Path
    origin: np.ndarray  # (4, 4) visual in link frame
    scale: tuple[float, float, float]
    rgba: tuple[float, float, float, float]


def _floats(text, default):
    return tuple(float(v) for v in text.split()) if text else default


def urdf_visuals(urdf_path) -> list[LinkVisual]:
    """Every mesh visual of a URDF (``package://`` and relative paths resolved beside the file)."""
    urdf_path = Path(urdf_path)
    root = ET.parse(urdf_path).getroot()
    materials = {}
    for mat in root.iter("material"):
        colour = mat.find("color")
        if mat.get("name") and colour is not None:
            materials[mat.get("name")] = _floats(colour.get("rgba"), (0.8, 0.8, 0.8, 1.0))
    out = []
    for link in root.findall("link"):
        for vis in link.findall("visual"):
            mesh = vis.find("geometry/mesh")
            if mesh is None:
                continue
            name = mesh.get("filename", "")
            rel = name.split("://", 1)[1] if "://" in name else name
            origin = vis.find("origin")
            o = rpy_xyz_to_matrix(_floats(origin.get("rpy") if origin is not None else None, (0, 0, 0)),
                                  _floats(origin.get("xyz") if origin is not None else None, (0, 0, 0)))
            mat = vis.find("material")
            rgba = (0.85, 0.85, 0.85, 1.0)
            if mat is not None:
                colour = mat.find("color")
                rgba = _floats(colour.get("rgba"), rgba) if colour is not None else materials.get(mat.get("name"), rgba)
            out.append(LinkVisual(link.get("name"), (urdf_path.parent / rel).resolve(), o,
                                  _floats(mesh.get("scale"), (1.0, 1.0, 1.0)), rgba))
    return out


def _rgb_int(rgba) -> int:
    r, g, b = (int(round(255 * float(c))) for c in rgba[:3])
    return (r << 16) + (g << 8) + b


class BuildView:
    """Robot links and bricks in meshcat, updated from poses, with a recording for replay.

    vis : a ``meshcat.Visualizer``. urdf_path : the robot's URDF (link poses arrive in world
    frame, so the robot's base pose is part of them). brick_dims_m : (length, width, height).
    max_live_hz : live sends per wall second at most (the recording keeps every frame).
    """

    def __init__(self, vis, urdf_path, brick_dims_m, *, max_live_hz: float = 20.0, record_fps: float = 20.0):
        self.vis = vis
        self.brick_dims_m = tuple(float(v) for v in brick_dims_m)
        self.max_live_hz = max_live_hz
        self.record_fps = record_fps
        self.visuals = urdf_visuals(urdf_path)
        self.links = sorted({v.link for v in self.visuals})
        self._bricks: set[int] = set()
        self._last_send = -np.inf
        self._pending: dict[str, np.ndarray] = {}
        self.frames: list[tuple[float, dict[str, np.ndarray]]] = []
        self._last_frame_t = -np.inf
        self._unrecorded: dict[str, np.ndarray] = {}
        self.live_sends = 0
        self.send_time_s = 0.0

    # ----- scene objects -----------------------------------------------------------------------
    def load_robot(self) -> "BuildView":
        import meshcat.geometry as mg
        import trimesh

        for i, v in enumerate(self.visuals):
            mesh = trimesh.load(v.mesh_path, force="mesh", process=False)
            verts = np.asarray(mesh.vertices) * np.asarray(v.scale)
            node = self.vis[f"{ROOT}/robot/{v.link}/visual_{i}"]
            node.set_object(mg.TriangularMeshGeometry(verts, np.asarray(mesh.faces)),
                            mg.MeshLambertMaterial(color=_rgb_int(v.rgba), flatShading=True))
            node.set_transform(v.origin)
        return self

    def add_box(self, name: str, size_m, pose, rgb: int = 0x555555, opacity: float = 1.0) -> None:
        """A static box (belt, table, target markers)."""
        import meshcat.geometry as mg

        node = self.vis[f"{ROOT}/static/{name}"]
        node.set_object(mg.Box(list(size_m)), mg.MeshLambertMaterial(color=rgb, opacity=opacity))
        node.set_transform(np.asarray(pose, dtype=float))

    def _brick_path(self, brick_id: int) -> str:
        return f"{ROOT}/bricks/{int(brick_id)}"

    def _ensure_brick(self, brick_id: int) -> None:
        if brick_id in self._bricks:
            return
        import meshcat.geometry as mg

        self.vis[self._brick_path(brick_id)].set_object(mg.Box(list(self.brick_dims_m)),
                                                        mg.MeshLambertMaterial(color=0xC8643C))
        self._bricks.add(brick_id)

    # ----- frames ------------------------------------------------------------------------------
    def update(self, time_s: float, link_poses: dict, brick_poses: dict | None = None, force: bool = False) -> None:
        """New poses at simulated time ``time_s``.

        link_poses : {link name: (4, 4) world pose of its URDF frame}.
        brick_poses : {brick id: (4, 4) world pose} for bricks that moved (or appeared).
        """
        transforms = {f"{ROOT}/robot/{name}": np.asarray(m, float) for name, m in link_poses.items()}
        for bid, m in (brick_poses or {}).items():
            self._ensure_brick(int(bid))
            transforms[self._brick_path(bid)] = np.asarray(m, float)
        # Poses between recorded frames fold into the next one, so no object misses its move.
        self._unrecorded.update(transforms)
        if time_s - self._last_frame_t >= 1.0 / self.record_fps - 1e-9 or force:
            self.frames.append((float(time_s), self._unrecorded))
            self._unrecorded = {}
            self._last_frame_t = time_s
        self._pending.update(transforms)
        now = time.perf_counter()
        if force or now - self._last_send >= 1.0 / self.max_live_hz:
            t0 = time.perf_counter()
            for path, m in self._pending.items():
                self.vis[path].set_transform(m)
            self.send_time_s += time.perf_counter() - t0
            self._pending.clear()
            self._last_send = now
            self.live_sends += 1

    def send_recording(self, play: bool = False) -> int:
        """Send every recorded frame as a meshcat animation (play, pause and scrub in the viewer's
        controls). Returns the number of frames."""
        from meshcat.animation import Animation

        if not self.frames:
            return 0
        anim = Animation(default_framerate=self.record_fps)
        t0 = self.frames[0][0]
        for t, transforms in self.frames:  # an object keeps its pose between its keyframes
            k = int(round((t - t0) * self.record_fps))
            with anim.at_frame(self.vis, k) as frame:
                for path, m in transforms.items():
                    frame[path].set_transform(m)
        self.vis.set_animation(anim, play=play)
        return len(self.frames)

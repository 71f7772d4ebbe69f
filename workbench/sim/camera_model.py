"""The depth camera's model, without a simulator: where it looks from, its OpenCV intrinsics
and pose, and the depth buffer's conversion to metres.

PyBullet renders with an OpenGL camera (y up, z backwards) and hands back a non-linear depth
buffer; perception wants z-depth in metres, an OpenCV ``K`` (pixel centres at col + 0.5,
row + 0.5) and an OpenCV ``cam2world`` (x right, y down, z forward). This module does those
conversions (``sim.camera`` renders). The renderers do not sample the same point of each pixel
(docs/simulation.md): the TinyRenderer samples pixel (col, row) at image coordinates
(col, row + 1), the EGL plugin at (col + 0.5, row + 0.5); ``intrinsics_K`` moves the principal
point to match.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["CameraSpec", "SAMPLE_OFFSET_PX", "depth_buffer_to_m", "intrinsics_K", "look_down_cam2world"]

# where each renderer samples pixel (col, row), relative to the pixel's top-left corner
SAMPLE_OFFSET_PX = {"tiny": (0.0, 1.0), "egl": (0.5, 0.5)}


@dataclass(frozen=True)
class CameraSpec:
    """A pinhole depth camera looking straight down, ``height_m`` above ``target_m`` and
    ``offset_xy_m`` (world x, y) to the side of it.

    The offset is along the image's diagonal, so that the camera sees a brick at the target
    from the side: whatever the brick's yaw, one of its long side faces is in view, and the
    depths across that face fix its direction to a fraction of a pixel. Straight above, a
    brick lying near the pixel axes shows no side face and its yaw rests on the outline, which
    resolves about a pixel over the brick's length (measured in the loop: up to 0.3 deg).
    fy_px is the focal length at the given resolution (the paper's camera: 618.62 px at
    640 x 480); depth_noise_m is the standard deviation of seeded Gaussian noise added to every
    depth reading.
    """

    target_m: tuple = (0.0, 0.0, 0.0)
    height_m: float = 0.45
    offset_xy_m: tuple = (0.07, 0.07)
    width_px: int = 640
    height_px: int = 480
    fy_px: float = 618.62
    near_m: float = 0.05
    far_m: float = 1.5
    depth_noise_m: float = 0.0005
    renderer: str = "auto"  # "auto": whatever the world loaded (EGL if it could, else tiny)

    @property
    def fov_deg(self) -> float:
        return float(np.rad2deg(2.0 * np.arctan(self.height_px / 2.0 / self.fy_px)))


def depth_buffer_to_m(depth_buffer, near_m: float, far_m: float) -> np.ndarray:
    """OpenGL depth buffer values d in [0, 1] -> z-depth in metres (d = 1 is no hit: NaN)."""
    d = np.asarray(depth_buffer, dtype=float)
    z = far_m * near_m / (far_m - (far_m - near_m) * d)
    return np.where(d >= 1.0, np.nan, z)


def intrinsics_K(spec: CameraSpec, renderer: str | None = None) -> np.ndarray:
    """(3, 3) OpenCV intrinsics matching what the renderer actually samples.

    The projection is symmetric about the image middle; a pixel sampled at image coordinates
    (col + ox, row + oy) is read back by perception at (col + 0.5, row + 0.5), so the principal
    point moves by (0.5 - ox, 0.5 - oy).
    """
    ox, oy = SAMPLE_OFFSET_PX[renderer or spec.renderer]
    f = float(spec.fy_px)
    cx = spec.width_px / 2.0 + (0.5 - ox)
    cy = spec.height_px / 2.0 + (0.5 - oy)
    return np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])


def look_down_cam2world(target_m, height_m: float, offset_xy_m=(0.0, 0.0)) -> np.ndarray:
    """(4, 4) OpenCV camera pose ``height_m`` above target_m and ``offset_xy_m`` beside it,
    looking straight down: image right = world +x, image down = world -y, optical axis =
    world -z."""
    cam2world = np.eye(4)
    cam2world[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
    cam2world[:3, 3] = np.asarray(target_m, dtype=float) + np.array([*offset_xy_m, height_m])
    return cam2world

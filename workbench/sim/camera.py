"""A depth camera in the PyBullet world: rendering, depth in metres (the camera's model and
the conversions to what perception wants: ``sim.camera_model``).

A frame can be read out of a window of the sensor (an AOI, as industrial depth cameras offer):
the window is rendered through the matching off-centre frustum, so its pixels are the same
as the full frame's there, at a fraction of the rendering cost, and its ``K`` is the sensor's
shifted to the window.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ._pybullet import p, quiet_c_output
from .camera_model import SAMPLE_OFFSET_PX, CameraSpec, depth_buffer_to_m, intrinsics_K, look_down_cam2world

__all__ = ["DepthFrame", "DepthCamera", "window_around"]


@dataclass(frozen=True)
class DepthFrame:
    """One rendered frame: depth_m (H, W) z-depth in metres (NaN = no reading), K (3, 3) of
    these pixels, cam2world (4, 4) OpenCV, time_s the simulated time of capture, render_time_s
    wall seconds, window_px the sensor window read out (row_start, row_stop, col_start,
    col_stop), the whole sensor when the frame is full."""

    depth_m: np.ndarray
    K: np.ndarray
    cam2world: np.ndarray
    time_s: float
    render_time_s: float
    window_px: tuple = (0, 0, 0, 0)


class DepthCamera:
    """Renders depth frames of a ``SimWorld`` from a fixed pose. The camera has no body: it
    neither casts shadows nor collides with the arm."""

    def __init__(self, world, spec: CameraSpec, seed: int = 0):
        renderer = world.renderer if spec.renderer == "auto" else spec.renderer
        if renderer not in SAMPLE_OFFSET_PX:
            raise ValueError(f"renderer must be 'auto' or one of {sorted(SAMPLE_OFFSET_PX)}")
        if renderer == "egl" and world.renderer != "egl":
            raise ValueError("an EGL camera needs a SimWorld created with renderer='egl'")
        self.renderer = renderer
        self.world = world
        self.spec = spec
        self.rng = np.random.default_rng(seed)
        self.cam2world = look_down_cam2world(spec.target_m, spec.height_m, spec.offset_xy_m)
        self.K = intrinsics_K(spec, renderer)
        eye = self.cam2world[:3, 3]
        # OpenGL up = OpenCV -y, expressed in the world
        up = -self.cam2world[:3, 1]
        below = eye - np.array([0.0, 0.0, spec.height_m])
        self._view = p.computeViewMatrix(eye.tolist(), below.tolist(), up.tolist())
        self._renderer = p.ER_BULLET_HARDWARE_OPENGL if renderer == "egl" else p.ER_TINY_RENDERER
        self.full_window_px = (0, spec.height_px, 0, spec.width_px)

    def capture(self, blank: bool = False, window_px=None) -> DepthFrame:
        """Render one frame, of the sensor window (row_start, row_stop, col_start, col_stop)
        when given; ``blank=True`` returns a frame with no readings (fault injection)."""
        spec = self.spec
        r0, r1, c0, c1 = window = self._checked_window(window_px)
        start = time.perf_counter()
        # the frustum of the window: the sensor's, cut at the window's edges on the near plane
        top = spec.near_m * spec.height_px / 2.0 / spec.fy_px
        right = top * spec.width_px / spec.height_px
        projection = p.computeProjectionMatrix(
            -right + 2.0 * right * c0 / spec.width_px, -right + 2.0 * right * c1 / spec.width_px,
            top - 2.0 * top * r1 / spec.height_px, top - 2.0 * top * r0 / spec.height_px, spec.near_m, spec.far_m,
        )
        def render():
            return p.getCameraImage(c1 - c0, r1 - r0, self._view, projection, renderer=self._renderer,
                                    flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=self.world.client)

        if self._renderer == p.ER_BULLET_HARDWARE_OPENGL:
            # Mesa prints "ven = Mesa/X.org" to the process' stdout (a notebook's stderr) from one
            # of the first EGL frames: they are drawn with C output silenced (some microseconds).
            with quiet_c_output():
                _, _, _, depth_buffer, _ = render()
        else:
            _, _, _, depth_buffer, _ = render()
        depth = depth_buffer_to_m(np.reshape(depth_buffer, (r1 - r0, c1 - c0)), spec.near_m, spec.far_m)
        if spec.depth_noise_m > 0:
            depth = depth + self.rng.normal(0.0, spec.depth_noise_m, depth.shape)
        if blank:
            depth = np.full_like(depth, np.nan)
        render_time = time.perf_counter() - start
        K = self.K.copy()
        K[0, 2] -= c0
        K[1, 2] -= r0
        return DepthFrame(depth, K, self.cam2world.copy(), self.world.sim_time_s, render_time, window)

    def _checked_window(self, window_px) -> tuple:
        if window_px is None:
            return self.full_window_px
        r0, r1, c0, c1 = (int(v) for v in window_px)
        if not (0 <= r0 < r1 <= self.spec.height_px and 0 <= c0 < c1 <= self.spec.width_px):
            raise ValueError(
                f"window_px must be (row_start, row_stop, col_start, col_stop) with 0 <= row_start < row_stop <= "
                f"{self.spec.height_px} and 0 <= col_start < col_stop <= {self.spec.width_px}, got {tuple(window_px)}"
            )
        return (r0, r1, c0, c1)


def window_around(camera: DepthCamera, point_m, half_size_m: float | None):
    """(row_start, row_stop, col_start, col_stop) of the image square covering half_size_m
    around a point on the belt (where a stopped brick lies), or None for the whole image."""
    if half_size_m is None:
        return None
    world2cam = np.linalg.inv(camera.cam2world)
    centre = world2cam[:3, :3] @ np.asarray(point_m, dtype=float) + world2cam[:3, 3]
    K = camera.K
    u = K[0, 0] * centre[0] / centre[2] + K[0, 2]
    v = K[1, 1] * centre[1] / centre[2] + K[1, 2]
    # the brick top is 0.025 m nearer than the belt: use the nearer depth, the larger square
    half_px = K[0, 0] * half_size_m / (centre[2] - 0.03)
    h, w = camera.spec.height_px, camera.spec.width_px
    r0, r1 = int(max(0, np.floor(v - half_px))), int(min(h, np.ceil(v + half_px)))
    c0, c1 = int(max(0, np.floor(u - half_px))), int(min(w, np.ceil(u + half_px)))
    return (r0, r1, c0, c1)

"""Pinhole camera model: intrinsics, pose checks, projection and back-projection.

Conventions (OpenCV): the camera frame has x right, y down, z forward (along the optical axis).
Pixel (row r, col c) has its centre at image coordinates ``u = c + 0.5``, ``v = r + 0.5``, so a
camera whose optical axis passes through the middle of a ``W x H`` image has ``cx = W / 2``,
``cy = H / 2``. Depth images hold the *z-depth* (distance along the optical axis), not the range
along the ray. Renderer-specific pixel offsets belong in ``K`` (shift ``cx``/``cy``), not here.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "intrinsics",
    "check_intrinsics",
    "check_pose",
    "look_at_cam2world",
    "normalised_coords",
    "pixel_rays_cam",
    "backproject_pixels",
    "backproject_depth",
    "project_points",
    "transform_points",
]

_POSE_TOL = 1e-6
_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])
_EYE3 = np.eye(3)


def intrinsics(width_px: int, height_px: int, fx_px: float, fy_px: float | None = None,
               cx_px: float | None = None, cy_px: float | None = None) -> np.ndarray:
    """Build a 3x3 intrinsics matrix.

    Parameters
    ----------
    width_px, height_px : int
        Image size; used only to default the principal point to the image middle.
    fx_px, fy_px : float
        Focal lengths in pixels (``fy_px`` defaults to ``fx_px``).
    cx_px, cy_px : float, optional
        Principal point in pixels, OpenCV convention (pixel centres at ``col + 0.5``);
        defaults ``width_px / 2`` and ``height_px / 2``.

    Returns
    -------
    K : (3, 3) float
    """
    if int(width_px) <= 0 or int(height_px) <= 0:
        raise ValueError(f"width_px and height_px must be positive, got {width_px}x{height_px}")
    fy_px = fx_px if fy_px is None else fy_px
    cx_px = width_px / 2.0 if cx_px is None else cx_px
    cy_px = height_px / 2.0 if cy_px is None else cy_px
    K = np.array([[fx_px, 0.0, cx_px], [0.0, fy_px, cy_px], [0.0, 0.0, 1.0]], dtype=float)
    return check_intrinsics(K)


def check_intrinsics(K) -> np.ndarray:
    """Validate an intrinsics matrix and return it as a (3, 3) float array.

    Accepts skew (``K[0, 1]``); requires ``fx, fy > 0``, ``K[1, 0] == 0`` and the last row
    ``(0, 0, 1)``.
    """
    K = np.asarray(K, dtype=float)
    if K.shape != (3, 3):
        raise ValueError(f"K must have shape (3, 3), got {K.shape}")
    k = K.tolist()  # plain floats: these checks run on every estimate
    if not all(np.isfinite(v) for row in k for v in row):
        raise ValueError("K must be finite")
    if not (k[0][0] > 0 and k[1][1] > 0):
        raise ValueError(f"K focal lengths must be > 0, got fx={k[0][0]}, fy={k[1][1]}")
    if k[1][0] != 0 or k[2] != [0.0, 0.0, 1.0]:
        raise ValueError("K must be upper triangular with last row (0, 0, 1) (OpenCV convention)")
    return K


def check_pose(a2b, name: str = "cam2world") -> np.ndarray:
    """Validate a 4x4 rigid transform (rotation orthonormal, det +1, last row (0, 0, 0, 1))."""
    T = np.asarray(a2b, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"{name} must have shape (4, 4), got {T.shape}")
    if not np.isfinite(T).all():
        raise ValueError(f"{name} must be finite")
    if np.abs(T[3] - _LAST_ROW).max() > _POSE_TOL:
        raise ValueError(f"{name} last row must be (0, 0, 0, 1), got {T[3]}")
    R = T[:3, :3]
    (a, b, c), (d, e, f), (g, h, i) = R.tolist()
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)  # np.cross costs more
    if np.abs(R.T @ R - _EYE3).max() > _POSE_TOL or det < 0:
        raise ValueError(f"{name} rotation must be orthonormal with det +1")
    return T


def look_at_cam2world(eye_m, target_m, up_hint=(0.0, 1.0, 0.0)) -> np.ndarray:
    """Camera pose looking from ``eye_m`` at ``target_m`` (OpenCV camera axes).

    Parameters
    ----------
    eye_m, target_m : (3,) float, metres, world frame
    up_hint : (3,) float
        World direction that should appear towards the *top* of the image (camera -y). The
        default, world +y, makes a straight-down camera see the belt like a map: world +x to
        the right, world +y up the image.

    Returns
    -------
    cam2world : (4, 4) float
    """
    eye = np.asarray(eye_m, dtype=float)
    z = np.asarray(target_m, dtype=float) - eye
    if not np.linalg.norm(z) > 0:
        raise ValueError("eye_m and target_m must differ")
    z /= np.linalg.norm(z)
    up = np.asarray(up_hint, dtype=float)
    y = -(up - np.dot(up, z) * z)
    if np.linalg.norm(y) < 1e-9:
        raise ValueError("up_hint must not be parallel to the viewing direction")
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def normalised_coords(rows, cols, K):
    """Normalised image coordinates ``(x, y)`` of pixel centres: the camera-frame ray through
    pixel ``(row, col)`` is ``(x, y, 1)``.

    Parameters
    ----------
    rows, cols : (n,) int or float
        Pixel indices (centre at ``+0.5``).
    K : (3, 3) float

    Returns
    -------
    x, y : (n,) float
    """
    fx, s, cx = K[0]
    fy, cy = K[1, 1], K[1, 2]
    y = (np.asarray(rows) - (cy - 0.5)) / fy
    x = np.asarray(cols) - (cx - 0.5)
    if s != 0:
        x = x - s * y
    return x / fx, y


def pixel_rays_cam(rows, cols, K) -> np.ndarray:
    """Rays through pixel centres, scaled to unit z-depth.

    Parameters
    ----------
    rows, cols : (n,) int or float
        Pixel indices (centre at ``+0.5``).
    K : (3, 3) float

    Returns
    -------
    rays : (n, 3) float, camera frame, ``rays[:, 2] == 1``
    """
    x, y = normalised_coords(rows, cols, K)
    return np.stack([x, y, np.ones_like(x)], axis=-1)


def backproject_pixels(rows, cols, z_m, K) -> np.ndarray:
    """Back-project pixels with z-depths into camera-frame points.

    Returns
    -------
    points : (n, 3) float, metres, camera frame
    """
    return pixel_rays_cam(rows, cols, K) * np.asarray(z_m, dtype=float)[:, None]


def backproject_depth(depth_m, K, mask=None):
    """Back-project every valid pixel of a z-depth image.

    Parameters
    ----------
    depth_m : (H, W) float
        z-depth in metres; NaN, inf and values <= 0 mean "no reading".
    K : (3, 3) float
    mask : (H, W) bool, optional
        Restrict to these pixels.

    Returns
    -------
    points : (n, 3) float, metres, camera frame
    rows, cols : (n,) int
        Pixel index of each point.
    """
    depth = np.asarray(depth_m)
    K = check_intrinsics(K)
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(depth) & (depth > 0)
    if mask is not None:
        valid &= np.asarray(mask, dtype=bool)
    rows, cols = np.nonzero(valid)
    return backproject_pixels(rows, cols, depth[rows, cols], K), rows, cols


def project_points(points_cam_m, K) -> np.ndarray:
    """Project camera-frame points to image coordinates ``(u, v)`` (pixel centre at +0.5).

    Returns
    -------
    uv : (n, 2) float, pixels
    """
    p = np.asarray(points_cam_m, dtype=float)
    uvw = p @ np.asarray(K, dtype=float).T
    return uvw[:, :2] / uvw[:, 2:3]


def transform_points(a2b, points_a) -> np.ndarray:
    """Apply a 4x4 transform to (n, 3) points given in frame a; returns (n, 3) in frame b."""
    T = np.asarray(a2b, dtype=float)
    return np.asarray(points_a, dtype=float) @ T[:3, :3].T + T[:3, 3]

"""Analytic depth images of bricks on a belt, for tests and benchmarks (no simulator).

Depth is rendered exactly: every pixel-centre ray is intersected with the belt plane and with each
box (slab method), and the nearest hit's z-depth is kept. Sensor effects are applied afterwards by
:func:`apply_noise`, each seeded: Gaussian depth noise, quantisation, dropouts and mixed
("flying") pixels at depth edges.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.design.geometry import yaw_to_pose_matrix

from .camera import check_intrinsics, check_pose, intrinsics, look_at_cam2world

__all__ = [
    "PAPER_FX_PX",
    "BRICK_DIMS_M",
    "DepthNoise",
    "BrickScene",
    "brick2world",
    "render_depth",
    "apply_noise",
    "camera_above",
    "random_brick_scene",
]

#: Focal length of the paper's 640x480 depth camera.
PAPER_FX_PX = 618.62
#: The paper's brick (length, width, height).
BRICK_DIMS_M = (0.10, 0.05, 0.025)


@dataclass(frozen=True)
class DepthNoise:
    """Sensor model applied to a clean depth image, in this order: flying pixels, Gaussian
    noise, quantisation, dropouts.

    Attributes
    ----------
    sigma_m : float
        Standard deviation of additive Gaussian z-depth noise.
    dropout_fraction : float in [0, 1)
        Share of pixels, chosen uniformly, that return no reading.
    quantisation_m : float
        Depth step (0 = none); depths are rounded to multiples of it.
    flying_fraction : float in [0, 1]
        Share of depth-edge pixels turned into mixed pixels, whose depth is a random blend of
        their own and their most different 4-neighbour's depth.
    edge_threshold_m : float
        Depth jump between 4-neighbours that makes a depth edge.
    dropout_value : float
        What a dropout reads as (NaN, or 0 as many drivers write).
    """

    sigma_m: float = 0.0
    dropout_fraction: float = 0.0
    quantisation_m: float = 0.0
    flying_fraction: float = 0.0
    edge_threshold_m: float = 0.005
    dropout_value: float = float("nan")

    def __post_init__(self):
        for name in ("sigma_m", "quantisation_m", "edge_threshold_m"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")
        if not 0.0 <= self.dropout_fraction < 1.0:
            raise ValueError(f"dropout_fraction must be in [0, 1), got {self.dropout_fraction}")
        if not 0.0 <= self.flying_fraction <= 1.0:
            raise ValueError(f"flying_fraction must be in [0, 1], got {self.flying_fraction}")
        if not (np.isnan(self.dropout_value) or self.dropout_value == 0.0):
            raise ValueError(f"dropout_value must be NaN or 0, got {self.dropout_value}")


@dataclass(frozen=True)
class BrickScene:
    """One analytic view of a brick lying flat on a belt.

    Attributes
    ----------
    depth_m : (H, W) float
        Clean z-depth image (NaN where a ray hits nothing).
    K : (3, 3) float
    cam2world : (4, 4) float
    position_m : (3,) float
        True brick centre, world frame.
    yaw_deg : float
        True yaw of the long axis about world z, in (-90, 90].
    brick_dims_m : (3,) float
        (length, width, height).
    belt_z_m : float
        Height of the belt's top surface (world z).
    """

    depth_m: np.ndarray
    K: np.ndarray
    cam2world: np.ndarray
    position_m: np.ndarray
    yaw_deg: float
    brick_dims_m: tuple
    belt_z_m: float


def brick2world(position_m, yaw_deg: float) -> np.ndarray:
    """4x4 pose of a brick centred at ``position_m`` with its long (box x) axis at ``yaw_deg``."""
    return yaw_to_pose_matrix(position_m, np.deg2rad(yaw_deg))


def _camera_rays_world(K, shape, cam2world):
    H, W = shape
    v, u = np.mgrid[0:H, 0:W].astype(float) + 0.5
    Kinv = np.linalg.inv(K)
    d_cam = np.stack([u, v, np.ones_like(u)], axis=-1) @ Kinv.T  # z component == 1
    return d_cam @ cam2world[:3, :3].T, cam2world[:3, 3]


def render_depth(K, shape, cam2world, boxes=(), belt_z_m: float | None = 0.0) -> np.ndarray:
    """Exact z-depth image of boxes above a horizontal belt plane.

    Parameters
    ----------
    K : (3, 3) float
    shape : (H, W)
    cam2world : (4, 4) float
    boxes : sequence of (box2world (4, 4), dims_m (3,))
        Boxes centred on their frame origin, ``dims_m`` along the box x, y, z axes.
    belt_z_m : float or None
        Height of the belt plane ``z = belt_z_m`` (world), or None for no belt.

    Returns
    -------
    depth_m : (H, W) float
        z-depth in metres, NaN where the ray hits nothing in front of the camera.
    """
    K = check_intrinsics(K)
    cam2world = check_pose(cam2world)
    d_world, origin = _camera_rays_world(K, shape, cam2world)
    # With the camera-frame ray scaled to unit z, the ray parameter *is* the z-depth.
    depth = np.full(tuple(shape), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        if belt_z_m is not None:
            t = (belt_z_m - origin[2]) / d_world[..., 2]
            depth = np.where(t > 0, np.minimum(depth, t), depth)
        for box2world, dims in boxes:
            box2world = check_pose(box2world, "box2world")
            half = 0.5 * np.asarray(dims, dtype=float)
            R = box2world[:3, :3]
            o_b = R.T @ (origin - box2world[:3, 3])
            d_b = d_world @ R  # world -> box frame: R^T d, row-wise
            t1 = (-half - o_b) / d_b
            t2 = (half - o_b) / d_b
            t_near = np.nanmax(np.minimum(t1, t2), axis=-1)
            t_far = np.nanmin(np.maximum(t1, t2), axis=-1)
            hit = (t_far >= t_near) & (t_near > 0)
            depth = np.where(hit, np.minimum(depth, t_near), depth)
    depth[~np.isfinite(depth)] = np.nan
    return depth


def _flying_pixels(depth, noise: DepthNoise, rng) -> np.ndarray:
    H, W = depth.shape
    padded = np.pad(depth, 1, constant_values=np.nan)
    neighbours = np.stack([padded[:-2, 1:-1], padded[2:, 1:-1],
                           padded[1:-1, :-2], padded[1:-1, 2:]])
    with np.errstate(invalid="ignore"):
        jump = np.abs(neighbours - depth)
        jump = np.where(np.isfinite(jump), jump, -1.0)
    k = np.argmax(jump, axis=0)
    biggest = np.take_along_axis(jump, k[None], axis=0)[0]
    edge = biggest > noise.edge_threshold_m
    chosen = edge & (rng.random((H, W)) < noise.flying_fraction)
    other = np.take_along_axis(neighbours, k[None], axis=0)[0]
    t = rng.random((H, W))
    out = depth.copy()
    out[chosen] = t[chosen] * depth[chosen] + (1.0 - t[chosen]) * other[chosen]
    return out


def apply_noise(depth_m, noise: DepthNoise, rng) -> np.ndarray:
    """Apply a :class:`DepthNoise` model to a clean depth image.

    Parameters
    ----------
    depth_m : (H, W) float
    noise : DepthNoise
    rng : numpy.random.Generator or int
        Seed or generator; the same seed gives the same image.

    Returns
    -------
    noisy_depth_m : (H, W) float
    """
    rng = np.random.default_rng(rng)
    out = np.array(depth_m, dtype=float, copy=True)
    if noise.flying_fraction > 0:
        out = _flying_pixels(out, noise, rng)
    if noise.sigma_m > 0:
        out += rng.normal(0.0, noise.sigma_m, out.shape)
    if noise.quantisation_m > 0:
        out = np.round(out / noise.quantisation_m) * noise.quantisation_m
    if noise.dropout_fraction > 0:
        out[rng.random(out.shape) < noise.dropout_fraction] = noise.dropout_value
    with np.errstate(invalid="ignore"):
        out[out <= 0] = noise.dropout_value
    return out


def camera_above(target_m, height_m: float, tilt_deg: float = 0.0, tilt_azimuth_deg: float = 0.0,
                 ) -> np.ndarray:
    """``cam2world`` of a camera looking at ``target_m``, ``height_m`` above it, tilted.

    The camera sits on a cone around the vertical through ``target_m``: ``tilt_deg`` from
    straight down, leaning towards ``tilt_azimuth_deg`` (about world z). At tilt 0, image right
    is world +x and image up is world +y.
    """
    if not 0.0 <= tilt_deg < 80.0:
        raise ValueError(f"tilt_deg must be in [0, 80), got {tilt_deg}")
    if not height_m > 0:
        raise ValueError(f"height_m must be > 0, got {height_m}")
    target = np.asarray(target_m, dtype=float)
    t, a = np.deg2rad(tilt_deg), np.deg2rad(tilt_azimuth_deg)
    offset = height_m * np.array([np.tan(t) * np.cos(a), np.tan(t) * np.sin(a), 1.0])
    return look_at_cam2world(target + offset, target, up_hint=(0.0, 1.0, 0.0))


def random_brick_scene(rng, width_px: int = 640, height_px: int = 480,
                       fx_px: float | None = None, brick_dims_m=BRICK_DIMS_M,
                       camera_height_m=(0.5, 0.7), tilt_deg=(0.0, 0.0), belt_z_m: float = 0.0,
                       margin_px: float = 12.0) -> BrickScene:
    """A brick at a random position and yaw, fully in view of a camera above the belt.

    Parameters
    ----------
    rng : numpy.random.Generator or int
    width_px, height_px : int
        Image size; ``fx_px`` defaults to the paper's 618.62 px scaled by ``width_px / 640``.
    camera_height_m, tilt_deg : (lo, hi)
        Ranges sampled uniformly: camera height above the belt, and tilt from straight down
        (in a random azimuth).
    margin_px : float
        The brick's image (all 8 corners) stays at least this far from the border.

    Returns
    -------
    BrickScene
    """
    rng = np.random.default_rng(rng)
    fx = PAPER_FX_PX * width_px / 640.0 if fx_px is None else float(fx_px)
    K = intrinsics(width_px, height_px, fx)
    l, w, h = (float(x) for x in brick_dims_m)
    for _ in range(1000):
        cam_h = rng.uniform(*camera_height_m)
        cam2world = camera_above((0.0, 0.0, belt_z_m), cam_h, rng.uniform(*tilt_deg),
                                 rng.uniform(-180.0, 180.0))
        # Sample the centre where the belt is seen, then reject poses that leave the frame.
        u, v = rng.uniform(0, width_px), rng.uniform(0, height_px)
        ray = cam2world[:3, :3] @ np.linalg.solve(K, [u, v, 1.0])
        o = cam2world[:3, 3]
        t = (belt_z_m + h / 2 - o[2]) / ray[2]
        centre = o + t * ray
        yaw = rng.uniform(-90.0, 90.0)
        b2w = brick2world(centre, yaw)
        corners = np.array([[sx * l / 2, sy * w / 2, sz * h / 2, 1.0]
                            for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        cam = (corners @ b2w.T) @ np.linalg.inv(cam2world).T
        uv = cam[:, :2] / cam[:, 2:3] * [K[0, 0], K[1, 1]] + K[:2, 2]
        if (np.all(uv >= margin_px) and np.all(uv[:, 0] <= width_px - margin_px)
                and np.all(uv[:, 1] <= height_px - margin_px)):
            break
    else:  # pragma: no cover - only with absurd margins
        raise ValueError("could not place the brick in view; reduce margin_px")
    if yaw <= -90.0:
        yaw += 180.0
    depth = render_depth(K, (height_px, width_px), cam2world, [(b2w, (l, w, h))], belt_z_m)
    return BrickScene(depth, K, cam2world, centre, float(yaw), (l, w, h), float(belt_z_m))

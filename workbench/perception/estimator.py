"""Brick pose from one depth image: the public entry point of ``workbench.perception``.

Pipeline (each stage timed):

1. **filter**: region of interest, then the largest connected region raised above the belt by
   about the brick height (:func:`~workbench.perception.filters.raised_component`); optionally
   statistical outlier removal;
2. **backproject**: the region's pixels through the pinhole model into camera-frame points,
   held as three coordinate rows (3, n);
3. **plane_fit**: the top face by MLESAC (or MSAC/RANSAC) with the normal constrained near world
   +z, refined by least squares on the inliers;
4. **rectangle**: the inliers projected onto the plane (by default each inlier *pixel's ray* is
   intersected with the fitted plane, which removes depth noise from the outline; ``"orthogonal"``
   drops the points onto the plane instead), convex hull, minimum-area rectangle by rotating
   calipers (with rays, the hull is taken on the pixel grid, where it is exact and cheap, and
   only its vertices are put onto the plane: the pixel-to-plane map is a homography, which keeps
   hulls); then (``refine="profile"``, the default) each side of that rectangle is moved to
   where the depth profile of all pixels across it puts the edge, sub-pixel and free of the
   side-face bias (:mod:`~workbench.perception.edges`), and the yaw is corrected from the two
   halves of the long sides. The centre is the rectangle's centre on the plane, moved down half
   a brick height along the normal.

Every check that could let a wrong pose through raises :class:`PerceptionError` instead: too few
points, a plane with too little support or too much scatter, and a top face whose measured size
is not the brick's.

Stages 2 to 4 work in the camera frame, where a pixel's ray is ``(x, y, 1)`` in normalised
image coordinates and the plane's point for a ray is a division away; only the result is moved
to the world frame. With a few thousand pixels per brick, the cost is the number of numpy calls
more than the arithmetic, which is why the code prefers one call on all sides or all points to
a loop, and why the connected components and the side profiles, which are loops by nature,
are compiled (numba: :mod:`.filters_kernel`, :mod:`.edges_kernel`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from workbench.design.geometry import wrap_half_turn_deg

from .camera import check_intrinsics, check_pose, normalised_coords
from .edges import locate_sides, ring_samples
from .errors import PerceptionError
from .filters import raised_component, statistical_outlier_mask
from .plane_fit import METHODS, fit_plane
from .rectangle import min_area_rectangle, pixel_hull, refine_rectangle_edges

__all__ = ["StageTimes", "BrickPoseEstimate", "estimate_brick_pose"]

PROJECTIONS = ("ray", "orthogonal")
REFINEMENTS = ("profile", "outline", None)
_OUTLINE_SIGMAS = 0.5
_SIDE_BAND_PX = 4.0
_REFIT_TURN_RAD = np.deg2rad(0.1)


@dataclass(frozen=True)
class StageTimes:
    """Wall time of each stage, seconds (``time.perf_counter``)."""

    filter_s: float
    backproject_s: float
    plane_fit_s: float
    rectangle_s: float
    total_s: float


@dataclass(frozen=True)
class BrickPoseEstimate:
    """Estimated pose of one brick.

    Attributes
    ----------
    position_m : (3,) float
        Brick centre, world frame.
    yaw_deg : float
        Angle of the brick's long axis about world z, in (-90, 90] (a brick is symmetric under a
        half turn).
    extents_m : (2,) float
        Measured (length, width) of the top face.
    normal : (3,) float
        Unit normal of the top face, world frame, pointing up.
    top_centre_m : (3,) float
        Centre of the top-face rectangle, world frame.
    corners_m : (4, 3) float
        Top-face rectangle corners, world frame, counter-clockwise seen from above.
    inlier_ratio : float
        Share of the raised region's points that are plane inliers.
    residual_m : float
        RMS distance of the inliers to the fitted plane.
    sigma_m : float
        Depth noise scale the plane fit used (estimated unless given).
    n_points, n_inliers : int
    method : str
    times : StageTimes
    """

    position_m: np.ndarray
    yaw_deg: float
    extents_m: np.ndarray
    normal: np.ndarray
    top_centre_m: np.ndarray
    corners_m: np.ndarray
    inlier_ratio: float
    residual_m: float
    sigma_m: float
    n_points: int
    n_inliers: int
    method: str
    times: StageTimes

    @property
    def brick2world(self) -> np.ndarray:
        """(4, 4) pose: x along the long axis, z along the top-face normal, origin at the centre."""
        z = self.normal
        a = np.deg2rad(self.yaw_deg)
        x = np.array([np.cos(a), np.sin(a), 0.0])
        x -= (x @ z) * z
        x /= np.linalg.norm(x)
        T = np.eye(4)
        T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, self.position_m
        return T


def _check_dims(brick_dims_m):
    try:
        dims = np.asarray(brick_dims_m, dtype=float)
    except (TypeError, ValueError):
        dims = np.array([])
    if dims.shape != (3,) or not np.all(np.isfinite(dims)) or not np.all(dims > 0):
        raise ValueError(f"brick_dims_m must be 3 positive lengths (length, width, height), "
                         f"got {brick_dims_m!r}")
    if dims[0] < dims[1]:
        raise ValueError(f"brick_dims_m must be (length, width, height) with length >= width, "
                         f"got {brick_dims_m!r}")
    return dims


def _check_depth(depth_m):
    depth = np.asarray(depth_m)
    if depth.ndim != 2 or min(depth.shape) < 3:
        raise ValueError(f"depth_m must be an (H, W) image with H, W >= 3, got shape {depth.shape}")
    if not np.issubdtype(depth.dtype, np.floating):
        raise ValueError(f"depth_m must be a float image in metres, got dtype {depth.dtype}")
    return depth


def _profile_sides(depth, K, rect, n, c, basis, footprint, sigma, h):
    """Re-locate the rectangle's sides from every pixel around its outline (see ``edges``).

    Camera frame: the plane is ``n . p = c``, the rectangle in its 2-D frame (origin ``c n``,
    axes ``basis`` (2, 3)).
    """
    samples = ring_samples(depth, K, rect, (_SIDE_BAND_PX + 0.5) * footprint, basis, n, c)
    located = locate_sides(samples, rect, footprint, sigma, h, band_px=_SIDE_BAND_PX)
    # A large turn (the hull was off, e.g. near the pixel axes) leaves the sides fitted along
    # slightly wrong lines: fit once more along the turned ones.
    if abs(located.axis[0] * rect.axis[1] - located.axis[1] * rect.axis[0]) > _REFIT_TURN_RAD:
        located = locate_sides(samples, located, footprint, sigma, h, band_px=_SIDE_BAND_PX)
    return located


def _plane_basis(n):
    """(2, 3) axes of a plane with unit normal ``n``: world x dropped onto it, and ``n`` cross
    that (Python floats: numpy's overhead on 3-vectors is most of the cost)."""
    a, b, c = n.tolist()
    x, y, z = 1.0 - a * a, -a * b, -a * c
    k = 1.0 / math.sqrt(x * x + y * y + z * z)
    x, y, z = x * k, y * k, z * k
    return np.array([[x, y, z], [b * z - c * y, c * x - a * z, a * y - b * x]])


def _ray_hits(xn, yn, n, c, basis):
    """Where the rays ``(xn, yn, 1)`` (m,) meet the plane ``n . p = c``, in the plane frame of
    ``_profile_sides``: (m, 2)."""
    rays = np.vstack([xn, yn, np.ones_like(xn)])
    return ((basis @ rays) * (c / (n @ rays))).T


def _outline_indices(rows, cols):
    """Indices of the first and last pixel of each image row and each image column of a region.

    These pixels carry the region's outline (and every convex-hull vertex).
    """
    r0, c0 = rows.min(), cols.min()
    index = np.full((rows.max() - r0 + 1, cols.max() - c0 + 1), -1)
    index[rows - r0, cols - c0] = np.arange(len(rows))
    hit = index >= 0
    picks = []
    for axis in (0, 1):
        present = hit.any(axis=axis)
        first = hit.argmax(axis=axis)
        last = hit.shape[axis] - 1 - np.flip(hit, axis=axis).argmax(axis=axis)
        other = np.flatnonzero(present)
        for at in (first[present], last[present]):
            picks.append(index[at, other] if axis == 0 else index[other, at])
    mark = np.zeros(len(rows), dtype=bool)  # dedupe without sorting
    for p in picks:
        mark[p] = True
    return np.flatnonzero(mark)


def estimate_brick_pose(depth_m, K, cam2world, brick_dims_m, roi=None, method: str = "mlesac", *,
                        sigma_m: float | None = None, max_tilt_deg: float | None = 10.0,
                        projection: str = "ray", refine: str | None = "profile",
                        remove_outliers: bool = False,
                        extent_tolerance_m: float | None = None, min_inlier_ratio: float = 0.3,
                        max_sigma_m: float | None = None, seed=0) -> BrickPoseEstimate:
    """Estimate the pose of a brick lying flat on a belt from one z-depth image.

    Parameters
    ----------
    depth_m : (H, W) float
        z-depth in metres (distance along the optical axis); NaN or 0 = no reading.
    K : (3, 3) float
        Intrinsics, OpenCV convention (x right, y down, z forward; pixel centres at
        ``col + 0.5, row + 0.5``). Renderer-specific pixel offsets go into K.
    cam2world : (4, 4) float
        Camera pose; world z is up and the belt is horizontal.
    brick_dims_m : (3,) float
        (length, width, height), length >= width.
    roi : None or (row_start, row_stop, col_start, col_stop)
        Region of interest in numpy slice order; the brick must lie fully inside it.
    method : {"mlesac", "msac", "ransac"}
    sigma_m : float, optional
        Depth noise along the normal, metres; estimated from the data if None.
    max_tilt_deg : float or None
        Top-face normal constraint: at most this far from world +z (None: unconstrained).
    projection : {"ray", "orthogonal"}
        How inliers are put onto the plane before the hull (see module notes).
    refine : {"profile", "outline", None}
        How the hull rectangle (which rests on a few extreme pixels) is refined:
        ``"profile"`` re-locates each side to sub-pixel accuracy from the depth profile of all
        pixels across it, with the side face's geometry modelled (:mod:`.edges`), and its
        direction from the two halves of the long sides; ``"outline"`` fits the four sides
        jointly by least squares to the outermost inlier pixels at or above the plane (faster,
        biased by half a pixel and by visible side faces); None keeps the hull rectangle.
    remove_outliers : bool
        Also apply statistical outlier removal before the plane fit.
    extent_tolerance_m : float, optional
        Largest accepted difference between the measured top face and (length, width);
        default ``max(6 mm, 4 pixel footprints)``.
    min_inlier_ratio : float in (0, 1)
        Smallest accepted share of plane inliers in the raised region.
    max_sigma_m : float, optional
        Largest accepted estimated noise scale; default a quarter of the brick height.
    seed : int or numpy.random.Generator
        Seeds the plane fit's sampling; the same inputs and seed give the same estimate.

    Returns
    -------
    BrickPoseEstimate

    Raises
    ------
    ValueError
        Malformed input (shapes, ranges, unknown method), naming the parameter.
    PerceptionError (a ValueError)
        Nothing or too little in view, all readings invalid, no plane with enough support, or
        a measured top face that does not match ``brick_dims_m``. Never a silent wrong pose.
    """
    t0 = time.perf_counter()
    depth = _check_depth(depth_m)
    K = check_intrinsics(K)
    cam2world = check_pose(cam2world, "cam2world")
    dims = _check_dims(brick_dims_m)
    l, w, h = dims
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if refine not in REFINEMENTS:
        raise ValueError(f"refine must be one of {REFINEMENTS}, got {refine!r}")
    if projection not in PROJECTIONS:
        raise ValueError(f"projection must be one of {PROJECTIONS}, got {projection!r}")
    if max_tilt_deg is not None and not 0.0 < max_tilt_deg <= 90.0:
        raise ValueError(f"max_tilt_deg must be in (0, 90] or None, got {max_tilt_deg}")
    if not 0.0 < min_inlier_ratio < 1.0:
        raise ValueError(f"min_inlier_ratio must be in (0, 1), got {min_inlier_ratio}")
    if extent_tolerance_m is not None and not extent_tolerance_m > 0:
        raise ValueError(f"extent_tolerance_m must be > 0, got {extent_tolerance_m}")
    max_sigma = h / 4 if max_sigma_m is None else float(max_sigma_m)
    if not max_sigma > 0:
        raise ValueError(f"max_sigma_m must be > 0, got {max_sigma_m}")

    # 1. filter
    region = raised_component(depth, K, cam2world, dims, roi)
    t1 = time.perf_counter()

    # 2. back-project, camera frame: the ray of pixel (row, col) is (xn, yn, 1)
    rows, cols, z = region.rows, region.cols, region.depth_m
    xn, yn = normalised_coords(rows, cols, K)
    points = np.empty((3, len(z)))  # one row per coordinate: see plane_fit
    np.multiply(xn, z, out=points[0])
    np.multiply(yn, z, out=points[1])
    points[2] = z
    if remove_outliers:
        keep = statistical_outlier_mask(points.T)
        points, xn, yn, rows, cols = points[:, keep], xn[keep], yn[keep], rows[keep], cols[keep]
    t2 = time.perf_counter()

    # 3. plane fit
    R, o = cam2world[:3, :3], cam2world[:3, 3]
    fit = fit_plane(points.T, method, sigma_m=sigma_m, normal_hint=R[2],  # world +z, camera frame
                    max_normal_angle_deg=max_tilt_deg, rng=seed)
    if fit.sigma_m > max_sigma:
        raise PerceptionError(
            f"the raised region is not a plane: noise scale {fit.sigma_m * 1e3:.1f} mm exceeds "
            f"max_sigma_m={max_sigma * 1e3:.1f} mm")
    if fit.inlier_ratio < min_inlier_ratio:
        raise PerceptionError(
            f"too few plane inliers: {fit.inlier_ratio:.2f} of {points.shape[1]} points "
            f"< min_inlier_ratio={min_inlier_ratio}")
    t3 = time.perf_counter()

    # 4. rectangle, in the plane's 2-D frame: origin the plane's point nearest the camera,
    # axes the world x axis on the plane and the normal's cross with it
    n, c = fit.normal, fit.offset_m  # camera frame
    n_world = R @ n
    basis_world = _plane_basis(n_world)
    basis = basis_world @ R  # (2, 3), camera frame
    anchor = c * n
    inl = np.flatnonzero(fit.inlier_mask)
    if projection == "ray":
        # Each pixel's ray meets the plane where the pixel saw it, free of depth noise; the
        # map pixel -> plane is a homography, which keeps hulls: hull the pixels, map vertices.
        hull_idx = inl[pixel_hull(rows[inl], cols[inl])]
        hull = _ray_hits(xn[hull_idx], yn[hull_idx], n, c, basis)
        if len(hull) >= 3:
            (x0, y0), (x1, y1), (x2, y2) = hull[:3].tolist()
            if (x1 - x0) * (y2 - y1) < (y1 - y0) * (x2 - x1):  # the image may mirror the plane
                hull = hull[::-1]
        hull_rect = min_area_rectangle(hull, is_hull=True)
    else:
        # dropping a point onto the plane moves it along n, which the plane axes do not see
        hull_rect = min_area_rectangle((basis @ points[:, inl]).T)
    footprint = abs(c) / min(K[0, 0], K[1, 1])  # |c|: the camera's distance to the plane
    rect = hull_rect
    if refine == "outline":
        # Whatever pollutes the outline (side-face pixels seen near the top edge, mixed pixels
        # blending top face and belt) lies *below* the top face, while genuine top-face pixels
        # scatter evenly about it: fit the sides to the outline pixels at or above the plane.
        b_idx = inl[_outline_indices(rows[inl], cols[inl])]
        b_idx = b_idx[n @ points[:, b_idx] - c >= -_OUTLINE_SIGMAS * fit.sigma_m]
        rect = refine_rectangle_edges(_ray_hits(xn[b_idx], yn[b_idx], n, c, basis), hull_rect,
                                      gate=max(4 * footprint, 0.003), corner_margin=3 * footprint)
    elif refine == "profile":
        rect = _profile_sides(depth, K, rect, n, c, basis, footprint, fit.sigma_m, h)

    top_centre = R @ (anchor + rect.centre @ basis) + o
    axis = rect.axis @ basis_world
    corners = (anchor + rect.corners @ basis) @ R.T + o
    t4 = time.perf_counter()

    tol = (max(0.006, 4 * footprint) if extent_tolerance_m is None
           else float(extent_tolerance_m))
    ext = rect.extents
    if abs(ext[0] - l) > tol or abs(ext[1] - w) > tol:
        raise PerceptionError(
            f"measured top face {ext[0] * 1e3:.1f} x {ext[1] * 1e3:.1f} mm does "
            f"not match the brick {l * 1e3:.1f} x {w * 1e3:.1f} mm within "
            f"extent_tolerance_m={tol * 1e3:.1f} mm (occluded, touching another object, or not "
            "a brick)")

    yaw = float(wrap_half_turn_deg(np.degrees(np.arctan2(axis[1], axis[0]))))
    return BrickPoseEstimate(
        position_m=top_centre - 0.5 * h * n_world,
        yaw_deg=yaw,
        extents_m=np.array(rect.extents, dtype=float),
        normal=n_world,
        top_centre_m=top_centre,
        corners_m=corners,
        inlier_ratio=float(fit.inlier_ratio),
        residual_m=float(fit.residual_rms_m),
        sigma_m=float(fit.sigma_m),
        n_points=int(points.shape[1]),
        n_inliers=int(fit.n_inliers),
        method=method,
        times=StageTimes(t1 - t0, t2 - t1, t3 - t2, t4 - t3, t4 - t0),
    )

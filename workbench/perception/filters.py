"""Finding the brick's pixels: region of interest, raised region above the belt, outliers.

The brick lies flat on a belt whose top is a horizontal plane (normal = world +z). Its top face
is the highest extended surface in view, ``brick height`` above the belt, so the filter works on
the *height* of each pixel's point (world z, a linear function of the pixel for a fixed depth):

1. on a strided copy of the image, find the top face's level: the k-th highest point, with k a
   quarter of the pixel count a top face would have at that distance (isolated high outliers
   cannot reach it), then the median of the points in a band around it;
2. threshold half a brick height below that level and keep the largest 8-connected component
   (the belt, its noise and anything else low fall away; belt speckles are not connected);
3. redo 2 at full resolution in a window around the coarse component only, so the cost does not
   grow with the image, keeping the full-resolution component that holds most of the coarse
   one's samples (they are pixels of the image too; as a rule the only large one in the window,
   and cheaper to find than the sizes of all the speckles). Where that component reaches the
   window's border (the coarse pass missed part of it, e.g. a dropout at an extreme sample:
   one image in ten at 5 % dropouts), the window grows there, by two strides at a time.

A component that touches the border of the image or ROI is rejected: its outline is cut, so the
rectangle would be wrong. :func:`statistical_outlier_mask` is an optional extra filter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import PerceptionError

__all__ = ["TopRegion", "check_roi", "pixel_heights", "raised_component",
           "statistical_outlier_mask"]

_MIN_VALID = 20


@dataclass(frozen=True)
class TopRegion:
    """Pixels of the raised component, full resolution.

    Attributes
    ----------
    rows, cols : (n,) int
        Pixel indices in the full image.
    depth_m : (n,) float
        Their z-depths.
    top_level_m : float
        Estimated height (world z) of the top face, from the strided pass.
    threshold_m : float
        Height above which a pixel counted as raised.
    stride : int
        Stride of the coarse pass.
    """

    rows: np.ndarray
    cols: np.ndarray
    depth_m: np.ndarray
    top_level_m: float
    threshold_m: float
    stride: int


def check_roi(roi, shape):
    """Validate a region of interest and return it as ``(row_start, row_stop, col_start, col_stop)``.

    ``roi`` is ``None`` (whole image) or 4 integers in numpy slice order, so that the region is
    ``depth[row_start:row_stop, col_start:col_stop]``; it must lie inside the image and be at
    least 3 pixels each way.
    """
    H, W = shape
    if roi is None:
        return 0, H, 0, W
    try:
        r0, r1, c0, c1 = (int(x) for x in roi)
        if any(int(x) != x for x in roi):
            raise TypeError
    except (TypeError, ValueError):
        raise ValueError(
            f"roi must be None or 4 integers (row_start, row_stop, col_start, col_stop), got {roi!r}"
        ) from None
    if not (0 <= r0 and r1 <= H and 0 <= c0 and c1 <= W and r1 - r0 >= 3 and c1 - c0 >= 3):
        raise ValueError(
            f"roi {roi!r} must satisfy 0 <= row_start, row_stop <= {H}, 0 <= col_start, "
            f"col_stop <= {W}, and span at least 3 pixels each way"
        )
    return r0, r1, c0, c1


def _ray_z_affine(K, cam2world):
    """World-z component of the ray through pixel (row, col), per unit z-depth, as
    ``(constant, per row, per col)``: it is affine in the pixel."""
    (a, b, c), (fx, s, cx), (fy, cy) = cam2world[2, :3].tolist(), K[0].tolist(), K[1, 1:].tolist()
    # ray_z = a x + b y + c with y = (row + 0.5 - cy) / fy, x = (col + 0.5 - cx - s y) / fx
    ky = (b - a * s / fx) / fy
    return a * (0.5 - cx) / fx + ky * (0.5 - cy) + c, ky, a / fx


def _ray_z(K, cam2world, rows, cols):
    """:func:`_ray_z_affine` on the grid ``rows x cols``: (len(rows), len(cols))."""
    k0, k_row, k_col = _ray_z_affine(K, cam2world)
    return (np.asarray(cols) * k_col)[None, :] + (np.asarray(rows) * k_row + k0)[:, None]


def pixel_heights(depth_m, K, cam2world, rows, cols) -> np.ndarray:
    """World z (metres) of the points seen at the grid ``rows x cols`` of ``depth_m``.

    ``depth_m`` is the (len(rows), len(cols)) block of z-depths at those pixels; invalid readings
    (NaN, <= 0) give NaN.
    """
    d = np.asarray(depth_m, dtype=float)
    with np.errstate(invalid="ignore"):
        d = np.where(d > 0, d, np.nan)
    return cam2world[2, 3] + d * _ray_z(K, cam2world, rows, cols)


def raised_component(depth_m, K, cam2world, brick_dims_m, roi=None, *,
                     min_top_share: float = 0.25) -> TopRegion:
    """The largest connected region raised above the belt by about the brick height.

    Parameters
    ----------
    depth_m : (H, W) float
        z-depth image (NaN or <= 0 = no reading).
    K : (3, 3) float
    cam2world : (4, 4) float
    brick_dims_m : (3,) float
        (length, width, height).
    roi : see :func:`check_roi`
    min_top_share : float in (0, 1]
        Share of the expected top-face pixel count that must be seen for a level to count as
        the top face (guards the level estimate against isolated outliers).

    Returns
    -------
    TopRegion

    Raises
    ------
    PerceptionError
        Too few valid readings, no raised region, or a region touching the ROI/image border.
    """
    depth = np.asarray(depth_m)
    H, W = depth.shape
    r0, r1, c0, c1 = check_roi(roi, (H, W))
    l, w, h = brick_dims_m
    fx, fy = K[0, 0], K[1, 1]
    cos_view = -cam2world[2, 2]  # cosine between the optical axis and straight down
    if cos_view < 0.2:
        off_deg = np.degrees(np.arccos(np.clip(cos_view, -1.0, 1.0)))
        raise PerceptionError(f"the camera must look down at the belt (optical axis {off_deg:.0f} "
                              "deg from straight down; at most 78 deg supported)")
    # about 60 coarse rows: a 0.05 m brick at 0.7 m is still 5 coarse pixels wide at 640x480
    stride = max(1, min(r1 - r0, c1 - c0) // 60)
    cam_z = cam2world[2, 3]

    coarse = depth[r0:r1:stride, c0:c1:stride]
    hs = coarse * _ray_z(K, cam2world, np.arange(r0, r1, stride), np.arange(c0, c1, stride))
    hs += cam_z
    valid = coarse > 0  # NaN compares false
    hv = hs[valid]
    if hv.size < _MIN_VALID:
        raise PerceptionError(
            f"too few valid depth readings in the region of interest: {hv.size} sampled at "
            f"stride {stride} (need {_MIN_VALID}); is anything in view?")

    # The top face is a small share of the view (a few hundred coarse pixels at most, and k
    # a quarter of that): sort only the highest readings, once.
    n_top = min(hv.size, 512)
    top = np.sort(np.partition(hv, hv.size - n_top)[hv.size - n_top:])[::-1]

    def kth_highest(k):
        k = min(max(int(k), 1), hv.size)
        if k <= n_top:
            return float(top[k - 1])
        return float(np.partition(hv, hv.size - k)[hv.size - k])

    def expected_top_pixels(level):
        dist = max(cam_z - level, 1e-3)
        return l * w * fx * fy * cos_view**3 / (stride**2 * dist**2)

    level = kth_highest(3)
    for _ in range(2):
        level = kth_highest(min_top_share * expected_top_pixels(level))
    band = hv[(hv > level - h / 3) & (hv < level + h / 6)]
    top_level = float(np.partition(band, band.size // 2)[band.size // 2]) if band.size else level
    threshold = top_level - h / 2

    from .filters_kernel import largest_component, seeded_component

    sample = largest_component(valid & (hs > threshold))
    if len(sample) == 0:
        raise PerceptionError("no raised region found above the belt")
    sr = sample // hs.shape[1]
    sc = sample - sr * hs.shape[1]
    sr, sc = r0 + sr * stride, c0 + sc * stride  # the coarse component's pixels, full image
    pad = stride + 2
    win = (max(r0, sr[0] - pad), min(r1, sr[-1] + pad + 1),
           max(c0, sc.min() - pad), min(c1, sc.max() + pad + 1))
    k0, k_row, k_col = _ray_z_affine(K, cam2world)

    grown = 0
    while True:
        wr0, wr1, wc0, wc1 = win
        rows, cols, z, reach = seeded_component(
            depth[wr0:wr1, wc0:wc1], k0 + k_row * wr0 + k_col * wc0, k_row, k_col, cam_z,
            threshold, sr - wr0, sc - wc0)
        if len(rows) == 0:  # every coarse sample sat on the threshold, within rounding
            raise PerceptionError("no raised region found above the belt")
        # does the component reach the window's top, bottom, left, right border?
        reach = reach.tolist()
        if any(a and b for a, b in zip(reach, (wr0 == r0, wr1 == r1, wc0 == c0, wc1 == c1))):
            raise PerceptionError(
                "the raised region touches the border of the image/ROI: the brick is not fully "
                "in view (or the belt itself was taken for the top face: nothing raised in view)")
        if not any(reach):
            break
        # The coarse pass missed part of the region (an extreme sample was a dropout, say):
        # widen the window where the region reaches out, twice by two strides, then to the ROI.
        grown += 1
        g = 2 * stride if grown <= 2 else max(H, W)
        win = (max(r0, wr0 - g * reach[0]), min(r1, wr1 + g * reach[1]),
               max(c0, wc0 - g * reach[2]), min(c1, wc1 + g * reach[3]))
    return TopRegion(rows + wr0, cols + wc0, z, top_level, threshold, stride)


def statistical_outlier_mask(points_m, k: int = 16, std_ratio: float = 2.0,
                             backend: str = "scipy") -> np.ndarray:
    """Statistical outlier removal: keep points whose mean distance to their ``k`` nearest
    neighbours is at most ``mean + std_ratio * std`` over all points.

    Parameters
    ----------
    points_m : (n, 3) float
    k : int >= 1
    std_ratio : float > 0
    backend : {"scipy", "open3d"}
        ``"open3d"`` uses ``PointCloud.remove_statistical_outlier`` (imported lazily).

    Returns
    -------
    keep : (n,) bool
    """
    p = np.asarray(points_m, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points_m must have shape (n, 3), got {p.shape}")
    if int(k) < 1:
        raise ValueError(f"k must be >= 1, got {k}")
    if not std_ratio > 0:
        raise ValueError(f"std_ratio must be > 0, got {std_ratio}")
    if backend not in ("scipy", "open3d"):
        raise ValueError(f"backend must be 'scipy' or 'open3d', got {backend!r}")
    if len(p) <= k:
        raise PerceptionError(f"statistical outlier removal needs more than k={k} points, got {len(p)}")
    if backend == "open3d":
        import open3d as o3d

        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p))
        _, idx = pcd.remove_statistical_outlier(nb_neighbors=int(k), std_ratio=float(std_ratio))
        keep = np.zeros(len(p), dtype=bool)
        keep[np.asarray(idx, dtype=int)] = True
        return keep
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(p).query(p, k=int(k) + 1)  # the first neighbour is the point itself
    mean_d = dist[:, 1:].mean(axis=1)
    return mean_d <= mean_d.mean() + std_ratio * mean_d.std()

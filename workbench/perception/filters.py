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
   grow with the image.

A component that touches the border of the image or ROI is rejected: its outline is cut, so the
rectangle would be wrong. :func:`statistical_outlier_mask` is an optional extra filter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import PerceptionError

__all__ = ["TopRegion", "check_roi", "pixel_heights", "raised_component",
           "statistical_outlier_mask"]

_EIGHT = np.ones((3, 3), dtype=bool)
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


def _height_terms(K, cam2world, rows, cols):
    """World-z of the ray through each pixel, per unit z-depth, as row and column terms.

    ``height = cam_z + depth * (col_term[None, :] + row_term[:, None])``: the ray's world z
    component is affine in (u, v), so a full image costs one broadcast add.
    """
    R = cam2world[:3, :3]
    fx, s, cx = K[0]
    fy, cy = K[1, 1], K[1, 2]
    yn = (np.asarray(rows, dtype=float) + 0.5 - cy) / fy
    col_term = R[2, 0] * (np.asarray(cols, dtype=float) + 0.5 - cx) / fx
    row_term = (R[2, 1] - R[2, 0] * s / fx) * yn + R[2, 2]
    return row_term, col_term


def pixel_heights(depth_m, K, cam2world, rows, cols) -> np.ndarray:
    """World z (metres) of the points seen at the grid ``rows x cols`` of ``depth_m``.

    ``depth_m`` is the (len(rows), len(cols)) block of z-depths at those pixels; invalid readings
    (NaN, <= 0) give NaN.
    """
    row_term, col_term = _height_terms(K, cam2world, rows, cols)
    d = np.asarray(depth_m, dtype=float)
    with np.errstate(invalid="ignore"):
        d = np.where(d > 0, d, np.nan)
    return cam2world[2, 3] + d * (col_term[None, :] + row_term[:, None])


def _largest_component(mask):
    from scipy import ndimage

    labels, n = ndimage.label(mask, structure=_EIGHT)
    if n == 0:
        return None
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    return labels == int(np.argmax(sizes))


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

    rows_s = np.arange(r0, r1, stride)
    cols_s = np.arange(c0, c1, stride)
    hs = pixel_heights(depth[r0:r1:stride, c0:c1:stride], K, cam2world, rows_s, cols_s)
    hv = hs[np.isfinite(hs)]
    if hv.size < _MIN_VALID:
        raise PerceptionError(
            f"too few valid depth readings in the region of interest: {hv.size} sampled at "
            f"stride {stride} (need {_MIN_VALID}); is anything in view?")
    cam_z = cam2world[2, 3]

    # The top face is a small share of the view: sort only the highest readings, once.
    n_top = min(hv.size, 2048)
    top = np.sort(np.partition(hv, hv.size - n_top)[hv.size - n_top:])[::-1]

    def kth_highest(k):
        k = int(np.clip(k, 1, hv.size))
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

    with np.errstate(invalid="ignore"):
        coarse = _largest_component(hs > threshold)
    if coarse is None:
        raise PerceptionError("no raised region found above the belt")
    rr, cc = np.nonzero(coarse)
    pad = stride + 2
    win = (max(r0, r0 + rr.min() * stride - pad), min(r1, r0 + rr.max() * stride + pad + 1),
           max(c0, c0 + cc.min() * stride - pad), min(c1, c0 + cc.max() * stride + pad + 1))

    for attempt in range(2):
        wr0, wr1, wc0, wc1 = win
        block = depth[wr0:wr1, wc0:wc1]
        hw = pixel_heights(block, K, cam2world, np.arange(wr0, wr1), np.arange(wc0, wc1))
        with np.errstate(invalid="ignore"):
            comp = _largest_component(hw > threshold)
        if comp is None:
            raise PerceptionError("no raised region found above the belt at full resolution")
        rows, cols = np.nonzero(comp)
        touches_roi = ((wr0 == r0 and rows.min() == 0) or (wr1 == r1 and rows.max() == wr1 - wr0 - 1)
                       or (wc0 == c0 and cols.min() == 0) or (wc1 == c1 and cols.max() == wc1 - wc0 - 1))
        if touches_roi:
            raise PerceptionError(
                "the raised region touches the border of the image/ROI: the brick is not fully "
                "in view (or the belt itself was taken for the top face: nothing raised in view)")
        touches_win = (rows.min() == 0 or cols.min() == 0 or rows.max() == wr1 - wr0 - 1
                       or cols.max() == wc1 - wc0 - 1)
        if not touches_win:
            break
        win = (r0, r1, c0, c1)  # the coarse pass missed part of it: look at the whole ROI
    return TopRegion(rows + wr0, cols + wc0, block[rows, cols].astype(float), top_level,
                     threshold, stride)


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

"""Sub-pixel location of the top face's sides from the depth profile across each side.

The outline of the top face, taken as the outermost inlier pixels, is biased: pixel centres lie
on average half a pixel inside a side, and on a side whose side face the camera sees, pixels of
that face just below the top edge pass as top-face inliers. Both biases are removed by fitting,
per side, a model of the depth residual ``r`` (signed distance to the top plane, negative below)
of *every* pixel near the side against its position ``x`` on the top plane (where its ray meets
the plane, signed, outward from the side's current estimate ``e``):

- inside (``x < e``): the top face, ``r = 0``;
- outside, side face visible: the ray meets the side face ``delta = (x - e) / tan(a)`` below the
  top edge, ``tan(a)`` being how far the ray moves inward per unit of descent, so
  ``r = -min(delta, h)`` (beyond the face, the belt);
- outside, side face hidden: the belt, anything clearly below the top (a one-sided cost, so
  that the belt's exact depth does not matter).

The cost is MSAC's truncated square, so dropouts (absent), mixed pixels and belt noise count at
most ``(3 sigma)^2`` each (at least a pixel footprint squared). For a visible side it is
minimised over ``e`` on a grid (coarse, then fine); for a hidden side it is a step in ``e``,
minimised exactly over the sorted pixels: flat between the last top-face pixel and the first
belt pixel of each image row, an interval that shrinks with many rows at different phases, and
whose middle is taken. The two halves of a long side with a visible face, located apart, give the
side's direction, which corrects the yaw.

The work is a few passes over the few thousand pixels around the outline, compiled with numba
(:mod:`~workbench.perception.edges_kernel`): in numpy it took some two hundred calls, and their
fixed cost, not the arithmetic, was most of the estimator's time.
"""

from __future__ import annotations

import numpy as np

from .rectangle import Rectangle, _rectangle

__all__ = ["ring_samples", "locate_sides"]


# corners of a rectangle as multiples of its half extents, counter-clockwise (Rectangle.corners)
_CORNER_SIGNS = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])


def ring_samples(depth_m, K, rect: Rectangle, margin_m: float, basis, normal, offset_m: float):
    """The pixels whose rays meet the plane within ``margin_m`` of the rectangle's outline, as
    :func:`locate_sides` takes them.

    The plane ``normal . p = offset_m`` is in the camera frame; the rectangle lives in its 2-D
    frame, origin ``offset_m * normal`` and axes ``basis`` (2, 3). The plane-to-image map is a
    homography, so the outer and inner rectangles map to convex quads and the ring is the one
    less the other, row by row, without touching the rest of the image.

    Returns
    -------
    tuple of six (m,) float arrays
        ``(px, py, resid, rx, ry, rn)``: where each pixel's ray (x, y, 1) meets the plane (plane
        frame, metres); the seen point's signed distance to the plane, scaled by the ray
        (``z (n . ray) - offset``; NaN for no reading); the ray's components along the plane's
        two axes and its normal.
    """
    from .edges_kernel import ring_samples as kernel

    basis = np.ascontiguousarray(basis, dtype=float)
    normal = np.ascontiguousarray(normal, dtype=float)
    half = np.array([rect.extents + 2 * margin_m, np.maximum(rect.extents - 2 * margin_m, 0)]) / 2
    u = rect.axis
    frame = np.array([u, [-u[1], u[0]]])  # rectangle axes in the plane frame
    corners = rect.centre + (_CORNER_SIGNS[:, None, :] * half) @ frame  # (4, outer/inner, 2)
    cam = offset_m * normal + corners @ basis
    quads = (cam[..., :2] / cam[..., 2:]) @ K[:2, :2].T + K[:2, 2]
    (fx, skew, cx), (fy, cy) = K[0].tolist(), K[1, 1:].tolist()
    return kernel(depth_m, fx, skew, cx, fy, cy, np.ascontiguousarray(quads[:, 0]),
                  np.ascontiguousarray(quads[:, 1]), basis, normal, float(offset_m))


def locate_sides(samples, rect: Rectangle, footprint_m: float, sigma_m: float, height_m: float,
                 band_px: float = 4.0, corner_px: float = 3.0) -> Rectangle:
    """Re-locate the four sides of a rectangle from the depth profile across each side.

    Parameters
    ----------
    samples : tuple of six (n,) float arrays
        The pixels around the outline, as :func:`ring_samples` gives them.
    rect : Rectangle
        Current estimate (orientation kept, up to the turn the long sides' halves give; the four
        side offsets are re-estimated).
    footprint_m : float
        Size of a pixel on the plane; sets the search band and grid.
    sigma_m : float
        Depth noise; the cost is truncated at 3 sigma (at least a pixel footprint).
    height_m : float
        Brick height: how far below the top the belt is.
    band_px, corner_px : float
        Pixels within ``band_px`` footprints of a side count for it, except within
        ``corner_px`` of a corner (where the side a pixel belongs to is ambiguous).

    Returns
    -------
    Rectangle
        With the sides moved to the fitted positions; ``rect`` itself when a side has fewer
        than 10 pixels near it.
    """
    from .edges_kernel import locate

    u = np.asarray(rect.axis, dtype=float)
    half = np.asarray(rect.extents, dtype=float) / 2
    (cx, cy), (ux, uy), (hl, hw) = rect.centre.tolist(), u.tolist(), half.tolist()
    ok, e, dtheta = locate(*samples, cx, cy, ux, uy, hl, hw, float(footprint_m), float(sigma_m),
                           float(height_m), float(band_px), float(corner_px))
    if not ok:
        return rect
    v = np.array([-u[1], u[0]])
    t_plus, t_minus = half[1] + e[0], half[1] + e[1]
    s_plus, s_minus = half[0] + e[2], half[0] + e[3]
    centre = rect.centre + u * ((s_plus - s_minus) / 2) + v * ((t_plus - t_minus) / 2)
    if np.isfinite(dtheta):
        u = u * np.cos(dtheta) + v * np.sin(dtheta)
    return _rectangle(centre, u, s_plus + s_minus, t_plus + t_minus)

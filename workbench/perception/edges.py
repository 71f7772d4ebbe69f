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

Every step works on all sides at once: the pixels are grouped side by side (segments of one
array), each grid is evaluated as one (grid, pixels) array and summed per segment with
``reduceat``; with about 3000 pixels around a brick, per-call overhead, not arithmetic, is what
a loop over sides would cost.
"""

from __future__ import annotations

import numpy as np

from .rectangle import Rectangle, _rectangle

__all__ = ["locate_sides"]

_TRUNC_SIGMAS = 3.0
_MIN_PIXELS = 10  # per side, and per half of a long side used for the direction
# Edge offsets searched, in pixel footprints. The hull's sides can sit two pixels out (side-face
# pixels within the plane's inlier band at 3 mm noise): +-3 pixels in steps of 3/8, then 3/32.
_COARSE_PX = np.linspace(-3.0, 3.0, 17)
_FINE_PX = np.linspace(-0.375, 0.375, 9)
_HALF_PX = np.linspace(-0.5, 0.5, 11)
# Per side (0 = +v long, 1 = -v long, 2 = +u short, 3 = -u short): +1 if its outward offset
# growing along the side means a counter-clockwise turn.
_TURN = np.array([1.0, -1.0])


def _plateau_middle(cost, grid):
    """Middle of the minimal plateau of each column of ``cost`` (k, m) over ``grid`` (k,)."""
    best = cost.min(axis=0)
    near = cost <= best + 1e-12 * np.maximum(best, 1e-30)
    first = near.argmax(axis=0)
    last = len(grid) - 1 - near[::-1].argmax(axis=0)
    return 0.5 * (grid[first] + grid[last])


def _visible_edges(x, r, inv_tau, starts, counts, centre, grid, h, c):
    """Best edge position per segment (sides whose face is seen) on ``centre + grid``.

    ``x, r, inv_tau`` (n,) are the pixels' positions, residuals and inverse ray slopes, grouped
    by segment (``starts``, ``counts``); ``centre`` (m,) is each segment's current edge. The
    cost of edge ``e`` is the truncated square of ``r`` against ``-min(max(x - e, 0) / tau, h)``:
    ``0`` inside, the side face, then the belt (a belt at another depth saturates the same for
    every ``e``). Returns (m,) positions.
    """
    beyond = x - np.repeat(centre, counts).astype(x.dtype)
    d = beyond[None, :] - grid.astype(x.dtype)[:, None]  # (k, n): outside edge centre + grid[i]
    np.maximum(d, 0.0, out=d)
    d *= inv_tau
    np.minimum(d, h, out=d)
    d += r  # r - model
    d *= d
    np.minimum(d, c * c, out=d)
    return centre + _plateau_middle(np.add.reduceat(d, starts, axis=1), grid)


def _hidden_edges(x, r, starts, counts, lo, hi, h, c):
    """Exact minimiser in [lo, hi] of each segment's step cost (sides whose face is hidden).

    Inside, ``r = 0``; outside, the belt: merely *below* the top, a one-sided cost, so that the
    belt's exact depth (a pad, a sagging belt) does not matter. The cost only changes where
    ``e`` crosses a pixel, so with the pixels sorted it is a prefix sum of the inside costs plus
    a suffix sum of the outside costs; the middle of the minimal plateau is returned, (m,).
    One side at a time: two as a rule, and the index arithmetic to batch them costs more.
    """
    c2 = c * c
    # full cost down to c below the top (a top-face pixel called "outside" pays in full), none
    # from c + min(c, h/2) below on (the belt)
    shift = c + min(c, h / 2)
    out = []
    for s0, n in zip(starts.tolist(), counts.tolist()):
        order = np.argsort(x[s0: s0 + n])
        rs = r[s0: s0 + n].take(order)
        inside = np.minimum(rs * rs, c2)
        below = np.maximum(rs + shift, 0.0)
        below *= below
        np.minimum(below, c2, out=below)
        # cost[j]: the first j sorted pixels inside, the rest outside
        cost = np.empty(n + 1)
        cost[0] = below.sum()
        np.cumsum(inside - below, out=cost[1:])
        cost[1:] += cost[0]
        edges = np.empty(n + 2)
        edges[0], edges[-1] = lo, hi
        np.clip(x[s0: s0 + n].take(order), lo, hi, out=edges[1:-1])
        # only plateaus that overlap [lo, hi] (lo < hi leaves one at least)
        cost[edges[1:] <= edges[:-1]] = np.inf
        best = cost.min()
        near = np.flatnonzero(cost <= best + 1e-12 * max(best, 1e-30))
        out.append(0.5 * (edges[near[0]] + edges[near[-1] + 1]))
    return np.array(out)


def locate_sides(points_2d, residual_m, ray_2d, ray_normal, rect: Rectangle, footprint_m: float,
                 sigma_m: float, height_m: float, band_px: float = 4.0,
                 corner_px: float = 3.0) -> Rectangle:
    """Re-locate the four sides of a rectangle from the depth profile across each side.

    Parameters
    ----------
    points_2d : (n, 2) float
        Where each pixel's ray meets the top plane, in the plane's 2-D frame (metres). A
        transposed (2, n) array is read without a copy.
    residual_m : (n,) float
        Each pixel's measured point's signed distance to the plane (negative below); NaN for
        no reading.
    ray_2d : (n, 2) float
        Each pixel ray's direction projected on the plane's 2-D axes (any common scale).
    ray_normal : (n,) float
        The same rays' component along the plane normal (same scale; negative: downwards).
    rect : Rectangle
        Current estimate (orientation kept; the four side offsets are re-estimated).
    footprint_m : float
        Size of a pixel on the plane; sets the search band and grid.
    sigma_m : float
        Depth noise; the cost is truncated at 3 sigma.
    height_m : float
        Brick height: how far below the top the belt is.

    Returns
    -------
    Rectangle
        With the orientation of ``rect`` and sides moved to the fitted positions; ``rect``
        itself when a side has too few pixels near it.
    """
    u = np.asarray(rect.axis, dtype=float)
    v = np.array([-u[1], u[0]])
    half = np.asarray(rect.extents, dtype=float) / 2
    s = points_2d @ u - rect.centre @ u  # along the long axis, from the centre
    t = points_2d @ v - rect.centre @ v  # along the short axis
    out_s = np.abs(s) - half[0]  # how far outside the short sides
    out_t = np.abs(t) - half[1]  # and the long ones
    band, corner = band_px * footprint_m, corner_px * footprint_m
    valid = np.isfinite(residual_m)
    # Each pixel to at most one side (a long side first), then grouped by side, a long side's
    # pixels by half (along it): 0, 1 = +v (long), halves s < 0 and s >= 0; 2, 3 = -v (long),
    # likewise; 4 = +u (short), 5 = -u (short), 6 = none. Arithmetic on uint8 views, not nested
    # np.where (which buffers), and numpy sorts small integers by radix.
    on_long = (np.abs(out_t) < band) & (out_s < -corner) & valid
    on_short = (np.abs(out_s) < band) & (out_t < -corner) & valid
    L, S = on_long.view(np.uint8), on_short.view(np.uint8) > on_long.view(np.uint8)
    neg_t, neg_s = (t <= 0).view(np.uint8), (s <= 0).view(np.uint8)
    code = 6 - L * (6 - 2 * neg_t - (s >= 0).view(np.uint8)) - S * (2 - neg_s)
    n_seg = np.bincount(code, minlength=7)[:6]
    counts = np.array([n_seg[0] + n_seg[1], n_seg[2] + n_seg[3], n_seg[4], n_seg[5]])
    if counts.min() < _MIN_PIXELS:
        return rect
    order = np.argsort(code, kind="stable")[: counts.sum()]
    seg_starts = np.concatenate(([0], np.cumsum(n_seg[:5])))
    starts = seg_starts[[0, 2, 4, 5]]
    # per pixel: position across its side (outward), along it, and the ray's outward component
    # (sides 1 and 3 face -v and -u)
    long_px, short_px = order[: starts[2]], order[starts[2]:]
    x = np.concatenate((out_t.take(long_px), out_s.take(short_px)))
    outward = np.concatenate(((ray_2d @ v).take(long_px), (ray_2d @ u).take(short_px)))
    outward[starts[1]: starts[2]] *= -1.0
    outward[starts[3]:] *= -1.0
    r = residual_m.take(order)
    # inward motion of the ray per unit of descent: > 0 where the side face is visible
    tau = outward / ray_normal.take(order)
    visible = np.add.reduceat(tau > 0, starts, dtype=np.intp) * 2 > counts
    inv_tau = 1.0 / np.maximum(tau, 1e-6)
    # At least a pixel footprint: with (near) noise-free depth a tighter truncation saturates
    # every side-face pixel and flattens the cost of a visible side.
    trunc = float(max(_TRUNC_SIGMAS * sigma_m, footprint_m))
    h = float(height_m)
    # The grid searches in float32, twice as many values per vector instruction: costs are
    # sums of squared millimetres, far above its rounding, and only compared.
    x32, r32, it32 = x.astype(np.float32), r.astype(np.float32), inv_tau.astype(np.float32)
    e = np.empty(4)
    for want, rows in ((True, visible), (False, ~visible)):
        if not rows.any():
            continue
        ck = counts[rows]
        sk = np.concatenate(([0], np.cumsum(ck[:-1])))
        keep = slice(None) if rows.all() else np.repeat(rows, counts)
        if want:
            xk, rk, tk = x32[keep], r32[keep], it32[keep]
            ek = _visible_edges(xk, rk, tk, sk, ck, np.zeros(len(ck)), _COARSE_PX * footprint_m,
                                h, trunc)
            e[rows] = _visible_edges(xk, rk, tk, sk, ck, ek, _FINE_PX * footprint_m, h, trunc)
        else:
            lo, hi = _COARSE_PX[0] * footprint_m, _COARSE_PX[-1] * footprint_m
            e[rows] = _hidden_edges(x[keep], r[keep], sk, ck, lo, hi, h, trunc)
    dtheta = _long_side_turn(x32, r32, it32, s.take(long_px), seg_starts, n_seg, visible, e,
                             _HALF_PX * footprint_m, h, trunc)
    t_plus, t_minus = half[1] + e[0], half[1] + e[1]
    s_plus, s_minus = half[0] + e[2], half[0] + e[3]
    centre = rect.centre + u * ((s_plus - s_minus) / 2) + v * ((t_plus - t_minus) / 2)
    if dtheta is not None:
        u = u * np.cos(dtheta) + v * np.sin(dtheta)
    return _rectangle(centre, u, s_plus + s_minus, t_plus + t_minus)


def _long_side_turn(x, r, inv_tau, along, seg_starts, n_seg, visible, e, grid, h, c):
    """Rotation (rad, counter-clockwise) from the two halves of each long side whose face is
    seen, located apart, or None when no such side has enough pixels in both halves.

    The face's depths vary continuously with the edge, so this resolves the direction to
    sub-pixel accuracy where a binary outline (all a hidden side offers) does not, near the
    pixel axes. The short sides, half as long with half the pixels, would add an eighth of the
    weight. The pixels are grouped by half of a long side (segments 2k, 2k + 1 of side k);
    ``along`` (n_long,) is their position along it.
    """
    sides = [k for k in (0, 1) if visible[k] and min(n_seg[2 * k], n_seg[2 * k + 1]) >= _MIN_PIXELS]
    if not sides:
        return None
    # the one side's or both sides' halves: contiguous
    lo, hi = seg_starts[2 * sides[0]], seg_starts[2 * sides[-1] + 1] + n_seg[2 * sides[-1] + 1]
    cnt = n_seg[2 * sides[0]: 2 * sides[-1] + 2]
    hs = np.concatenate(([0], np.cumsum(cnt[:-1])))
    eh = _visible_edges(x[lo:hi], r[lo:hi], inv_tau[lo:hi], hs, cnt, np.repeat(e[sides], 2),
                        grid, h, c).reshape(-1, 2)
    mean_along = (np.add.reduceat(along[lo:hi], hs) / cnt).reshape(-1, 2)
    span = mean_along[:, 1] - mean_along[:, 0]
    tilt = _TURN[sides] * (eh[:, 1] - eh[:, 0]) / span
    weight = span**2 * cnt.reshape(-1, 2).min(axis=1)
    return float(weight @ tilt / weight.sum())

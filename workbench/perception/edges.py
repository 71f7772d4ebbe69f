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
"""

from __future__ import annotations

import numpy as np

from .rectangle import Rectangle, _rectangle

__all__ = ["locate_sides"]

_TRUNC_SIGMAS = 3.0


def _visible_cost(x, r, tau, e, h, c):
    """Truncated-square cost (k,) of edge positions ``e`` (k,) of a side whose face is seen,
    for pixels at ``x`` with residuals ``r`` and ray slopes ``tau`` (n,): ``r = 0`` inside,
    ``r = -delta`` on the face, ``-h`` (the belt) beyond it; a belt at another depth saturates
    the same for every ``e``."""
    beyond = x[None, :] - e[:, None]
    model = -np.minimum(np.maximum(beyond, 0.0) / tau[None, :], h)
    return np.minimum((r[None, :] - model) ** 2, c * c).sum(axis=1)


def _best_on_grid(x, r, tau, grid, h, c):
    cost = _visible_cost(x, r, tau, grid, h, c)
    best = cost.min()
    near = np.flatnonzero(cost <= best + 1e-12 * max(best, 1e-30))
    return 0.5 * (grid[near[0]] + grid[near[-1]])  # middle of the minimal plateau


def _best_step(x, r, h, c, lo, hi):
    """Exact minimiser in [lo, hi] of the cost of a side whose face is hidden.

    Inside, ``r = 0``; outside, the belt: merely *below* the top, a one-sided cost, so that the
    belt's exact depth (a pad, a sagging belt) does not matter. The cost only changes where
    ``e`` crosses a pixel, so with the pixels sorted it is a prefix sum of the inside costs plus
    a suffix sum of the outside costs; the middle of the minimal plateau is returned.
    """
    order = np.argsort(x)
    xs, rs = x[order], r[order]
    c2 = c * c
    inside = np.minimum(rs * rs, c2)
    # full cost down to c below the top (a top-face pixel called "outside" pays in full), none
    # from c + min(c, h/2) below on (the belt)
    below = np.minimum(np.maximum(rs + c + min(c, h / 2), 0.0) ** 2, c2)
    # cost[j]: the first j sorted pixels inside, the rest outside
    cost = np.concatenate([[0.0], np.cumsum(inside)]) + np.concatenate(
        [np.cumsum(below[::-1])[::-1], [0.0]])
    edges = np.concatenate([[lo], np.clip(xs, lo, hi), [hi]])
    j = np.arange(len(cost))
    ok = edges[j + 1] > edges[j]  # plateaus that overlap [lo, hi]
    if not ok.any():
        return 0.5 * (lo + hi)
    best = cost[ok].min()
    near = j[ok & (cost <= best + 1e-12 * max(best, 1e-30))]
    return 0.5 * (edges[near[0]] + edges[near[-1] + 1])


def _locate(x, r, tau, visible, h, c, grids):
    """Edge position: exact for a hidden side, grid search (coarse, then finer) for a visible one."""
    if not visible:
        return _best_step(x, r, h, c, grids[0][0], grids[0][-1])
    e = 0.0
    for g in grids:
        e = _best_on_grid(x, r, tau, e + g, h, c)
    return e


def locate_sides(points_2d, residual_m, ray_2d, ray_normal, rect: Rectangle, footprint_m: float,
                 sigma_m: float, height_m: float, band_px: float = 4.0,
                 corner_px: float = 3.0) -> Rectangle:
    """Re-locate the four sides of a rectangle from the depth profile across each side.

    Parameters
    ----------
    points_2d : (n, 2) float
        Where each pixel's ray meets the top plane, in the plane's 2-D frame (metres).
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
    u = rect.axis
    v = np.array([-u[1], u[0]])
    half = np.asarray(rect.extents, dtype=float) / 2
    d = points_2d - rect.centre
    s, t = d @ u, d @ v
    valid = np.isfinite(residual_m)
    band, corner = band_px * footprint_m, corner_px * footprint_m
    # At least a pixel footprint: with (near) noise-free depth a tighter truncation saturates
    # every side-face pixel and flattens the cost of a visible side.
    trunc = max(_TRUNC_SIGMAS * sigma_m, footprint_m)
    # The hull's sides can sit two pixels out (side-face pixels within the plane's inlier band
    # at 3 mm noise): search +-3 pixels.
    coarse = np.linspace(-3.0, 3.0, 17) * footprint_m  # step: 3/8 pixel
    fine = np.linspace(-0.375, 0.375, 9) * footprint_m  # then 3/32 pixel
    half_grid = np.linspace(-0.5, 0.5, 11) * footprint_m
    # Each pixel to at most one side, then sorted by side: one pass instead of one per side.
    # sides: 0 = +v (long), 1 = -v (long), 2 = +u (short), 3 = -u (short)
    near_long = (np.abs(np.abs(t) - half[1]) < band) & (np.abs(s) < half[0] - corner)
    near_short = (np.abs(np.abs(s) - half[0]) < band) & (np.abs(t) < half[1] - corner)
    side = np.where(near_long, np.where(t > 0, 0, 1), np.where(near_short, np.where(s > 0, 2, 3), -1))
    keep = np.flatnonzero(valid & (side >= 0))
    order = keep[np.argsort(side[keep], kind="stable")]
    side = side[order]
    bounds = np.searchsorted(side, np.arange(5))
    if np.diff(bounds).min() < 10:
        return rect
    is_long = side < 2
    x_all = np.where(is_long, np.abs(t[order]) - half[1], np.abs(s[order]) - half[0])
    along_all = np.where(is_long, s[order], t[order])
    normals = np.array([v, -v, u, -u])
    # inward motion of the ray per unit of descent: > 0 where the side face is visible
    tau_all = np.einsum("ij,ij->i", ray_2d[order], normals[side]) / ray_normal[order]
    r_all = residual_m[order]
    offsets, tilts = [], []
    # turn: +1 if a side's outward offset growing along it means a counter-clockwise turn
    for k, (half_across, turn) in enumerate(((half[1], 1.0), (half[1], -1.0), (half[0], -1.0),
                                             (half[0], 1.0))):
        sl = slice(bounds[k], bounds[k + 1])
        xs, rs, al, tau = x_all[sl], r_all[sl], along_all[sl], tau_all[sl]
        visible = bool(np.count_nonzero(tau > 0) * 2 > len(tau))
        tau = np.maximum(tau, 1e-6)
        e = _locate(xs, rs, tau, visible, height_m, trunc, (coarse, fine))
        offsets.append(half_across + e)
        # The two halves of a long side whose side face is seen, located apart, give its
        # direction to sub-pixel accuracy (the face's depths vary continuously with the edge;
        # a binary outline, all a hidden side offers, does not, near the pixel axes). The short
        # sides, half as long with half the pixels, would add an eighth of the weight.
        if k >= 2 or not visible:
            continue
        halves = []
        for m in (al < 0, al >= 0):
            if np.count_nonzero(m) < 10:
                break
            eh = e + _locate(xs[m] - e, rs[m], tau[m], visible, height_m, trunc, (half_grid,))
            halves.append((eh, float(al[m].mean()), np.count_nonzero(m)))
        if len(halves) == 2:
            (e0, a0, n0), (e1, a1, n1) = halves
            span = a1 - a0
            tilts.append((turn * (e1 - e0) / span, span**2 * min(n0, n1)))
    t_plus, t_minus, s_plus, s_minus = offsets
    centre = rect.centre + u * (s_plus - s_minus) / 2 + v * (t_plus - t_minus) / 2
    if tilts:
        w = np.array([x[1] for x in tilts])
        dtheta = float(np.dot(w, [x[0] for x in tilts]) / w.sum())
        u = u * np.cos(dtheta) + v * np.sin(dtheta)
    return _rectangle(centre, u, s_plus + s_minus, t_plus + t_minus)

"""Convex hull and the minimum-area enclosing rectangle by rotating calipers.

The minimum-area rectangle of a convex polygon has one side flush with a hull edge (Freeman and
Shapira 1975). Rotating calipers (Toussaint 1983) find, for every hull edge, the three other
support vertices (extreme along the edge, against it, and farthest from it). Because the support
vertex of a convex CCW polygon for a direction is where that direction falls between the outward
normals of its two edges, all calipers for all edges are found at once by a sorted search over the
edge angles: ``O(h log h)`` and vectorised, instead of a Python loop advancing four pointers.
(Projecting a small hull whole onto every edge's frame, ``O(h^2)``, is 30 microseconds faster
for a brick's ten to twenty vertices, about 1 % of an estimate: not worth a second code path.)

:func:`pixel_hull` takes the hull of a set of pixels exactly, on the integer pixel grid, from the
first and last pixel of each row.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import PerceptionError

__all__ = ["Rectangle", "convex_hull", "pixel_hull", "min_area_rectangle",
           "min_area_rectangle_bruteforce", "refine_rectangle_edges"]


@dataclass(frozen=True)
class Rectangle:
    """An oriented rectangle in the plane.

    Attributes
    ----------
    centre : (2,) float
    axis : (2,) float
        Unit vector along the long side, with angle in (-pi/2, pi/2].
    extents : (2,) float
        (long side, short side).
    """

    centre: np.ndarray
    axis: np.ndarray
    extents: np.ndarray

    @property
    def area(self) -> float:
        return float(self.extents[0] * self.extents[1])

    @property
    def angle_rad(self) -> float:
        """Angle of the long side, in (-pi/2, pi/2]."""
        return float(np.arctan2(self.axis[1], self.axis[0]))

    @property
    def corners(self) -> np.ndarray:
        """(4, 2) corners, counter-clockwise."""
        u = self.axis * self.extents[0] / 2
        v = np.array([-self.axis[1], self.axis[0]]) * self.extents[1] / 2
        c = self.centre
        return np.array([c - u - v, c + u - v, c + u + v, c - u + v])


def _check_points_2d(points):
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"points must have shape (n, 2), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("points must be finite")
    return p


def convex_hull(points) -> np.ndarray:
    """Vertices (h, 2) of the convex hull of (n, 2) points, counter-clockwise, no collinear ones.

    Raises
    ------
    PerceptionError
        Fewer than 3 points, or all points collinear (the hull has no area).
    """
    from scipy.spatial import ConvexHull, QhullError

    p = _check_points_2d(points)
    if len(p) < 3:
        raise PerceptionError(f"a convex hull needs at least 3 points, got {len(p)}")
    try:
        hull = ConvexHull(p)
    except QhullError as exc:
        raise PerceptionError("points are collinear or coincident: the hull has no area") from exc
    return p[hull.vertices]  # 2-D qhull vertices come counter-clockwise


def _lower_chains(x, y, ends):
    """Indices of the vertices of lower convex chains of points, each chain a run of strictly
    increasing ``x`` (n,) ending where ``ends`` (n,) is set (its first point follows the
    previous end): the chains' end points and every point strictly below the chord of its
    neighbours.

    Every point on or above the chord of its current neighbours is off its chain, so all of
    them go at once; a few such passes leave the chains (a digital outline has short runs).
    All chains are pruned together: their end points are never dropped, so no chord spans two.
    """
    fixed = ends | np.concatenate(([True], ends[:-1]))
    keep = np.arange(len(x))
    while True:
        xk, yk, fk = x[keep], y[keep], fixed[keep]
        dx, dy = xk[1:] - xk[:-1], yk[1:] - yk[:-1]
        convex = dx[:-1] * dy[1:] > dy[:-1] * dx[1:]  # turn at each interior point
        stay = np.concatenate(([True], convex, [True]))
        stay |= fk
        if stay.all():
            return keep
        keep = keep[stay]


def pixel_hull(rows, cols) -> np.ndarray:
    """Convex hull of a set of pixels, from the first and last pixel of each image row.

    Parameters
    ----------
    rows, cols : (n,) int
        The pixels in row-major order (rows non-decreasing, cols increasing within a row),
        as ``np.nonzero`` gives them.

    Returns
    -------
    (h,) int
        Indices into ``rows``/``cols`` of the hull's vertices, no collinear ones: down the
        left side, then up the right side (counter-clockwise on screen, clockwise in (col,
        row) coordinates). Integer arithmetic, so exact. Fewer than 3 when the pixels are
        collinear.
    """
    cut = np.flatnonzero(rows[1:] != rows[:-1]) + 1
    first = np.concatenate(([0], cut))
    last = np.concatenate((cut - 1, [len(rows) - 1]))
    m = len(first)
    # the left side is the lower chain of col(row), the right side that of -col(row)
    ends = np.zeros(2 * m, dtype=bool)
    ends[[m - 1, 2 * m - 1]] = True
    r = rows[first]
    keep = _lower_chains(np.concatenate((r, r)), np.concatenate((cols[first], -cols[last])), ends)
    split = int(np.searchsorted(keep, m))
    left, right = first[keep[:split]], last[keep[split:] - m][::-1]
    # a top or bottom row of one pixel is on both sides
    right = right[int(right[0] == left[-1]): len(right) - int(right[-1] == left[0])]
    return np.concatenate((left, right))


def _rectangle(centre, u, len_u, len_n):
    """Canonical Rectangle from a frame (u, its left normal) and the two side lengths."""
    n = np.array([-u[1], u[0]])
    axis, extents = (u, (len_u, len_n)) if len_u >= len_n else (n, (len_n, len_u))
    # The long axis is a line, not an arrow: pick the representative with angle in (-90, 90].
    if axis[0] < 0 or (axis[0] == 0 and axis[1] < 0):
        axis = -axis
    return Rectangle(np.asarray(centre, dtype=float), axis, np.asarray(extents, dtype=float))


def _edges_by_calipers(P, U, N):
    """Per edge (frame ``U``, inward normal ``N``, (h, 2)) the extents of the hull ``P`` along
    and across it, ``(s_min, s_max, t_min, t_max)``, each (h,), by rotating calipers: the
    support vertices of all edges from one sorted search over the edge angles."""
    h = len(P)
    nu = np.unwrap(np.arctan2(U[:, 1], U[:, 0])) - np.pi / 2
    # outward normal angle of each edge, increasing over [nu0, nu0 + 2pi); vertex j is extreme
    # for directions between the outward normals of edges j-1 and j
    theta = nu + np.array([[np.pi / 2], [3 * np.pi / 2], [np.pi]])
    j = np.searchsorted(nu, nu[0] + np.mod(theta - nu[0], 2 * np.pi), side="left") % h
    s_max = np.einsum("ij,ij->i", U, P[j[0]])
    s_min = np.einsum("ij,ij->i", U, P[j[1]])
    t_far = np.einsum("ij,ij->i", N, P[j[2]])
    t_edge = np.einsum("ij,ij->i", N, P)
    return s_min, s_max, t_edge, t_far


def min_area_rectangle(points, *, is_hull: bool = False) -> Rectangle:
    """Minimum-area rectangle enclosing (n, 2) points: every hull edge's frame, its extents
    by rotating calipers.

    Parameters
    ----------
    points : (n, 2) float
    is_hull : bool
        Set when ``points`` already are convex-hull vertices in counter-clockwise order.
    """
    P = _check_points_2d(points) if is_hull else convex_hull(points)
    h = len(P)
    if h < 3:
        raise PerceptionError(f"the hull needs at least 3 vertices, got {h}")
    E = np.concatenate((P[1:], P[:1])) - P
    elen = np.hypot(E[:, 0], E[:, 1])
    if not elen.all():
        raise ValueError("hull vertices must be distinct")
    U = E / elen[:, None]
    N = np.column_stack((-U[:, 1], U[:, 0]))  # inward normals (CCW polygon)
    V = np.concatenate((U[1:], U[:1]))
    if not (U[:, 0] * V[:, 1] > U[:, 1] * V[:, 0]).all():  # each turn left, by under a half turn
        raise ValueError("hull must be strictly convex and counter-clockwise")
    s_min, s_max, t_min, t_max = _edges_by_calipers(P, U, N)
    area = (s_max - s_min) * (t_max - t_min)
    k = int(np.argmin(area))
    centre = U[k] * (s_max[k] + s_min[k]) / 2 + N[k] * (t_max[k] + t_min[k]) / 2
    return _rectangle(centre, U[k], s_max[k] - s_min[k], t_max[k] - t_min[k])


def min_area_rectangle_bruteforce(points) -> Rectangle:
    """Reference ``O(h^2)``: try every hull edge against every hull vertex (for tests)."""
    P = convex_hull(points)
    E = np.roll(P, -1, axis=0) - P
    U = E / np.linalg.norm(E, axis=1)[:, None]
    N = np.stack([-U[:, 1], U[:, 0]], axis=1)
    s = P @ U.T  # (h vertices, h edges)
    t = P @ N.T
    area = np.ptp(s, axis=0) * np.ptp(t, axis=0)
    k = int(np.argmin(area))
    centre = U[k] * (s[:, k].max() + s[:, k].min()) / 2 + N[k] * (t[:, k].max() + t[:, k].min()) / 2
    return _rectangle(centre, U[k], np.ptp(s[:, k]), np.ptp(t[:, k]))


def _median(x):
    """Median of a short array (np.median's checks cost more than the sort here)."""
    h = len(x) // 2
    part = np.sort(x)
    return 0.5 * (part[h - 1] + part[h]) if len(x) % 2 == 0 else part[h]


def _shared_slope_fit(a, b, side, weight):
    """Least squares for ``b_i = a_i * dtheta - offset[side_i]``: returns (dtheta, offsets (4,))."""
    wsum = np.bincount(side, weights=weight, minlength=4)
    a_mean = np.bincount(side, weights=weight * a, minlength=4) / wsum
    b_mean = np.bincount(side, weights=weight * b, minlength=4) / wsum
    da, db = a - a_mean[side], b - b_mean[side]
    dtheta = float(np.sum(weight * da * db) / np.sum(weight * da * da))
    return dtheta, a_mean * dtheta - b_mean


def refine_rectangle_edges(points, initial: Rectangle, gate: float, corner_margin: float,
                           iterations: int = 2, trim_sigmas: float = 3.0) -> Rectangle:
    """Refine a rectangle by fitting its four sides to boundary points at once.

    The hull rectangle rests on a few extreme points; this fit uses every boundary point: two
    pairs of parallel lines sharing one orientation (``t = t_plus / t_minus`` for the long
    sides, ``s = s_plus / s_minus`` for the short ones, in the rectangle's frame), linearised in
    the rotation ``dtheta``. Eliminating the four offsets leaves a one-unknown least-squares
    problem in ``dtheta`` (closed form); the fit is repeated without residuals beyond
    ``trim_sigmas`` robust standard deviations.

    Parameters
    ----------
    points : (n, 2) float
        Boundary points (e.g. the outermost pixels of each image row and column).
    initial : Rectangle
        Starting rectangle, e.g. from :func:`min_area_rectangle`.
    gate : float
        Points farther than this from every side are ignored.
    corner_margin : float
        Points within this distance of a corner (along the side) are ignored: there the side a
        point belongs to is ambiguous.

    Returns
    -------
    Rectangle
        The refined rectangle, or ``initial`` when some side has fewer than 3 points.
    """
    p = _check_points_2d(points)
    c = np.asarray(initial.centre, dtype=float)
    u = np.asarray(initial.axis, dtype=float)
    L, Wd = (float(x) for x in initial.extents)
    for _ in range(int(iterations)):
        n = np.array([-u[1], u[0]])
        d = p - c
        s, t = d @ u, d @ n
        ds = np.abs(np.abs(s) - L / 2)
        dt = np.abs(np.abs(t) - Wd / 2)
        on_long = (dt < ds) & (dt < gate) & (np.abs(s) < L / 2 - corner_margin)
        on_short = (ds <= dt) & (ds < gate) & (np.abs(t) < Wd / 2 - corner_margin)
        use = on_long | on_short
        # side 0: t = t_plus, 1: t = t_minus, 2: s = s_plus, 3: s = s_minus
        side = np.where(on_long, np.where(t > 0, 0, 1), np.where(s > 0, 2, 3))[use]
        if np.bincount(side, minlength=4).min() < 3:
            return initial
        lg = on_long[use]
        # Long sides: t - dtheta * s = t_pm;  short sides: s + dtheta * t = s_pm.
        a = np.where(lg, -s[use], t[use])
        b = np.where(lg, -t[use], -s[use])
        weight = np.ones(len(a))
        dtheta, off = _shared_slope_fit(a, b, side, weight)
        r = a * dtheta - off[side] - b
        scale = 1.4826 * _median(np.abs(r - _median(r)))
        keep = np.abs(r) <= trim_sigmas * max(scale, 1e-12)
        if not np.all(keep) and np.bincount(side[keep], minlength=4).min() >= 3:
            dtheta, off = _shared_slope_fit(a, b, side, keep.astype(float))
        t_plus, t_minus, s_plus, s_minus = off
        c = c + u * (s_plus + s_minus) / 2 + n * (t_plus + t_minus) / 2
        u = u * np.cos(dtheta) + n * np.sin(dtheta)
        u /= np.linalg.norm(u)
        L, Wd = s_plus - s_minus, t_plus - t_minus
        if abs(dtheta) < 1e-7:
            break
    if not (L > 0 and Wd > 0):
        return initial
    return _rectangle(c, u, L, Wd)

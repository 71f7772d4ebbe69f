"""Compiled kernel of :func:`workbench.perception.edges.locate_sides` (numba, cached on disk).

One pass sorts the pixels near the rectangle's outline into its four sides (a long side's pixels
also by half), then each side is located as :mod:`~workbench.perception.edges` describes: a grid
search of the side-face model where the face is seen, the exact minimiser of the step cost where
it is not, and the long sides' halves for the direction. Loops over a few thousand pixels, no
temporaries: in numpy the same work was some two hundred calls, whose fixed cost was most of the
estimator's time. Imported lazily (numba takes half a second to import; the first call compiles,
or loads the compiled code from ``__pycache__``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

_MIN_PIXELS = 10  # per side, and per half of a long side used for the direction
# Edge offsets searched, in pixel footprints. The hull's sides can sit two pixels out (side-face
# pixels within the plane's inlier band at 3 mm noise): +-3 pixels in steps of 3/8, then 3/32.
COARSE_PX = np.linspace(-3.0, 3.0, 17)
FINE_PX = np.linspace(-0.375, 0.375, 9)
HALF_PX = np.linspace(-0.5, 0.5, 11)


@njit(cache=True, nogil=True)
def _plateau_middle(cost, grid):
    """Middle of the minimal plateau of ``cost`` (k,) over ``grid`` (k,)."""
    best = cost.min()
    tol = best + 1e-12 * max(best, 1e-30)
    first, last = -1, -1
    for i in range(len(cost)):
        if cost[i] <= tol:
            if first < 0:
                first = i
            last = i
    return 0.5 * (grid[first] + grid[last])


@njit(cache=True, nogil=True)
def _visible_edge(x, r, inv_tau, lo, hi, centre, grid, h, c2):
    """Best edge of one side whose face is seen, on ``centre + grid``: the truncated square of
    ``r`` against the model ``-min(max(x - e, 0) / tau, h)`` (top face, side face, belt)."""
    k = len(grid)
    cost = np.zeros(k)
    for i in range(lo, hi):
        xi, ri, ti = x[i] - centre, r[i], inv_tau[i]
        for g in range(k):  # branch-free, so that it vectorises over the grid
            d = min(max(xi - grid[g], 0.0) * ti, h) + ri
            cost[g] += min(d * d, c2)
    return centre + _plateau_middle(cost, grid)


@njit(cache=True, nogil=True)
def _hidden_edge(x, r, lo, hi, e_lo, e_hi, h, c):
    """Exact minimiser in [e_lo, e_hi] of one side's step cost (its face hidden): inside,
    ``r = 0``; outside, merely *below* the top (a one-sided cost: the belt's depth does not
    matter). The cost changes only where the edge crosses a pixel, so over the sorted pixels it
    is a prefix sum of inside costs plus a suffix sum of outside ones; the middle of the minimal
    plateau is returned."""
    c2 = c * c
    # full cost down to c below the top (a top-face pixel called "outside" pays in full), none
    # from c + min(c, h/2) below on (the belt)
    shift = c + min(c, h / 2)
    # Pixels outside (e_lo, e_hi) are inside, or outside, for every edge searched: only a
    # constant; the others are sorted.
    base = 0.0
    mid = np.empty(hi - lo, dtype=np.int64)
    n = 0
    for i in range(lo, hi):
        if x[i] <= e_lo:
            base += min(r[i] * r[i], c2)
        elif x[i] >= e_hi:
            b = max(r[i] + shift, 0.0)
            base += min(b * b, c2)
        else:
            mid[n] = i
            n += 1
    mid = mid[:n]
    mid = mid[np.argsort(x[mid])]
    inside = np.empty(n)
    below = np.empty(n)
    total_below = base
    for j in range(n):
        rj = r[mid[j]]
        inside[j] = min(rj * rj, c2)
        b = max(rj + shift, 0.0)
        below[j] = min(b * b, c2)
        total_below += below[j]
    # plateau j (0..n): the first j sorted pixels inside, between edges[j] and edges[j + 1]
    edges = np.empty(n + 2)
    edges[0], edges[n + 1] = e_lo, e_hi
    for j in range(n):
        edges[j + 1] = x[mid[j]]
    cost = np.empty(n + 1)
    acc = total_below
    best = np.inf
    for j in range(n + 1):
        if j > 0:
            acc += inside[j - 1] - below[j - 1]
        # a plateau of no width (pixels at the same position) is not one
        cost[j] = acc if edges[j + 1] > edges[j] else np.inf
        if cost[j] < best:
            best = cost[j]
    tol = best + 1e-12 * max(best, 1e-30)
    first, last = -1, -1
    for j in range(n + 1):
        if cost[j] <= tol:
            if first < 0:
                first = j
            last = j
    return 0.5 * (edges[first] + edges[last + 1])


@njit(cache=True, nogil=True)
def locate(px, py, resid, rx, ry, rn, cx, cy, ux, uy, half_l, half_w, footprint, sigma, h,
           band_px, corner_px):
    """The kernel of ``locate_sides`` on flat arrays.

    ``px, py`` (n,): pixels on the top plane (2-D frame); ``resid`` (n,): their residuals (NaN:
    no reading); ``rx, ry, rn`` (n,): their rays along the plane axes and normal; the rectangle
    centre ``(cx, cy)``, long axis ``(ux, uy)`` and half extents. Returns ``(ok, e (4,),
    dtheta)``: the outward moves of the sides (+v long, -v long, +u short, -u short), and the
    turn (NaN when no long side could give one); ``ok`` False when a side has too few pixels.
    """
    n = len(px)
    vx, vy = -uy, ux
    band, corner = band_px * footprint, corner_px * footprint
    cu, cv = cx * ux + cy * uy, cx * vx + cy * vy
    # segments: 0, 1 = +v long side, halves s < 0 and s >= 0; 2, 3 = -v long side, likewise;
    # 4 = +u short side; 5 = -u short side; -1 = none
    seg = np.full(n, -1, dtype=np.int8)
    n_seg = np.zeros(6, dtype=np.int64)
    for i in range(n):
        if not np.isfinite(resid[i]):
            continue
        s = px[i] * ux + py[i] * uy - cu
        t = px[i] * vx + py[i] * vy - cv
        out_s, out_t = abs(s) - half_l, abs(t) - half_w
        if abs(out_t) < band and out_s < -corner:  # a long side first
            k = (0 if t > 0 else 2) + (1 if s >= 0 else 0)
        elif abs(out_s) < band and out_t < -corner:
            k = 4 if s > 0 else 5
        else:
            continue
        seg[i] = k
        n_seg[k] += 1
    counts = np.array([n_seg[0] + n_seg[1], n_seg[2] + n_seg[3], n_seg[4], n_seg[5]])
    e = np.zeros(4)
    if counts.min() < _MIN_PIXELS:
        return False, e, np.nan
    starts = np.zeros(7, dtype=np.int64)
    for k in range(6):
        starts[k + 1] = starts[k] + n_seg[k]
    m = starts[6]
    # per pixel, grouped by segment: position across its side (outward), along the long axis,
    # residual, and the inverse of tau, the ray's inward motion per unit of descent (> 0 where
    # the side face is visible)
    x, along, r, inv_tau = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    fill = starts[:6].copy()
    n_ahead = np.zeros(4, dtype=np.int64)  # pixels with tau > 0, per side
    for i in range(n):
        k = seg[i]
        if k < 0:
            continue
        j = fill[k]
        fill[k] += 1
        s = px[i] * ux + py[i] * uy - cu
        t = px[i] * vx + py[i] * vy - cv
        if k < 4:
            x[j] = abs(t) - half_w
            outward = rx[i] * vx + ry[i] * vy
            side = k // 2
        else:
            x[j] = abs(s) - half_l
            outward = rx[i] * ux + ry[i] * uy
            side = k - 2
        if side == 1 or side == 3:
            outward = -outward
        along[j] = s
        r[j] = resid[i]
        tau = outward / rn[i]
        if tau > 0:
            n_ahead[side] += 1
        inv_tau[j] = 1.0 / max(tau, 1e-6)
    # At least a pixel footprint: with (near) noise-free depth a tighter truncation saturates
    # every side-face pixel and flattens the cost of a visible side.
    c = max(3.0 * sigma, footprint)
    c2 = c * c
    coarse, fine, halfg = COARSE_PX * footprint, FINE_PX * footprint, HALF_PX * footprint
    side_lo = np.array([starts[0], starts[2], starts[4], starts[5]])
    side_hi = np.array([starts[2], starts[4], starts[5], starts[6]])
    visible = np.zeros(4, dtype=np.bool_)
    for side in range(4):
        lo, hi = side_lo[side], side_hi[side]
        if 2 * n_ahead[side] > counts[side]:
            visible[side] = True
            e0 = _visible_edge(x, r, inv_tau, lo, hi, 0.0, coarse, h, c2)
            e[side] = _visible_edge(x, r, inv_tau, lo, hi, e0, fine, h, c2)
        else:
            e[side] = _hidden_edge(x, r, lo, hi, coarse[0], coarse[-1], h, c)
    # The two halves of a long side whose face is seen, located apart, give its direction:
    # the face's depths vary continuously with the edge, which resolves the direction to
    # sub-pixel accuracy where a binary outline (all a hidden side offers) does not, near the
    # pixel axes. The short sides, half as long with half the pixels, would add an eighth.
    wsum, wtilt = 0.0, 0.0
    for side in range(2):
        a0, a1, a2 = starts[2 * side], starts[2 * side + 1], starts[2 * side + 2]
        n0, n1 = a1 - a0, a2 - a1
        if not visible[side] or min(n0, n1) < _MIN_PIXELS:
            continue
        e_first = _visible_edge(x, r, inv_tau, a0, a1, e[side], halfg, h, c2)
        e_second = _visible_edge(x, r, inv_tau, a1, a2, e[side], halfg, h, c2)
        span = along[a1:a2].mean() - along[a0:a1].mean()
        # +v side: an outward move growing with s turns counter-clockwise; -v side: clockwise
        tilt = (e_second - e_first) / span * (1.0 if side == 0 else -1.0)
        weight = span * span * min(n0, n1)
        wsum += weight
        wtilt += weight * tilt
    return True, e, (wtilt / wsum if wsum > 0 else np.nan)


@njit(cache=True, nogil=True)
def _row_span(quad, v):
    """Columns ``(lo, hi)`` (inclusive; ``lo > hi`` when none) whose pixel centres on the row
    with centre line ``v`` lie inside the convex quadrilateral ``quad`` (4, 2), image (u, v)."""
    lo, hi = np.inf, -np.inf
    for k in range(4):
        pu, pv = quad[k, 0], quad[k, 1]
        qu, qv = quad[(k + 1) % 4, 0], quad[(k + 1) % 4, 1]
        # the edge spans the row's centre line (a horizontal edge never does: its ends do)
        if qv != pv and (v - pv) * (v - qv) <= 0.0:
            u = pu + (v - pv) * (qu - pu) / (qv - pv)
            lo, hi = min(lo, u), max(hi, u)
    if lo > hi:
        return 0, -1
    return int(np.ceil(lo - 0.5)), int(np.floor(hi - 0.5))


@njit(cache=True, nogil=True)
def ring_samples(depth, fx, skew, cx, fy, cy, outer, inner, basis, normal, offset):
    """The pixels inside the image quad ``outer`` but not ``inner`` (4, 2) (the ring around the
    rectangle's outline), each seen through the plane ``normal . p = offset`` (camera frame).

    Returns ``(px, py, resid, rx, ry, rn)`` (m,): where the pixel's ray ``(x, y, 1)`` meets the
    plane, in the plane frame with axes ``basis`` (2, 3) (origin ``offset * normal``); the
    measured point's signed distance to the plane along the ray's depth scale (``z * (n . ray)
    - offset``; NaN for no reading); and the ray's components along the two axes and the normal.
    """
    H, W = depth.shape
    v_lo, v_hi = outer[:, 1].min(), outer[:, 1].max()
    r0, r1 = max(int(np.floor(v_lo)), 0), min(int(np.ceil(v_hi)) + 1, H)
    spans = np.empty((max(r1 - r0, 0), 4), dtype=np.int64)
    total = 0
    for i in range(r1 - r0):
        v = r0 + i + 0.5
        a, b = _row_span(outer, v)
        a, b = max(a, 0), min(b, W - 1)
        ia, ib = _row_span(inner, v)
        spans[i, 0], spans[i, 1], spans[i, 2], spans[i, 3] = a, b, ia, ib
        for col in range(a, b + 1):
            if not ia <= col <= ib:
                total += 1
    px, py, resid = np.empty(total), np.empty(total), np.empty(total)
    rx, ry, rn = np.empty(total), np.empty(total), np.empty(total)
    bx, by, bz = basis[0, 0], basis[0, 1], basis[0, 2]
    qx, qy, qz = basis[1, 0], basis[1, 1], basis[1, 2]
    nx, ny, nz = normal[0], normal[1], normal[2]
    j = 0
    for i in range(r1 - r0):
        row = r0 + i
        yn = (row + 0.5 - cy) / fy
        a, b, ia, ib = spans[i, 0], spans[i, 1], spans[i, 2], spans[i, 3]
        for col in range(a, b + 1):
            if ia <= col <= ib:
                continue
            xn = (col + 0.5 - cx - skew * yn) / fx
            d0 = bx * xn + by * yn + bz
            d1 = qx * xn + qy * yn + qz
            dn = nx * xn + ny * yn + nz
            t = offset / dn  # ray parameter (= z-depth) where the ray meets the plane
            z = depth[row, col]
            px[j], py[j] = d0 * t, d1 * t
            resid[j] = z * dn - offset if z > 0 else np.nan
            rx[j], ry[j], rn[j] = d0, d1, dn
            j += 1
    return px, py, resid, rx, ry, rn

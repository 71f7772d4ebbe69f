"""The centre-of-mass screen: a fast necessary condition for standing, not a verdict.

A brick as placed must have its centre over the convex hull of its contact with the layer below,
and the structure above an interface (layer k on layer k-1, or layer 0 on the ground), taken as
one rigid body, must have its centre of mass over the hull of that interface's contact, after
every placement from the interface's completion on. Failing either proves the column falls;
passing both proves nothing (the bricks of a layer are separate blocks), which is what the
equilibrium analysis decides. Its margins are from the clipped contact pieces
(:class:`~workbench.design.stability.contacts.ContactPieces`), hulls and distances from shapely's
vectorised operations; the interface sweep is near-linear in the bricks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from workbench.design.column import Column
from workbench.design.stability.contacts import ContactPieces


@dataclass(frozen=True)
class ComScreen:
    """The screen's margins, signed distances in m, positive inside.

    brick_margin_m : (N,) float, from each brick's centre to the boundary of its contact hull as
        placed (-inf with no contact).
    interface_margin_m : (L,) float, the worst, over every build state from the interface's
        completion on, of the centre of mass above interface k to its contact hull.
    interface_worst_brick : (L,) int, the brick whose placement gave that worst state.
    """

    brick_margin_m: np.ndarray
    interface_margin_m: np.ndarray
    interface_worst_brick: np.ndarray


def com_screen(column: Column, pieces: ContactPieces) -> ComScreen:
    """The screen of ``column`` from its contact ``pieces``: per-brick margins as placed and
    per-interface margins as built. Every build state from an interface's completion on is
    covered: the centre of mass of the bricks above the interface after each placement, from
    cumulative sums."""
    # Contact hulls: layer 0 rests on its whole footprint, bricks above on their pieces.
    corners = pieces.footprints_xy
    on_ground = np.flatnonzero(column.layer == 0)
    all_xy = np.concatenate([pieces.vertices_xy_m, np.pad(corners[on_ground], ((0, 0), (0, 4), (0, 0)), mode="edge")])
    all_count = np.concatenate([pieces.count, np.full(len(on_ground), 4)])
    all_owner = np.concatenate([pieces.upper, on_ground])
    out = ComScreen(*_margins(column, column.layer_bounds(), all_xy, all_count, all_owner))
    for a in (out.brick_margin_m, out.interface_margin_m, out.interface_worst_brick):
        a.setflags(write=False)
    return out


def _margins(column: Column, bounds, all_xy, all_count, all_owner):
    """The margins of :func:`com_screen` from every contact hull's vertices (``all_xy`` (m, 8, 2),
    the first ``all_count`` (m,) real) and their bricks ``all_owner`` (m,).

    Returns (brick_margin (N,), interface_margin (L,), interface_worst (L,)). Every build state
    from an interface's completion on is covered: the centre of mass of the bricks above the
    interface after each placement, from cumulative sums.
    """
    n, n_layers = len(column), column.n_layers
    hulls = _grouped_hulls(all_xy, all_count, all_owner, n)
    brick_margin = _signed_distance_to_hulls(column.positions_m[:, :2], hulls)
    if n == 0:
        return brick_margin, np.zeros(0), np.zeros(0, np.int64)
    origin = column.positions_m[:, :2].mean(axis=0)
    mass = column.relative_mass()  # half bricks weigh half
    csum = np.concatenate([[[0.0, 0.0]], np.cumsum(mass[:, None] * (column.positions_m[:, :2] - origin), axis=0)])
    msum = np.concatenate([[0.0], np.cumsum(mass)])
    hull_per_layer = _grouped_hulls(all_xy, all_count, column.layer[all_owner], n_layers)

    def planes_of(k):
        planes = _hull_halfplanes(hull_per_layer[k]) if not hull_per_layer[k].is_empty else None
        if planes is None:
            return None
        normals, offsets = planes
        return normals, offsets - normals @ origin  # the same half-planes, about the shifted origin

    interface_margin, interface_worst = _interface_sweep(csum, msum, bounds, n, planes_of, lambda k: bounds[k + 1] - 1)
    for k in np.flatnonzero(np.isfinite(interface_margin) & (interface_margin < 0)):
        # Outside: the half-plane value only bounds the distance; measure it.
        t, b = interface_worst[k], bounds[k]
        com = (csum[t + 1] - csum[b]) / (msum[t + 1] - msum[b]) + origin
        interface_margin[k] = float(_signed_distance_to_hulls(com[None, :], np.array([hull_per_layer[k]]))[0])
    return brick_margin, interface_margin, interface_worst


def _grouped_hulls(vertices, count, owner, n_groups):
    """Convex hull of the real vertices of all pieces owned by each group: (n_groups,) geometries."""
    real = np.arange(vertices.shape[1])[None, :] < count[:, None]
    pts = vertices[real]
    who = np.broadcast_to(owner[:, None], real.shape)[real]
    out = np.full(n_groups, None, dtype=object)
    if len(pts):
        order = np.argsort(who, kind="stable")
        shapely.multipoints(pts[order], indices=who[order], out=out)
    hulls = shapely.convex_hull(out)
    return np.where(shapely.is_missing(hulls), shapely.Polygon(), hulls)


def _signed_distance_to_hulls(points_xy, hulls):
    """(n,) signed distance from each point to the boundary of its convex hull (positive inside)."""
    pts = shapely.points(points_xy)
    dist = shapely.distance(pts, shapely.boundary(hulls))
    inside = shapely.contains_properly(hulls, pts)
    dist = np.where(inside, dist, -dist)
    return np.where(shapely.is_empty(hulls), -np.inf, dist)


def _hull_halfplanes(hull):
    """Inward unit normals (k, 2) and offsets (k,) of a convex polygon: n.p - c >= 0 inside."""
    if hull.geom_type != "Polygon":  # a degenerate contact (a line or a point) has no inside
        return None
    xy = shapely.get_coordinates(shapely.get_exterior_ring(hull))
    if len(xy) < 4:
        return None
    xy = xy[:-1]
    area2 = np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - np.roll(xy[:, 0], -1) * xy[:, 1])
    e = np.roll(xy, -1, axis=0) - xy
    n = np.stack([-e[:, 1], e[:, 0]], -1) * np.sign(area2)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return n, np.einsum("ij,ij->i", n, xy)



#: States per block of the interface sweep: a block is evaluated point by point only when a
#: bound over the whole block could beat the worst margin found so far.
SWEEP_BLOCK = 512


def _interface_sweep(csum, msum, bounds, n, planes_of, start_of):
    """Worst centre-of-mass margin of every interface over its build states, in near-linear time.

    csum : (N + 1, 2) cumulative mass-weighted sums of brick centres (shifted to the column's mean,
    so that the bounds below stay tight) and msum (N + 1,) the cumulative masses (> 0 each); for
    interface k the states are the last brick placed t in [start_of(k), N), the centre of mass
    (csum[t + 1] - csum[b]) / (msum[t + 1] - msum[b]) with b the interface's first brick; planes_of(k) gives its hull's half-planes (normals (m, 2), offsets
    (m,)) or None. Returns (margin (L,), worst state (L,)), margins as half-plane values.

    Every block of SWEEP_BLOCK states has the range of csum precomputed; the centre of mass of
    any state in it lies in a box (numerator range over denominator range), whose worst corner
    bounds the block's margins from below. Blocks that cannot beat the worst margin so far are
    skipped, which for columns whose centre of mass settles (every generated column: each
    complete layer's centre is on the axis) leaves a few blocks per interface.
    """
    n_layers = len(bounds) - 1
    margin = np.full(n_layers, np.inf)
    worst = np.full(n_layers, -1, dtype=np.int64)
    blocks = np.arange(0, n, SWEEP_BLOCK)
    ends = np.minimum(blocks + SWEEP_BLOCK, n)
    # Range of csum[t + 1] over the states t of each block.
    lo = np.minimum.reduceat(csum[1:], blocks, axis=0)
    hi = np.maximum.reduceat(csum[1:], blocks, axis=0)

    def exact(t, b, normals, offsets):
        com = (csum[t + 1] - csum[b]) / (msum[t + 1] - msum[b])[:, None]
        m = np.min(com @ normals.T - offsets[None, :], axis=1)
        i = int(np.argmin(m))
        return float(m[i]), int(t[i])

    for k in range(n_layers):
        planes = planes_of(k)
        if planes is None:
            margin[k], worst[k] = -np.inf, bounds[k]
            continue
        normals, offsets = planes
        b, e = int(bounds[k]), int(start_of(k))
        first_end = min(n, (e // SWEEP_BLOCK + 1) * SWEEP_BLOCK)
        best, best_t = exact(np.arange(e, first_end), b, normals, offsets)
        later = np.arange(first_end // SWEEP_BLOCK, len(blocks)) if first_end < n else np.zeros(0, int)
        if len(later):
            d_lo = (msum[blocks[later] + 1] - msum[b])[:, None]
            d_hi = (msum[ends[later]] - msum[b])[:, None]
            num_lo, num_hi = lo[later] - csum[b], hi[later] - csum[b]
            q = np.stack([num_lo / d_lo, num_lo / d_hi, num_hi / d_lo, num_hi / d_hi])  # (4, J, 2)
            box_lo, box_hi = q.min(axis=0), q.max(axis=0)
            corners = np.stack([box_lo, np.stack([box_lo[:, 0], box_hi[:, 1]], -1),
                                np.stack([box_hi[:, 0], box_lo[:, 1]], -1), box_hi], axis=1)  # (J, 4, 2)
            bound = np.min(corners @ normals.T - offsets, axis=(1, 2))
            for j in later[np.argsort(bound)]:
                if bound[j - later[0]] >= best:
                    break
                m, t = exact(np.arange(blocks[j], ends[j]), b, normals, offsets)
                if m < best:
                    best, best_t = m, t
        margin[k], worst[k] = best, best_t
    return margin, worst


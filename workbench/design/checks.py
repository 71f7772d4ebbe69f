"""Design checks: overlaps, support, static stability as built, size and mass.

Everything works on a :class:`~workbench.design.column.Column` (designed, imported or as built),
vectorised over bricks: candidate pairs come from a k-d tree over (x, y, layer), rectangle
overlap is exact (separating axes), contact areas come from vectorised convex clipping (GEOS
overlays were 8x slower and, on rectangles touching along an edge, returned a whole rectangle
as their intersection), hulls and distances from shapely's vectorised operations.

Stability model: rigid bricks, equal masses, friction enough to prevent sliding. A brick as
placed is stable if its centre lies over the convex hull of its contact with the layer below.
The structure above an interface (layer k on layer k-1, or layer 0 on the ground) is stable if
its centre of mass lies inside the convex hull of the contact region; this is checked after
every brick placement from the moment the interface's upper layer is complete (before that,
the per-brick rule implies it: a centre of mass of bricks each over its own contact hull lies
over the union's hull).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from scipy.spatial import cKDTree

from workbench.design.column import Column
from workbench.design.geometry import clip_convex_quads, rectangle_corners_xy

#: Bricks closer than this (metres of penetration) count as touching, not overlapping.
TOUCH_TOLERANCE_M = 1e-7
#: Neighbours of one layer closer than this count as touching: real bricks, with their
#: dimensional tolerances, would collide there (the polygon formulas put corners at zero gap).
JOINT_GAP_M = 1e-4
#: Bricks of one layer count as neighbours, for the joint report, when their bounding circles
#: come within this of each other (for overlaps, only circles that meet matter).
JOINT_HORIZON_M = 0.02


@dataclass(frozen=True)
class Overlap:
    layer: int
    brick_a: int
    brick_b: int
    depth_m: float


@dataclass(frozen=True)
class CheckReport:
    """The outcome of :func:`check_column`. Brick ids are build-order indices.

    support_share : (N,) float in [0, 1], share of each footprint resting on the layer below
        (1 for layer 0, on the ground).
    brick_margin_m : (N,) float, signed distance from each brick's centre to the boundary of its
        contact hull as placed (positive inside).
    interface_margin_m : (L,) float, worst signed distance, over every build state from the
        interface's completion on, of the centre of mass above interface k to its contact hull.
    interface_worst_brick : (L,) int, the brick whose placement gave that worst state.
    touching_pairs : neighbours of one layer that touch without overlapping (gap under
        ``JOINT_GAP_M``); not a failure, but the design leaves no joint for brick tolerances.
    min_joint_gap_m : smallest distance between neighbours of one layer (bricks whose bounding
        circles come within ``JOINT_HORIZON_M``; inf with none).
    """

    n_bricks: int
    n_layers: int
    bricks_per_layer: tuple[int, ...]
    overlaps: tuple[Overlap, ...]
    support_share: np.ndarray
    brick_margin_m: np.ndarray
    interface_margin_m: np.ndarray
    interface_worst_brick: np.ndarray
    min_support_required: float
    footprint_area_m2: float
    height_m: float
    bbox_min_m: tuple[float, float, float]
    bbox_max_m: tuple[float, float, float]
    mass_kg: float
    density_kg_m3: float
    failures: tuple[str, ...] = field(default=())
    touching_pairs: tuple[tuple[int, int], ...] = field(default=())
    min_joint_gap_m: float = float("inf")

    @property
    def passed(self) -> bool:
        return not self.failures

    @property
    def min_support(self) -> float:
        return float(self.support_share.min()) if self.n_bricks else 1.0

    @property
    def stability_margin_m(self) -> float:
        """Worst margin over every brick as placed and every interface as built."""
        if not self.n_bricks:
            return 0.0
        return float(min(self.brick_margin_m.min(), self.interface_margin_m.min()))

    @property
    def low_support_bricks(self) -> np.ndarray:
        return np.flatnonzero(self.support_share < self.min_support_required)

    @property
    def unstable_bricks(self) -> np.ndarray:
        return np.flatnonzero(self.brick_margin_m <= 0)

    @property
    def unstable_interfaces(self) -> np.ndarray:
        return np.flatnonzero(self.interface_margin_m <= 0)

    @property
    def flagged_bricks(self) -> np.ndarray:
        """Bricks that fail support or stability, or take part in an overlap (for viewers)."""
        ids = [self.low_support_bricks, self.unstable_bricks]
        ids += [np.array([o.brick_a, o.brick_b]) for o in self.overlaps]
        return np.unique(np.concatenate(ids)).astype(int)

    def summary(self) -> dict:
        """Headline figures, JSON-ready (what the designer panel shows)."""
        return {
            "passed": self.passed,
            "bricks": self.n_bricks,
            "layers": self.n_layers,
            "overlaps": len(self.overlaps),
            "min_support": round(self.min_support, 4),
            "low_support_bricks": int(len(self.low_support_bricks)),
            "stability_margin_mm": round(1e3 * self.stability_margin_m, 2),
            "touching_pairs": len(self.touching_pairs),
            "min_joint_gap_mm": round(1e3 * self.min_joint_gap_m, 3) if np.isfinite(self.min_joint_gap_m) else None,
            "footprint_area_m2": round(self.footprint_area_m2, 5),
            "height_m": round(self.height_m, 4),
            "bbox_m": [[round(float(v), 4) for v in self.bbox_min_m], [round(float(v), 4) for v in self.bbox_max_m]],
            "mass_kg": round(self.mass_kg, 2),
        }

    def __str__(self) -> str:
        lo, hi = np.asarray(self.bbox_min_m), np.asarray(self.bbox_max_m)
        size = hi - lo
        per_layer = sorted(set(self.bricks_per_layer))
        lines = [
            f"design check: {'PASSED' if self.passed else 'FAILED'}",
            f"  bricks            {self.n_bricks} in {self.n_layers} layers "
            f"({', '.join(map(str, per_layer))} per layer)",
            f"  overlaps          {len(self.overlaps)}",
            f"  min support       {100 * self.min_support:.1f} % of a footprint "
            f"(required {100 * self.min_support_required:.0f} %)",
            f"  stability margin  {1e3 * self.stability_margin_m:.1f} mm "
            f"(bricks as placed {1e3 * self.brick_margin_m.min():.1f} mm, "
            f"structure above each interface {1e3 * self.interface_margin_m.min():.1f} mm)",
            "  joints            " + (
                f"{len(self.touching_pairs)} neighbour pairs touch with no gap (brick tolerances need one)"
                if self.touching_pairs else (f"smallest gap between neighbours {1e3 * self.min_joint_gap_m:.1f} mm"
                                             if np.isfinite(self.min_joint_gap_m) else "no neighbours in a layer")),
            f"  footprint         {self.footprint_area_m2:.4f} m^2 on the ground; plan "
            f"{size[0]:.3f} x {size[1]:.3f} m",
            f"  height            {self.height_m:.3f} m",
            f"  bounding box      [{lo[0]:.3f}, {lo[1]:.3f}, {lo[2]:.3f}] to [{hi[0]:.3f}, {hi[1]:.3f}, {hi[2]:.3f}] m",
            f"  mass              {self.mass_kg:.1f} kg at {self.density_kg_m3:g} kg/m^3",
        ]
        for f in self.failures:
            lines.append(f"  FAIL {f}")
        return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
def rectangle_overlap_depth_m(ca, yaw_a, cb, yaw_b, length_m, width_m):
    """Exact separating-axis overlap of pairs of equal rectangles.

    ca, cb : (n, 2) float centres; yaw_a, yaw_b : (n,) float. Returns (n,) float: the smallest
    interval overlap over the four candidate axes, i.e. the penetration depth when positive and
    minus the separation along the best separating axis when negative.
    """
    hl, hw = 0.5 * length_m, 0.5 * width_m
    ua = np.stack([np.cos(yaw_a), np.sin(yaw_a)], -1)
    va = np.stack([-ua[:, 1], ua[:, 0]], -1)
    ub = np.stack([np.cos(yaw_b), np.sin(yaw_b)], -1)
    vb = np.stack([-ub[:, 1], ub[:, 0]], -1)
    d = cb - ca
    depth = np.full(len(d), np.inf)
    for axis in (ua, va, ub, vb):
        ra = hl * np.abs(np.einsum("ij,ij->i", ua, axis)) + hw * np.abs(np.einsum("ij,ij->i", va, axis))
        rb = hl * np.abs(np.einsum("ij,ij->i", ub, axis)) + hw * np.abs(np.einsum("ij,ij->i", vb, axis))
        depth = np.minimum(depth, ra + rb - np.abs(np.einsum("ij,ij->i", d, axis)))
    return depth


def rectangle_distance_m(ca, yaw_a, cb, yaw_b, length_m, width_m):
    """Euclidean distance between pairs of equal rectangles (0 where they touch or overlap).

    ca, cb : (n, 2) float centres; yaw_a, yaw_b : (n,) float. Returns (n,) float. The closest
    points of two disjoint convex polygons include a vertex of one, so this is the smallest
    distance from a corner of either to a side of the other. The separating-axis depth is
    smaller where the closest points are two corners (the joint at a polygon's corner).
    """
    a = rectangle_corners_xy(ca, yaw_a, length_m, width_m)
    b = rectangle_corners_xy(cb, yaw_b, length_m, width_m)

    def corner_to_sides(p, q):
        start, d = q, np.roll(q, -1, axis=1) - q  # (n, 4, 2): the sides of q
        rel = p[:, :, None, :] - start[:, None, :, :]  # (n, corner, side, 2)
        t = np.clip(np.einsum("npsk,nsk->nps", rel, d) / np.einsum("nsk,nsk->ns", d, d)[:, None, :], 0.0, 1.0)
        gap = rel - t[..., None] * d[:, None, :, :]
        return np.sqrt(np.einsum("npsk,npsk->nps", gap, gap)).min(axis=(1, 2))

    overlapping = rectangle_overlap_depth_m(ca, yaw_a, cb, yaw_b, length_m, width_m) >= 0
    return np.where(overlapping, 0.0, np.minimum(corner_to_sides(a, b), corner_to_sides(b, a)))


def _joints(column: Column, pair_i, pair_j, pair_depth):
    """The touching pairs (indices into the pair arrays) and the smallest distance between
    neighbours that do not overlap (inf with none).

    The separating-axis separation never exceeds the distance, so the distance is computed only
    for the pairs whose separation could make them touch or beat the best distance found among
    the closest few: a few pairs per layer, not every neighbour of a 100,000-brick column.
    """
    apart = np.flatnonzero(pair_depth <= TOUCH_TOLERANCE_M)
    if len(apart) == 0:
        return apart, float("inf")
    l, w, _ = column.brick_dims_m
    separation = -pair_depth[apart]

    def distance(idx):
        i, j = pair_i[idx], pair_j[idx]
        return rectangle_distance_m(column.positions_m[i, :2], column.yaw_rad[i],
                                    column.positions_m[j, :2], column.yaw_rad[j], l, w)

    closest = apart[np.argsort(separation)[:64]]
    best = float(np.min(distance(closest)))
    near = apart[separation < max(best, JOINT_GAP_M)]
    gap = distance(near)
    return near[gap < JOINT_GAP_M], float(min(best, np.min(gap, initial=np.inf)))


def _layer_lifted_points(column: Column, layer_offset: int = 0):
    """(N, 3) points: xy plus the layer scaled far beyond any brick pair's reach."""
    l, w, _ = column.brick_dims_m
    reach = float(np.hypot(l, w))
    p = np.empty((len(column), 3))
    p[:, :2] = column.positions_m[:, :2]
    p[:, 2] = (column.layer + layer_offset) * (4.0 * reach)
    return p, reach


def _neighbour_depths(column: Column, margin_m: float = 0.0):
    """Pairs (i, j), i < j, of one layer whose bounding circles come within ``margin_m``, and
    their SAT overlap depth (negative: separation), as three (P,) arrays."""
    if len(column) < 2:
        return np.zeros(0, int), np.zeros(0, int), np.zeros(0)
    pts, reach = _layer_lifted_points(column)
    pairs = cKDTree(pts).query_pairs(r=reach * (1 + 1e-9) + margin_m, output_type="ndarray")
    if len(pairs) == 0:
        return np.zeros(0, int), np.zeros(0, int), np.zeros(0)
    i, j = pairs[:, 0], pairs[:, 1]
    l, w, _ = column.brick_dims_m
    depth = rectangle_overlap_depth_m(
        column.positions_m[i, :2], column.yaw_rad[i], column.positions_m[j, :2], column.yaw_rad[j], l, w
    )
    return i, j, depth


def find_overlaps(column: Column, tolerance_m: float = TOUCH_TOLERANCE_M) -> tuple[Overlap, ...]:
    """Every pair of bricks in one layer whose footprints overlap by more than ``tolerance_m``."""
    return _overlaps_from(column, *_neighbour_depths(column), tolerance_m)


def _overlaps_from(column: Column, i, j, depth, tolerance_m: float = TOUCH_TOLERANCE_M) -> tuple[Overlap, ...]:
    hit = np.flatnonzero(depth > tolerance_m)
    order = np.lexsort((j[hit], i[hit]))
    hit = hit[order]
    return tuple(
        Overlap(int(column.layer[i[h]]), int(min(i[h], j[h])), int(max(i[h], j[h])), float(depth[h])) for h in hit
    )


def _contact_pieces(column: Column, corners):
    """Intersections of every brick (layer >= 1) with the bricks of the layer below.

    corners : (N, 4, 2) footprints. Returns (upper (m,) int, vertices (m, 8, 2), count (m,) int,
    area (m,) float) for the nonempty intersections.
    """
    pts, reach = _layer_lifted_points(column)
    below, _ = _layer_lifted_points(column, layer_offset=1)
    # A brick of layer k-1 lifted by one layer sits where layer k's bricks are.
    sdm = cKDTree(pts).sparse_distance_matrix(cKDTree(below), reach * (1 + 1e-9), output_type="ndarray")
    upper, lower = sdm["i"].astype(np.int64), sdm["j"].astype(np.int64)
    vertices, count, area = clip_convex_quads(corners[upper], corners[lower])
    keep = area > 1e-12
    order = np.argsort(upper[keep], kind="stable")
    return upper[keep][order], vertices[keep][order], count[keep][order], area[keep][order]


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


def _min_halfplane_margin(points, normals, offsets, chunk: int = 8192):
    """min over points of min over edges of (n . p - c): the worst margin and its point index.

    Exact, but it evaluates only the points that can matter: every half-plane value is 1-Lipschitz,
    so a point at distance r from a centre with margin m0 has a margin of at least m0 - r. The
    point with the lowest bound is evaluated first; then only points whose bound is below it.
    """
    centre = points.mean(axis=0)
    m0 = float(np.min(normals @ centre - offsets))
    bound = m0 - np.linalg.norm(points - centre, axis=1)

    def exact(idx):
        return np.min(points[idx] @ normals.T - offsets[None, :], axis=1)

    best_i = int(np.argmin(bound))
    best = float(exact(np.array([best_i]))[0])
    cand = np.flatnonzero(bound < best)
    for start in range(0, len(cand), chunk):
        idx = cand[start:start + chunk]
        margin = exact(idx)
        j = int(np.argmin(margin))
        if margin[j] < best:
            best, best_i = float(margin[j]), int(idx[j])
    return best, best_i


def check_column(
    column: Column,
    *,
    density_kg_m3: float = 1800.0,
    min_support: float = 0.5,
) -> CheckReport:
    """Run every design check on ``column``; see the module docstring for the models.

    density_kg_m3 : brick density for the mass (clay brick about 1800).
    min_support : share of a footprint that must rest on the layer below, in [0, 1].
    """
    if not (np.isfinite(density_kg_m3) and density_kg_m3 > 0):
        raise ValueError(f"density_kg_m3 must be a positive finite number, got {density_kg_m3!r}")
    if not (np.isfinite(min_support) and 0.0 <= min_support <= 1.0):
        raise ValueError(f"min_support must be in [0, 1], got {min_support!r}")
    n = len(column)
    l, w, h = (float(v) for v in column.brick_dims_m)
    bounds = column.layer_bounds()
    n_layers = column.n_layers
    per_layer = tuple(int(v) for v in np.diff(bounds))
    pair_i, pair_j, pair_depth = _neighbour_depths(column, JOINT_HORIZON_M)
    overlaps = _overlaps_from(column, pair_i, pair_j, pair_depth)
    touch, min_gap = _joints(column, pair_i, pair_j, pair_depth)
    touching = tuple((int(a), int(b)) for a, b in zip(pair_i[touch], pair_j[touch]))

    corners = column.footprints_xy()
    upper, piece_xy, piece_count, piece_area = _contact_pieces(column, corners)
    area = np.bincount(upper, weights=piece_area, minlength=n)
    support = np.where(column.layer == 0, 1.0, np.clip(area / (l * w), 0.0, 1.0))

    # Per-brick contact hulls: layer 0 rests on its whole footprint, bricks above on their pieces.
    on_ground = np.flatnonzero(column.layer == 0)
    all_xy = np.concatenate([piece_xy, np.pad(corners[on_ground], ((0, 0), (0, 4), (0, 0)), mode="edge")])
    all_count = np.concatenate([piece_count, np.full(len(on_ground), 4)])
    all_owner = np.concatenate([upper, on_ground])
    hulls = _grouped_hulls(all_xy, all_count, all_owner, n)
    floating = (column.layer > 0) & (area <= 1e-12)
    brick_margin = _signed_distance_to_hulls(column.positions_m[:, :2], hulls)

    # Interfaces: contact region of layer k with layer k-1 (k = 0: layer 0 on the ground).
    interface_margin = np.full(n_layers, np.inf)
    interface_worst = np.full(n_layers, -1, dtype=np.int64)
    csum = np.concatenate([[[0.0, 0.0]], np.cumsum(column.positions_m[:, :2], axis=0)])
    hull_per_layer = _grouped_hulls(all_xy, all_count, column.layer[all_owner], n_layers)
    for k in range(n_layers):
        planes = _hull_halfplanes(hull_per_layer[k]) if not hull_per_layer[k].is_empty else None
        if planes is None:
            interface_margin[k], interface_worst[k] = -np.inf, bounds[k]
            continue
        t = np.arange(bounds[k + 1] - 1, n)  # states: the last brick placed, from layer k complete
        com = (csum[t + 1] - csum[bounds[k]]) / (t + 1 - bounds[k])[:, None]
        worst_margin, worst = _min_halfplane_margin(com, *planes)
        interface_margin[k], interface_worst[k] = worst_margin, t[worst]
        if worst_margin < 0:  # outside: the half-plane value only bounds the distance
            interface_margin[k] = float(_signed_distance_to_hulls(com[worst:worst + 1], np.array([hull_per_layer[k]]))[0])

    failures: list[str] = []
    for o in overlaps[:20]:
        failures.append(
            f"overlap: bricks {o.brick_a} and {o.brick_b} in layer {o.layer} overlap by {1e3 * o.depth_m:.2f} mm"
        )
    if len(overlaps) > 20:
        failures.append(f"overlap: {len(overlaps) - 20} more overlapping pairs")
    low = np.flatnonzero(support < min_support)
    for b in low[:20]:
        failures.append(
            f"support: brick {b} (layer {column.layer[b]}, index {column.index[b]}) rests "
            f"{100 * support[b]:.1f} % of its footprint on layer {column.layer[b] - 1} "
            f"(required {100 * min_support:.0f} %)"
        )
    if len(low) > 20:
        failures.append(f"support: {len(low) - 20} more bricks below the required support")
    unstable = np.flatnonzero(brick_margin <= 0)
    for b in unstable[:20]:
        why = "has nothing under it" if floating[b] else (
            f"has its centre {-1e3 * brick_margin[b]:.1f} mm outside its contact with layer {column.layer[b] - 1}"
        )
        failures.append(f"stability: brick {b} (layer {column.layer[b]}, index {column.index[b]}) {why}")
    if len(unstable) > 20:
        failures.append(f"stability: {len(unstable) - 20} more bricks unstable as placed")
    for k in np.flatnonzero(interface_margin <= 0)[:20]:
        below = "the ground" if k == 0 else f"layer {k - 1}"
        failures.append(
            f"stability: after brick {interface_worst[k]} is placed, the centre of mass of layers >= {k} "
            f"lies {-1e3 * interface_margin[k]:.1f} mm outside their contact with {below}"
        )

    if n:
        all_corners = corners.reshape(-1, 2)
        bbox_min = (*all_corners.min(axis=0), float(column.positions_m[:, 2].min() - h / 2))
        bbox_max = (*all_corners.max(axis=0), float(column.positions_m[:, 2].max() + h / 2))
        ground = corners[bounds[0]:bounds[1]]
        footprint = float(shapely.area(shapely.union_all(shapely.polygons(np.concatenate([ground, ground[:, :1]], 1)))))
    else:
        bbox_min = bbox_max = (0.0, 0.0, 0.0)
        footprint = 0.0
    for a in (support, brick_margin, interface_margin, interface_worst):
        a.setflags(write=False)
    return CheckReport(
        n_bricks=n,
        n_layers=n_layers,
        bricks_per_layer=per_layer,
        overlaps=overlaps,
        support_share=support,
        brick_margin_m=brick_margin,
        interface_margin_m=interface_margin,
        interface_worst_brick=interface_worst,
        min_support_required=float(min_support),
        footprint_area_m2=footprint,
        height_m=float(bbox_max[2] - bbox_min[2]),
        bbox_min_m=tuple(float(v) for v in bbox_min),
        bbox_max_m=tuple(float(v) for v in bbox_max),
        mass_kg=float(n * l * w * h * density_kg_m3),
        density_kg_m3=float(density_kg_m3),
        failures=tuple(failures),
        touching_pairs=touching,
        min_joint_gap_m=min_gap,
    )

"""Design checks: overlaps, support, static stability as built, size and mass.

Everything works on a :class:`~workbench.design.column.Column` (designed, imported or as built),
vectorised over bricks: candidate pairs come from a k-d tree over (x, y, layer), rectangle
overlap is exact (separating axes), contact areas come from vectorised convex clipping (GEOS
overlays were 8x slower and, on rectangles touching along an edge, returned a whole rectangle
as their intersection), hulls and distances from shapely's vectorised operations.

Stability: rigid-block equilibrium with friction (:mod:`workbench.design.equilibrium`) decides,
for the complete column and for every build state. The older centre-of-mass rule stays as a fast
screen: a brick as placed must have its centre over the convex hull of its contact with the layer
below, and the structure above an interface (layer k on layer k-1, or layer 0 on the ground),
taken as one rigid body, must have its centre of mass over the hull of that interface's contact,
after every placement from the interface's completion on. Both are necessary conditions (failing
them proves the column falls), never sufficient ones: the bricks of a layer are separate blocks.
Above the size limits of :data:`STABILITY_SCOPES` only the screen runs, and the report says the
stability is not verified.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import shapely
from scipy.spatial import cKDTree

from workbench.design.column import Column
from workbench.design.contacts import contact_pieces, layer_lifted_points
from workbench.design.equilibrium import LOAD_DIRECTIONS, EquilibriumReport, JointModel, analyse_equilibrium
from workbench.design.errors import DesignError
from workbench.design.geometry import rectangle_rows, rectangle_separation_m, rectangle_signed_distance_m

#: Bricks closer than this (metres of penetration) count as touching, not overlapping.
TOUCH_TOLERANCE_M = 1e-7
#: Neighbours of one layer closer than this count as touching: real bricks, with their
#: dimensional tolerances, would collide there (the polygon formulas put corners at zero gap).
JOINT_GAP_M = 1e-4
#: Bricks of one layer count as neighbours, for the joint report, when their bounding circles
#: come within this of each other (for overlaps, only circles that meet matter).
JOINT_HORIZON_M = 0.02
#: How much stability analysis ``stability="auto"`` runs, by brick count (measured on this
#: 2-core machine, docs/stability.md): "full" = the complete column, every build state and the
#: load factor (seconds for the 17-layer presets); "states" = without the load factor;
#: "column" = the complete column only; above the last limit only the centre-of-mass screen.
STABILITY_SCOPES = (("full", 200), ("states", 400), ("column", 1000))
STABILITY_CHOICES = ("auto", "full", "states", "column", "screen")
#: Failures of one kind listed one by one before the rest are counted.
LISTED_FAILURES = 20


@dataclass(frozen=True)
class Overlap:
    layer: int
    brick_a: int
    brick_b: int
    depth_m: float


@dataclass(frozen=True)
class CheckReport:
    """The outcome of :func:`check_column` (compute it there, print it with :func:`format_report`
    or ``str``). Brick ids are build-order indices.

    support_share : (N,) float in [0, 1], share of each footprint resting on the layer below
        (1 for layer 0, on the ground).
    brick_margin_m : (N,) float, centre-of-mass screen: signed distance from each brick's centre
        to the boundary of its contact hull as placed (positive inside).
    interface_margin_m : (L,) float, centre-of-mass screen: worst signed distance, over every
        build state from the interface's completion on, of the centre of mass above interface k
        to its contact hull.
    interface_worst_brick : (L,) int, the brick whose placement gave that worst state.
    equilibrium : the rigid-block equilibrium analysis, or None where only the screen ran
        (``stability_scope`` "screen"); ``stability_scope`` says what ran, ``scope_reason`` why.
    touching_pairs : neighbours of one layer that touch without overlapping (gap under
        ``JOINT_GAP_M``); not a failure, but the design leaves no joint for brick tolerances.
    min_joint_gap_m : smallest distance between neighbours of one layer (bricks whose bounding
        circles come within ``JOINT_HORIZON_M``; inf with none).
    floating_bricks : bricks of layer >= 1 with nothing under them.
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
    floating_bricks: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    equilibrium: EquilibriumReport | None = None
    stability_scope: str = "screen"
    scope_reason: str = ""
    layer_of: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    index_of: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    @property
    def passed(self) -> bool:
        """No check failed and the stability is verified (an empty column passes)."""
        return not self.failures

    @property
    def stands(self) -> bool | None:
        """The stability verdict: True stands, False falls, None not verified (screen only,
        and the screen found nothing)."""
        if not self.n_bricks:
            return True
        if self.equilibrium is not None:
            return self.equilibrium.verdict
        return False if self.screen_failed else None

    @property
    def screen_failed(self) -> bool:
        return bool(len(self.unstable_bricks) or len(self.unstable_interfaces))

    @property
    def min_support(self) -> float:
        return float(self.support_share.min()) if self.n_bricks else 1.0

    @property
    def stability_margin_m(self) -> float:
        """Centre-of-mass screen: worst margin over every brick as placed and every interface."""
        if not self.n_bricks:
            return 0.0
        return float(min(self.brick_margin_m.min(), self.interface_margin_m.min()))

    @property
    def low_support_bricks(self) -> np.ndarray:
        return np.flatnonzero(self.support_share < self.min_support_required)

    @property
    def unstable_bricks(self) -> np.ndarray:
        """Bricks failing the screen as placed (their centre outside their contact hull)."""
        return np.flatnonzero(self.brick_margin_m <= 0)

    @property
    def unstable_interfaces(self) -> np.ndarray:
        return np.flatnonzero(self.interface_margin_m <= 0)

    @property
    def flagged_bricks(self) -> np.ndarray:
        """Bricks that fail support or stability, or take part in an overlap (for viewers)."""
        ids = [self.low_support_bricks, self.unstable_bricks, np.asarray(self.floating_bricks, int)]
        ids += [np.array([o.brick_a, o.brick_b]) for o in self.overlaps]
        eq = self.equilibrium
        if eq is not None and eq.failing_brick is not None:
            ids.append(np.array([eq.failing_brick]))
        return np.unique(np.concatenate(ids)).astype(int)

    def summary(self) -> dict:
        """Headline figures, JSON-ready (what the designer panel and ``--json-report`` show)."""
        eq = self.equilibrium
        return {
            "passed": self.passed,
            "stands": self.stands,
            "stability_scope": self.stability_scope,
            "bricks": self.n_bricks,
            "layers": self.n_layers,
            "overlaps": len(self.overlaps),
            "min_support": round(self.min_support, 4),
            "low_support_bricks": int(len(self.low_support_bricks)),
            "stability_margin_mm": round(1e3 * self.stability_margin_m, 2),
            "screen_margin_mm": round(1e3 * self.stability_margin_m, 2),
            "touching_pairs": len(self.touching_pairs),
            "min_joint_gap_mm": round(1e3 * self.min_joint_gap_m, 3) if np.isfinite(self.min_joint_gap_m) else None,
            "footprint_area_m2": round(self.footprint_area_m2, 5),
            "height_m": round(self.height_m, 4),
            "bbox_m": [[round(float(v), 4) for v in self.bbox_min_m], [round(float(v), 4) for v in self.bbox_max_m]],
            "mass_kg": round(self.mass_kg, 2),
            "equilibrium": eq.summary() if eq is not None else None,
        }

    def __str__(self) -> str:
        return format_report(self)


def _brick(report: CheckReport, b: int) -> str:
    return f"brick {b} (layer {report.layer_of[b]}, index {report.index_of[b]})"


def _joint_text(report: CheckReport, j, weight_n: float) -> str:
    below = "the ground" if j.lower < 0 else f"brick {j.lower}"
    return f"{_brick(report, j.upper)} on {below}: {j.tension_n:.1f} N ({j.tension_n / weight_n:.2f} brick weights)"


def _listed(items, describe, rest) -> list[str]:
    """One line per item up to LISTED_FAILURES, then one line counting the rest."""
    lines = [describe(x) for x in items[:LISTED_FAILURES]]
    if len(items) > LISTED_FAILURES:
        lines.append(rest(len(items) - LISTED_FAILURES))
    return lines


def _failures(r: CheckReport) -> list[str]:
    """Every failure of ``r`` as one line each (the report data, put in words)."""
    out = _listed(r.overlaps, lambda o: f"overlap: bricks {o.brick_a} and {o.brick_b} in layer {o.layer} overlap "
                  f"by {1e3 * o.depth_m:.2f} mm", lambda k: f"overlap: {k} more overlapping pairs")
    out += _listed(r.low_support_bricks, lambda b: f"support: {_brick(r, b)} rests {100 * r.support_share[b]:.1f} % "
                   f"of its footprint on layer {r.layer_of[b] - 1} (required {100 * r.min_support_required:.0f} %)",
                   lambda k: f"support: {k} more bricks below the required support")
    out += _listed(r.floating_bricks, lambda b: f"stability: {_brick(r, b)} has nothing under it",
                   lambda k: f"stability: {k} more bricks with nothing under them")
    eq = r.equilibrium
    if eq is None:
        # The screen is a necessary condition: where it fails, the column falls.
        screen = "stability (centre-of-mass screen)"
        leaning = [b for b in r.unstable_bricks if b not in set(r.floating_bricks)]
        out += _listed(leaning, lambda b: f"{screen}: {_brick(r, b)} has its centre {-1e3 * r.brick_margin_m[b]:.1f} mm "
                       f"outside its contact with layer {r.layer_of[b] - 1}",
                       lambda k: f"{screen}: {k} more bricks unstable as placed")
        out += _listed(r.unstable_interfaces, lambda k: f"{screen}: after brick {r.interface_worst_brick[k]} is placed, "
                       f"the centre of mass of layers >= {k} lies {-1e3 * r.interface_margin_m[k]:.1f} mm outside "
                       f"their contact with {'the ground' if k == 0 else f'layer {k - 1}'}",
                       lambda k: f"{screen}: {k} more interfaces")
        if r.n_bricks and not r.screen_failed:
            out.append(f"stability: not verified ({r.scope_reason}); the centre-of-mass screen passes, which is "
                       "necessary but not sufficient")
        return out
    w = eq.brick_weight_n
    if eq.first_failing_state is not None and not len(r.floating_bricks):
        b = eq.failing_brick
        where = "; ".join(_joint_text(r, j, w) for j in eq.failing_joints[:3])
        out.append(f"stability: build state {eq.first_failing_state} (placing {_brick(r, b)}) is not in equilibrium: "
                   f"it needs {eq.failing_tension_n:.1f} N ({eq.failing_tension_n / w:.2f} brick weights) of tension"
                   + (f", most at {where}" if where else ""))
    if not eq.stands and not len(r.floating_bricks):
        where = "; ".join(_joint_text(r, j, w) for j in eq.joints[:3])
        out.append(f"stability: the complete column is not in equilibrium ({eq.model.describe()}): it needs "
                   f"{eq.tension_n:.1f} N ({eq.tension_brick_weights:.1f} brick weights) of tension in "
                   f"{len(eq.joints)} joints, most at {where}")
    return out


def _stability_lines(r: CheckReport) -> list[str]:
    eq = r.equilibrium
    screen = (f"  screen            centre-of-mass rule (not a verdict): margin {1e3 * r.stability_margin_m:.1f} mm "
              f"(bricks as placed {1e3 * r.brick_margin_m.min():.1f} mm, structure above each interface "
              f"{1e3 * r.interface_margin_m.min():.1f} mm)")
    if eq is None:
        verdict = "FALLS (the screen fails)" if r.screen_failed else "NOT VERIFIED"
        return [f"  stability         {verdict}: equilibrium not analysed ({r.scope_reason})", screen]
    w = eq.brick_weight_n
    lines = [f"  stability         {'STANDS' if eq.verdict else 'DOES NOT STAND'} "
             f"({'mortar' if not eq.model.dry else 'dry-stacked'}); model: {eq.model.describe()}"]
    if eq.swept:
        proofs = f"{eq.states_by_load_paths} by their load paths, the rest by the programme"
        if eq.first_failing_state is None:
            lines.append(f"  build states      all {eq.states_checked} stand, in build order ({proofs})")
        else:
            lines.append(f"  build states      {eq.states_checked - 1} stand ({proofs}); state {eq.first_failing_state} "
                         f"(placing {_brick(r, eq.failing_brick)}) does not: the design stands up to "
                         f"{eq.standing_layers} complete layers")
    else:
        lines.append(f"  build states      not checked ({r.scope_reason})")
    lines.append(f"  complete column   {'in equilibrium' if eq.stands else 'not in equilibrium'}"
                 + ("" if eq.stands else f": {eq.proof}" if not np.isfinite(eq.tension_n) else
                    f": needs {eq.tension_n:.1f} N ({eq.tension_brick_weights:.1f} brick "
                    f"weights of {w:.2f} N) of tension in {len(eq.joints)} joints")
                 + (f"; mortar carries tension in {len(eq.joints)} joints" if eq.stands and eq.joints else ""))
    for j in eq.joints[:5]:
        lines.append(f"    tension         {_joint_text(r, j, w)}")
    if eq.load_factor is not None:
        lines.append(f"  stability margin  horizontal load factor {eq.load_factor:.3f} g (worst of "
                     f"{LOAD_DIRECTIONS} directions, at {eq.load_direction_deg:.0f} deg), tilt at failure {eq.tilt_deg:.1f} deg")
    elif eq.stands:
        lines.append(f"  stability margin  load factor not computed ({r.scope_reason})")
    t = eq.timings_s
    lines.append(f"  analysis          programmes of up to {eq.sizes['friction'][0]} rows x {eq.sizes['friction'][1]} "
                 f"columns (friction) and {eq.sizes['vertical_forces'][0]} x {eq.sizes['vertical_forces'][1]} "
                 f"(vertical forces); " + ", ".join(f"{k.replace('_', ' ')} {v:.2f} s" for k, v in t.items()))
    lines.append(screen)
    return lines


def format_report(r: CheckReport) -> str:
    """The report as text: headline, one line per figure, then every failure."""
    lo, hi = np.asarray(r.bbox_min_m), np.asarray(r.bbox_max_m)
    size = hi - lo
    per_layer = sorted(set(r.bricks_per_layer))
    # Not verified, and nothing else wrong: say so rather than "failed".
    status = "PASSED" if r.passed else ("NOT VERIFIED" if r.stands is None and len(r.failures) == 1 else "FAILED")
    lines = [
        f"design check: {status}",
        f"  bricks            {r.n_bricks} in {r.n_layers} layers ({', '.join(map(str, per_layer)) or 0} per layer)",
        f"  overlaps          {len(r.overlaps)}",
        f"  min support       {100 * r.min_support:.1f} % of a footprint (required {100 * r.min_support_required:.0f} %)",
    ]
    if r.n_bricks:
        lines += _stability_lines(r)
    lines += [
        "  joints            " + (
            f"{len(r.touching_pairs)} neighbour pairs touch with no gap (brick tolerances need one)"
            if r.touching_pairs else (f"smallest gap between neighbours {1e3 * r.min_joint_gap_m:.1f} mm"
                                      if np.isfinite(r.min_joint_gap_m) else "no neighbours in a layer")),
        f"  footprint         {r.footprint_area_m2:.4f} m^2 on the ground; plan {size[0]:.3f} x {size[1]:.3f} m",
        f"  height            {r.height_m:.3f} m",
        f"  bounding box      [{lo[0]:.3f}, {lo[1]:.3f}, {lo[2]:.3f}] to [{hi[0]:.3f}, {hi[1]:.3f}, {hi[2]:.3f}] m",
        f"  mass              {r.mass_kg:.1f} kg at {r.density_kg_m3:g} kg/m^3",
    ]
    lines += [f"  FAIL {f}" for f in r.failures]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
def rectangle_overlap_depth_m(ca, yaw_a, cb, yaw_b, length_m, width_m):
    """Exact separating-axis overlap of pairs of equal rectangles.

    ca, cb : (n, 2) float centres; yaw_a, yaw_b : (n,) float. Returns (n,) float: the
    penetration depth when positive and minus the separation along the best separating axis
    when negative (``geometry.rectangle_separation_m``, sign turned).
    """
    return -rectangle_separation_m(rectangle_rows(ca, yaw_a, length_m, width_m),
                                   rectangle_rows(cb, yaw_b, length_m, width_m))


def rectangle_distance_m(ca, yaw_a, cb, yaw_b, length_m, width_m):
    """Euclidean distance between pairs of equal rectangles (0 where they touch or overlap).

    ca, cb : (n, 2) float centres; yaw_a, yaw_b : (n,) float. Returns (n,) float
    (``geometry.rectangle_signed_distance_m``, at least 0). The separating-axis depth is smaller
    where the closest points are two corners (the joint at a polygon's corner).
    """
    d = rectangle_signed_distance_m(rectangle_rows(ca, yaw_a, length_m, width_m),
                                    rectangle_rows(cb, yaw_b, length_m, width_m))
    return np.maximum(d, 0.0)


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


def _neighbour_depths(column: Column, margin_m: float = 0.0):
    """Pairs (i, j), i < j, of one layer whose bounding circles come within ``margin_m``, and
    their SAT overlap depth (negative: separation), as three (P,) arrays."""
    if len(column) < 2:
        return np.zeros(0, int), np.zeros(0, int), np.zeros(0)
    pts, reach = layer_lifted_points(column)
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


def _stability_scope(stability: str, n: int) -> tuple[str, str]:
    """What runs for ``stability`` on ``n`` bricks, and why (for the report)."""
    if stability not in STABILITY_CHOICES:
        raise DesignError(f"stability must be one of {', '.join(STABILITY_CHOICES)}, got {stability!r}")
    if stability != "auto":
        return stability, f"stability={stability!r} was asked for"
    for scope, limit in STABILITY_SCOPES:
        if n <= limit:
            return scope, f"up to {limit} bricks the default analysis is {scope!r}"
    limit = STABILITY_SCOPES[-1][1]
    return "screen", f"{n} bricks exceed the {limit} that the default analyses; use stability='column' or 'states'"


#: States per block of the interface sweep: a block is evaluated point by point only when a
#: bound over the whole block could beat the worst margin found so far.
SWEEP_BLOCK = 512


def _interface_sweep(csum, bounds, n, planes_of, start_of):
    """Worst centre-of-mass margin of every interface over its build states, in near-linear time.

    csum : (N + 1, 2) cumulative sums of brick centres (shifted to the column's mean, so that the
    bounds below stay tight); for interface k the states are the last brick placed
    t in [start_of(k), N), the centre of mass (csum[t + 1] - csum[b]) / (t + 1 - b) with b the
    interface's first brick; planes_of(k) gives its hull's half-planes (normals (m, 2), offsets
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
        com = (csum[t + 1] - csum[b]) / (t + 1 - b)[:, None]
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
            d_lo = (blocks[later] + 1 - b).astype(float)[:, None]
            d_hi = (ends[later] - b).astype(float)[:, None]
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


def _screen(column: Column, corners, bounds, all_xy, all_count, all_owner):
    """The centre-of-mass screen: per-brick margins as placed and per-interface margins as built.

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
    csum = np.concatenate([[[0.0, 0.0]], np.cumsum(column.positions_m[:, :2] - origin, axis=0)])
    hull_per_layer = _grouped_hulls(all_xy, all_count, column.layer[all_owner], n_layers)

    def planes_of(k):
        planes = _hull_halfplanes(hull_per_layer[k]) if not hull_per_layer[k].is_empty else None
        if planes is None:
            return None
        normals, offsets = planes
        return normals, offsets - normals @ origin  # the same half-planes, about the shifted origin

    interface_margin, interface_worst = _interface_sweep(csum, bounds, n, planes_of, lambda k: bounds[k + 1] - 1)
    for k in np.flatnonzero(np.isfinite(interface_margin) & (interface_margin < 0)):
        # Outside: the half-plane value only bounds the distance; measure it.
        t, b = interface_worst[k], bounds[k]
        com = (csum[t + 1] - csum[b]) / (t + 1 - b) + origin
        interface_margin[k] = float(_signed_distance_to_hulls(com[None, :], np.array([hull_per_layer[k]]))[0])
    return brick_margin, interface_margin, interface_worst


def with_equilibrium(report: CheckReport, equilibrium: EquilibriumReport, scope: str, reason: str) -> CheckReport:
    """``report`` (typically a ``stability="screen"`` one) with an equilibrium analysis run apart,
    e.g. in the background: the same figures, the verdict and failures of the analysis."""
    out = replace(report, equilibrium=equilibrium, stability_scope=scope, scope_reason=reason, failures=())
    return replace(out, failures=tuple(_failures(out)))


def check_column(
    column: Column,
    *,
    density_kg_m3: float = 1800.0,
    min_support: float = 0.5,
    friction: float = 0.6,
    joint_tensile_mpa: float = 0.0,
    stability: str = "auto",
) -> CheckReport:
    """Run every design check on ``column``; see the module docstring for the models.

    density_kg_m3 : brick density for the mass and the weights (clay brick about 1800).
    min_support : share of a footprint that must rest on the layer below, in [0, 1].
    friction, joint_tensile_mpa : the joint model of the equilibrium analysis
        (:class:`~workbench.design.equilibrium.JointModel`; 0 MPa is dry-stacked).
    stability : "full" (complete column, every build state, load factor), "states" (no load
        factor), "column" (the complete column only), "screen" (the centre-of-mass rule only:
        not a verdict), or "auto" (by size, :data:`STABILITY_SCOPES`).
    """
    if not (np.isfinite(density_kg_m3) and density_kg_m3 > 0):
        raise DesignError(f"density_kg_m3 must be a positive finite number, got {density_kg_m3!r}")
    if not (np.isfinite(min_support) and 0.0 <= min_support <= 1.0):
        raise DesignError(f"min_support must be in [0, 1], got {min_support!r}")
    model = JointModel(friction=friction, joint_tensile_mpa=joint_tensile_mpa, density_kg_m3=density_kg_m3)
    n = len(column)
    scope, reason = _stability_scope(stability, n)
    l, w, h = (float(v) for v in column.brick_dims_m)
    bounds = column.layer_bounds()
    n_layers = column.n_layers
    per_layer = tuple(int(v) for v in np.diff(bounds))
    pair_i, pair_j, pair_depth = _neighbour_depths(column, JOINT_HORIZON_M)
    overlaps = _overlaps_from(column, pair_i, pair_j, pair_depth)
    touch, min_gap = _joints(column, pair_i, pair_j, pair_depth)
    touching = tuple((int(a), int(b)) for a, b in zip(pair_i[touch], pair_j[touch]))

    corners = column.footprints_xy()
    upper, _, piece_xy, piece_count, piece_area = contact_pieces(column, corners)
    area = np.bincount(upper, weights=piece_area, minlength=n)
    support = np.where(column.layer == 0, 1.0, np.clip(area / (l * w), 0.0, 1.0))
    floating = np.flatnonzero((column.layer > 0) & (area <= 1e-12))

    # Contact hulls: layer 0 rests on its whole footprint, bricks above on their pieces.
    on_ground = np.flatnonzero(column.layer == 0)
    all_xy = np.concatenate([piece_xy, np.pad(corners[on_ground], ((0, 0), (0, 4), (0, 0)), mode="edge")])
    all_count = np.concatenate([piece_count, np.full(len(on_ground), 4)])
    all_owner = np.concatenate([upper, on_ground])
    brick_margin, interface_margin, interface_worst = _screen(column, corners, bounds, all_xy, all_count, all_owner)

    equilibrium = None
    if scope != "screen" and n:
        equilibrium = analyse_equilibrium(column, model, build_states=scope in ("full", "states"),
                                          margins=scope == "full")

    if n:
        all_corners = corners.reshape(-1, 2)
        bbox_min = (*all_corners.min(axis=0), float(column.positions_m[:, 2].min() - h / 2))
        bbox_max = (*all_corners.max(axis=0), float(column.positions_m[:, 2].max() + h / 2))
        ground = corners[bounds[0]:bounds[1]]
        footprint = float(shapely.area(shapely.union_all(shapely.polygons(np.concatenate([ground, ground[:, :1]], 1)))))
    else:
        bbox_min = bbox_max = (0.0, 0.0, 0.0)
        footprint = 0.0
    for a in (support, brick_margin, interface_margin, interface_worst, floating):
        a.setflags(write=False)
    report = CheckReport(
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
        touching_pairs=touching,
        min_joint_gap_m=min_gap,
        floating_bricks=floating,
        equilibrium=equilibrium,
        stability_scope=scope if n else "none",
        scope_reason=reason,
        layer_of=column.layer,
        index_of=column.index,
    )
    return replace(report, failures=tuple(_failures(report)))

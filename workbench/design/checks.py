"""Design checks: overlaps, support, static stability as built, size and mass.

Everything works on a :class:`~workbench.design.column.Column` (designed, imported or as built),
vectorised over bricks: candidate pairs come from a k-d tree over (x, y, layer), rectangle
overlap is exact (separating axes), contact areas come from vectorised convex clipping (GEOS
overlays were 8x slower and, on rectangles touching along an edge, returned a whole rectangle
as their intersection), hulls and distances from shapely's vectorised operations.

Stability (:mod:`workbench.design.stability`, one :class:`StabilityAnalysis` per check, whose
contacts also give the support shares): rigid-block equilibrium with friction decides, for the
complete column and for every build state. The older centre-of-mass rule stays as a fast screen,
a necessary condition only. Above the size limits of :data:`STABILITY_SCOPES` only the screen
runs, and the report says the stability is not verified. The report in words is
:mod:`workbench.design.check_text`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import shapely
from scipy.spatial import cKDTree

from workbench.design.check_text import failure_lines, format_report
from workbench.design.column import Column
from workbench.design.errors import DesignError, check_type
from workbench.design.geometry import rectangle_rows, rectangle_separation_m, rectangle_signed_distance_m
from workbench.design.stability import MAX_LOAD_FACTOR, MIN_LOAD_FACTOR, EquilibriumReport, JointModel, StabilityAnalysis
from workbench.design.stability.contacts import layer_lifted_points

#: The share of its footprint every brick above the first course must rest on, by default: a
#: brick on less than half its length hangs over its support's end (the check's ``min_support``).
MIN_SUPPORT = 0.5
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
#: load factor (under a second for the 17-layer presets); "states" = without the load factor (a
#: 10,000-brick `square` in 4 to 6 s); "column" = the complete column only; above the last limit only
#: the centre-of-mass screen. A column that only friction holds up takes longest: every state of
#: a 10,000-brick `concave-decagon` in 15 to 26 s, of a 5,000-brick one in 6 to 10 s.
STABILITY_SCOPES = (("full", 200), ("states", 10_000), ("column", 20_000))
STABILITY_CHOICES = ("auto", "full", "states", "column", "screen")


@dataclass(frozen=True)
class Overlap:
    layer: int
    brick_a: int
    brick_b: int
    depth_m: float


@dataclass(frozen=True)
class CheckReport:
    """The outcome of :func:`check_column` (compute it there, print it with
    :func:`~workbench.design.check_text.format_report` or ``str``). Brick ids are build-order indices.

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
    min_load_factor : the verdict's margin, a fraction of g: a column that stands with a lower
        load factor "stands, but only just" (``only_just``), which fails the check.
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
    min_load_factor: float = MIN_LOAD_FACTOR
    brick_sizes: tuple = ()

    @property
    def only_just(self) -> bool | None:
        """It stands, but its complete column's load factor is below ``min_load_factor`` (None:
        the load factor was not computed, or it does not stand)."""
        eq = self.equilibrium
        if eq is None or not eq.verdict or eq.load_factor is None:
            return None
        return bool(eq.load_factor < self.min_load_factor)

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
    def com_screen_margin_m(self) -> float:
        """Centre-of-mass screen: worst margin over every brick as placed and every interface
        (not a stability margin: the screen is a necessary condition, not a verdict)."""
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
            "only_just": self.only_just,
            "min_load_factor": self.min_load_factor,
            "stability_scope": self.stability_scope,
            "bricks": self.n_bricks,
            "brick_sizes": [{"dims_m": [round(v, 6) for v in dims], "count": n} for dims, n in self.brick_sizes],
            "layers": self.n_layers,
            "overlaps": len(self.overlaps),
            "min_support": round(self.min_support, 4),
            "low_support_bricks": int(len(self.low_support_bricks)),
            "com_screen_margin_mm": round(1e3 * self.com_screen_margin_m, 2),
            "screen_margin_mm": round(1e3 * self.com_screen_margin_m, 2),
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


# ---------------------------------------------------------------------------------------------
def rectangle_overlap_depth_m(ca, yaw_a, cb, yaw_b, length_m, width_m, length_b_m=None):
    """Exact separating-axis overlap of pairs of rectangles of one width.

    ca, cb : (n, 2) float centres; yaw_a, yaw_b : (n,) float; length_m : the first rectangles'
    lengths, scalar or (n,), and ``length_b_m`` the second's (None: the same). Returns (n,)
    float: the penetration depth when positive and minus the separation along the best
    separating axis when negative (``geometry.rectangle_separation_m``, sign turned).
    """
    length_b_m = length_m if length_b_m is None else length_b_m
    return -rectangle_separation_m(rectangle_rows(ca, yaw_a, length_m, width_m),
                                   rectangle_rows(cb, yaw_b, length_b_m, width_m))


def rectangle_distance_m(ca, yaw_a, cb, yaw_b, length_m, width_m, length_b_m=None):
    """Euclidean distance between pairs of rectangles of one width (0 where they touch or
    overlap); arguments as :func:`rectangle_overlap_depth_m`.

    Returns (n,) float (``geometry.rectangle_signed_distance_m``, at least 0). The
    separating-axis depth is smaller where the closest points are two corners (the joint at a
    polygon's corner).
    """
    length_b_m = length_m if length_b_m is None else length_b_m
    d = rectangle_signed_distance_m(rectangle_rows(ca, yaw_a, length_m, width_m),
                                    rectangle_rows(cb, yaw_b, length_b_m, width_m))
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
    lengths, w = column.lengths_m, column.brick_dims_m[1]
    separation = -pair_depth[apart]

    def distance(idx):
        i, j = pair_i[idx], pair_j[idx]
        return rectangle_distance_m(column.positions_m[i, :2], column.yaw_rad[i],
                                    column.positions_m[j, :2], column.yaw_rad[j], lengths[i], w, lengths[j])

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
    lengths, w = column.lengths_m, column.brick_dims_m[1]
    depth = rectangle_overlap_depth_m(column.positions_m[i, :2], column.yaw_rad[i], column.positions_m[j, :2],
                                      column.yaw_rad[j], lengths[i], w, lengths[j])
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


def stability_scope(stability: str, n: int) -> tuple[str, str]:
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


def with_scope_reason(report: CheckReport, reason: str) -> CheckReport:
    """``report`` with its scope explained by ``reason`` (why the equilibrium was not analysed),
    its failure lines saying so."""
    out = replace(report, scope_reason=reason, failures=())
    return replace(out, failures=tuple(failure_lines(out)))


def with_equilibrium(report: CheckReport, equilibrium: EquilibriumReport, scope: str, reason: str) -> CheckReport:
    """``report`` (typically a ``stability="screen"`` one) with an equilibrium analysis run apart,
    e.g. in the background: the same figures, the verdict and failures of the analysis."""
    out = replace(report, equilibrium=equilibrium, stability_scope=scope, scope_reason=reason, failures=())
    return replace(out, failures=tuple(failure_lines(out)))


def support_shares(column: Column, pieces) -> tuple[np.ndarray, np.ndarray]:
    """Each brick's share of its own footprint resting on the bricks below (1 on the ground),
    (N,) in [0, 1], and that contact area, (N,) m^2, from the column's contact ``pieces``."""
    area = np.bincount(pieces.upper, weights=pieces.area_m2, minlength=len(column))
    share = np.clip(area / (column.lengths_m * column.brick_dims_m[1]), 0.0, 1.0)
    return np.where(column.layer == 0, 1.0, share), area


def check_column(
    column: Column,
    *,
    density_kg_m3: float = 1800.0,
    min_support: float = MIN_SUPPORT,
    friction: float = 0.6,
    joint_tensile_mpa: float = 0.0,
    stability: str = "auto",
    min_load_factor: float = MIN_LOAD_FACTOR,
) -> CheckReport:
    """Run every design check on ``column``; see the module docstring for the models.

    density_kg_m3 : brick density for the mass and the weights (clay brick about 1800).
    min_support : share of a footprint that must rest on the layer below, in [0, 1].
    friction, joint_tensile_mpa : the joint model of the equilibrium analysis
        (:class:`~workbench.design.stability.JointModel`; 0 MPa is dry-stacked).
    stability : "full" (complete column, every build state, load factor), "states" (no load
        factor), "column" (the complete column only), "screen" (the centre-of-mass rule only:
        not a verdict), or "auto" (by size, :data:`STABILITY_SCOPES`).
    min_load_factor : the verdict's margin in [0, 10], a fraction of g (default
        :data:`~workbench.design.stability.MIN_LOAD_FACTOR`): below it the column "stands, but
        only just" and the check fails. The margin is the complete column's load factor.
    """
    check_type("column", column, Column, "a Column, e.g. generate_column(design)")
    if not (np.isfinite(density_kg_m3) and density_kg_m3 > 0):
        raise DesignError(f"density_kg_m3 must be a positive finite number, got {density_kg_m3!r}")
    if not (np.isfinite(min_support) and 0.0 <= min_support <= 1.0):
        raise DesignError(f"min_support must be in [0, 1], got {min_support!r}")
    if isinstance(min_load_factor, bool) or not isinstance(min_load_factor, (int, float, np.floating)) or not (
            np.isfinite(min_load_factor) and 0.0 <= min_load_factor <= MAX_LOAD_FACTOR):
        raise DesignError(f"min_load_factor must be a number in [0, {MAX_LOAD_FACTOR:g}] (a fraction of g), "
                          f"got {min_load_factor!r}")
    model = JointModel(friction=friction, joint_tensile_mpa=joint_tensile_mpa, density_kg_m3=density_kg_m3)
    n = len(column)
    scope, reason = stability_scope(stability, n)
    _, w, h = (float(v) for v in column.brick_dims_m)
    bounds = column.layer_bounds()
    n_layers = column.n_layers
    per_layer = tuple(int(v) for v in np.diff(bounds))
    pair_i, pair_j, pair_depth = _neighbour_depths(column, JOINT_HORIZON_M)
    overlaps = _overlaps_from(column, pair_i, pair_j, pair_depth)
    touch, min_gap = _joints(column, pair_i, pair_j, pair_depth)
    touching = tuple((int(a), int(b)) for a, b in zip(pair_i[touch], pair_j[touch]))

    analysis = StabilityAnalysis(column, model)
    pieces = analysis.pieces
    corners = pieces.footprints_xy
    support, area = support_shares(column, pieces)
    floating = np.flatnonzero((column.layer > 0) & (area <= 1e-12))
    screen = analysis.screen()

    equilibrium = None
    if scope != "screen" and n:
        equilibrium = analysis.report(build_states=scope in ("full", "states"), load_factor=scope == "full")

    if n:
        all_corners = corners.reshape(-1, 2)
        bbox_min = (*all_corners.min(axis=0), float(column.positions_m[:, 2].min() - h / 2))
        bbox_max = (*all_corners.max(axis=0), float(column.positions_m[:, 2].max() + h / 2))
        ground = corners[bounds[0]:bounds[1]]
        footprint = float(shapely.area(shapely.union_all(shapely.polygons(np.concatenate([ground, ground[:, :1]], 1)))))
    else:
        bbox_min = bbox_max = (0.0, 0.0, 0.0)
        footprint = 0.0
    for a in (support, floating):
        a.setflags(write=False)
    report = CheckReport(
        n_bricks=n,
        n_layers=n_layers,
        bricks_per_layer=per_layer,
        overlaps=overlaps,
        support_share=support,
        brick_margin_m=screen.brick_margin_m,
        interface_margin_m=screen.interface_margin_m,
        interface_worst_brick=screen.interface_worst_brick,
        min_support_required=float(min_support),
        footprint_area_m2=footprint,
        height_m=float(bbox_max[2] - bbox_min[2]),
        bbox_min_m=tuple(float(v) for v in bbox_min),
        bbox_max_m=tuple(float(v) for v in bbox_max),
        mass_kg=float(column.lengths_m.sum() * w * h * density_kg_m3),
        density_kg_m3=float(density_kg_m3),
        touching_pairs=touching,
        min_joint_gap_m=min_gap,
        floating_bricks=floating,
        equilibrium=equilibrium,
        stability_scope=scope if n else "none",
        scope_reason=reason,
        layer_of=column.layer,
        index_of=column.index,
        min_load_factor=float(min_load_factor),
        brick_sizes=tuple(column.sizes()),
    )
    return replace(report, failures=tuple(failure_lines(report)))

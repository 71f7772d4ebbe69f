"""The horizontal load factor: the largest sideways load, as a fraction of each brick's weight,
that a build state resists in each of a few directions; the column's stability margin.

The load acts at every brick's centre, like the weight: tilting the column by atan(factor)
loads it the same way (exactly so for dry joints). One friction programme per direction, with
no tension beyond the mortar's capacity, maximises the factor. A column that maps onto itself
turned half a turn has the same factor in opposite directions, and one that does so turned a
quarter turn in directions a quarter turn apart: half or a quarter of the programmes suffice.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from workbench.design.stability.banded_interior_point import banded_interior_point
from workbench.design.stability.lp import interior_point
from workbench.design.stability.model import MORTAR_COST, AnalysisCancelled
from workbench.design.stability.normal_equations import Band, band_of, one_blas_thread
from workbench.design.stability.programmes import EquilibriumSystem

#: Horizontal load directions tried for the load factor (every 45 degrees).
LOAD_DIRECTIONS = 8
#: Largest load factor searched (a fraction of g); beyond it the column counts as unbounded.
MAX_LOAD_FACTOR = 10.0
#: The load factor is a figure (shown to a thousandth of g), not a proof: its programmes stop at
#: this relative gap, and with the equations balanced to this fraction of a brick's weight. The
#: factor found is a load the column carries (a feasible point, to that residual), at most the
#: gap below the largest: half the last digit shown, so that the figure shown is the largest's
#: or one thousandth under it. Measured on a 250-course `square` (2,000 bricks), the banded
#: method's iterations a direction 37 -> 28 (tolerances of 1e-8 -> 1e-4), the factor 0.048406 ->
#: 0.048402 g; on a 200-course `concave-decagon`, 37, 38, 35 -> 27, 27, 25 iterations (1e-4 ->
#: 5e-4, three directions), the factors 0.066540 -> 0.066405 g at most.
LOAD_FACTOR_GAP = 5e-4
LOAD_FACTOR_FEASIBILITY = 1e-6
#: The verdict's default margin: a column whose complete state resists less than this sideways
#: load (fraction of g) "stands, but only just". 0.1 g is a sideways pull of a tenth of every
#: brick's weight, or a tilt of the column's base by atan(0.1) = 5.7 deg; for scale, Eurocode 8
#: (EN 1998-1, 3.2.1) calls sites whose design ground acceleration times the soil factor is up to
#: 0.10 g "low seismicity". A judgement for a free-standing, dry-stacked model column that a robot
#: leans on while it builds, not a design code's value; the user sets it.
MIN_LOAD_FACTOR = 0.1


@dataclass(frozen=True)
class LoadFactor:
    """factors : (D,) float, the load factor in each of D evenly spaced directions (world frame,
    from +x towards +y, the first along +x), fractions of g: 0 where the state does not even
    stand under gravity alone, :data:`MAX_LOAD_FACTOR` where it resists more than that.
    time_s : the wall time of the programmes."""

    factors: np.ndarray
    time_s: float

    @property
    def worst(self) -> float:
        return float(self.factors[int(np.nanargmin(self.factors))])

    @property
    def worst_direction_deg(self) -> float:
        return 360.0 * int(np.nanargmin(self.factors)) / len(self.factors)


def turn_symmetric(column, turns: int = 2, n_bricks: int | None = None, tol_m: float = 1e-9) -> bool:
    """The first ``n_bricks`` bricks (all when None) map onto themselves turned by 1 / ``turns``
    of a turn about the vertical axis through their mean centre: every brick has a twin in its
    layer at the turned centre, turned the same way (yaw modulo a half turn: a brick's footprint
    maps onto itself turned half a turn). Then a load in direction d and one turned by that much
    meet the same structure, and their load factors are equal. (Half a turn: parallel rows, the
    plus sign and the square; a quarter turn: the square; neither: the triangle, the 5-point
    star and the polynomial loop.)"""
    from scipy.spatial import cKDTree

    n = len(column) if n_bricks is None else n_bricks
    if n == 0:
        return False
    xy = column.positions_m[:n, :2]
    centre = xy.mean(axis=0)
    turn = 2 * np.pi / turns
    c, s = np.cos(turn), np.sin(turn)
    turned = centre + (xy - centre) @ np.array([[c, s], [-s, c]])
    scale = float(column.brick_dims_m[0])

    # One point per brick: xy, the layer far apart, the yaw as a direction (a half turn maps a
    # brick's axis onto itself), all in metres.
    def points(p, yaw):
        return np.column_stack([p, 1e3 * scale * column.layer[:n], scale * np.cos(2 * yaw), scale * np.sin(2 * yaw)])

    tree = cKDTree(points(xy, column.yaw_rad[:n]))
    d, _ = tree.query(points(turned, column.yaw_rad[:n] + turn), distance_upper_bound=1e3 * tol_m + 1e-12)
    return bool(np.all(d <= max(tol_m * 10, 1e-9)))


def symmetry_period(column, n_bricks: int | None = None, directions: int = LOAD_DIRECTIONS) -> int | None:
    """The fewest of ``directions`` evenly spaced load directions after which the first
    ``n_bricks`` bricks meet the same loads again by their symmetry (:func:`turn_symmetric`): a
    quarter or half of them, or None."""
    for turns in (4, 2):
        if directions % turns == 0 and turn_symmetric(column, turns, n_bricks):
            return directions // turns
    return None


def narrowest_first(column, which, directions: int = LOAD_DIRECTIONS) -> tuple[int, ...]:
    """The direction indices ``which``, those across which the column's first course is narrowest
    first: a column usually tips across its narrow side, so a search that stops at the first
    direction below its margin (``stop_below``) meets it sooner."""
    corners = column.footprints_xy()[column.layer == 0].reshape(-1, 2)
    if not len(corners):
        return tuple(which)
    ang = 2 * np.pi * np.asarray(which, float) / directions
    proj = corners @ np.vstack([np.cos(ang), np.sin(ang)])
    width = proj.max(axis=0) - proj.min(axis=0)
    return tuple(int(which[i]) for i in np.argsort(width, kind="stable"))


def _load_column(n: int, load_x, load_y) -> sp.csc_matrix:
    """The sideways loads ``load_x``, ``load_y`` (n,) on the horizontal rows of n bricks, one
    column (6n, 1)."""
    bricks = np.arange(n)
    rows = np.r_[6 * bricks, 6 * bricks + 1]
    return sp.csc_matrix((np.r_[load_x, load_y], (rows, np.zeros(2 * n, int))), shape=(6 * n, 1))


def _shared_band(a_used, ub_used, n: int, order) -> Band | None:
    """The band every direction's programme shares: the load column is dense (more than a few
    bricks), the rest the same; None where there is none to share."""
    ones = np.ones(n)
    band = band_of(sp.hstack([a_used, _load_column(n, ones, ones)], format="csc"), np.r_[ub_used, MAX_LOAD_FACTOR],
                   order)
    return band if band is not None and band.n_sparse == len(band.columns) - 1 else None


def _factor_in(a_used, cost_used, ub_used, rhs, load_x, load_y, band: Band | None, order) -> float | None:
    """The largest factor f for which the contact forces ``a_used`` (6n rows, compressions and
    mortar) carry the weights ``rhs`` plus f times the sideways loads ``load_x``, ``load_y`` (n,)
    at the bricks' centres (brick weights); None where not even the weights alone are carried.

    One load-factor column on every brick's horizontal rows, which the banded interior point
    method keeps out of its band (``band``: :func:`_shared_band`, made here if None, trying the
    row order ``order``). Where it does not converge, one variable per brick chained
    equal instead, for Clarabel: a dense column makes its KKT factor dense (measured 2x slower)
    and its answer, almost solved, 3.5 % low on a 250-course `square`.
    """
    n = len(load_x)
    a, upper = sp.hstack([a_used, _load_column(n, load_x, load_y)], format="csc"), np.r_[ub_used, MAX_LOAD_FACTOR]
    band = band or band_of(a, upper, order)
    r = None if band is None else banded_interior_point(
        a, np.r_[cost_used, -1.0], upper, rhs, tol_feas=LOAD_FACTOR_FEASIBILITY, tol_gap=LOAD_FACTOR_GAP, band=band)
    if r is not None:
        return float(r.x[-1])
    bricks = np.arange(n)
    rows = np.r_[6 * bricks, 6 * bricks + 1]
    loads = sp.csc_matrix((np.r_[load_x, load_y], (rows, np.r_[bricks, bricks])), shape=(6 * n, n))
    chain = sp.csc_matrix((np.r_[np.ones(n - 1), -np.ones(n - 1)], (np.r_[bricks[:-1], bricks[:-1]],
                          np.r_[bricks[:-1], bricks[1:]])), shape=(max(n - 1, 0), n))
    a = sp.vstack([sp.hstack([a_used, loads]), sp.hstack([sp.csc_matrix((n - 1, a_used.shape[1])), chain])],
                  format="csc")
    # Interior point: the simplex needs about ten times the rows in pivots here (measured 4x slower).
    x = interior_point(a, np.r_[cost_used, -1.0, np.zeros(n - 1)], np.r_[ub_used, np.full(n, MAX_LOAD_FACTOR)],
                       np.r_[rhs, np.zeros(n - 1)], f"load factor of {n} bricks", allow_infeasible=True,
                       almost=lambda x: True, gap=LOAD_FACTOR_GAP)
    return None if x is None else float(x[a_used.shape[1]])


def parallel_workers() -> int:
    """The threads a load factor's directions may run on: the cores this process may use, or
    fewer where ``OMP_NUM_THREADS`` says so (Dask's workers, one thread each, are told 1)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    try:
        return max(1, min(cores, int(os.environ.get("OMP_NUM_THREADS", cores))))
    except ValueError:
        return cores


def load_factors(system: EquilibriumSystem, n_bricks: int | None = None, directions: int = LOAD_DIRECTIONS,
                 cancelled=None, stop_below: float | None = None, which=None,
                 workers: int | None = None) -> LoadFactor:
    """The load factor of the first ``n_bricks`` bricks (all when None) in each of ``directions``
    directions. ``cancelled``: a callable checked between directions; when it returns True,
    :class:`~workbench.design.stability.model.AnalysisCancelled` is raised. ``stop_below``: start
    no direction after the first whose factor is below it (those not computed are NaN; the worst
    is then an upper bound of the true worst). ``which``: the indices of the directions to
    compute, in that order (None: all); the others are NaN. ``workers``: threads, each solving
    one direction at a time (None: :func:`parallel_workers`); a direction's answer does not
    depend on them (one BLAS thread each)."""
    n = system.contacts.n_bricks if n_bricks is None else n_bricks
    block, cost, ub, kind, rhs, n_dir, n_v = system.programme(n, friction=True)
    used = np.flatnonzero(kind < 2)  # no tension beyond the mortar's capacity
    a_used, ub_used = block[:, used], ub[used]
    cost_used = np.where(kind[used] == 1, MORTAR_COST, 0.0)
    order = system.row_order(n, friction=True)
    mass = system.column.relative_mass()[:n]  # the load is a fraction of each brick's own weight
    out = np.full(directions, np.nan)
    t0 = time.perf_counter()
    period = symmetry_period(system.column, n, directions)
    to_solve: list[int] = []  # one direction of each class the column's symmetry turns onto each other
    for i in (range(directions) if which is None else which):
        if period is None or all((i + j * period) % directions not in to_solve for j in range(1, directions // period)):
            to_solve.append(int(i))
    band = _shared_band(a_used, ub_used, n, order)

    def factor(i: int) -> float:
        ang = 2 * np.pi * i / directions
        f = _factor_in(a_used, cost_used, ub_used, rhs, mass * np.cos(ang), mass * np.sin(ang), band, order)
        return 0.0 if f is None else max(f, 0.0)

    def check():
        if cancelled is not None and cancelled():
            raise AnalysisCancelled()

    workers = min(parallel_workers() if workers is None else max(1, int(workers)), len(to_solve))
    if workers <= 1:
        for i in to_solve:
            check()
            out[i] = factor(i)
            if stop_below is not None and out[i] < stop_below:
                break
    else:
        # One BLAS thread for all: each solver's own limit, entered and left by threads in turn,
        # would otherwise restore the library's threads under another.
        with one_blas_thread(), ThreadPoolExecutor(workers) as pool:
            running: dict = {}
            queue = list(to_solve)
            while queue or running:
                stop = stop_below is not None and np.nanmin(out, initial=np.inf) < stop_below
                while queue and len(running) < workers and not stop:
                    check()
                    i = queue.pop(0)
                    running[pool.submit(factor, i)] = i
                if not running:
                    break
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for future in done:
                    out[running.pop(future)] = future.result()
    for i in range(directions):  # the directions the column's symmetry turns onto one computed
        if np.isnan(out[i]) and period is not None and (which is None or i in which):
            twins = [(i + j * period) % directions for j in range(1, directions // period)]
            done_twins = [j for j in twins if not np.isnan(out[j])]
            if done_twins:
                out[i] = out[done_twins[0]]
    out.setflags(write=False)
    return LoadFactor(out, time.perf_counter() - t0)

"""The programme by which a chain of slabs (:mod:`~workbench.design.stability.slab_chain`) gives
a window of its bricks new forces at once: the compression forces of the bricks ``lowest`` to
``top`` - 1 (a slab, a run of slabs, or the top courses with the top slabs) that carry their
load, those resting on the bricks under the window changed as little as can be, so that what
the slab under it must take is the least that will do."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from workbench.design.stability.load_paths import RESIDUAL_TOLERANCE_W
from workbench.design.stability.lp import interior_point
from workbench.design.stability.normal_equations import band_of
from workbench.design.stability.references import ACCEPT_RESIDUAL_SHARE


def least_change(a, low_brick, first_column, r: int, lowest: int, top: int, before, load, brick_order=None):
    """Compression forces (the window's columns,) of the bricks ``lowest`` to ``top`` - 1 that
    carry ``load`` (their rows,) at their rows, ``a`` (their rows, their columns) CSC, those
    resting on the bricks under them changed least from ``before`` (their columns,); and their
    largest residual, brick weights. None where there are none within the tolerance.
    ``low_brick`` (C,) each column's lower brick (-1: the ground), ``first_column`` (n + 1,) each
    brick's first column, ``r`` rows a brick; ``brick_order`` (n,) int: the bricks in the order
    the window's rows are tried in (:func:`window_band`; None: build order)."""
    c0, c1 = first_column[lowest], first_column[top]
    # the least change of what it hands on: a column on the bricks under it is its force
    # before, plus p >= 0, less q in [0, before] (so never below zero), p + q as small as can
    # be. As bounds, not as rows x - p + q = before: those rows, one a column, made the
    # programme's band 2 to 3 times as wide (measured on a 7-point star's slabs, half-widths
    # up to 295 rows)
    lower = low_brick[c0:c1]
    below = np.flatnonzero((lower >= 0) & (lower < lowest))
    m, k = c1 - c0, len(below)
    programme = sp.hstack([a, -a[:, below]], format="csc")  # x (p where below), then q
    cost = np.zeros(m + k)
    cost[below], cost[m:] = 1.0, 1.0
    upper = np.concatenate([np.full(m, np.inf), before[below]])
    rhs = load - a[:, below] @ before[below]
    tolerance_w = ACCEPT_RESIDUAL_SHARE * RESIDUAL_TOLERANCE_W * (top - lowest)

    def accept(y) -> bool:
        # any compressions that balance prove the state: the least change is only the
        # gentlest for the slab under them (measured on a star turned 8 degrees a course of
        # 200 courses: 12 -> 6 iterations a programme, its 2,000 states 5.6 -> 4.7 s)
        return bool(np.all(y[m:] <= upper[m:])
                    and float(np.abs(programme @ y - rhs).max(initial=0.0)) <= tolerance_w)

    x = interior_point(programme, cost, upper, rhs, f"compression forces of bricks {lowest} to {top}",
                       allow_infeasible=True, accept=accept, keep=np.ones(m + k, bool),
                       band=window_band(programme, upper, r, lowest, top, brick_order))
    if x is None:
        return None
    change = x[below] - x[m:]
    x = np.maximum(x[:m], 0.0)
    x[below] = np.maximum(before[below] + change, 0.0)
    error = float(np.abs(a @ x - load).max(initial=0.0))
    return None if error > RESIDUAL_TOLERANCE_W * (top - lowest) else (x, error)


def window_band(programme, upper, r: int, lowest: int, top: int, brick_order):
    """The band of a programme of the bricks ``lowest`` to ``top`` - 1 (``r`` rows a brick),
    trying its rows in ``brick_order``; None (its own) without one. Measured on 2,000-brick
    stars' windows: half-widths 71 rows in the slabs' order of the bricks against 119 in build
    order and reverse Cuthill-McKee's (the star turned 8 degrees a course), 83 against 95 to 143
    (the 6-point star); reverse Cuthill-McKee's is narrower in windows of a few courses."""
    if brick_order is None:
        return None
    bricks = np.asarray(brick_order)
    bricks = bricks[(bricks >= lowest) & (bricks < top)] - lowest
    return band_of(programme, upper, (r * bricks[:, None] + np.arange(r)).ravel())

"""A programme's columns in runs of a few rows, each run held by its values on its pivot rows.

A contact's columns are the wrenches of forces between two bricks, 12 values each (6 on either
brick); what the upper brick gets is the lower one's, negated and moved, so 6 of each column's 12
values hold it. The banded normal equations (:mod:`~workbench.design.stability.normal_equations`)
multiply by a programme's columns, and sum its normal matrix, from those (measured on a
2,000-brick `concave-decagon`'s load factor: ``A x`` 3x, ``A^T y`` 2x and the normal matrix 1.6x
faster than from all 12 values).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numba import njit

#: Columns are taken in runs whose rows together are at most this many (a contact's columns: the
#: rows of its two bricks), each run's part of the normal matrix summed densely, then added.
GROUP_ROWS = 16
#: A run's columns are kept by their values on at most this many of its rows (:class:`ColumnRuns`).
PIVOT_ROWS = 6
#: A run's values left over after its pivots (a column of them, its norm) count as none below
#: this times its largest value times the square root of its columns; rebuilt from its pivots, a
#: run's values may differ from its own by this times its largest value at most, or it is split.
RANK_TOL = 1e-11
REBUILD_TOL = 1e-13


@njit(cache=True, nogil=True)
def _runs(indptr, indices, n_rows, width, groups):
    """Greedy runs of consecutive columns whose rows (of ``n_rows``) together are at most
    ``width``, a new one begun wherever ``groups`` (n,) changes: the run of each column (n,) and
    each run's rows (runs, width), -1 padded."""
    n = len(indptr) - 1
    run_of = np.empty(n, np.int64)
    rows = np.full((n // 16 + 16, width), -1, np.int64)  # grown as needed (a contact: 32 columns)
    union = np.empty(width, np.int64)
    in_run = np.full(n_rows, -1, np.int64)  # the run a row was last put in
    size, g = 0, 0
    for j in range(n):
        new = 0
        for p in range(indptr[j], indptr[j + 1]):
            if in_run[indices[p]] != g:
                new += 1
        if size > 0 and (size + new > width or groups[j] != groups[j - 1]):
            rows[g, :size] = np.sort(union[:size])
            g += 1
            size = 0
            if g == len(rows):
                grown = np.full((2 * len(rows), width), -1, np.int64)
                grown[:g] = rows
                rows = grown
        for p in range(indptr[j], indptr[j + 1]):
            i = indices[p]
            if in_run[i] != g:
                in_run[i] = g
                union[size] = i
                size += 1
        run_of[j] = g
    if n:
        rows[g, :size] = np.sort(union[:size])
        g += 1
    return run_of, rows[:g]


@njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
def _pivots(vt, piv, rest, x, basis, r):
    """Pivot rows of ``vt`` (n_rows, k; a run's values, a row a row of the programme), taken in
    their order by Gram-Schmidt: a row is a pivot where what is left of it after the pivots
    before is more than :data:`RANK_TOL` of the run's largest value (times the root of k).
    Writes their indices into ``piv``, the others' into ``rest`` and the coefficients into ``x``
    (vt[rest[b]] = sum_a x[a, b] vt[piv[a]]); returns their number q, or -1 where the run needs
    more than ``len(piv)`` or its values are not rebuilt within :data:`REBUILD_TOL` of its
    largest. ``basis`` (len(piv), >= k) and ``r`` (len(piv), >= n_rows): scratch. In order
    rather than by the largest: a contact's rows are its two bricks' in turn, and the first
    brick's six hold the rest (a pivoted choice cost twice as much). Sums in any order (the
    rebuilt values are checked)."""
    n_rows, k = vt.shape
    top = 0.0
    for t in range(n_rows):
        for j in range(k):
            top = max(top, abs(vt[t, j]))
    limit2 = (RANK_TOL * top) ** 2 * k
    w = np.empty(k)
    q, o = 0, 0
    for t in range(n_rows):
        for j in range(k):
            w[j] = vt[t, j]
        for a in range(len(piv)):  # a row before a pivot has none of it
            r[a, t] = 0.0
        last = 0.0
        for j in range(k):
            last += w[j] * w[j]
        for _ in range(2):
            for a in range(q):
                c = 0.0
                for j in range(k):
                    c += basis[a, j] * w[j]
                r[a, t] += c
                for j in range(k):
                    w[j] -= c * basis[a, j]
            after = 0.0
            for j in range(k):
                after += w[j] * w[j]
            # once more only for a new pivot that lost much of its size: twice is enough
            if q == 0 or after <= limit2 or after > 0.25 * last:
                break
            last = after
        if after > limit2:
            if q == len(piv):
                return -1
            norm = np.sqrt(after)
            for j in range(k):
                basis[q, j] = w[j] / norm
            r[q, t] = norm
            piv[q] = t
            q += 1
        else:
            rest[o] = t
            o += 1
    for b in range(o):  # the pivots' triangle, r[a, piv[a]] on its diagonal
        t = rest[b]
        for a in range(q - 1, -1, -1):
            c = r[a, t]
            for e in range(a + 1, q):
                c -= r[a, piv[e]] * x[e, b]
            x[a, b] = c / r[a, piv[a]]
    for b in range(o):
        for j in range(k):
            c = vt[rest[b], j]
            for a in range(q):
                c -= x[a, b] * vt[piv[a], j]
            if abs(c) > REBUILD_TOL * top:
                return -1
    return q


@njit(cache=True, nogil=True)
def _compressed_runs(indptr, indices, data, n_rows_all, width, n_piv, groups):
    """The columns of a CSC matrix (row indices sorted, at most ``width`` entries a column) in runs
    (see :class:`ColumnRuns`): greedy runs of at most ``width`` rows within a group, each split in
    halves until its values have at most ``n_piv`` pivots (a single column has one)."""
    n = len(indptr) - 1
    run_of, group_rows = _runs(indptr, indices, n_rows_all, width, groups)
    g0 = len(group_rows)
    first = np.searchsorted(run_of, np.arange(g0 + 1))
    cap = g0 + 16
    starts = np.empty(cap + 1, np.int64)
    piv_rows = np.full((cap, n_piv), -1, np.int64)
    rest_rows = np.full((cap, width), -1, np.int64)
    coef = np.zeros((cap, n_piv, width))
    values = np.zeros((max(n, 1), n_piv))
    piv = np.empty(n_piv, np.int64)
    rest = np.empty(width, np.int64)
    x = np.zeros((n_piv, width))
    r = np.zeros((n_piv, width))
    basis = np.empty((n_piv, max(1, int(np.max(np.diff(first)))) if g0 else 1))
    stack = np.empty((64, 2), np.int64)
    g = 0
    for run in range(g0):
        n_rows = 0
        while n_rows < width and group_rows[run, n_rows] >= 0:
            n_rows += 1
        j0 = first[run]
        vt = np.zeros((n_rows, first[run + 1] - j0))  # the run's values, its rows by its columns
        for j in range(j0, first[run + 1]):
            for p in range(indptr[j], indptr[j + 1]):
                t = 0
                while group_rows[run, t] != indices[p]:
                    t += 1
                vt[t, j - j0] = data[p]
        stack[0, 0], stack[0, 1] = 0, vt.shape[1]
        depth = 1
        while depth:
            depth -= 1
            lo, hi = stack[depth, 0], stack[depth, 1]
            x[:, :] = 0.0
            q = _pivots(vt[:, lo:hi], piv, rest, x, basis, r)
            if q < 0:
                if hi - lo == 1:
                    raise ValueError("a programme's column is not finite")
                mid = (lo + hi) // 2
                stack[depth, 0], stack[depth, 1] = mid, hi  # the first half first
                stack[depth + 1, 0], stack[depth + 1, 1] = lo, mid
                depth += 2
                continue
            if g == cap:  # more runs than greedy ones: room for twice as many
                cap *= 2
                starts = np.concatenate((starts, np.empty(cap - len(starts) + 1, np.int64)))
                grown = np.full((cap, n_piv), -1, np.int64)
                grown[:g] = piv_rows
                piv_rows = grown
                grown_rest = np.full((cap, width), -1, np.int64)
                grown_rest[:g] = rest_rows
                rest_rows = grown_rest
                grown_coef = np.zeros((cap, n_piv, width))
                grown_coef[:g] = coef
                coef = grown_coef
            starts[g] = j0 + lo
            for a in range(q):
                piv_rows[g, a] = group_rows[run, piv[a]]
                for j in range(lo, hi):
                    values[j0 + j, a] = vt[piv[a], j]
            for b in range(n_rows - q):
                rest_rows[g, b] = group_rows[run, rest[b]]
                for a in range(q):
                    coef[g, a, b] = x[a, b]
            g += 1
    starts[g] = n
    return starts[:g + 1].copy(), piv_rows[:g].copy(), rest_rows[:g].copy(), coef[:g].copy(), values[:n]


@dataclass(frozen=True, eq=False)
class ColumnRuns:
    """A programme's sparse columns in runs of consecutive columns over a few rows (a contact's
    columns: its two bricks' rows), each run's columns kept as their values on its *pivot* rows,
    its other rows' values fixed combinations of those. A contact's columns are the wrenches of
    forces between two bricks: the upper brick gets the lower one's wrench, negated and moved,
    so 6 numbers of each column's 12 hold it (a friction contact of 4 vertices: 32 columns, 12
    rows, 6 pivots); ``A x``, ``A^T y`` and ``A D A^T`` then cost about half.

    starts : (g + 1,) int, run r's columns are starts[r] to starts[r + 1] - 1.
    pivot_rows : (g, P) int, its pivot rows (-1 padded); other_rows (g, R) int, the others.
    coefficients : (g, P, R) float, other row b of a column = sum_a coefficients[r, a, b] times
        its value on pivot row a.
    values : (n, P) float, each column's values on its run's pivot rows (0 padded).
    """

    starts: np.ndarray
    pivot_rows: np.ndarray
    other_rows: np.ndarray
    coefficients: np.ndarray
    values: np.ndarray


def column_runs(a: sp.csc_matrix, groups: np.ndarray | None = None) -> ColumnRuns:
    """:class:`ColumnRuns` of ``a`` (CSC, row indices sorted, at most :data:`GROUP_ROWS` entries
    a column), no run holding columns of two ``groups`` (n,) int (None: one group)."""
    groups = np.zeros(a.shape[1], np.int64) if groups is None else np.ascontiguousarray(groups, np.int64)
    return ColumnRuns(*_compressed_runs(a.indptr, a.indices, a.data, a.shape[0], GROUP_ROWS, PIVOT_ROWS, groups))


@njit(cache=True, nogil=True)
def times(starts, pivot_rows, other_rows, coefficients, values, x, out):
    """out (m,) := a x (:class:`ColumnRuns`)."""
    out[:] = 0.0
    t = np.empty(PIVOT_ROWS)
    for g in range(len(starts) - 1):
        for a in range(PIVOT_ROWS):
            t[a] = 0.0
        for j in range(starts[g], starts[g + 1]):
            xj = x[j]
            for a in range(PIVOT_ROWS):
                t[a] += xj * values[j, a]
        for a in range(PIVOT_ROWS):
            i = pivot_rows[g, a]
            if i < 0:
                break
            out[i] += t[a]
        for b in range(other_rows.shape[1]):
            i = other_rows[g, b]
            if i < 0:
                break
            c = 0.0
            for a in range(PIVOT_ROWS):
                c += coefficients[g, a, b] * t[a]
            out[i] += c
    return out


@njit(cache=True, nogil=True)
def transpose_times(starts, pivot_rows, other_rows, coefficients, values, y, out):
    """out (n,) := a^T y (:class:`ColumnRuns`)."""
    e = np.empty(PIVOT_ROWS)
    for g in range(len(starts) - 1):
        for a in range(PIVOT_ROWS):
            i = pivot_rows[g, a]
            e[a] = y[i] if i >= 0 else 0.0
        for b in range(other_rows.shape[1]):
            i = other_rows[g, b]
            if i < 0:
                break
            yi = y[i]
            for a in range(PIVOT_ROWS):
                e[a] += coefficients[g, a, b] * yi
        for j in range(starts[g], starts[g + 1]):
            c = 0.0
            for a in range(PIVOT_ROWS):
                c += values[j, a] * e[a]
            out[j] = c
    return out

"""A primal-dual interior point method for the column's programmes, its normal equations banded.

Every programme of the analysis is min c.x subject to A x = b, 0 <= x <= u, with one block of
rows per brick and every column touching the rows of two bricks that touch (a contact's upper
and lower brick). In build order two bricks that touch are at most a course or two apart, so
the normal equations ``A D A^T`` of an interior point method are *banded*: of half-width a
course's rows or two (measured on 2,000-brick columns: 26 to 119 rows in build order, 5 to 18
for `parallel`, `triangle` and `polynomial` after a reverse Cuthill-McKee ordering), whatever
the column's height. A banded Cholesky factor (LAPACK's ``pbtrf``) costs rows x half-width^2:
a general sparse solver's symbolic work, pivoting and scattered memory are not needed, and the
cost grows linearly with the column.

The method is Mehrotra's predictor-corrector (Wright, *Primal-Dual Interior-Point Methods*,
1997, ch. 10) from his starting point, with upper bounds as slacks. It stops where the
equations balance to ``tol_feas`` of the largest sum of forces one of them balances, the dual
residual is below ``tol_feas`` and the gap (the duality gap plus what the residuals could
hide) below ``tol_gap``; every answer states the residuals and gap measured at the end, and
whether it is only *almost* solved (stalled within :data:`ALMOST_GAP`). Where it does not get
there (an infeasible programme, a factor that breaks down) it returns None and the caller asks
another solver.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
from numba import njit
from scipy.linalg.lapack import dpbtrs
from threadpoolctl import threadpool_limits

#: Most half-width (rows) the band is built for: beyond it a general sparse solver is cheaper.
MAX_HALF_WIDTH = 400
#: Columns are taken in runs whose rows together are at most this many (a contact's columns: the
#: rows of its two bricks), each run's part of the normal matrix summed densely, then added.
GROUP_ROWS = 16
#: A column with more entries than this (a load on every brick) is *dense*: kept out of the band
#: and added to its factor by the Sherman-Morrison-Woodbury formula; at most this many.
DENSE_COLUMN_ROWS = GROUP_ROWS
MAX_DENSE_COLUMNS = 16
#: Stopping tolerances (as Clarabel's defaults).
TOL_FEAS = 1e-8
TOL_GAP = 1e-8
MAX_ITERATIONS = 80
#: Given up where the worst of the residuals and the gap has not halved over the last half of
#: this many iterations.
STALL_ITERATIONS = 16
#: Where round-off stops the gap short of ``tol_gap`` (the dual residual times forces of
#: thousands of brick weights: a 200-course `concave-decagon`'s vertical-force programme stalls
#: at 2e-8 to 4e-8), a feasible answer within this gap is taken where the last half of this
#: many iterations did not halve it; its gap is stated with it.
#: (Clarabel's answer to that programme, "solved", was 4.5e-5 above the simplex's optimum.)
STALLED_GAP = 1e-6
STALLED_GAP_ITERATIONS = 6
#: A feasible answer stopped within this gap is returned *almost solved* (``solved`` False), for
#: the caller to take where that accuracy decides what it asks (as Clarabel's reduced tolerance:
#: a 10,002-brick `triangle`'s tension map, 4.36 million brick weights, stalls at 1.3e-6).
ALMOST_GAP = 5e-5
#: Added to every column's ``z/x`` (a proximal term): bounds ``d`` so that the normal equations
#: stay solvable to working precision where the columns at zero and those in the solution part
#: (without it the steps of a falling `triangle`'s 2,000-brick tension map stalled at a 1e-5
#: residual).
PRIMAL_REGULARISATION = 1e-10
#: A step's solve of the normal equations is refined up to this many times, until what it leaves
#: in the step's equations is a tenth of the feasibility tolerance (a falling `triangle`'s
#: 2,000-brick tension map: its primal residual grew from 3e-8 to 5e-6 in its last ten steps
#: with a residual relative to the right-hand side). The predictor's direction only sets the
#: centring and the second-order term: not refined.
REFINEMENTS = 3
PREDICTOR_REFINEMENTS = 0
#: Fraction of the step to the boundary taken (keeps the iterates strictly interior).
STEP_FRACTION = 0.995


@dataclass(frozen=True)
class InteriorPointResult:
    """x : (n,) float, the solution, within [0, u]. y : (m,) float, the equations' multipliers.
    iterations; primal_residual, dual_residual : relative, at the end; gap : how far the cost
    of x can be above the least, relative to 1 + |cost|: the duality gap plus what the residuals
    could hide (within ``tol_gap``, or within :data:`STALLED_GAP` where round-off stopped it).
    solved : within those; else only *almost* solved, stalled within :data:`ALMOST_GAP`."""

    x: np.ndarray
    y: np.ndarray
    iterations: int
    primal_residual: float
    dual_residual: float
    gap: float
    solved: bool = True


def banded_order(a: sp.csc_matrix) -> tuple[np.ndarray | None, int]:
    """The row order that gives ``a a^T`` the narrower band, build order (None) or reverse
    Cuthill-McKee, and its half-width."""
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    def half_width(indptr, indices):
        starts, ends = indptr[:-1], indptr[1:]
        used = ends > starts
        if not used.any():
            return 0
        lo = np.minimum.reduceat(indices, starts[used])
        hi = np.maximum.reduceat(indices, starts[used])
        return int((hi - lo).max())

    natural = half_width(a.indptr, a.indices)
    if natural <= 16:  # a band this narrow is not worth the reordering's cost
        return None, natural
    pattern = sp.csr_matrix((np.ones(a.nnz), a.indices, a.indptr), shape=a.shape[::-1])  # a^T, by rows
    g = (pattern.T @ pattern).tocsr()
    order = reverse_cuthill_mckee(g, symmetric_mode=True)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    permuted = half_width(a.indptr, rank[a.indices].astype(a.indices.dtype))
    return (order, permuted) if permuted < natural else (None, natural)


@njit(cache=True, nogil=True)
def _runs(indptr, indices, width):
    """Greedy runs of consecutive columns whose rows together are at most ``width``: the run of
    each column (n,) and each run's rows (runs, width), -1 padded."""
    n = len(indptr) - 1
    run_of = np.empty(n, np.int64)
    rows = np.full((max(n, 1), width), -1, np.int64)
    union = np.empty(2 * width, np.int64)
    size, g = 0, 0
    for j in range(n):
        merged = size
        for p in range(indptr[j], indptr[j + 1]):
            found = False
            for t in range(merged):
                if union[t] == indices[p]:
                    found = True
                    break
            if not found:
                union[merged] = indices[p]
                merged += 1
        if merged > width and size > 0:
            rows[g, :size] = np.sort(union[:size])
            g += 1
            merged = 0
            for p in range(indptr[j], indptr[j + 1]):
                union[merged] = indices[p]
                merged += 1
        size = merged
        run_of[j] = g
    if n:
        rows[g, :size] = np.sort(union[:size])
        g += 1
    return run_of, rows[:g]


def column_groups(a: sp.csc_matrix):
    """Runs of consecutive columns of ``a`` (CSC, row indices sorted, at most
    :data:`GROUP_ROWS` entries a column) whose rows together are at most :data:`GROUP_ROWS`:
    (starts (g + 1,), rows (g, GROUP_ROWS) int, -1 padded, each column's values over its run's
    rows (n, GROUP_ROWS))."""
    run_of, group_rows = _runs(a.indptr, a.indices, GROUP_ROWS)
    starts = np.searchsorted(run_of, np.arange(len(group_rows) + 1)).astype(np.int64)
    return starts, group_rows, _run_values(a.indptr, a.indices, a.data, run_of, group_rows)


@njit(cache=True, nogil=True)
def _run_values(indptr, indices, data, run_of, rows):
    """Each column's values over its run's rows (n, width)."""
    values = np.zeros((len(indptr) - 1, rows.shape[1]))
    for j in range(len(indptr) - 1):
        g = run_of[j]
        for p in range(indptr[j], indptr[j + 1]):
            t = 0
            while rows[g, t] != indices[p]:
                t += 1
            values[j, t] = data[p]
    return values


@njit(cache=True, nogil=True)
def _normal_band(starts, group_rows, values, d, band_t):
    """``band_t`` (m, kd + 1) := the lower band of G = a diag(d) a^T, row j holding G[j + k, j]
    at k (the transpose of LAPACK's lower band storage, so ``band_t.T`` is it in Fortran order),
    scaled to a unit diagonal: returns the scale s (m,), G = S^-1 band S^-1. ``a`` as its column
    runs (:func:`column_groups`)."""
    band_t[:, :] = 0.0
    width = values.shape[1]
    buf = np.empty((width, width))
    for g in range(len(starts) - 1):
        r = 0
        while r < width and group_rows[g, r] >= 0:
            r += 1
        for t in range(r):
            for u in range(r):
                buf[t, u] = 0.0
        for j in range(starts[g], starts[g + 1]):
            dj = d[j]
            for t in range(r):
                vt = dj * values[j, t]
                if vt != 0.0:
                    for u in range(t + 1):
                        buf[t, u] += vt * values[j, u]
        for t in range(r):
            i = group_rows[g, t]
            for u in range(t + 1):
                iq = group_rows[g, u]
                band_t[iq, i - iq] += buf[t, u]
    m = band_t.shape[0]
    kd1 = band_t.shape[1]
    scale = np.empty(m)
    for j in range(m):
        g0 = band_t[j, 0]
        scale[j] = 1.0 / np.sqrt(g0) if g0 > 0.0 else 1.0
    for j in range(m):
        for k in range(min(kd1, m - j)):
            band_t[j, k] *= scale[j] * scale[j + k]
    return scale


@dataclass(frozen=True, eq=False)
class Band:
    """A programme's columns prepared for banded normal equations (:func:`band_of`).

    columns : (n_sparse + n_dense,) int, the programme's columns taken (those with room, ub >
        0): the sparse ones first, then the dense ones (a load on every brick), which stay out of
        the band.
    order : (m,) int or None, the row order of the band (None: as given); kd its half-width.
    a_sparse : (m, n_sparse) CSC, the sparse columns, rows in that order; at_sparse its transpose.
    groups : their runs (:func:`column_groups`).
    """

    columns: np.ndarray
    n_sparse: int
    order: np.ndarray | None
    kd: int
    a_sparse: sp.csc_matrix
    at_sparse: sp.csr_matrix
    groups: tuple


def band_of(a, ub) -> Band | None:
    """The band of the programme with matrix ``a`` (m, n) and upper bounds ``ub`` (n,); valid for
    every programme with the same sparse columns and bounds (a load factor's directions differ
    only in their dense column). None where it has more than :data:`MAX_DENSE_COLUMNS` dense
    columns or its band is wider than :data:`MAX_HALF_WIDTH`."""
    a = sp.csc_matrix(a, dtype=float)
    keep = np.flatnonzero(np.asarray(ub, float) > 0)  # a column with no room is 0
    counts = np.diff(a.indptr)[keep]
    sparse, dense = keep[counts <= DENSE_COLUMN_ROWS], keep[counts > DENSE_COLUMN_ROWS]
    if len(dense) > MAX_DENSE_COLUMNS or not a.shape[0] or not len(keep):
        return None
    a_sparse = a[:, sparse]
    order, kd = banded_order(a_sparse)
    if kd > MAX_HALF_WIDTH:
        return None
    if order is not None:
        a_sparse = a_sparse[order]
    a_sparse = a_sparse.tocsc()
    a_sparse.sort_indices()
    return Band(np.r_[sparse, dense], len(sparse), order, kd, a_sparse, a_sparse.T.tocsr(),
                column_groups(a_sparse))


class _NormalEquations:
    """``a diag(d) a^T`` in band storage, scaled to a unit diagonal and factored, with a small
    regularisation of that unit diagonal where it is singular (rows only tension columns reach,
    a brick's moments about the line of its supports): scaled, the regularisation is relative to
    each row's own size, where d spans twenty and more orders of magnitude near the end. The
    dense columns ``a_dense`` (m, k) stay out of the band: their part, of rank one each, is
    added by the Sherman-Morrison-Woodbury formula. A solve is refined against the whole
    unregularised matrix where the factor leaves a residual."""

    def __init__(self, band: Band, a_dense: np.ndarray):
        self.band, self.a_dense = band, a_dense
        self.ns = band.n_sparse
        self.band_t = np.zeros((band.a_sparse.shape[0], band.kd + 1))
        self.factor = None

    def times(self, v):
        """a v, v (n_sparse + k,)."""
        return self.band.a_sparse @ v[:self.ns] + self.a_dense @ v[self.ns:]

    def transpose_times(self, y):
        """a^T y, y (m,)."""
        return np.concatenate([self.band.at_sparse @ y, self.a_dense.T @ y])

    def factor_at(self, d) -> bool:
        self.scale = _normal_band(*self.band.groups, d[:self.ns], self.band_t)
        self.d = d
        for reg in (1e-13, 1e-10, 1e-7):
            work = self.band_t.T.copy(order="F")
            work[0] += reg
            try:
                self.factor = la.cholesky_banded(work, lower=True, overwrite_ab=True, check_finite=False)
                break
            except la.LinAlgError:
                continue
        else:
            return False
        if self.a_dense.shape[1]:
            self.z_dense = self._band_inverse(self.a_dense)
            capacitance = np.diag(1.0 / d[self.ns:]) + self.a_dense.T @ self.z_dense
            try:
                self.capacitance = la.cho_factor(capacitance, check_finite=False)
            except la.LinAlgError:
                return False
        return True

    def _band_inverse(self, r):
        scale = self.scale if r.ndim == 1 else self.scale[:, None]
        y, info = dpbtrs(self.factor, scale * r, lower=1, overwrite_b=1)
        return scale * y.reshape(r.shape)

    def _apply_inverse(self, r):
        y = self._band_inverse(r)
        if self.a_dense.shape[1]:
            y -= self.z_dense @ la.cho_solve(self.capacitance, self.a_dense.T @ y, check_finite=False)
        return y

    def solve(self, rhs, refinements: int = 0, residual: float = 0.0):
        """The solution y of the normal equations for ``rhs`` (m,), refined at most
        ``refinements`` times until its residual is at most ``residual`` (the largest entry)."""
        y = self._apply_inverse(rhs)
        for _ in range(refinements):  # the regularised factor as the preconditioner
            r = rhs - self.times(self.d * self.transpose_times(y))
            if not np.all(np.isfinite(r)) or float(np.abs(r).max(initial=0.0)) <= residual:
                break
            y = y + self._apply_inverse(r)
        return y


def banded_interior_point(a, cost, ub, rhs, tol_feas: float = TOL_FEAS, tol_gap: float = TOL_GAP,
                          max_iterations: int = MAX_ITERATIONS, band: Band | None = None) -> InteriorPointResult | None:
    """min cost.x subject to a x = rhs, 0 <= x <= ub (a: (m, n) sparse; ub may be infinite) by
    the banded predictor-corrector method (see the module docstring); None where its band is too
    wide or it does not converge. ``band``: :func:`band_of` this programme (or one with the same
    sparse columns and bounds), made here if None."""
    band = band or band_of(a, ub)
    if band is None:
        return None
    # One BLAS thread: a band this narrow gains nothing from more, and threads that wait for a
    # busy core made a factorisation 9 to 100 times slower (measured, 2 cores, another process).
    # An infeasible programme drives the iterates to infinity: caught as non-finite residuals.
    with threadpool_limits(limits=1, user_api="blas"), np.errstate(over="ignore", invalid="ignore",
                                                                   divide="ignore"):
        return _solve(band, sp.csc_matrix(a, dtype=float), np.asarray(cost, float), np.asarray(ub, float),
                      np.asarray(rhs, float), tol_feas, tol_gap, max_iterations)


def _solve(band, a, c, u, b, tol_feas, tol_gap, max_iterations):
    m, n = a.shape
    order, columns = band.order, band.columns
    a_dense = a[:, columns[band.n_sparse:]].toarray()
    if order is not None:
        a_dense, b = a_dense[order], b[order]
    c, u = c[columns], u[columns]
    nk = len(columns)
    bounded = np.flatnonzero(np.isfinite(u))
    ub_b = u[bounded]

    normal = _NormalEquations(band, a_dense)
    times, transpose_times = normal.times, normal.transpose_times
    # Mehrotra's starting point: least-norm x and least-squares dual, shifted inside.
    if not normal.factor_at(np.ones(nk)):
        return None
    x = transpose_times(normal.solve(b, REFINEMENTS))
    y = normal.solve(times(c), REFINEMENTS)
    z = c - transpose_times(y)
    x += max(-1.5 * float(x.min(initial=0.0)), 0.0)
    z += max(-1.5 * float(z.min(initial=0.0)), 0.0)
    x[bounded] = np.minimum(x[bounded], 0.9 * ub_b)
    x = np.maximum(x, 1e-8)
    z = np.maximum(z, 1e-8)
    xz = float(x @ z)
    x += 0.5 * xz / float(z.sum())
    z += 0.5 * xz / float(x.sum())
    if len(bounded):
        x[bounded] = np.minimum(x[bounded], 0.9 * ub_b)
    s = np.maximum(ub_b - x[bounded], 1e-8 * (1.0 + ub_b))
    w = np.full(len(bounded), float(z.mean()))
    n_comp = nk + len(bounded)
    b_scale, c_scale = 1.0 + float(np.abs(b).max(initial=0.0)), 1.0 + float(np.abs(c).max(initial=0.0))
    u_scale = 1.0 + float(np.abs(ub_b).max(initial=0.0))

    abs_sparse = abs(band.a_sparse)
    abs_dense = np.abs(a_dense)

    def force_scale(x):
        # the equations' residuals are measured against the largest sum of forces they balance
        # (a falling column's tension map: millions of brick weights)
        return max(b_scale, 1.0 + float((abs_sparse @ x[:band.n_sparse] + abs_dense @ x[band.n_sparse:]).max()))

    def directions(rb, ru, rc, r_xz, r_sw, refinements=REFINEMENTS):
        # Newton's step reduced to the normal equations (see _NormalEquations).
        q = -rc + r_xz / x
        if len(bounded):
            q[bounded] -= (r_sw - w * ru) / s
        # a step's primal residual is what its solve leaves: refined to a tenth of the tolerance
        dy = normal.solve(rb - times(d * q), refinements, 0.1 * tol_feas * p_scale)
        dx = d * (transpose_times(dy) + q)
        dz = (r_xz - z * dx) / x
        ds = ru - dx[bounded]
        dw = (r_sw - w * ds) / s
        return dx, dy, dz, ds, dw

    def step_to_boundary(v, dv):
        neg = dv < 0
        return float(np.min(-v[neg] / dv[neg], initial=np.inf))

    def stalled(history, its):
        return len(history) > its and min(history[-(its // 2):]) > 0.5 * min(history[:-(its // 2)])

    history: list[float] = []
    for it in range(max_iterations + 1):
        rb = b - times(x)
        ru = ub_b - x[bounded] - s
        rc = c - transpose_times(y) - z
        if len(bounded):
            rc[bounded] += w
        primal_obj = float(c @ x)
        dual_obj = float(b @ y - ub_b @ w)
        p_scale = force_scale(x)
        p_res = max(float(np.abs(rb).max(initial=0.0)) / p_scale, float(np.abs(ru).max(initial=0.0)) / u_scale)
        d_res = float(np.abs(rc).max(initial=0.0)) / c_scale
        # How far c.x can be above the least cost: the gap, and what the residuals could hide
        # (each residual times what it multiplies in the dual and primal costs).
        hidden = float(np.abs(rc) @ x) + float(np.abs(rb) @ np.abs(y)) + float(np.abs(ru) @ w)
        gap = (abs(primal_obj - dual_obj) + hidden) / (1.0 + abs(primal_obj))
        if not (np.isfinite(p_res) and np.isfinite(d_res) and np.isfinite(gap)):
            return None
        history.append(max(p_res, d_res, gap))
        last = it == max_iterations
        stopped = last or stalled(history, STALLED_GAP_ITERATIONS)
        feasible = p_res <= tol_feas and d_res <= tol_feas
        solved = feasible and (gap <= tol_gap or (gap <= STALLED_GAP and stopped))
        if solved or (feasible and gap <= ALMOST_GAP and (last or stalled(history, STALL_ITERATIONS))):
            x_out = np.zeros(n)
            x_out[columns] = np.clip(x, 0.0, u)
            y_out = y if order is None else np.empty(m)
            if order is not None:
                y_out[order] = y
            return InteriorPointResult(x_out, y_out, it, p_res, d_res, gap, solved)
        if last or stalled(history, STALL_ITERATIONS):
            return None  # not converging (an infeasible programme, or steps the round-off blocks)
        mu = (float(x @ z) + float(s @ w)) / n_comp
        dinv = z / x
        if len(bounded):
            dinv[bounded] += w / s
        d = 1.0 / (dinv + PRIMAL_REGULARISATION)
        if not normal.factor_at(d):
            return None
        # predictor (affine scaling), then the corrector: centring and the second-order term
        dx, dy, dz, ds, dw = directions(rb, ru, rc, -x * z, -s * w, PREDICTOR_REFINEMENTS)
        ap = min(1.0, step_to_boundary(x, dx), step_to_boundary(s, ds))
        ad = min(1.0, step_to_boundary(z, dz), step_to_boundary(w, dw))
        mu_aff = (float((x + ap * dx) @ (z + ad * dz)) + float((s + ap * ds) @ (w + ad * dw))) / n_comp
        sigma = (mu_aff / mu) ** 3
        dx, dy, dz, ds, dw = directions(rb, ru, rc, sigma * mu - x * z - dx * dz, sigma * mu - s * w - ds * dw)
        ap = min(1.0, STEP_FRACTION * step_to_boundary(x, dx), STEP_FRACTION * step_to_boundary(s, ds))
        ad = min(1.0, STEP_FRACTION * step_to_boundary(z, dz), STEP_FRACTION * step_to_boundary(w, dw))
        x, s = x + ap * dx, s + ap * ds
        y, z, w = y + ad * dy, z + ad * dz, w + ad * dw
    return None

"""The normal equations of a column's programme, banded: how an interior point method's
``A D A^T`` is built, factored and solved (:mod:`~workbench.design.stability.banded_interior_point`).

Every column of a programme touches the rows of two bricks that touch (a contact's upper and
lower brick); in build order those are at most a course or two apart, so ``A D A^T`` is a band
of half-width a course's rows or two (measured on 2,000-brick columns: 26 to 119 rows in build
order, 5 to 18 for `parallel`, `triangle` and `polynomial` after a reverse Cuthill-McKee
ordering), whatever the column's height. :func:`band_of` prepares a programme's columns once:
the row order, the columns taken in runs of a contact's rows, and the dense columns (a load on
every brick) kept out of the band. A contact's columns are the wrenches of forces between two
bricks: what its upper brick gets is the lower one's, negated and moved, so 6 of each column's
12 values hold it (its run's pivot rows, :mod:`~workbench.design.stability.column_runs`), and
``A x``, ``A^T y`` and the normal matrix are computed from those (measured on a 2,000-brick
`concave-decagon`'s load factor: ``A x`` 3x, ``A^T y`` 2x and the normal matrix 1.6x faster
than from all 12).
:class:`NormalEquations` builds the band at each step's ``D``, scales it to a unit diagonal,
factors it in place by LAPACK's ``pbtrf`` and solves with it, the dense columns added by the
Sherman-Morrison-Woodbury formula.

The factor and its solves call LAPACK through ``ctypes``, which lets go of the GIL for the call
(SciPy's wrappers of ``pbtrf`` and ``pbtrs`` hold it: two threads factoring at once took 1.25
times as long as one after the other, measured), so that threads can solve programmes side by
side (the load factor's directions).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
from numba import njit

from workbench.design.stability.column_runs import (
    GROUP_ROWS,
    PIVOT_ROWS,
    ColumnRuns,
    column_runs,
    times,
    transpose_times,
)

#: Most half-width (rows) the band is built for: beyond it a general sparse solver is cheaper.
MAX_HALF_WIDTH = 400
#: A column with more entries than this (a load on every brick) is *dense*: kept out of the band
#: and added to its factor by the Sherman-Morrison-Woodbury formula; at most this many.
DENSE_COLUMN_ROWS = GROUP_ROWS
MAX_DENSE_COLUMNS = 16


def _half_width(indptr, indices) -> int:
    """The half-width of ``a a^T`` for the CSC structure ``indptr``, ``indices``: the widest span
    of one column's rows."""
    starts, ends = indptr[:-1], indptr[1:]
    used = ends > starts
    if not used.any():
        return 0
    lo = np.minimum.reduceat(indices, starts[used])
    hi = np.maximum.reduceat(indices, starts[used])
    return int((hi - lo).max())


def banded_order(a: sp.csc_matrix, hint: np.ndarray | None = None) -> tuple[np.ndarray | None, int]:
    """The row order that gives ``a a^T`` the narrowest band, and its half-width: build order
    (None), ``hint`` (an order of the rows the caller knows to suit them: a column's courses,
    folded flat and stacked, :func:`~workbench.design.stability.course_order.stacked_courses`) or
    reverse Cuthill-McKee. An order is a permutation of the rows: the first row of the band is
    row ``order[0]``."""
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    def permuted(order):
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        return _half_width(a.indptr, rank[a.indices].astype(a.indices.dtype))

    best: tuple[np.ndarray | None, int] = (None, _half_width(a.indptr, a.indices))
    if best[1] <= 16:  # a band this narrow is not worth the reordering's cost
        return best
    if hint is not None:
        hinted = permuted(hint)
        if hinted < best[1]:
            best = (hint, hinted)
    pattern = sp.csr_matrix((np.ones(a.nnz), a.indices, a.indptr), shape=a.shape[::-1])  # a^T, by rows
    g = (pattern.T @ pattern).tocsr()
    order = reverse_cuthill_mckee(g, symmetric_mode=True)
    width = permuted(order)
    return (order, width) if width < best[1] else best


@njit(cache=True, nogil=True)
def _normal_band(starts, pivot_rows, other_rows, coefficients, values, d, band_t):
    """``band_t`` (m, kd + 1) := the lower band of G = a diag(d) a^T, row j holding G[j + k, j]
    at k (the transpose of LAPACK's lower band storage, so ``band_t.T`` is it in Fortran order),
    scaled to a unit diagonal: returns the scale s (m,), G = S^-1 band S^-1. ``a`` as its
    :class:`~workbench.design.stability.column_runs.ColumnRuns`: each run's part is S = C^T D C on
    its pivot rows (C its columns' values there), X^T S between its other rows and those, X^T S X
    among its other rows (X its coefficients)."""
    band_t[:, :] = 0.0
    n_other = other_rows.shape[1]
    # loops of PIVOT_ROWS, a constant (padded with zeros): the compiler unrolls and vectorises them
    s = np.empty((PIVOT_ROWS, PIVOT_ROWS))
    xs = np.empty((n_other, PIVOT_ROWS))
    for g in range(len(starts) - 1):
        s[:, :] = 0.0
        for j in range(starts[g], starts[g + 1]):
            dj = d[j]
            for a in range(PIVOT_ROWS):
                va = dj * values[j, a]
                for c in range(PIVOT_ROWS):
                    s[a, c] += va * values[j, c]
        q = 0
        while q < PIVOT_ROWS and pivot_rows[g, q] >= 0:
            q += 1
        for a in range(q):
            i = pivot_rows[g, a]
            for c in range(a + 1):
                k = pivot_rows[g, c]
                lo, hi = min(i, k), max(i, k)
                band_t[lo, hi - lo] += s[a, c]
        o = 0
        while o < n_other and other_rows[g, o] >= 0:
            o += 1
        for b in range(o):
            for c in range(PIVOT_ROWS):
                xs[b, c] = 0.0
            for a in range(PIVOT_ROWS):
                xa = coefficients[g, a, b]
                for c in range(PIVOT_ROWS):
                    xs[b, c] += xa * s[a, c]
            i = other_rows[g, b]
            for c in range(q):
                k = pivot_rows[g, c]
                lo, hi = min(i, k), max(i, k)
                band_t[lo, hi - lo] += xs[b, c]
            for e in range(b + 1):
                acc = 0.0
                for c in range(PIVOT_ROWS):
                    acc += xs[b, c] * coefficients[g, c, e]
                k = other_rows[g, e]
                lo, hi = min(i, k), max(i, k)
                band_t[lo, hi - lo] += acc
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
    a_sparse : (m, n_sparse) CSC, the sparse columns, rows in that order.
    runs : their runs (:func:`column_runs`), through which they are multiplied.
    """

    columns: np.ndarray
    n_sparse: int
    order: np.ndarray | None
    kd: int
    a_sparse: sp.csc_matrix
    runs: ColumnRuns


def band_of(a, ub, order: np.ndarray | None = None, groups: np.ndarray | None = None) -> Band | None:
    """The band of the programme with matrix ``a`` (m, n) and upper bounds ``ub`` (n,); valid for
    every programme with the same sparse columns and bounds (a load factor's directions differ
    only in their dense column). ``order``: a row order to try (:func:`banded_order`'s hint).
    ``groups`` (n,) int: no run of columns (:func:`column_runs`) holds two groups' (a build
    state's leading block, :func:`leading_band`, must end where a run does). None where it has
    more than :data:`MAX_DENSE_COLUMNS` dense columns or its band is wider than
    :data:`MAX_HALF_WIDTH`."""
    a = sp.csc_matrix(a, dtype=float)
    keep = np.flatnonzero(np.asarray(ub, float) > 0)  # a column with no room is 0
    counts = np.diff(a.indptr)[keep]
    sparse, dense = keep[counts <= DENSE_COLUMN_ROWS], keep[counts > DENSE_COLUMN_ROWS]
    if len(dense) > MAX_DENSE_COLUMNS or not a.shape[0] or not len(keep):
        return None
    a_sparse = a[:, sparse]
    order, kd = banded_order(a_sparse, order)
    if kd > MAX_HALF_WIDTH:
        return None
    if order is not None:
        a_sparse = a_sparse[order]
    a_sparse = a_sparse.tocsc()
    a_sparse.sort_indices()
    runs = column_runs(a_sparse, None if groups is None else np.asarray(groups)[sparse])
    return Band(np.r_[sparse, dense], len(sparse), order, kd, a_sparse, runs)


def leading_band(band: Band, n_rows: int, n_columns: int) -> Band | None:
    """The band of the leading block of ``band``'s programme: its first ``n_rows`` rows and
    ``n_columns`` columns, which touch no other row (a build state's programme within a taller
    one's, :meth:`~workbench.design.stability.programmes.EquilibriumSystem.programme`). Its row
    order is ``band``'s restricted to those rows, its runs the leading ones: what :func:`band_of`
    would make of it with that order, without its cost (a 1,900-brick friction programme's: 0.15
    s, about a third of its solve). None where the block ends inside a run of columns (made
    without ``groups`` there) or ``band`` has dense columns."""
    runs = band.runs
    n_sparse = int(np.searchsorted(band.columns, n_columns))
    n_runs = int(np.searchsorted(runs.starts, n_sparse))
    if band.n_sparse != len(band.columns) or runs.starts[n_runs] != n_sparse:
        return None
    order = band.order
    if order is not None:
        kept = order < n_rows
        rank = np.where(kept, np.cumsum(kept) - 1, -1)  # a row's place in the block's band, by its place in band's
        order = order[kept]

    def ranked(rows):
        return rows if order is None else np.where(rows >= 0, rank[np.maximum(rows, 0)], -1)

    indptr = band.a_sparse.indptr[:n_sparse + 1]
    indices = ranked(band.a_sparse.indices[:indptr[-1]])
    if indices.min(initial=0) < 0 or indices.max(initial=-1) >= n_rows:
        raise ValueError(f"the block's columns touch rows beyond its n_rows={n_rows}")
    a_sparse = sp.csc_matrix((band.a_sparse.data[:indptr[-1]], indices.astype(band.a_sparse.indices.dtype), indptr),
                             shape=(n_rows, n_sparse))
    block_runs = ColumnRuns(runs.starts[:n_runs + 1], ranked(runs.pivot_rows[:n_runs]),
                            ranked(runs.other_rows[:n_runs]), runs.coefficients[:n_runs], runs.values[:n_sparse])
    return Band(band.columns[:n_sparse], n_sparse, order, _half_width(indptr, indices), a_sparse, block_runs)


_CONTROLLER = []


def one_blas_thread():
    """A context in which BLAS and LAPACK use one thread. The libraries are looked up once (the
    first time): ``threadpoolctl.threadpool_limits`` looks them up at each call, 1.6 ms, where a
    sweep's programme may take 20 ms."""
    from threadpoolctl import ThreadpoolController

    if not _CONTROLLER:
        _CONTROLLER.append(ThreadpoolController())
    return _CONTROLLER[0].limit(limits=1, user_api="blas")


def _lapack(name: str, n_args: int):
    """SciPy's LAPACK routine ``name`` as a ctypes function of ``n_args`` pointers (Fortran's
    calling convention: every argument by reference)."""
    from scipy.linalg import cython_lapack

    capsule = cython_lapack.__pyx_capi__[name]
    api = ctypes.pythonapi
    api.PyCapsule_GetName.restype, api.PyCapsule_GetName.argtypes = ctypes.c_char_p, [ctypes.py_object]
    api.PyCapsule_GetPointer.restype = ctypes.c_void_p
    api.PyCapsule_GetPointer.argtypes = [ctypes.py_object, ctypes.c_char_p]
    address = api.PyCapsule_GetPointer(capsule, api.PyCapsule_GetName(capsule))
    return ctypes.CFUNCTYPE(None, *[ctypes.c_void_p] * n_args)(address)


_DPBTRF, _DPBTRS, _DTBTRS = _lapack("dpbtrf", 6), _lapack("dpbtrs", 9), _lapack("dtbtrs", 11)


def _int(v: int):
    return ctypes.byref(ctypes.c_int(int(v)))


def band_cholesky(ab: np.ndarray) -> bool:
    """Factors the lower band ``ab`` (kd + 1, m), Fortran order, in place (LAPACK's ``dpbtrf``):
    False where it is not positive definite."""
    info = ctypes.c_int(0)
    _DPBTRF(b"L", _int(ab.shape[1]), _int(ab.shape[0] - 1), ab.ctypes.data, _int(ab.shape[0]), ctypes.byref(info))
    return info.value == 0


def band_solve(factor: np.ndarray, b: np.ndarray, first: int = 0) -> np.ndarray:
    """The solution of ``L L^T y = b`` for the lower band factor ``factor`` (:func:`band_cholesky`)
    and ``b`` (m,) or (m, k): a new array (LAPACK's ``dpbtrs``). ``first``: the rows of ``b``
    above it are zero, so the forward substitution starts there (``L`` is lower triangular:
    what it leaves above is zero too) and only the backward one goes over every row (LAPACK's
    ``dtbtrs`` for each; a slab's answers to its top course, whose rows come last: 2.75 -> 1.5
    ms, measured on a 6-point star's slabs of 576 rows)."""
    y = np.array(b, dtype=float, order="F")
    info = ctypes.c_int(0)
    m, kd, ld = factor.shape[1], factor.shape[0] - 1, factor.shape[0]
    k = 1 if y.ndim == 1 else y.shape[1]
    if first <= 0:
        _DPBTRS(b"L", _int(m), _int(kd), _int(k), factor.ctypes.data, _int(ld), y.ctypes.data, _int(m),
                ctypes.byref(info))
        return y
    if first < m:  # the trailing block of L, and of y, from row ``first``: Fortran order, by columns
        _DTBTRS(b"L", b"N", b"N", _int(m - first), _int(kd), _int(k), factor.ctypes.data + 8 * ld * first, _int(ld),
                y.ctypes.data + 8 * first, _int(m), ctypes.byref(info))
    _DTBTRS(b"L", b"T", b"N", _int(m), _int(kd), _int(k), factor.ctypes.data, _int(ld), y.ctypes.data, _int(m),
            ctypes.byref(info))
    return y


class NormalEquations:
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
        runs = self.band.runs
        out = times(runs.starts, runs.pivot_rows, runs.other_rows, runs.coefficients, runs.values,
                     np.ascontiguousarray(v[:self.ns]), np.empty(self.band_t.shape[0]))
        return out + self.a_dense @ v[self.ns:] if self.a_dense.shape[1] else out

    def transpose_times(self, y):
        """a^T y, y (m,)."""
        runs = self.band.runs
        out = np.empty(self.ns + self.a_dense.shape[1])
        transpose_times(runs.starts, runs.pivot_rows, runs.other_rows, runs.coefficients, runs.values,
                         np.ascontiguousarray(y), out)
        out[self.ns:] = self.a_dense.T @ y
        return out

    def factor_at(self, d) -> bool:
        runs = self.band.runs
        d_sparse = np.ascontiguousarray(d[:self.ns])
        self.d = d
        # factored where it is built (band_t.T is LAPACK's storage, in Fortran order), built
        # anew for a larger regularisation, which few steps need: no copy of the band a step
        for reg in (1e-13, 1e-10, 1e-7):
            self.scale = _normal_band(runs.starts, runs.pivot_rows, runs.other_rows, runs.coefficients, runs.values,
                                      d_sparse, self.band_t)
            self.band_t[:, 0] += reg
            if band_cholesky(self.band_t.T):
                self.factor = self.band_t.T
                break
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
        return scale * band_solve(self.factor, scale * r)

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

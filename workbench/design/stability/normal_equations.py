"""The normal equations of a column's programme, banded: how an interior point method's
``A D A^T`` is built, factored and solved (:mod:`~workbench.design.stability.banded_interior_point`).

Every column of a programme touches the rows of two bricks that touch (a contact's upper and
lower brick); in build order those are at most a course or two apart, so ``A D A^T`` is a band
of half-width a course's rows or two (measured on 2,000-brick columns: 26 to 119 rows in build
order, 5 to 18 for `parallel`, `triangle` and `polynomial` after a reverse Cuthill-McKee
ordering), whatever the column's height. :func:`band_of` prepares a programme's columns once:
the row order, the columns taken in runs of a contact's rows (summed densely, then added), and
the dense columns (a load on every brick) kept out of the band. :class:`NormalEquations` builds
the band at each step's ``D``, scales it to a unit diagonal, factors it by LAPACK's ``pbtrf``
and solves with it, the dense columns added by the Sherman-Morrison-Woodbury formula.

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

#: Most half-width (rows) the band is built for: beyond it a general sparse solver is cheaper.
MAX_HALF_WIDTH = 400
#: Columns are taken in runs whose rows together are at most this many (a contact's columns: the
#: rows of its two bricks), each run's part of the normal matrix summed densely, then added.
GROUP_ROWS = 16
#: A column with more entries than this (a load on every brick) is *dense*: kept out of the band
#: and added to its factor by the Sherman-Morrison-Woodbury formula; at most this many.
DENSE_COLUMN_ROWS = GROUP_ROWS
MAX_DENSE_COLUMNS = 16


def banded_order(a: sp.csc_matrix, hint: np.ndarray | None = None) -> tuple[np.ndarray | None, int]:
    """The row order that gives ``a a^T`` the narrowest band, and its half-width: build order
    (None), ``hint`` (an order of the rows the caller knows to suit them: a column's courses,
    each folded flat, :func:`~workbench.design.stability.programmes.folded_courses`) or
    reverse Cuthill-McKee. An order is a permutation of the rows: the first row of the band is
    row ``order[0]``."""
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    def half_width(indptr, indices):
        starts, ends = indptr[:-1], indptr[1:]
        used = ends > starts
        if not used.any():
            return 0
        lo = np.minimum.reduceat(indices, starts[used])
        hi = np.maximum.reduceat(indices, starts[used])
        return int((hi - lo).max())

    def permuted(order):
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        return half_width(a.indptr, rank[a.indices].astype(a.indices.dtype))

    best: tuple[np.ndarray | None, int] = (None, half_width(a.indptr, a.indices))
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
    w = np.empty(width)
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
                w[t] = values[j, t]
            # the whole square, though only its lower half is used: loops of one length, which
            # the compiler vectorises (measured on a 2,000-brick star's load factor, 7.4 to 10.8
            # -> 5.5 to 6.6 ms a step; each entry's sum in the same order, so the same band)
            for t in range(r):
                vt = dj * w[t]
                for u in range(r):
                    buf[t, u] += vt * w[u]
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


def band_of(a, ub, order: np.ndarray | None = None) -> Band | None:
    """The band of the programme with matrix ``a`` (m, n) and upper bounds ``ub`` (n,); valid for
    every programme with the same sparse columns and bounds (a load factor's directions differ
    only in their dense column). ``order``: a row order to try (:func:`banded_order`'s hint).
    None where it has more than :data:`MAX_DENSE_COLUMNS` dense columns or its band is wider
    than :data:`MAX_HALF_WIDTH`."""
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
    return Band(np.r_[sparse, dense], len(sparse), order, kd, a_sparse, a_sparse.T.tocsr(),
                column_groups(a_sparse))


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


_DPBTRF, _DPBTRS = _lapack("dpbtrf", 6), _lapack("dpbtrs", 9)


def _int(v: int):
    return ctypes.byref(ctypes.c_int(int(v)))


def band_cholesky(ab: np.ndarray) -> bool:
    """Factors the lower band ``ab`` (kd + 1, m), Fortran order, in place (LAPACK's ``dpbtrf``):
    False where it is not positive definite."""
    info = ctypes.c_int(0)
    _DPBTRF(b"L", _int(ab.shape[1]), _int(ab.shape[0] - 1), ab.ctypes.data, _int(ab.shape[0]), ctypes.byref(info))
    return info.value == 0


def band_solve(factor: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The solution of ``L L^T y = b`` for the lower band factor ``factor`` (:func:`band_cholesky`)
    and ``b`` (m,) or (m, k): a new array (LAPACK's ``dpbtrs``)."""
    y = np.array(b, dtype=float, order="F")
    info = ctypes.c_int(0)
    m = factor.shape[1]
    _DPBTRS(b"L", _int(m), _int(factor.shape[0] - 1), _int(1 if y.ndim == 1 else y.shape[1]), factor.ctypes.data,
            _int(factor.shape[0]), y.ctypes.data, _int(m), ctypes.byref(info))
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
            if band_cholesky(work):
                self.factor = work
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

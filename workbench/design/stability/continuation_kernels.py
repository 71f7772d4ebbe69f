"""The compiled step of :mod:`~workbench.design.stability.continuation`: one brick's weight
carried down the bricks under it, each brick's increment shared among its supports by its
weighted normal equations (a Cholesky solve of r x r), a support that would pull held at zero.
Arrays in, arrays changed in place; no Python objects, so numba compiles it once (cached)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _cholesky(g) -> bool:
    """The Cholesky factor of a symmetric positive definite g (r, r), in place of its lower
    triangle; False where g is singular to working precision (supports on a line carry no
    moment about it)."""
    r = g.shape[0]
    for j in range(r):
        s = g[j, j]
        for k in range(j):
            s -= g[j, k] * g[j, k]
        if s <= 1e-12 * g[j, j]:
            return False
        d = np.sqrt(s)
        g[j, j] = d
        for i in range(j + 1, r):
            t = g[i, j]
            for k in range(j):
                t -= g[i, k] * g[j, k]
            g[i, j] = t / d
    return True


@njit(cache=True, nogil=True)
def _cholesky_solve(l, rhs, out) -> None:
    """Solve l l^T out = rhs, ``l`` (r, r) the lower triangle :func:`_cholesky` left."""
    r = l.shape[0]
    for i in range(r):
        t = rhs[i]
        for k in range(i):
            t -= l[i, k] * out[k]
        out[i] = t / l[i, i]
    for i in range(r - 1, -1, -1):
        t = out[i]
        for k in range(i + 1, r):
            t -= l[k, i] * out[k]
        out[i] = t / l[i, i]


@njit(cache=True, nogil=True)
def _split(b, x, du, new, c0, c1, up, l, wt, held, target, lam, carried) -> bool:
    """``new`` = ``x`` plus the increment ``du[b]`` split by the weights ``wt`` over the free
    columns (``l``: the factor of their weighted normal matrix), the ``held`` ones set to zero
    (what they carried taken by the others), and in ``carried`` (r,) what the change does to the
    brick's equations: False where a free column would pull."""
    r = up.shape[1]
    for i in range(r):
        target[i] = du[b, i]
    for c in range(c0, c1):
        if held[c] and x[c] != 0.0:
            for i in range(r):
                target[i] += up[c, i] * x[c]
    _cholesky_solve(l, target, lam)
    # r is 3 or 6: the sums in locals, which the compiler keeps in registers
    l0, l1, l2 = lam[0], lam[1], lam[2]
    l3 = lam[3] if r > 3 else 0.0
    l4 = lam[4] if r > 3 else 0.0
    l5 = lam[5] if r > 3 else 0.0
    s0 = s1 = s2 = s3 = s4 = s5 = 0.0
    for c in range(c0, c1):
        u = up[c]
        if held[c]:
            v = 0.0
        else:
            d = u[0] * l0 + u[1] * l1 + u[2] * l2
            if r > 3:
                d += u[3] * l3 + u[4] * l4 + u[5] * l5
            v = x[c] + wt[c] * d
            if v < -1e-12 * (1.0 + x[c]):
                return False
            v = max(v, 0.0)  # round-off below zero; counted in the residual
        new[c] = v
        d = v - x[c]
        s0 += u[0] * d
        s1 += u[1] * d
        s2 += u[2] * d
        if r > 3:
            s3 += u[3] * d
            s4 += u[4] * d
            s5 += u[5] * d
    carried[0], carried[1], carried[2] = s0, s1, s2
    if r > 3:
        carried[3], carried[4], carried[5] = s3, s4, s5
    return True


@njit(cache=True, nogil=True)
def _brick_step(b, x, du, new, first_column, up, share, ref, blend, drift, factor, factor_total, wt, held,
                g, target, lam, carried):
    """Brick ``b``'s new column forces into ``new``: carry the increment ``du[b]`` in proportion
    to the forces its columns carry, a column that would pull held at zero instead (its share
    taken by the others, as an active-set step). False where no such forces exist.

    The weights, which columns are held and the factor of the brick's weighted normal matrix
    are kept (``factor`` (n, r, r), ``wt`` and ``held`` (C,)) and used again while what the
    brick carries stays within ``drift`` of what it carried when they were made (the split is
    exact for any weights; these change slowly deep in a column) and no free column would pull;
    otherwise they are made anew. ``factor_total`` (n,): what the brick carried then (0: none
    kept). ``g``, ``target``, ``lam``: scratch, (r, r), (r,), (r,)."""
    r = up.shape[1]
    c0, c1 = first_column[b], first_column[b + 1]
    m = c1 - c0
    if m == 0:
        return False
    total, total_ref = 0.0, 0.0
    for c in range(c0, c1):
        total += x[c]
        total_ref += ref[c]
    kept = factor_total[b]
    if kept > 0.0 and abs(total - kept) <= drift * kept:
        if _split(b, x, du, new, c0, c1, up, factor[b], wt, held, target, lam, carried):
            return True
    mean = total / m
    # the reference's shape, at the size of what the brick carries now (its own shape if new)
    to_ref = blend * (total / total_ref if total > 0.0 else 1.0) if total_ref > 0.0 else 0.0
    for c in range(c0, c1):
        wt[c] = x[c] + share * mean + to_ref * ref[c] + 1e-12
        held[c] = False
    factor_total[b] = 0.0
    for _ in range(m):
        for i in range(r):
            for j in range(i + 1):
                g[i, j] = 0.0
        free = 0
        for c in range(c0, c1):
            if not held[c]:
                free += 1
                w = wt[c]
                for i in range(r):
                    for j in range(i + 1):
                        g[i, j] += w * up[c, i] * up[c, j]
        if free < r or not _cholesky(g):
            return False
        if _split(b, x, du, new, c0, c1, up, g, wt, held, target, lam, carried):
            factor[b] = g
            factor_total[b] = total
            return True
        # hold the column that would pull most at zero and solve again
        worst, worst_c = 0.0, -1
        for c in range(c0, c1):
            if not held[c]:
                d = 0.0
                for i in range(r):
                    d += up[c, i] * lam[i]
                v = x[c] + wt[c] * d
                if v < worst:
                    worst, worst_c = v, c
        held[worst_c] = True
    return False


@njit(cache=True, nogil=True)
def add_brick(b_new, x, du, new, first_column, up, low, low_brick, rhs, share, ref, blend, drift, factor,
              factor_total, wt, held, floor, pending):
    """Add brick ``b_new``'s load to the certificate ``x`` in place; returns the largest residual
    of a brick's updated equations, or -1 - b (``x`` unchanged) where brick b has no forces
    without a pull. ``drift``, ``factor``, ``factor_total``, ``wt``, ``held``: the splits kept
    (:func:`_brick_step`). Bricks under ``floor`` are not stepped: what reaches them is added to
    ``pending`` (r n,) instead (on success only)."""
    r = up.shape[1]
    g, target, lam, carried = np.zeros((r, r)), np.empty(r), np.empty(r), np.empty(r)
    du[b_new, :] = rhs[b_new, :]
    lowest = b_new
    worst = 0.0
    failed_at = -1
    for b in range(b_new, floor - 1, -1):
        if b < lowest:
            break  # nothing below carries any of the increment
        any_load = False
        for i in range(r):
            if du[b, i] != 0.0:
                any_load = True
        if not any_load:
            continue
        if not _brick_step(b, x, du, new, first_column, up, share, ref, blend, drift, factor, factor_total, wt,
                           held, g, target, lam, carried):
            failed_at = b
            break
        # this brick's equations with the new forces, against what it must carry
        for i in range(r):
            worst = max(worst, abs(carried[i] - du[b, i]))
        for c in range(first_column[b], first_column[b + 1]):
            j = low_brick[c]
            if j >= 0:
                d = new[c] - x[c]
                for i in range(r):
                    du[j, i] -= low[c, i] * d
                if j < lowest:
                    lowest = j
    # Commit or roll back, and clear the scratch loads.
    for b in range(b_new, lowest - 1, -1):
        touched = False
        for i in range(r):
            if du[b, i] != 0.0:
                touched = True
                if b < floor and failed_at < 0:
                    pending[r * b + i] += du[b, i]
            du[b, i] = 0.0
        if touched and failed_at < 0 and b >= floor:
            for c in range(first_column[b], first_column[b + 1]):
                x[c] = new[c]
    if failed_at >= 0:
        return -1.0 - failed_at
    return worst

"""The compiled step of :mod:`~workbench.design.stability.continuation`: one brick's weight
carried down the bricks under it, each brick's increment shared among its supports by its
weighted normal equations (a Cholesky solve of r x r), a support that would pull held at zero.
Arrays in, arrays changed in place; no Python objects, so numba compiles it once (cached)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _spd_solve(g, rhs, out) -> bool:
    """Solve g out = rhs for a symmetric positive definite g (r, r) by its Cholesky factor, in
    place of g's lower triangle; False where g is singular to working precision (supports on a
    line carry no moment about it)."""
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
    for i in range(r):
        t = rhs[i]
        for k in range(i):
            t -= g[i, k] * out[k]
        out[i] = t / g[i, i]
    for i in range(r - 1, -1, -1):
        t = out[i]
        for k in range(i + 1, r):
            t -= g[k, i] * out[k]
        out[i] = t / g[i, i]
    return True


@njit(cache=True, nogil=True)
def _brick_step(b, x, du, new, first_column, up, share, ref, blend, g, target, lam, wt, held):
    """Brick ``b``'s new column forces into ``new``: carry the increment ``du[b]`` in proportion
    to the forces its columns carry, a column that would pull held at zero instead (its share
    taken by the others, as an active-set step). False where no such forces exist. ``g``,
    ``target``, ``lam``, ``wt``, ``held``: scratch arrays, (r, r), (r,), (r,) and two of at least
    the brick's columns."""
    r = up.shape[1]
    c0, c1 = first_column[b], first_column[b + 1]
    m = c1 - c0
    if m == 0:
        return False
    total, total_ref = 0.0, 0.0
    for c in range(c0, c1):
        total += x[c]
        total_ref += ref[c]
    mean = total / m
    # the reference's shape, at the size of what the brick carries now (its own shape if new)
    to_ref = blend * (total / total_ref if total > 0.0 else 1.0) if total_ref > 0.0 else 0.0
    for c in range(c0, c1):
        wt[c - c0] = x[c] + share * mean + to_ref * ref[c] + 1e-12
        held[c - c0] = False
    for _ in range(m):
        # what the free columns must carry: the increment, less the columns released to zero
        for i in range(r):
            target[i] = du[b, i]
            for j in range(r):
                g[i, j] = 0.0
        free = 0
        for c in range(c0, c1):
            if held[c - c0]:
                for i in range(r):
                    target[i] += up[c, i] * x[c]
            else:
                free += 1
                w = wt[c - c0]
                for i in range(r):
                    for j in range(i + 1):
                        g[i, j] += w * up[c, i] * up[c, j]
        if free < r or not _spd_solve(g, target, lam):
            return False
        worst, worst_c = 0.0, -1
        for c in range(c0, c1):
            if held[c - c0]:
                new[c] = 0.0
                continue
            w = wt[c - c0]
            d = 0.0
            for i in range(r):
                d += up[c, i] * lam[i]
            v = x[c] + w * d
            new[c] = v
            if v < worst:
                worst, worst_c = v, c
        if worst_c < 0:
            return True
        if worst > -1e-12 * (1.0 + x[worst_c]):
            for c in range(c0, c1):
                if new[c] < 0.0:
                    new[c] = 0.0  # round-off; counted in the residual
            return True
        held[worst_c - c0] = True
    return False


@njit(cache=True, nogil=True)
def add_brick(b_new, x, du, new, first_column, up, low, low_brick, rhs, share, ref, blend, most, floor, pending):
    """Add brick ``b_new``'s load to the certificate ``x`` in place; returns the largest residual
    of a brick's updated equations, or -1 - b (``x`` unchanged) where brick b has no forces
    without a pull. ``most``: the most columns a brick has. Bricks under ``floor`` are not
    stepped: what reaches them is added to ``pending`` (r n,) instead (on success only)."""
    r = up.shape[1]
    g, target, lam = np.empty((r, r)), np.empty(r), np.empty(r)
    wt, held = np.empty(most), np.empty(most, np.bool_)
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
        if not _brick_step(b, x, du, new, first_column, up, share, ref, blend, g, target, lam, wt, held):
            failed_at = b
            break
        c0, c1 = first_column[b], first_column[b + 1]
        # this brick's equations with the new forces, against what it must carry
        for i in range(r):
            s = 0.0
            for c in range(c0, c1):
                s += up[c, i] * (new[c] - x[c])
            worst = max(worst, abs(s - du[b, i]))
        for c in range(c0, c1):
            j = low_brick[c]
            if j >= 0:
                for i in range(r):
                    du[j, i] -= low[c, i] * (new[c] - x[c])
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

"""The compiled step of :mod:`~workbench.design.stability.continuation`: one brick's weight
carried down the bricks under it, each brick's increment shared among its supports by its
weighted normal equations (a Cholesky solve of r x r), a support that would pull held at zero.
Arrays in, arrays changed in place; no Python objects, so numba compiles it once (cached).

A column is a force along one of ``directions`` (E, 3; unit normal part) at a contact vertex;
vertex v's columns are ``E v`` to ``E v + E - 1``. What it does to a brick is the force and its moment
``offset x direction`` about the brick's centre, of which the programme keeps the rows ``rows``
(r,) (all six with friction; vertical force and the two tipping moments without). The kernel
works from the vertices' offsets rather than the programme's matrix: a sixteenth of the memory
a brick's step reads with friction, and the step's time is mostly that reading."""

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
def _column(c, offset, directions, rows, out) -> None:
    """Column ``c``'s rows ``out`` (r,) on a brick its vertex is at ``offset`` (V, 3) from."""
    n_e = directions.shape[0]
    v, e = c // n_e, c % n_e
    for i in range(rows.shape[0]):
        out[i] = 0.0
    _add_wrench(directions[e, 0], directions[e, 1], directions[e, 2], offset[v, 0], offset[v, 1], offset[v, 2], rows,
                out)


@njit(cache=True, nogil=True)
def _add_wrench(f0, f1, f2, p0, p1, p2, rows, out) -> None:
    """``out`` (r,) += the rows of force f at offset p: (f, p x f). ``rows``: all six, or the
    vertical force and the two tipping moments (2, 3, 4), the two kinds of programme."""
    if rows.shape[0] == 6:
        out[0] += f0
        out[1] += f1
        out[2] += f2
        out[3] += p1 * f2 - p2 * f1
        out[4] += p2 * f0 - p0 * f2
        out[5] += p0 * f1 - p1 * f0
    else:
        out[0] += f2
        out[1] += p1 * f2 - p2 * f1
        out[2] += p2 * f0 - p0 * f2


@njit(cache=True, nogil=True)
def _split(inc, x, new, v0, v1, offset, directions, rows, l, wt, held, target, lam, carried, force) -> bool:
    """``new`` = ``x`` plus the increment ``inc`` (r,) of a brick's load split by the weights
    ``wt`` over the free columns of vertices ``v0`` to ``v1`` - 1 (``l``: the factor of their
    weighted normal matrix), the ``held`` ones set to zero (what they carried taken by the
    others); ``carried`` (r,): what the change does to the brick's equations, ``force``
    (v1 - v0, 3): the change of each vertex's force. False where a free column would pull."""
    r, n_e = rows.shape[0], directions.shape[0]
    for i in range(r):
        target[i] = inc[i]
    for v in range(v0, v1):
        f0 = f1 = f2 = 0.0
        for e in range(n_e):
            c = n_e * v + e
            if held[c]:
                f0 += x[c] * directions[e, 0]
                f1 += x[c] * directions[e, 1]
                f2 += x[c] * directions[e, 2]
        if f0 != 0.0 or f1 != 0.0 or f2 != 0.0:
            _add_wrench(f0, f1, f2, offset[v, 0], offset[v, 1], offset[v, 2], rows, target)
    _cholesky_solve(l, target, lam)
    # A column's row sum with lam is direction . (lam_force + lam_moment x offset).
    if r == 6:
        m0, m1, m2, m3, m4, m5 = lam[0], lam[1], lam[2], lam[3], lam[4], lam[5]
    else:  # the vertical force and the two tipping moments (:func:`_add_wrench`)
        m0, m1, m2, m3, m4, m5 = 0.0, 0.0, lam[0], lam[1], lam[2], 0.0
    for i in range(r):
        carried[i] = 0.0
    for v in range(v0, v1):
        p0, p1, p2 = offset[v, 0], offset[v, 1], offset[v, 2]
        if r == 3:  # one vertical column a vertex (as Continuation checks): the same, shorter
            if held[v]:
                value = 0.0
            else:
                value = x[v] + wt[v] * (m2 + m3 * p1 - m4 * p0)
                if value < -1e-12 * (1.0 + x[v]):
                    return False
                value = max(value, 0.0)
            new[v] = value
            d = value - x[v]
            force[v - v0, 0], force[v - v0, 1], force[v - v0, 2] = 0.0, 0.0, d
            carried[0] += d
            carried[1] += p1 * d
            carried[2] -= p0 * d
            continue
        q0 = m0 + m4 * p2 - m5 * p1
        q1 = m1 + m5 * p0 - m3 * p2
        q2 = m2 + m3 * p1 - m4 * p0
        f0 = f1 = f2 = 0.0
        for e in range(n_e):
            c = n_e * v + e
            if held[c]:
                value = 0.0
            else:
                value = x[c] + wt[c] * (directions[e, 0] * q0 + directions[e, 1] * q1 + directions[e, 2] * q2)
                if value < -1e-12 * (1.0 + x[c]):
                    return False
                value = max(value, 0.0)  # round-off below zero; counted in the residual
            new[c] = value
            d = value - x[c]
            f0 += d * directions[e, 0]
            f1 += d * directions[e, 1]
            f2 += d * directions[e, 2]
        force[v - v0, 0], force[v - v0, 1], force[v - v0, 2] = f0, f1, f2
        _add_wrench(f0, f1, f2, p0, p1, p2, rows, carried)
    return True


@njit(cache=True, nogil=True)
def _weighted_factor(c0, c1, offset, directions, rows, wt, held, g, column) -> bool:
    """``g`` (r, r): the Cholesky factor of the weighted normal matrix of columns ``c0`` to ``c1``
    - 1 that are not ``held``; False where too few are free or they carry no moment about a
    line."""
    r = rows.shape[0]
    for i in range(r):
        for j in range(i + 1):
            g[i, j] = 0.0
    free = 0
    for c in range(c0, c1):
        if not held[c]:
            free += 1
            w = wt[c]
            _column(c, offset, directions, rows, column)
            for i in range(r):
                for j in range(i + 1):
                    g[i, j] += w * column[i] * column[j]
    return free >= r and _cholesky(g)


@njit(cache=True, nogil=True)
def _hold_worst(c0, c1, base, offset, directions, rows, wt, held, lam, column) -> None:
    """Hold at zero the free column that the last split (``lam``) would make pull most."""
    r = rows.shape[0]
    worst, worst_c = 0.0, c0
    for c in range(c0, c1):
        if not held[c]:
            _column(c, offset, directions, rows, column)
            d = 0.0
            for i in range(r):
                d += column[i] * lam[i]
            value = base[c] + wt[c] * d
            if value < worst:
                worst, worst_c = value, c
    held[worst_c] = True


@njit(cache=True, nogil=True)
def _brick_step(b, inc, x, new, first_vertex, offset, directions, rows, share, ref, blend, drift, factor,
                factor_total, wt, held, g, target, lam, carried, force, column):
    """Brick ``b``'s new column forces into ``new``: carry the increment ``inc`` (r,) in proportion
    to the forces its columns carry, a column that would pull held at zero instead (its share
    taken by the others, as an active-set step). False where no such forces exist.

    The weights, which columns are held and the factor of the brick's weighted normal matrix
    are kept (``factor`` (n, r, r), ``wt`` and ``held`` (C,)) and used again while what the
    brick carries stays within ``drift`` of what it carried when they were made (the split is
    exact for any weights; these change slowly deep in a column) and no free column would pull;
    otherwise they are made anew. ``factor_total`` (n,): what the brick carried then (0: none
    kept). ``carried``, ``force``: see :func:`_split`. ``g``, ``target``, ``lam``, ``column``:
    scratch, (r, r), (r,), (r,), (r,)."""
    n_e = directions.shape[0]
    v0, v1 = first_vertex[b], first_vertex[b + 1]
    c0, c1 = n_e * v0, n_e * v1
    m = c1 - c0
    if m == 0:
        return False
    total = 0.0
    for c in range(c0, c1):
        total += x[c]
    kept = factor_total[b]
    if kept > 0.0 and abs(total - kept) <= drift * kept:
        if _split(inc, x, new, v0, v1, offset, directions, rows, factor[b], wt, held, target, lam, carried, force):
            return True
    total_ref = 0.0
    for c in range(c0, c1):
        total_ref += ref[c]
    mean = total / m
    # the reference's shape, at the size of what the brick carries now (its own shape if new)
    to_ref = blend * (total / total_ref if total > 0.0 else 1.0) if total_ref > 0.0 else 0.0
    # a new brick's weights are the reference's shape alone: a share of its mean too, so that a
    # support the complete column hardly loads can take the new brick's own weight (a 7-point
    # star of 100 courses: from state 200 on, every new brick failed without it)
    floor_ref = share * to_ref * total_ref / m if total == 0.0 else 0.0
    for c in range(c0, c1):
        wt[c] = x[c] + share * mean + to_ref * ref[c] + floor_ref + 1e-12
        held[c] = False
    factor_total[b] = 0.0
    for _ in range(m):
        if not _weighted_factor(c0, c1, offset, directions, rows, wt, held, g, column):
            return False
        if _split(inc, x, new, v0, v1, offset, directions, rows, g, wt, held, target, lam, carried, force):
            factor[b] = g
            factor_total[b] = total
            return True
        _hold_worst(c0, c1, x, offset, directions, rows, wt, held, lam, column)
    return False


@njit(cache=True, nogil=True)
def _hand_down(b, force, first_vertex, offset_low, vertex_lower, rows, load, lowest) -> int:
    """The change ``force`` of each vertex of brick ``b`` pushes the brick under it down: added to
    that brick's ``load`` (n, r); returns the lowest brick reached (at most ``lowest``)."""
    for v in range(first_vertex[b], first_vertex[b + 1]):
        j = vertex_lower[v]
        if j >= 0:
            k = v - first_vertex[b]
            _add_wrench(force[k, 0], force[k, 1], force[k, 2], offset_low[v, 0], offset_low[v, 1],
                        offset_low[v, 2], rows, load[j])
            if j < lowest:
                lowest = j
    return lowest


@njit(cache=True, nogil=True)
def add_brick(b_new, x, du, new, first_vertex, offset, offset_low, vertex_lower, directions, rows, rhs, share, ref,
              blend, drift, factor, factor_total, wt, held, force, floor, pending):
    """Add brick ``b_new``'s load to the certificate ``x`` in place; returns the largest residual
    of a brick's updated equations, or -1 - b (``x`` unchanged) where brick b has no forces
    without a pull. ``first_vertex`` (n + 1,): each brick's first vertex (those it rests on);
    ``offset``, ``offset_low`` (V, 3): each vertex from its upper and its lower brick's centre;
    ``vertex_lower`` (V,): its lower brick (-1: the ground). ``drift``, ``factor``,
    ``factor_total``, ``wt``, ``held``: the splits kept (:func:`_brick_step`); ``force``: scratch
    (at least a brick's vertices, 3). Bricks under ``floor`` are not stepped: what reaches them is
    added to ``pending`` (r n,) instead (on success only)."""
    r, n_e = rows.shape[0], directions.shape[0]
    g, target, lam = np.zeros((r, r)), np.empty(r), np.empty(r)
    carried, column = np.empty(r), np.empty(r)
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
        if not _brick_step(b, du[b], x, new, first_vertex, offset, directions, rows, share, ref, blend, drift, factor,
                           factor_total, wt, held, g, target, lam, carried, force, column):
            failed_at = b
            break
        # this brick's equations with the new forces, against what it must carry
        for i in range(r):
            worst = max(worst, abs(carried[i] - du[b, i]))
        lowest = _hand_down(b, force, first_vertex, offset_low, vertex_lower, rows, du, lowest)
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
            for c in range(n_e * first_vertex[b], n_e * first_vertex[b + 1]):
                x[c] = new[c]
    if failed_at >= 0:
        return -1.0 - failed_at
    return worst

"""The compiled pieces of a tall column's base (:mod:`~workbench.design.stability.base_response`,
:mod:`~workbench.design.stability.slab`, :mod:`~workbench.design.stability.slab_chain`): a base's
weighted least-norm response from its factor, the forces that could pull within a box, a slab's
anchor and the forces near it, and one state's step down a chain of slabs. Arrays in, arrays
changed in place; numba compiles them once (cached). Sums may be reordered by the compiler
(``reassoc``): they are certificates' forces, checked with their own residuals, not their last
bits."""

from __future__ import annotations

import numpy as np
from numba import njit

from workbench.design.stability.continuation_kernels import _cholesky, _cholesky_solve


@njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
def tight_columns(x0, e, low, high):
    """The rows ``i`` of ``x0 + e dF`` (``x0`` (m,), ``e`` (m, d)) that could be negative for
    some ``dF`` in the box ``low`` <= dF <= ``high`` (d,), which holds 0: those whose least value
    over the box, ``x0_i + sum_k min(e_ik low_k, e_ik high_k)``, is negative (a tenth of a
    billionth of the least added for round-off) and not all zero. (m,) bool."""
    m, d = e.shape
    out = np.zeros(m, np.bool_)
    for i in range(m):
        least = 0.0
        for k in range(d):
            v = e[i, k]
            least += v * low[k] if v > 0.0 else v * high[k]
        out[i] = least < 0.0 and x0[i] + least * (1.0 + 1e-9) <= 1e-300
    return out


#: The increments' scales: the changes from one anchor to the next, at least this share of the
#: largest, and at least this share of the scales before (so that an increment that paused does
#: not make the next anchor's bound tight; measured on a 100-course column's 400 states over its
#: base, full evaluations 1,062 with the changes alone, 792 so; with the anchors' directions, a
#: share of 0.1 rather than 0.2 moved them 20 % less often: 2,704 -> 2,162 times in the 2,000
#: states of a 200-course `concave-decagon`, 18,677 -> 15,131 in 10,000).
SCALE_FLOOR = 0.1
SCALE_MEMORY = 0.9
#: The increments' change from one anchor to the next is the next anchor's *direction*; how far
#: the change strayed from the direction before (its part off that direction over its part
#: along it) is the next anchor's ``tau``, at least this.
TAU_FLOOR = 0.02


@njit(cache=True, nogil=True)
def adapt_scales(inp, anchor, scale, direction) -> float:
    """An anchor moved from ``anchor`` to ``inp`` (d,): the increments' ``scale`` and
    ``direction`` (d,) follow the change (in place, see :data:`SCALE_FLOOR`,
    :data:`TAU_FLOOR`); returns the new anchor's ``tau``."""
    d = len(inp)
    largest = 0.0
    for k in range(d):
        largest = max(largest, abs(inp[k] - anchor[k]))
    gg = 0.0
    along = 0.0
    for k in range(d):
        step = inp[k] - anchor[k]
        scale[k] = max(abs(step), SCALE_FLOOR * max(largest, 1e-12), SCALE_MEMORY * scale[k])
        gg += direction[k] * direction[k]
        along += step * direction[k]
    along = along / gg if gg > 0.0 else 0.0
    stray = 0.0
    for k in range(d):
        step = inp[k] - anchor[k]
        stray = max(stray, abs(step - along * direction[k]) / scale[k])
        direction[k] = step
    return min(1.0, max(TAU_FLOOR, stray / along)) if along > 0.0 else 1.0


@njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
def anchor_bounds(x0, e, inp, scale, direction, tau, radius, force, along, spread):
    """Every row's force ``x0 + e inp`` into ``force`` (m,), its change per unit along
    ``direction`` (d,), ``e direction``, into ``along`` and its ``|e| scale`` into ``spread``;
    into ``radius`` how far the increments may go from ``inp`` before it could reach zero,
    measured by :func:`near_forces`' reach: the force over ``along``'s decreasing part plus
    ``tau`` times its increasing part and ``spread`` (inf where that is 0). Returns (the least
    force, its row, the sum of the negatives' sizes)."""
    m, d = e.shape
    least, where, negative = np.inf, -1, 0.0
    for i in range(m):
        f = x0[i]
        c = 0.0
        b = 0.0
        for k in range(d):
            v = e[i, k]
            f += v * inp[k]
            c += v * direction[k]
            b += abs(v) * scale[k]
        force[i], along[i], spread[i] = f, c, b
        rate = (max(-c, 0.0) + tau * (max(c, 0.0) + b)) * (1.0 + 1e-9)
        radius[i] = f / rate if rate > 0.0 else np.inf
        if f < least:
            least, where = f, i
        if f < 0.0:
            negative -= f
    return least, where, negative


@njit(cache=True, nogil=True)
def weighted_normal_band(indptr, indices, data, first_row, n_rows, w):
    """``A W A^T`` of a base's rows ``first_row`` to ``first_row + n_rows - 1`` as a lower band:
    (n_rows, kd + 1), row j holding ``g[j + i, j]`` at i, so that its transpose is LAPACK's
    band (:func:`~workbench.design.stability.normal_equations.band_cholesky`). ``indptr``,
    ``indices``, ``data``: the base's columns (CSC, rows of the whole programme, sorted); ``w``
    (m,): their weights (0: left out). A column's rows are its upper and its lower brick's, so
    the band is as wide as a brick's rows from those of the bricks it rests on (a few courses'
    bricks at most, in build order)."""
    m = len(indptr) - 1
    last = first_row + n_rows
    kd = 0
    for c in range(m):
        if w[c] > 0.0:
            low, high = last, first_row - 1
            for j in range(indptr[c], indptr[c + 1]):
                row = indices[j]
                if first_row <= row < last:
                    low, high = min(low, row), max(high, row)
            kd = max(kd, high - low)
    band = np.zeros((n_rows, kd + 1))
    for c in range(m):
        wc = w[c]
        if wc > 0.0:
            for p in range(indptr[c], indptr[c + 1]):
                row_p = indices[p]
                if first_row <= row_p < last:
                    v = wc * data[p]
                    for q in range(indptr[c], indptr[c + 1]):
                        row_q = indices[q]
                        if first_row <= row_q <= row_p:
                            band[row_q - first_row, row_p - row_q] += v * data[q]
    return band


@njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
def weighted_response(indptr, indices, data, first_row, y, w, p_rows, out_map, e, residual, out):
    """A base's response (:func:`~workbench.design.stability.base_response.base_response`) from
    ``y = (A W A^T)^-1 P`` (rows, d): ``e = W A^T y`` (m, d), what ``A e - P`` leaves into
    ``residual`` (rows, d; ``P`` has a 1 at row ``p_rows[k]`` of column k) and ``-A_below e``
    into ``out`` (d_out, d). ``indptr``, ``indices``, ``data``: the base's m columns (CSC, rows of
    the whole programme); a row from ``first_row`` on is the base's (row - first_row), a row
    under it goes to ``out`` at ``out_map[row]`` (-1: none)."""
    m, d = e.shape
    for i in range(m):
        for k in range(d):
            e[i, k] = 0.0
        if w[i] == 0.0:  # held where it is: no change, nothing to hand on
            continue
        for j in range(indptr[i], indptr[i + 1]):
            row = indices[j]
            if row >= first_row:
                a = data[j]
                for k in range(d):
                    e[i, k] += a * y[row - first_row, k]
        for k in range(d):
            e[i, k] *= w[i]
        for j in range(indptr[i], indptr[i + 1]):
            row = indices[j]
            a = data[j]
            if row >= first_row:
                for k in range(d):
                    residual[row - first_row, k] += a * e[i, k]
            elif out_map[row] >= 0:
                for k in range(d):
                    out[out_map[row], k] -= a * e[i, k]
    for k in range(d):
        residual[p_rows[k], k] -= 1.0


@njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
def near_forces(x0, e, inp, anchor, scale, direction, tau, radius, order, near, reach_limit, extra, n_extra):
    """A slab's check from its anchor (:class:`~workbench.design.stability.slab.Slab`): the
    increments' change since the anchor, ``inp - anchor`` (d,), split as ``a direction + rho``
    (``a`` its least-squares share), and its *reach*, the largest of ``a``, ``-a / tau`` and
    ``rho``'s largest part over ``scale`` divided by ``tau``. Where that is short of
    ``reach_limit``, the rows in ``order`` whose ``radius`` it reaches are bounded from their
    force at the anchor, change along the direction and spread (``near`` (n, 3): each row's, in
    that order): ``force + a along - |rho / scale| spread``; only where that bound is not clearly
    positive, and for the first ``n_extra`` rows of ``extra``, is the force ``x0 + e inp``
    evaluated. Returns (True, the least evaluated force, its row, the sum of the negatives'
    sizes); (False, ...) where the reach is not short (the anchor must move)."""
    d = e.shape[1]
    gg = 0.0
    dg = 0.0
    for k in range(d):
        gg += direction[k] * direction[k]
        dg += (inp[k] - anchor[k]) * direction[k]
    a = dg / gg if gg > 0.0 else 0.0
    rho = 0.0
    for k in range(d):
        rho = max(rho, abs(inp[k] - anchor[k] - a * direction[k]) / scale[k])
    rho *= 1.0 + 1e-9
    reach = max(a, max(-a, rho) / tau)
    if not reach < reach_limit:
        return False, 0.0, -1, 0.0
    least, where, negative = np.inf, -1, 0.0
    n = np.searchsorted(radius, reach, side="right")
    for j in range(n + n_extra):
        if j < n:
            f0, c, b = near[j, 0], a * near[j, 1], rho * near[j, 2]
            if f0 + c - b > 1e-9 * (abs(f0) + abs(c) + b):
                continue  # its bound is positive: it cannot pull
            i = order[j]
        else:
            i = extra[j - n]
        f = _row_force(x0, e, inp, i)
        if f < least:
            least, where = f, i
        if f < 0.0:
            negative -= f
    return True, least, where, negative


@njit(cache=True, nogil=True, fastmath={"reassoc", "contract"}, inline="always")
def _row_force(x0, e, inp, i) -> float:
    """Row ``i``'s force ``x0[i] + e[i] inp``."""
    f = x0[i]
    for k in range(e.shape[1]):
        f += e[i, k] * inp[k]
    return f


@njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
def every_force(x0, e, inp):
    """Every row's force ``x0 + e inp`` (``x0`` (m,), ``e`` (m, d)), evaluated: (the least, its
    row, the sum of the negatives' sizes)."""
    least, where, negative = np.inf, -1, 0.0
    for i in range(e.shape[0]):
        f = _row_force(x0, e, inp, i)
        if f < least:
            least, where = f, i
        if f < 0.0:
            negative -= f
    return least, where, negative


@njit(cache=True, nogil=True)
def hold_column(c, members, held, wrench, weights, x_laid, e, x0, inp):
    """A slab's column ``c`` held at its force now (:meth:`~workbench.design.stability.slab.Slab.hold`):
    the other free columns of its contact, ``members`` (its columns), take its share by the
    least change weighted by ``weights`` that leaves the contact's wrench as it is, from
    ``wrench`` (m, 2, r): a change of their rows of ``e`` (m, d) and of ``x0`` (m,) so that
    ``x0 + e inp`` is as before. Where the weighted columns span less than the held one needs,
    the columns of weight zero take a share too, by their forces ``x_laid`` when the slab was
    laid (measured, a 2,004-brick 6-point star: 186 of 8,600 holds, each a slab laid anew
    before). Returns (the free columns, None where they cannot take it), what the change leaves
    on the contact's bricks per unit force, the force held and the row sum of ``|e|`` it had."""
    group = np.empty(len(members), np.int64)
    k = 0
    for g in members:
        if not held[g] and g != c:
            group[k] = g
            k += 1
    r = wrench.shape[2]
    if k < r:
        return None, 0.0, 0.0, 0.0
    normal, lam, w, v = np.zeros((r, r)), np.empty(r), np.empty(k), np.empty(k)
    left_w = np.inf
    for attempt in range(2):
        for i in range(k):
            g = group[i]
            w[i] = weights[g] if attempt == 0 or weights[g] > 0.0 else x_laid[g]
        for p in range(r):
            for q in range(p + 1):
                t = 0.0
                for i in range(k):
                    t += w[i] * wrench[group[i], 0, p] * wrench[group[i], 0, q]
                normal[p, q] = t
                normal[q, p] = t
        full = normal.copy()
        if _cholesky(normal):
            _cholesky_solve(normal, wrench[c, 0], lam)
        else:
            lam[:] = np.linalg.lstsq(full, wrench[c, 0].copy())[0]
        for i in range(k):
            t = 0.0
            for p in range(r):
                t += wrench[group[i], 0, p] * lam[p]
            v[i] = -w[i] * t  # with a unit force more at c, no change of the contact's wrench
        left_w = 0.0  # what the change leaves on both bricks (zero but for round-off)
        for side in range(2):
            for p in range(r):
                t = wrench[c, side, p]
                for i in range(k):
                    t += v[i] * wrench[group[i], side, p]
                left_w = max(left_w, abs(t))
        if left_w <= 1e-9:
            break
    if not left_w <= 1e-9:
        return None, 0.0, 0.0, 0.0
    d = e.shape[1]
    shift = 0.0
    e_sum = 0.0
    for j in range(d):
        shift += e[c, j] * inp[j]
        e_sum += abs(e[c, j])
    for i in range(k):
        g = group[i]
        for j in range(d):
            e[g, j] -= v[i] * e[c, j]
        x0[g] += v[i] * shift
    x0[c] += shift
    for j in range(d):
        e[c, j] = 0.0
    held[c] = True
    return group[:k], left_w, shift, e_sum


@njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
def chain_step(j, d_f, c0s, e_ats, out_ats, ms, ds, vecs, d_outs, n_nears, n_extras, reaches, taus, x0, e, out, inp,
               anchor, scale, direction, staged, radius, order, near, extra, round_off, negatives, sizes):
    """Hand ``d_f`` down a chain of slabs (:class:`~workbench.design.stability.slab_chain.SlabChain`)
    from slab ``j`` on, their arrays in flat buffers (each slab's places: ``c0s``, ``e_ats``,
    ``out_ats``, ``vecs``; its columns, increments and rows handed on: ``ms``, ``ds``, ``d_outs``;
    see :class:`~workbench.design.stability.slab.SlabBuffers`). Each slab's increments
    ``inp + d_f`` go into ``staged``, what its round-off negatives leave into ``negatives[j]``
    and its largest increment into ``sizes[j]``, while its anchor covers them
    (:func:`near_forces`; ``n_extras[j]`` -1: it has none) and no force it evaluates pulls
    beyond ``round_off``; ``d_f`` then becomes what the slab hands on. A slab whose ``n_extras``
    is -2 has no anchor: every force of it is evaluated (:func:`every_force`), and its scales
    follow its increments (:func:`adapt_scales`, each state's its anchor). Returns the first
    slab that needs more (an anchor to move, a force to hold), ``len(c0s)`` where none does, and
    the increments handed to it."""
    n = len(c0s)
    d = d_f.copy()
    while j < n:
        if n_extras[j] == -1:
            return j, d
        c0, m, dd, v = c0s[j], ms[j], ds[j], vecs[j]
        size = 0.0
        for k in range(dd):
            staged[v + k] = inp[v + k] + d[k]
            size = max(size, abs(staged[v + k]))
        e_j = e[e_ats[j]:e_ats[j] + m * dd].reshape((m, dd))
        if n_extras[j] == -2:
            covered = True
            least, _, negative = every_force(x0[c0:c0 + m], e_j, staged[v:v + dd])
            if least >= -round_off:  # this state's increments its anchor, for the scales
                taus[j] = adapt_scales(staged[v:v + dd], anchor[v:v + dd], scale[v:v + dd], direction[v:v + dd])
                for k in range(dd):
                    anchor[v + k] = staged[v + k]
        else:
            covered, least, _, negative = near_forces(x0[c0:c0 + m], e_j, staged[v:v + dd], anchor[v:v + dd],
                                                      scale[v:v + dd], direction[v:v + dd], taus[j],
                                                      radius[c0:c0 + n_nears[j]], order[c0:c0 + m], near[c0:c0 + m],
                                                      reaches[j], extra[c0:c0 + m], n_extras[j])
        if not covered or least < -round_off:
            return j, d
        negatives[j], sizes[j] = negative, size
        d_out = d_outs[j]
        nxt = np.zeros(d_out)
        base = out_ats[j]
        for i in range(d_out):
            acc = 0.0
            for k in range(dd):
                acc += out[base + i * dd + k] * d[k]
            nxt[i] = acc
        d = nxt
        j += 1
    return j, d


@njit(cache=True, nogil=True)
def commit_staged(vecs, ds, inp, staged) -> None:
    """Each slab's staged increments (:func:`chain_step`) become its increments."""
    for j in range(len(vecs)):
        for k in range(vecs[j], vecs[j] + ds[j]):
            inp[k] = staged[k]

"""Compiled kernels of :func:`workbench.perception.filters.raised_component` (numba, cached).

8-connected components by flood fill, which costs what the component has, not the image: the
largest component of the coarse pass, and at full resolution the component that holds most of
the coarse one's samples. Imported lazily, like :mod:`~workbench.perception.edges_kernel`.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _flood(mask, labels, r, c, label, stack):
    """Label the 8-connected component of ``mask`` (h, w) holding (r, c) with ``label`` in
    ``labels`` (h, w) int32; ``stack`` is scratch of at least h * w. Returns its size and its
    first pixel in raster order (flat index)."""
    h, w = mask.shape
    labels[r, c] = label
    stack[0] = r * w + c
    top, size, first = 1, 0, r * w + c
    while top > 0:
        top -= 1
        p = stack[top]
        pr, pc = p // w, p - (p // w) * w
        size += 1
        first = min(first, p)
        for dr in (-1, 0, 1):
            rr = pr + dr
            if rr < 0 or rr >= h:
                continue
            for dc in (-1, 0, 1):
                cc = pc + dc
                if cc < 0 or cc >= w or labels[rr, cc] != 0 or not mask[rr, cc]:
                    continue
                labels[rr, cc] = label
                stack[top] = rr * w + cc
                top += 1
    return size, first


@njit(cache=True, nogil=True)
def largest_component(mask):
    """Flat indices (row-major, ascending) of the largest 8-connected component of ``mask``
    (h, w) bool (the first found on a tie); empty when nothing is set."""
    h, w = mask.shape
    labels = np.zeros((h, w), dtype=np.int32)
    stack = np.empty(h * w, dtype=np.int64)
    best, best_size, label = 0, 0, 0
    for r in range(h):
        for c in range(w):
            if mask[r, c] and labels[r, c] == 0:
                label += 1
                size = _flood(mask, labels, r, c, label, stack)[0]
                if size > best_size:
                    best, best_size = label, size
    out = np.empty(best_size, dtype=np.int64)
    k = 0
    if best_size:
        for r in range(h):
            for c in range(w):
                if labels[r, c] == best:
                    out[k] = r * w + c
                    k += 1
    return out


@njit(cache=True, nogil=True)
def seeded_component(block, ray_z0, ray_z_row, ray_z_col, cam_z, threshold, seed_r, seed_c):
    """Pixels of the depth ``block`` (h, w) raised above ``threshold`` (world z) in the
    8-connected component that holds the most of the seeds ``(seed_r, seed_c)`` (block
    coordinates; each seed is raised here too; on a tie, the component first in raster order).

    A pixel's height is ``cam_z + z * ray_z`` with ``ray_z = ray_z0 + ray_z_row * row +
    ray_z_col * col`` (affine in the pixel); no reading (NaN, <= 0) is never raised.

    Returns ``(rows, cols, z)`` (n,), row-major, and whether the component reaches the block's
    top, bottom, left and right border (4,) bool.
    """
    h, w = block.shape
    mask = np.zeros((h, w), dtype=np.bool_)
    for r in range(h):
        base = ray_z0 + ray_z_row * r
        for c in range(w):
            z = block[r, c]
            mask[r, c] = z > 0 and cam_z + z * (base + ray_z_col * c) > threshold
    labels = np.zeros((h, w), dtype=np.int32)
    stack = np.empty(h * w, dtype=np.int64)
    n_seeds = len(seed_r)
    votes = np.zeros(n_seeds + 1, dtype=np.int64)
    sizes = np.zeros(n_seeds + 1, dtype=np.int64)
    firsts = np.zeros(n_seeds + 1, dtype=np.int64)
    label = 0
    for i in range(n_seeds):
        r, c = seed_r[i], seed_c[i]
        if not mask[r, c]:
            continue
        if labels[r, c] == 0:
            label += 1
            sizes[label], firsts[label] = _flood(mask, labels, r, c, label, stack)
        votes[labels[r, c]] += 1
    best = 0
    for k in range(1, label + 1):
        if best == 0 or votes[k] > votes[best] or (votes[k] == votes[best]
                                                   and firsts[k] < firsts[best]):
            best = k
    n = sizes[best]
    rows = np.empty(n, dtype=np.int64)
    cols = np.empty(n, dtype=np.int64)
    zs = np.empty(n)
    reach = np.zeros(4, dtype=np.bool_)
    k = 0
    if n:
        for r in range(h):
            for c in range(w):
                if labels[r, c] == best:
                    rows[k], cols[k], zs[k] = r, c, block[r, c]
                    k += 1
        reach[0], reach[1] = rows[0] == 0, rows[n - 1] == h - 1
        reach[2], reach[3] = cols.min() == 0, cols.max() == w - 1
    return rows, cols, zs, reach

"""The order of a column's bricks that gives its programmes' normal equations a narrow band
(:mod:`~workbench.design.stability.normal_equations`): course by course, each ring folded flat,
each course above stacked on the one under it."""

from __future__ import annotations

import numpy as np

from workbench.design.stability.contacts import GROUND


def folded_courses(xy: np.ndarray, layer: np.ndarray) -> np.ndarray:
    """The bricks course by course, each course's ring folded flat: ordered by the size of their
    angle about the column's axis (from +x, either way), the one above +x before the one below.

    xy : (n, 2) float, the bricks' centres, metres; layer : (n,) int. Returns (n,) int, the
    bricks in that order.

    Why: in build order a course goes round its ring, so its first and last bricks touch and the
    brick above its first comes a whole course later: a programme's band (its rows in that
    order) spans two courses. Folded, bricks that touch in a ring are at most about two apart,
    and one above another about a course apart at any angle, the layers' turn notwithstanding:
    measured on the friction programme of a 200-course `concave-decagon`, a half-width of 119
    rows -> 83 (95 -> 65 for a 250-course `square`; a banded factor costs as its square).
    """
    centre = xy.mean(axis=0)
    angle = np.arctan2(xy[:, 1] - centre[1], xy[:, 0] - centre[0])
    return np.lexsort((angle < 0, np.abs(angle), layer))


def stacked_courses(xy: np.ndarray, layer: np.ndarray, upper: np.ndarray, lower: np.ndarray) -> np.ndarray:
    """The bricks course by course: the first course folded flat (:func:`folded_courses`), every
    course above it in the order of the mean place of the bricks each of its bricks rests on in
    the course under it (ties, and bricks resting on none, as folded).

    xy : (n, 2) float, the bricks' centres, metres; layer : (n,) int; upper, lower : (C,) int,
    each contact's bricks (lower :data:`~workbench.design.stability.contacts.GROUND` on the
    ground). Returns (n,) int, the bricks in that order.

    Why: in a ring folded flat, neighbours are two apart, and a brick of the course above rests
    on two neighbours; folded by its own angle it lands up to two places from either, at its
    neighbours' mean place at most one, so one brick above another is at most a course and one
    apart (a ring folded so is again a ring folded flat, course after course). Measured on the
    friction programme of a 200-course `concave-decagon`: half-width 83 rows folded, 71 so (59
    against 65 for a 250-course `square`, 83 against 89 for a 150-course 6-point star); a banded
    factor costs as its square.
    """
    fold = folded_courses(xy, layer)
    n = len(layer)
    first = np.searchsorted(layer[fold], np.arange(int(layer.max(initial=-1)) + 2))
    slot = np.empty(n, np.int64)  # a brick's place in its course, folded
    for k in range(len(first) - 1):
        slot[fold[first[k]:first[k + 1]]] = np.arange(first[k + 1] - first[k])
    on_brick = lower != GROUND
    up, low = upper[on_brick], lower[on_brick]
    by_course = np.argsort(layer[up], kind="stable")
    up, low = up[by_course], low[by_course]
    bounds = np.searchsorted(layer[up], np.arange(len(first)))
    place = slot.astype(float)
    out = fold.copy()
    for k in range(1, len(first) - 1):
        bricks = fold[first[k]:first[k + 1]]
        u, lo = up[bounds[k]:bounds[k + 1]], low[bounds[k]:bounds[k + 1]]
        total = np.bincount(slot[u], weights=place[lo], minlength=len(bricks))
        count = np.bincount(slot[u], minlength=len(bricks))
        # a brick on nothing keeps its folded place (scaled to the course's: the same thing)
        key = np.where(count > 0, total / np.maximum(count, 1), slot[bricks].astype(float))
        ranked = bricks[np.lexsort((slot[bricks], key))]
        place[ranked] = np.arange(len(ranked))
        out[first[k]:first[k + 1]] = ranked
    return out

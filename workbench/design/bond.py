"""How a run of bricks is laid course by course: the stack bond (every course alike) or the
running bond (every other course shifted half a brick along the run).

A straight run with ends (a segment, a polygon's side between its corners) cannot shift its odd
courses whole: a brick would hang half off the run's end, or the run would stop half a brick
short and leave the even course's end brick resting on half its length. Masonry closes such a
course with a half brick (a "half bat") at each end, and so does the workbench: the odd course of
a run of B bricks is a half brick, B - 1 whole bricks and a half brick, in the same length as the
even course (B l + (B - 1) g). A half brick is ``(l - g) / 2`` long, so that two of them and the
joint between them make one whole brick: every head joint stays the design's gap.
"""

from __future__ import annotations

import numpy as np


def half_brick_length_m(length_m: float, gap_m: float) -> float:
    """The length of the half brick that closes a running-bond run: (l - g) / 2, metres."""
    return 0.5 * (length_m - gap_m)


def run_offsets(bricks: int, length_m: float, gap_m: float, running: bool = False):
    """The bricks of one straight run of ``bricks`` whole bricks' length, from the run's start.

    Returns (centres (k,) float, metres along the run from its start; lengths (k,) float,
    metres): ``bricks`` whole bricks in the stack bond, or with ``running`` the odd course of the
    running bond, a half brick, ``bricks - 1`` whole ones and a half brick (k = bricks + 1).
    """
    b = int(bricks)
    if not running:
        return 0.5 * length_m + np.arange(b) * (length_m + gap_m), np.full(b, float(length_m))
    half = half_brick_length_m(length_m, gap_m)
    whole = half + gap_m + 0.5 * length_m + np.arange(b - 1) * (length_m + gap_m)
    last = half + gap_m + (b - 1) * (length_m + gap_m) + 0.5 * half
    return (np.r_[0.5 * half, whole, last] if b > 1 else np.r_[0.5 * half, last],
            np.r_[half, np.full(b - 1, float(length_m)), half])

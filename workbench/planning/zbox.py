"""Z-boxes: the solids of the pre-flight sweep (``planning.sweep``) and their exact clearance.

The tool always points straight down and every brick is a box turned only about z, so every
solid the sweep meets is a *z-box*: a rectangle turned by a yaw about z, extruded over a z
interval. Boxes are (..., 7) arrays ``(x_m, y_m, yaw_rad, half_length_m, half_width_m,
z_low_m, z_high_m)`` in the world frame, the half length along the yaw. The signed distance
of two z-boxes is exact: the 2D signed distance of the rectangles (separating axes when they
overlap, corner distances when apart) combined with the gap of the z intervals.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from workbench.design.geometry import rectangle_signed_distance_m

from .cartesian import tool_rotation_matrix

__all__ = ["box_clearance_m", "tool_boxes_to_world", "aabb_half_xy", "aabbs_within", "pairs_within"]


def box_clearance_m(a, b) -> np.ndarray:
    """Signed distance between z-boxes a and b, (..., 7) each (broadcast): the separating
    distance when apart, minus the penetration depth (the shortest move that separates them)
    when they overlap. Exact."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    dxy = rectangle_signed_distance_m(a, b)
    dz = np.maximum(a[..., 5] - b[..., 6], b[..., 5] - a[..., 6])
    # the Minkowski difference of two z-boxes is a rectangle times an interval: apart in either
    # factor, the distances add in quadrature; overlapping in both, the shallower one separates
    outside = np.maximum(dxy, dz)
    return np.where(outside > 0, np.hypot(np.maximum(dxy, 0.0), np.maximum(dz, 0.0)), outside)


def tool_boxes_to_world(tool_boxes, tcp_m, yaw_rad, rise_m=0.0) -> np.ndarray:
    """Tool-frame boxes (K, 6) (``gripper.GripperModel.tool_boxes``), or (P, K, 6) one set per pose, at
    TCP poses -> world z-boxes (P, K, 7).

    tcp_m: (P, 3); yaw_rad: (P,) tool yaw (tool x at yaw, tool y at yaw - pi/2, as in
    ``cartesian.tool_rotation_matrix``); rise_m: (P,) or scalar >= 0, a vertical sweep from the
    pose up by that much (the boxes' z intervals stretched).
    """
    boxes = np.asarray(tool_boxes, dtype=float)
    tcp = np.atleast_2d(np.asarray(tcp_m, dtype=float))
    yaw = np.broadcast_to(np.asarray(yaw_rad, dtype=float), tcp.shape[:1])[:, None]
    rise = np.broadcast_to(np.asarray(rise_m, dtype=float), tcp.shape[:1])[:, None]
    R = tool_rotation_matrix(yaw)
    out = np.empty((tcp.shape[0], boxes.shape[-2], 7))
    out[..., 0] = tcp[:, 0:1] + R[..., 0, 0] * boxes[..., 0] + R[..., 0, 1] * boxes[..., 1]
    out[..., 1] = tcp[:, 1:2] + R[..., 1, 0] * boxes[..., 0] + R[..., 1, 1] * boxes[..., 1]
    out[..., 2] = yaw
    out[..., 3] = boxes[..., 2]
    out[..., 4] = boxes[..., 3]
    out[..., 5] = tcp[:, 2:3] + boxes[..., 4]
    out[..., 6] = tcp[:, 2:3] + rise + boxes[..., 5]
    return out


def aabb_half_xy(b):
    """(half x, half y) of the axis-aligned bounding rectangles of z-boxes (M, 7)."""
    c, s = np.abs(np.cos(b[:, 2])), np.abs(np.sin(b[:, 2]))
    return c * b[:, 3] + s * b[:, 4], s * b[:, 3] + c * b[:, 4]


def aabbs_within(a, b, gap_m) -> np.ndarray:
    """(M,) whether the axis-aligned bounding boxes of z-boxes a and b (M, 7) are within gap_m
    in every axis (if not, the boxes are farther apart than gap_m)."""
    ax, ay = aabb_half_xy(a)
    bx, by = aabb_half_xy(b)
    return ((np.abs(a[:, 0] - b[:, 0]) <= ax + bx + gap_m) & (np.abs(a[:, 1] - b[:, 1]) <= ay + by + gap_m)
            & (a[:, 5] <= b[:, 6] + gap_m) & (b[:, 5] <= a[:, 6] + gap_m))


def pairs_within(centres, radii, tree):
    """(i, j): centre i within radii[i] of the tree's point j. Radii are binned (25 % wide) so
    each bin is one vectorised ``sparse_distance_matrix`` query."""
    if len(centres) == 0:
        return np.zeros(0, int), np.zeros(0, int)
    bins = np.floor(np.log(radii / np.min(radii)) / np.log(1.25)).astype(int)
    out_i, out_j = [], []
    for k in np.unique(bins):
        sel = np.flatnonzero(bins == k)
        pairs = cKDTree(centres[sel]).sparse_distance_matrix(tree, float(np.max(radii[sel])), output_type="ndarray")
        ok = pairs["v"] <= radii[sel][pairs["i"]]
        out_i.append(sel[pairs["i"][ok]])
        out_j.append(pairs["j"][ok])
    return np.concatenate(out_i), np.concatenate(out_j)

"""Planar geometry shared by the layer families and the checks (pure numpy)."""

from __future__ import annotations

import numpy as np


def wrap_half_turn_rad(angle_rad):
    """Wrap angles to (-pi/2, pi/2]: a brick is symmetric under a half turn about z."""
    a = np.asarray(angle_rad, dtype=float)
    return np.pi / 2 - np.mod(np.pi / 2 - a, np.pi)


def wrap_half_turn_deg(angle_deg):
    """Wrap angles to (-90, 90] deg: the degree twin of :func:`wrap_half_turn_rad`, computed in
    degrees so that the angles perception reports carry no round trip through radians."""
    y = np.mod(np.asarray(angle_deg, dtype=float) + 90.0, 180.0) - 90.0
    return np.where(y == -90.0, 90.0, y)


def rotate_xy(xy, yaw_rad):
    """Points (..., 2) turned counter-clockwise by yaw_rad about the origin (z up); yaw_rad
    broadcasts against ``xy[..., 0]``. The one home of the planar rotation."""
    xy = np.asarray(xy, dtype=float)
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    return np.stack([c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1]], axis=-1)


def yaw_to_pose_matrix(position_m, yaw_rad) -> np.ndarray:
    """(..., 4, 4) poses turned by yaw_rad about +z and placed at position_m (..., 3): the
    matrix form of :func:`rotate_xy`, for exporters and scenes that take 4x4 transforms."""
    yaw = np.asarray(yaw_rad, dtype=float)
    position = np.asarray(position_m, dtype=float)
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.zeros(np.broadcast_shapes(yaw.shape, position.shape[:-1]) + (4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 1, 0], T[..., 1, 1] = c, -s, s, c
    T[..., 2, 2] = T[..., 3, 3] = 1.0
    T[..., :3, 3] = position
    return T


def corner_setback_m(interior_angle_rad, width_m):
    """Distance a butt-ended brick stops short of a corner, along its centerline.

    ``(w/2) * |cot(theta/2)|`` keeps the brick inside the miter line at a corner of interior
    angle theta; the absolute value makes the same rule hold at reflex corners (theta > pi).
    """
    half = 0.5 * np.asarray(interior_angle_rad, dtype=float)
    return 0.5 * width_m * np.abs(np.cos(half) / np.sin(half))


def interior_angles_rad(vertices_xy):
    """Interior angle at each vertex of a simple counter-clockwise polygon.

    vertices_xy : (n, 2) float. Returns (n,) float in (0, 2*pi): above pi at reflex vertices.
    """
    v = np.asarray(vertices_xy, dtype=float)
    e_in = v - np.roll(v, 1, axis=0)
    e_out = np.roll(v, -1, axis=0) - v
    turn = np.arctan2(
        e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0],
        np.einsum("ij,ij->i", e_in, e_out),
    )
    return np.pi - turn


def rectangle_corners_xy(centres_xy, yaw_rad, length_m, width_m):
    """Footprint corners of rectangles (bricks lying flat, finger pads).

    centres_xy : (n, 2) float, metres (extra trailing coordinates such as z are ignored), or one
    centre (2,); yaw_rad : (n,) float or scalar, long-axis heading. Returns (n, 4, 2) float, or
    (4, 2) for one centre, counter-clockwise, starting at the (+l/2, -w/2) corner. ``length_m``
    and ``width_m``: scalars, or (n,) one per rectangle.
    """
    c = np.asarray(centres_xy, dtype=float)
    if c.ndim == 1:
        return rectangle_corners_xy(c[None, :2], np.reshape(yaw_rad, (1,)), length_m, width_m)[0]
    c = c[:, :2]
    yaw = np.broadcast_to(np.asarray(yaw_rad, dtype=float), c.shape[:1])
    u = np.stack([np.cos(yaw), np.sin(yaw)], axis=-1) * (0.5 * np.asarray(length_m, dtype=float))[..., None]
    v = np.stack([-np.sin(yaw), np.cos(yaw)], axis=-1) * (0.5 * np.asarray(width_m, dtype=float))[..., None]
    signs = np.array([[1.0, -1.0], [1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0]])
    return c[:, None, :] + signs[None, :, 0, None] * u[:, None, :] + signs[None, :, 1, None] * v[:, None, :]


def yaw_from_quaternion_xyzw(quaternions_xyzw):
    """Heading (rad, in (-pi, pi]) of the local x axis of scalar-last quaternions, (..., 4) ->
    (...): the yaw of a brick's long axis, or of a tool frame's x axis, seen from above."""
    q = np.asarray(quaternions_xyzw, dtype=float)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.arctan2(2 * (x * y + z * w), 1 - 2 * (y * y + z * z))


def yaw_to_quaternion_xyzw(yaw_rad):
    """Rotation about +z as scalar-last quaternions, (n,) -> (n, 4)."""
    half = 0.5 * np.asarray(yaw_rad, dtype=float)
    q = np.zeros(half.shape + (4,))
    q[..., 2] = np.sin(half)
    q[..., 3] = np.cos(half)
    return q


def clip_convex_quads(subject_xy, clip_xy):
    """Intersections of pairs of convex quadrilaterals (Sutherland-Hodgman, vectorised).

    subject_xy, clip_xy : (P, 4, 2) float, counter-clockwise. Returns (vertices (P, 8, 2) float,
    count (P,) int, area (P,) float): each intersection's vertices padded with its last vertex
    (which adds nothing to the shoelace area), the number of real vertices and the area.
    Exact up to rounding for convex inputs and free of the topology failures of general overlay
    code on touching edges.
    """
    poly = np.zeros((len(subject_xy), 8, 2))
    poly[:, :4] = subject_xy
    count = np.full(len(subject_xy), 4)
    slots = np.arange(8)
    for e in range(4):
        a = clip_xy[:, e]
        b = clip_xy[:, (e + 1) % 4]
        normal = np.stack([a[:, 1] - b[:, 1], b[:, 0] - a[:, 0]], axis=-1)  # inward for CCW
        valid = slots[None, :] < count[:, None]
        d = np.einsum("pmk,pk->pm", poly - a[:, None, :], normal)
        nxt_idx = np.where(slots[None, :] + 1 < count[:, None], slots[None, :] + 1, 0)
        nxt = np.take_along_axis(poly, nxt_idx[..., None], axis=1)
        d_nxt = np.take_along_axis(d, nxt_idx, axis=1)
        inside, inside_nxt = d >= 0, d_nxt >= 0
        t = np.divide(d, d - d_nxt, out=np.zeros_like(d), where=(d - d_nxt) != 0)
        cross = poly + t[..., None] * (nxt - poly)
        cand = np.stack([poly, cross], axis=2).reshape(len(poly), 16, 2)
        keep = np.stack([inside & valid, (inside != inside_nxt) & valid], axis=2).reshape(len(poly), 16)
        order = np.argsort(~keep, axis=1, kind="stable")[:, :8]
        poly = np.take_along_axis(cand, order[..., None], axis=1)
        count = np.minimum(keep.sum(axis=1), 8)
        last = np.take_along_axis(poly, np.maximum(count - 1, 0)[:, None, None].repeat(2, axis=2), axis=1)
        poly = np.where(slots[None, :, None] < count[:, None, None], poly, last)
    x, y = poly[..., 0], poly[..., 1]
    area = 0.5 * np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1)
    area = np.where(count >= 3, np.maximum(area, 0.0), 0.0)
    return poly, count, area


def rectangle_separation_m(a, b) -> np.ndarray:
    """Separating-axis separation of rectangles in the plane, component-wise (broadcast).

    a, b : (..., >= 5) float rows ``(x_m, y_m, yaw_rad, half_length_m, half_width_m, ...)``.
    Returns (...) float: the largest gap between their projections over the four edge normals:
    positive when apart (a lower bound of their distance, equal to it unless the closest points
    are two corners), minus the penetration depth (the shortest move that separates them) when
    they overlap, 0 where they touch.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return _separation(a, b)[0]


def rectangle_signed_distance_m(a, b) -> np.ndarray:
    """Signed distance between rectangles in the plane, component-wise (broadcast).

    a, b : (..., >= 5) float rows as :func:`rectangle_separation_m`. Returns (...) float: the
    Euclidean distance when apart, minus the penetration depth when they overlap, 0 where they
    touch. Exact for any sizes and yaws.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    gap, (ax, ay, bx, by, c, s) = _separation(a, b)
    a0, a1, b0, b1 = a[..., 3], a[..., 4], b[..., 3], b[..., 4]
    # apart, the closest points include a corner of one rectangle
    apart = np.minimum(_corners_to_rectangle_m(bx, by, a0, a1, c, -s, b0, b1),
                       _corners_to_rectangle_m(ax, ay, b0, b1, c, s, a0, a1))
    return np.where(gap > 0, apart, gap)


def rectangle_rows(centres_xy, yaw_rad, length_m, width_m) -> np.ndarray:
    """(n, 5) rows ``(x, y, yaw, half length, half width)`` of rectangles (bricks); ``length_m``
    and ``width_m`` scalars or (n,)."""
    c = np.asarray(centres_xy, dtype=float)[..., :2]
    yaw = np.broadcast_to(np.asarray(yaw_rad, dtype=float), c.shape[:-1])
    half = np.stack(np.broadcast_arrays(0.5 * np.asarray(length_m, dtype=float), 0.5 * np.asarray(width_m, dtype=float),
                                        yaw)[:2], axis=-1)
    return np.concatenate([c, yaw[..., None], half], axis=-1)


def _separation(a, b):
    """(gap, frames): the separating-axis gap of rectangles a and b, and each centre in the
    other's frame with the cosine and sine of their turn (for the corner distances)."""
    dx, dy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    ca, sa = np.cos(a[..., 2]), np.sin(a[..., 2])
    turn = b[..., 2] - a[..., 2]
    c, s = np.cos(turn), np.sin(turn)
    ac, as_ = np.abs(c), np.abs(s)
    a0, a1, b0, b1 = a[..., 3], a[..., 4], b[..., 3], b[..., 4]
    # centre of b in a's frame and of a in b's frame
    ax, ay = ca * dx + sa * dy, ca * dy - sa * dx
    bx, by = -(c * ax + s * ay), -(c * ay - s * ax)
    # separating axes (the edge normals of both): for convex polygons the shallowest
    # separating move is along one of them
    gap = np.maximum.reduce([
        np.abs(ax) - a0 - b0 * ac - b1 * as_, np.abs(ay) - a1 - b0 * as_ - b1 * ac,
        np.abs(bx) - b0 - a0 * ac - a1 * as_, np.abs(by) - b1 - a0 * as_ - a1 * ac,
    ])
    return gap, (ax, ay, bx, by, c, s)


def _corners_to_rectangle_m(px, py, h0, h1, c, s, r0, r1) -> np.ndarray:
    """Smallest distance from a corner of a rectangle (centre (px, py), half sizes h0, h1,
    turned by the angle of cosine c and sine s) to the rectangle of half sizes r0, r1 centred at
    the origin of that frame."""
    best = None
    for s0, s1 in ((1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)):
        x = px + s0 * h0 * c - s1 * h1 * s
        y = py + s0 * h0 * s + s1 * h1 * c
        d = np.hypot(np.maximum(np.abs(x) - r0, 0.0), np.maximum(np.abs(y) - r1, 0.0))
        best = d if best is None else np.minimum(best, d)
    return best

"""Planar geometry shared by the layer families and the checks (pure numpy)."""

from __future__ import annotations

import numpy as np


def wrap_half_turn(angle_rad):
    """Wrap angles to (-pi/2, pi/2]: a brick is symmetric under a half turn about z."""
    a = np.asarray(angle_rad, dtype=float)
    return np.pi / 2 - np.mod(np.pi / 2 - a, np.pi)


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
    """Footprint corners of bricks lying flat.

    centres_xy : (n, 2) float, metres. yaw_rad : (n,) float, long-axis heading.
    Returns (n, 4, 2) float, counter-clockwise, starting at the (+l/2, -w/2) corner.
    """
    c = np.asarray(centres_xy, dtype=float)
    yaw = np.asarray(yaw_rad, dtype=float)
    u = np.stack([np.cos(yaw), np.sin(yaw)], axis=-1) * (0.5 * length_m)
    v = np.stack([-np.sin(yaw), np.cos(yaw)], axis=-1) * (0.5 * width_m)
    signs = np.array([[1.0, -1.0], [1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0]])
    return c[:, None, :] + signs[None, :, 0, None] * u[:, None, :] + signs[None, :, 1, None] * v[:, None, :]


def yaw_to_quaternion_xyzw(yaw_rad):
    """Rotation about +z as scalar-last quaternions, (n,) -> (n, 4)."""
    half = 0.5 * np.asarray(yaw_rad, dtype=float)
    q = np.zeros(half.shape + (4,))
    q[..., 2] = np.sin(half)
    q[..., 3] = np.cos(half)
    return q

"""Straight Cartesian tool paths: a position line with the tool yaw interpolated alongside.

The tool always points straight down (the grasps are top-down), so its orientation is one yaw
angle about world z and the quaternion slerp between two such orientations reduces to a linear
interpolation of that angle; ``tool_quaternions_xyzw`` gives the full orientations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["CartesianPath", "straight_line", "tool_quaternions_xyzw", "concatenate", "distance_to_line_m", "blend_mask"]


@dataclass(frozen=True)
class CartesianPath:
    """Tool waypoints in the world frame.

    positions_m: (N, 3) tool centre points; yaw_rad: (N,) tool yaw about world z (not wrapped:
    consecutive values differ by the small step actually turned); s: (N,) path parameter in [0, 1].
    """

    positions_m: np.ndarray
    yaw_rad: np.ndarray
    s: np.ndarray

    def __len__(self) -> int:
        return int(self.positions_m.shape[0])

    @property
    def quaternions_xyzw(self) -> np.ndarray:
        return tool_quaternions_xyzw(self.yaw_rad)

    @property
    def length_m(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.positions_m, axis=0), axis=1)))


def tool_rotation_matrix(yaw_rad) -> np.ndarray:
    """(..., 3, 3) rotation tool -> world of a tool pointing down turned by yaw: Rz(yaw) Rx(pi).

    Tool x along the heading, tool y at yaw - pi/2, tool z down (= -world z). The one home of
    the tool's orientation: the IK asks for it at every waypoint, the sweep turns the hand's
    boxes by its top-left block, ``tool_quaternions_xyzw`` is the same rotation.
    """
    yaw = np.asarray(yaw_rad, dtype=float)
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros(yaw.shape + (3, 3))
    R[..., 0, 0], R[..., 0, 1] = c, s
    R[..., 1, 0], R[..., 1, 1] = s, -c
    R[..., 2, 2] = -1.0
    return R


def tool_quaternions_xyzw(yaw_rad) -> np.ndarray:
    """(N,) yaw -> (N, 4) scalar-last quaternions of :func:`tool_rotation_matrix`:
    Rz(yaw) Rx(pi) = (cos(yaw/2), sin(yaw/2), 0, 0)."""
    half = 0.5 * np.atleast_1d(np.asarray(yaw_rad, dtype=float))
    q = np.zeros(half.shape + (4,))
    q[..., 0], q[..., 1] = np.cos(half), np.sin(half)
    return q


def straight_line(
    start_m,
    end_m,
    start_yaw_rad: float = 0.0,
    end_yaw_rad: float | None = None,
    max_step_m: float = 0.01,
    max_step_rad: float = np.deg2rad(2.0),
) -> CartesianPath:
    """Sample the straight segment from start to end, turning the yaw uniformly along it.

    The yaw goes from start to end exactly as given (the caller chooses which of the equivalent
    angles to aim at, e.g. the shorter turn). The number of samples is the smallest that keeps
    both steps below their maxima; both endpoints are included.
    """
    p0 = np.asarray(start_m, dtype=float).reshape(3)
    p1 = np.asarray(end_m, dtype=float).reshape(3)
    y0 = float(start_yaw_rad)
    y1 = y0 if end_yaw_rad is None else float(end_yaw_rad)
    if max_step_m <= 0 or max_step_rad <= 0:
        raise ValueError("steps must be positive")
    n_steps = int(max(1, np.ceil(np.linalg.norm(p1 - p0) / max_step_m), np.ceil(abs(y1 - y0) / max_step_rad)))
    s = np.linspace(0.0, 1.0, n_steps + 1)
    positions = p0[None, :] + s[:, None] * (p1 - p0)[None, :]
    yaw = y0 + s * (y1 - y0)
    return CartesianPath(positions, yaw, s)


def concatenate(*paths: CartesianPath) -> CartesianPath:
    """Join paths end to start (dropping each duplicated joint point); s is re-spread by arc length."""
    positions = [paths[0].positions_m]
    yaw = [paths[0].yaw_rad]
    for path in paths[1:]:
        positions.append(path.positions_m[1:])
        yaw.append(path.yaw_rad[1:])
    positions = np.concatenate(positions)
    yaw = np.concatenate(yaw)
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=1) + 0.05 * np.abs(np.diff(yaw))
    s = np.concatenate([[0.0], np.cumsum(steps)])
    s = s / s[-1] if s[-1] > 0 else np.linspace(0, 1, len(s))
    return CartesianPath(positions, yaw, s)


def distance_to_line_m(points_m, start_m, end_m) -> np.ndarray:
    """(N, 3) points -> (N,) distance of each to the segment from start to end."""
    p = np.asarray(points_m, dtype=float)
    a = np.asarray(start_m, dtype=float)
    b = np.asarray(end_m, dtype=float)
    ab = b - a
    denom = float(ab @ ab)
    t = np.zeros(len(p)) if denom == 0 else np.clip((p - a) @ ab / denom, 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def blend_mask(positions_m, corners_m, radius_m, after_radius_m=None, corner_index=None) -> np.ndarray:
    """(N,) bool: which waypoints to keep so a spline through them rounds each corner.

    Waypoints closer than radius_m (a scalar, or (K,) one per corner) to a corner (K, 3) are
    dropped, except the first and last of the path; the interpolating spline then cuts each
    corner by at most about its radius instead of stopping there. after_radius_m (scalar or
    (K,)): the radius for the waypoints of the move leaving each corner instead (after its
    index in the path, ``corner_index`` (K,), up to the next corner's), so a corner can be
    rounded further along the move that leaves it than along the one that reaches it.
    """
    positions = np.asarray(positions_m, dtype=float)
    corners = np.asarray(corners_m, dtype=float).reshape(-1, 3)
    radius = np.broadcast_to(np.asarray(radius_m, dtype=float), (len(corners),))
    keep = np.ones(len(positions), dtype=bool)
    if len(corners):
        distance = np.linalg.norm(positions[:, None, :] - corners[None, :, :], axis=2)
        radii = np.broadcast_to(radius[None, :], distance.shape)
        if after_radius_m is not None:
            after = np.broadcast_to(np.asarray(after_radius_m, dtype=float), (len(corners),))
            index = np.asarray(corner_index).reshape(1, -1)
            ends = np.append(index[0, 1:], len(positions)).reshape(1, -1)
            i = np.arange(len(positions))[:, None]
            past = (i > index) & (i <= ends)
            radii = np.where(past, after[None, :], radii)
        keep = ~np.any((distance < radii) & (radii > 0), axis=1)
    keep[0] = keep[-1] = True
    return keep

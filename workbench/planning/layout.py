"""Where the robot, the belt and the pick station go relative to a column.

The column stays where the design puts it (world frame = design frame). The robot base is
placed facing the column's centre at the azimuth and distance that leave every placement (and
the approach point above it) deepest inside the arm's top-down reach envelope; the pick station
and belt are fixed in the robot's frame, to its right, clear of the column.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .grasp import panda_wrist_angle_rad

__all__ = ["ReachEnvelope", "PANDA_TOP_DOWN_REACH", "Layout", "plan_layout", "robot2world_xy"]


@dataclass(frozen=True)
class ReachEnvelope:
    """Horizontal distance from the base axis (r_min_m, r_max_m) within which a top-down tool
    pose at height z_m is reachable; linear in between the listed heights, (K,) arrays."""

    z_m: tuple
    r_min_m: tuple
    r_max_m: tuple

    def bounds(self, z_m) -> tuple[np.ndarray, np.ndarray]:
        """(r_min, r_max) at heights z_m; beyond the measured heights the band closes by the
        distance outside them, so placements there come out unreachable, not clamped."""
        z = np.asarray(z_m, dtype=float)
        outside = np.maximum(z - self.z_m[-1], 0.0) + np.maximum(self.z_m[0] - z, 0.0)
        return (np.interp(z, self.z_m, self.r_min_m) + outside,
                np.interp(z, self.z_m, self.r_max_m) - outside)


# Heights relative to the base. Measured with the simulator's IK for tool yaws -1.2, 0 and
# 1.2 rad relative to the arm (tests/sim/test_robot.py re-checks points inside it), then shrunk
# by 0.02 m: reachable from 0.30 m out to 0.70 m (0.25 m below the base), 0.80 m (0.05 to 0.15 m
# above it) and 0.725 m (0.45 m above it).
PANDA_TOP_DOWN_REACH = ReachEnvelope(
    z_m=(-0.25, -0.15, -0.05, 0.05, 0.15, 0.25, 0.35, 0.45),
    r_min_m=(0.32,) * 8,
    r_max_m=(0.68, 0.73, 0.755, 0.78, 0.78, 0.755, 0.73, 0.705),
)


@dataclass(frozen=True)
class Layout:
    """Robot base (x, y), its height (the pedestal) and heading in the world, pick station and
    belt start (x, y), belt top height, all metres / radians; reach_margin_m is the worst placement's distance inside the
    envelope (negative: some placement is out of reach)."""

    robot_base_xy_m: tuple
    robot_base_z_m: float
    robot_yaw_rad: float
    pick_xy_m: tuple
    belt_start_xy_m: tuple
    belt_top_z_m: float
    reach_margin_m: float

    def robot2world_xy(self, xy_robot_m) -> np.ndarray:
        """(..., 2) points in the robot's base frame -> world frame."""
        return robot2world_xy(self.robot_base_xy_m, self.robot_yaw_rad, xy_robot_m)

    def world2robot_xy(self, xy_m) -> np.ndarray:
        """(..., 2+) world points (extra coordinates ignored) -> (..., 2) in the robot's base frame."""
        xy = np.asarray(xy_m, dtype=float)[..., :2] - np.asarray(self.robot_base_xy_m, dtype=float)
        c, s = np.cos(-self.robot_yaw_rad), np.sin(-self.robot_yaw_rad)
        return np.stack([c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1]], axis=-1)

    def wrist_angle_rad(self, tool_yaw_rad, xy_m) -> np.ndarray:
        """The wrist model (``planning.grasp.panda_wrist_angle_rad``) of the arm on this
        layout: approximate joint 7 angle of a top-down grasp at world tool yaw and xy."""
        return panda_wrist_angle_rad(np.asarray(tool_yaw_rad) - self.robot_yaw_rad, self.world2robot_xy(xy_m))


def robot2world_xy(base_xy_m, yaw_rad: float, xy_robot) -> np.ndarray:
    """(..., 2) points in the robot's base frame -> world frame."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    xy = np.asarray(xy_robot, dtype=float)
    return np.stack([c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1]], axis=-1) + np.asarray(
        base_xy_m, dtype=float
    )


def plan_layout(
    positions_m,
    tcp_above_centre_m: float = 0.004,
    approach_m: float = 0.10,
    envelope: ReachEnvelope = PANDA_TOP_DOWN_REACH,
    pick_robot_xy_m=(0.30, -0.45),
    belt_length_m: float = 0.6,
    belt_top_z_m: float = 0.10,
    robot_base_z_m: float = 0.15,
    distances_m=np.arange(0.35, 0.701, 0.025),
    azimuth_step_deg: float = 5.0,
) -> Layout:
    """Choose the robot's place for a column whose brick centres are positions_m (N, 3).

    The tool reaches each brick at its centre height + tcp_above_centre_m and at approach_m
    above that; both must be inside the envelope (heights relative to the base, which stands on
    a pedestal of robot_base_z_m). Candidates: the base at each distance from the
    column centre, on each azimuth; the best worst-case margin wins (ties: the nearer base).
    """
    positions = np.asarray(positions_m, dtype=float)
    centre = positions[:, :2].mean(axis=0)
    z_low = positions[:, 2] + tcp_above_centre_m - robot_base_z_m
    z_high = z_low + approach_m
    lo_a, hi_a = envelope.bounds(z_low)
    lo_b, hi_b = envelope.bounds(z_high)
    r_min = np.maximum(lo_a, lo_b)
    r_max = np.minimum(hi_a, hi_b)
    best = None
    for azimuth in np.deg2rad(np.arange(0.0, 360.0, azimuth_step_deg)):
        direction = np.array([np.cos(azimuth), np.sin(azimuth)])
        for d in distances_m:
            base = centre - d * direction
            r = np.linalg.norm(positions[:, :2] - base, axis=1)
            margin = float(np.min(np.minimum(r - r_min, r_max - r)))
            if best is None or margin > best[0] + 1e-9:
                best = (margin, base, float(azimuth), float(d))
    margin, base, yaw, _ = best
    pick = robot2world_xy(base, yaw, np.asarray(pick_robot_xy_m))
    belt_start = robot2world_xy(base, yaw, np.asarray(pick_robot_xy_m) - np.array([belt_length_m, 0.0]))
    return Layout(tuple(map(float, base)), float(robot_base_z_m), yaw, tuple(map(float, pick)), tuple(map(float, belt_start)), belt_top_z_m, margin)

"""Where the robot, the belt and the pick station go relative to a column.

The column stays where the design puts it (world frame = design frame). The robot base is
placed facing the column's centre at the azimuth and distance that leave every placement (and
the approach point above it) deepest inside the arm's top-down reach envelope; the pick station
and belt are fixed in the robot's frame, to its right, clear of the column.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.design.geometry import rotate_xy

from .arm_model import ReachEnvelope

__all__ = ["Mount", "Layout", "plan_layout", "robot2world_xy"]

#: The base distances from the column centre the placement rule tries by default.
DISTANCES_M = tuple(float(d) for d in np.arange(0.35, 0.701, 0.025))


@dataclass(frozen=True)
class Mount:
    """How the arm stands in the cell: on a pedestal, placed by a rule or at a fixed pose.

    pedestal_height_m: the base's height above the ground (0: on the floor, no pedestal);
    pedestal_half_xy_m: half the side of the square pedestal. The placement rule
    (``plan_layout``): the base faces the column's centre from one of the distances_m, on an
    azimuth every azimuth_step_deg, the one keeping every placement deepest inside the reach
    envelope. base_xy_m and base_yaw_rad, when given (both), fix the base in the world instead.
    ready_xy_m: where the tool waits between bricks, in the base's frame, at lift height with
    the hand square to the arm (the default: out of the camera's view, 0.23 m from its axis,
    just outside a 0.31 m column footprint, between belt and column).
    """

    pedestal_height_m: float = 0.15
    pedestal_half_xy_m: float = 0.12
    distances_m: tuple = DISTANCES_M
    azimuth_step_deg: float = 5.0
    base_xy_m: tuple | None = None
    base_yaw_rad: float | None = None
    ready_xy_m: tuple = (0.28, -0.22)

    @property
    def fixed(self) -> bool:
        return self.base_xy_m is not None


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
        return rotate_xy(xy, -self.robot_yaw_rad)

    def wrist_angle_rad(self, arm, tool_yaw_rad, xy_m) -> np.ndarray:
        """The wrist model of ``arm`` (a ``planning.arm_model.ArmModel``) standing on this
        layout: approximate last-joint angle of a top-down grasp at world tool yaw and xy."""
        return arm.wrist_angle_rad(np.asarray(tool_yaw_rad) - self.robot_yaw_rad, self.world2robot_xy(xy_m))


def robot2world_xy(base_xy_m, yaw_rad: float, xy_robot) -> np.ndarray:
    """(..., 2) points in the robot's base frame -> world frame."""
    return rotate_xy(xy_robot, yaw_rad) + np.asarray(base_xy_m, dtype=float)


def plan_layout(
    positions_m,
    envelope: ReachEnvelope,
    mount: Mount,
    belt_start_robot_xy_m,
    pick_robot_xy_m,
    belt_top_z_m: float,
    tcp_above_centre_m: float,
    approach_m: float,
) -> Layout:
    """Place the robot for a column whose brick centres are positions_m (N, 3).

    The tool reaches each brick at its centre height + tcp_above_centre_m and at approach_m
    above that; both must be inside the envelope (heights relative to the base, which stands on
    the mount's pedestal). Candidates (``Mount``): the base at each distance from the column
    centre, on each azimuth; the best worst-case margin wins (ties: the nearer base). A fixed
    mount keeps its base and reports its margin. The belt runs from belt_start_robot_xy_m to the
    pick station at pick_robot_xy_m, both in the robot's frame, its top at belt_top_z_m.
    """
    positions = np.asarray(positions_m, dtype=float)
    centre = positions[:, :2].mean(axis=0)
    z_low = positions[:, 2] + tcp_above_centre_m - mount.pedestal_height_m
    z_high = z_low + approach_m
    lo_a, hi_a = envelope.bounds(z_low)
    lo_b, hi_b = envelope.bounds(z_high)
    r_min = np.maximum(lo_a, lo_b)
    r_max = np.minimum(hi_a, hi_b)

    def margin_m(base):
        r = np.linalg.norm(positions[:, :2] - base, axis=1)
        return float(np.min(np.minimum(r - r_min, r_max - r)))

    if mount.fixed:
        base, yaw = np.asarray(mount.base_xy_m, dtype=float), float(mount.base_yaw_rad)
        best = (margin_m(base), base, yaw)
    else:
        best = None
        for azimuth in np.deg2rad(np.arange(0.0, 360.0, mount.azimuth_step_deg)):
            direction = np.array([np.cos(azimuth), np.sin(azimuth)])
            for d in mount.distances_m:
                base = centre - d * direction
                margin = margin_m(base)
                if best is None or margin > best[0] + 1e-9:
                    best = (margin, base, float(azimuth))
    margin, base, yaw = best
    pick = robot2world_xy(base, yaw, np.asarray(pick_robot_xy_m, dtype=float))
    belt_start = robot2world_xy(base, yaw, np.asarray(belt_start_robot_xy_m, dtype=float))
    return Layout(tuple(map(float, base)), float(mount.pedestal_height_m), yaw, tuple(map(float, pick)),
                  tuple(map(float, belt_start)), float(belt_top_z_m), margin)

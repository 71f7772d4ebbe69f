"""Measuring what the build did: a placed brick against its target, a held brick against the
hand, the column against where its bricks settled.

Definitions (docs/simulation.md, "Records"): position error is the distance of the settled
brick's centre from its target (3D, xy, z); yaw error the long-axis heading difference wrapped
to the half turn (a brick is symmetric under it); tilt the angle of the brick's z axis from
vertical; drift the distance from the target at the end of the build.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from workbench.design.geometry import wrap_half_turn_rad, yaw_from_quaternion_xyzw

from .records import FailureReason

__all__ = ["measure_placement", "held_pose", "slip_of", "wait_until_at_rest", "ColumnWatch"]

# beyond these a brick has left the hand, not slipped in it
_DROPPED_TURN_DEG = 20.0
_DROPPED_MOVE_M = 0.01


def measure_placement(world, body: int, target, record) -> np.ndarray:
    """Fill record's placement errors for ``body`` against ``target``; returns its position (3,)."""
    position, quaternion = world.pose(body)
    error = position - np.asarray(target.position_m)
    record.position_error_m = float(np.linalg.norm(error))
    record.position_error_xy_m = float(np.linalg.norm(error[:2]))
    record.position_error_z_m = float(error[2])
    yaw = yaw_from_quaternion_xyzw(quaternion)
    record.yaw_error_deg = float(np.rad2deg(abs(wrap_half_turn_rad(yaw - target.yaw_rad))))
    z_axis = Rotation.from_quat(quaternion).apply([0.0, 0.0, 1.0])
    record.tilt_deg = float(np.rad2deg(np.arccos(np.clip(z_axis[2], -1.0, 1.0))))
    return position


def held_pose(world, arm, body: int):
    """Pose of a held brick in the tool frame: (position (3,), rotation)."""
    tcp, tq = arm.tcp_pose()
    position, quaternion = world.pose(body)
    tool = Rotation.from_quat(tq)
    return tool.inv().apply(position - tcp), tool.inv() * Rotation.from_quat(quaternion)


def slip_of(world, arm, body: int, grasped, tolerance_m: float, tolerance_deg: float) -> FailureReason | None:
    """``slipped`` or ``dropped`` when the held brick has moved in the hand since ``grasped``
    (its ``held_pose`` then) beyond the tolerances, else None."""
    now, rotation = held_pose(world, arm, body)
    moved = float(np.linalg.norm(now - grasped[0]))
    # a brick pivoting between the pads keeps its centre: watch its attitude too
    turned_deg = float(np.rad2deg((rotation * grasped[1].inv()).magnitude()))
    # position, not contact count: a pad's contact points flicker from step to step; a brick
    # gone far, whether it turned or not, has left the hand
    if turned_deg > _DROPPED_TURN_DEG or moved > _DROPPED_MOVE_M:
        return FailureReason.DROPPED
    if turned_deg > tolerance_deg or moved > tolerance_m:
        return FailureReason.SLIPPED
    return None


def wait_until_at_rest(cell, body: int, timeout_s: float):
    """Step until ``body`` is at rest (1 mm/s, 0.01 rad/s) or timeout_s of simulated time passed."""
    world = cell.world
    deadline = world.sim_time_s + timeout_s
    while world.sim_time_s < deadline:
        linear, angular = world.velocity(body)
        if np.linalg.norm(linear) < 1e-3 and np.linalg.norm(angular) < 1e-2:
            break
        cell.step()


class ColumnWatch:
    """Where each placed brick settled, and whether the column has moved since.

    disturbance_m: a settled brick moving more than this disturbs the column (an event, and the
    new poses become the reference); collapse_m: more than this and the column collapsed.
    """

    def __init__(self, world, disturbance_m: float, collapse_m: float):
        self.world = world
        self.disturbance_m = disturbance_m
        self.collapse_m = collapse_m
        self.settled: dict[int, np.ndarray] = {}  # brick id -> settled position

    def settle(self, brick_id: int, position_m):
        self.settled[brick_id] = np.asarray(position_m)

    def check(self, placed: dict, events: list) -> str:
        """'ok', 'disturbed' or 'collapsed' for the bricks placed (body ids by brick id)."""
        worst = 0.0
        for brick_id, body in placed.items():
            if brick_id in self.settled:
                moved = float(np.linalg.norm(self.world.pose(body)[0] - self.settled[brick_id]))
                worst = max(worst, moved)
        if worst > self.collapse_m:
            return "collapsed"
        if worst > self.disturbance_m:
            events.append(f"column disturbed: a brick moved {worst * 1e3:.1f} mm")
            for brick_id, body in placed.items():
                self.settled[brick_id] = self.world.pose(body)[0]
            return "disturbed"
        return "ok"

    def final_drift(self, placed: dict, targets, records):
        """Each placed brick's distance from its target at the end of the build (drift_m)."""
        by_id = {t.brick_id: t for t in targets}
        for record in records:
            body = placed.get(record.brick_id)
            if body is not None:
                position = self.world.pose(body)[0]
                record.drift_m = float(np.linalg.norm(position - np.asarray(by_id[record.brick_id].position_m)))

"""Faults injected into a build (the tests use these): what a real cell does to a plan.

``Faults`` says which, keyed by brick id; ``FaultInjector`` applies them at the moments the task
asks for (a frame taken, the brick lifted, the carry begun, the brick placed). Each fault fires
as many times as it says, then the build goes on as usual. The caller's ``Faults`` is copied,
never changed.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ["Faults", "FaultInjector"]


@dataclass
class Faults:
    """Faults to inject, keyed by brick id: push the brick in the hand sideways (6 mm along its
    length, as by a knock) and drop it after the lift; blank depth frames (how many in a row);
    knock the column after placing a brick; put a brick-sized obstacle in the middle of the carry
    line (for that many attempts: something left in the robot's way, which the pre-flight cannot
    know); refuse the place descent of the first grasps (how many: as when the wrist runs out of
    range where the wrist model said it would not); pull the held brick along its length with a
    force (newtons) for 0.1 s after the lift (friction can hold up to lateral friction x the
    squeeze of both fingers: 80 N for the default hand's pads)."""

    push_in_hand: set = field(default_factory=set)
    drop_after_lift: set = field(default_factory=set)
    blank_frames: dict = field(default_factory=dict)
    knock_after_place: set = field(default_factory=set)
    obstacle_in_carry: dict = field(default_factory=dict)
    refused_place_grasps: dict = field(default_factory=dict)
    pull_in_hand: dict = field(default_factory=dict)


class FaultInjector:
    """Applies ``faults`` in ``cell`` (its world, arm and stepping)."""

    def __init__(self, cell, faults: Faults | None = None):
        self.cell = cell
        self.faults = copy.deepcopy(faults) if faults is not None else Faults()

    def blank_frame(self, brick_id: int) -> bool:
        """Whether the next frame taken while brick_id is being placed comes out blank."""
        left = self.faults.blank_frames.get(brick_id, 0)
        if left > 0:
            self.faults.blank_frames[brick_id] = left - 1
        return left > 0

    def refused_place_grasps(self, brick_id: int) -> int:
        return int(self.faults.refused_place_grasps.get(brick_id, 0))

    def after_lift(self, brick_id: int, body: int):
        """Push the held brick along its length, or open the hand (once each)."""
        world = self.cell.world
        if brick_id in self.faults.push_in_hand:
            self.faults.push_in_hand.discard(brick_id)
            position, quaternion = world.pose(body)
            along = Rotation.from_quat(quaternion).apply([0.006, 0.0, 0.0])
            world.set_pose(body, position + along, quaternion)
            self.cell.step(2)
        force = self.faults.pull_in_hand.pop(brick_id, None)
        if force is not None:
            along = Rotation.from_quat(world.pose(body)[1]).apply([float(force), 0.0, 0.0])
            for _ in range(int(round(0.1 / world.dt_s))):
                world.push(body, along)
                self.cell.step()
        if brick_id in self.faults.drop_after_lift:
            self.faults.drop_after_lift.discard(brick_id)
            self.cell.arm.set_fingers(self.cell.arm.gripper.max_finger_m)
            self.cell.step(int(0.3 / world.dt_s))

    def obstacle_in_carry(self, brick_id: int, lift_m, above_m, tcp_above_centre_m: float) -> int | None:
        """A fixed brick-sized box midway along the carry line (body id), or None."""
        left = self.faults.obstacle_in_carry.get(brick_id, 0)
        if left <= 0:
            return None
        self.faults.obstacle_in_carry[brick_id] = left - 1
        middle = 0.5 * (np.asarray(lift_m) + np.asarray(above_m)) - np.array([0.0, 0.0, tcp_above_centre_m])
        return self.cell.world.spawn_brick(middle, 0.0, rgba=(0.2, 0.2, 0.8, 1.0), static=True)

    def knock_after_place(self, brick_id: int, body: int):
        """A 20 N shove along x on the placed brick, then half a second for the column to react."""
        if brick_id in self.faults.knock_after_place:
            self.cell.world.push(body, [20.0, 0.0, 0.0])
            self.cell.step(int(0.5 / self.cell.world.dt_s))

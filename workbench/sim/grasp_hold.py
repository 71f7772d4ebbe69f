"""The grasp constraint: a held brick moves with the hand, until it would really slip.

PyBullet's friction contacts let a brick held between two pads creep about the vertical when
the hand turns hard (docs/simulation.md, "brick turning in the hand"), with friction that could
hold about a thousand times the torque involved: an artefact of the iterative contact solver,
not of the grasp. So once the fingers have closed and both pads touch the brick and have
stopped, the brick is fixed to the tool where it sits (``SimulatedArm.hold``): a constraint that can
pull with at most what the pads' friction can (lateral friction x squeeze of both fingers).

Real slips still happen and are still seen. When the brick has moved in the hand more than
``slip_m``/``slip_deg`` from where it was fixed (the constraint gave way: something pulled
harder than it allows, or knocked the brick), it is fixed again where it now sits: a real slip
gives way again and again, and the task's slip check (``measure.slip_of``), measured from the
grasp, sees the sum. The hold is dropped, and the brick left to the contacts, when a pad has
lost contact for 5 steps in a row, when the hand is commanded open, and at the release, before
the fingers open. It looks every 4 physics steps (17 ms).
"""

from __future__ import annotations

import numpy as np

from .measure import held_pose

__all__ = ["GraspHold"]

_LOST_CONTACT_STEPS = 5
# the watch runs every few steps: a slip shows within 17 ms, at a quarter of the cost
_WATCH_EVERY_STEPS = 4


class GraspHold:
    """The grasp constraint of the arm in ``cell`` and the watch that drops it on a real slip.

    slip_m, slip_deg: how far the brick may move in the hand from where it was fixed before the
    hold counts as broken; events: where a broken hold is reported.
    """

    def __init__(self, cell, events: list, slip_m: float = 5e-4, slip_deg: float = 0.25, strength: float = 0.1):
        self.cell = cell
        self.events = events
        self.slip_m = slip_m
        self.slip_deg = slip_deg
        gripper = cell.arm.gripper
        # the pads' friction still acts beside the constraint: together they hold a little more
        # than friction alone (1 + strength times), enough to stop the solver's creep
        self.max_force_n = strength * 2.0 * gripper.force_n * gripper.lateral_friction
        self._held: tuple | None = None  # (body, constraint, pose in the hand when fixed)
        self.broken = 0
        self.yielded = 0  # times the constraint gave way and was fixed again where the brick sat

    @property
    def engaged(self) -> bool:
        return self._held is not None

    def engage(self, body: int):
        """Fix ``body`` (held by both pads) to the tool where it sits."""
        self.release()
        arm = self.cell.arm
        self._held = (body, arm.hold(body, self.max_force_n), held_pose(self.cell.world, arm, body))
        self._lost_steps = 0

    def release(self):
        if self._held is not None:
            self.cell.arm.let_go(self._held[1])
            self._held = None

    def on_step(self):
        if self._held is None or self.cell.world.steps % _WATCH_EVERY_STEPS:
            return
        body, _, fixed = self._held
        arm = self.cell.arm
        now, rotation = held_pose(self.cell.world, arm, body)
        moved = float(np.linalg.norm(now - fixed[0]))
        turned = float(np.rad2deg((rotation * fixed[1].inv()).magnitude()))
        # a pad's contact points flicker from step to step: only a loss that lasts counts
        self._lost_steps = self._lost_steps + _WATCH_EVERY_STEPS if arm.finger_contacts(body) < 2 else 0
        if arm.finger_target_m > 0.0:
            why = "the hand opened"
        elif self._lost_steps >= _LOST_CONTACT_STEPS:
            why = "a pad lost contact"
        elif moved > self.slip_m or turned > self.slip_deg:
            # the constraint gave way: fix the brick again where it now sits, so the solver's
            # creep stays held; a real slip gives way again and again, and the task's slip
            # check, measured from the grasp, sees the sum
            self.yielded += 1
            self.engage(body)
            return
        else:
            return
        self.release()
        self.broken += 1
        self.events.append(f"grasp hold released: {why} (now held by friction alone)")

"""What the task loop (``sim.task``) is asked to do, without a simulator: its settings and the
bricks it places."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from workbench.planning.cycle import CycleSettings

__all__ = ["TaskSettings", "Target"]


@dataclass(frozen=True)
class TaskSettings:
    """Task parameters (metres, seconds).

    cycle: the pick-and-place cycle's geometry and timing (``planning.cycle.CycleSettings``).
    pose_source: "perception" (depth camera + estimator) or "truth" (the simulator's pose).
    freeze_below_layers: bricks more than this many layers below the one being built are fixed
    where they settled (0: every finished layer, as if its mortar had set; None keeps every
    brick dynamic; see docs/simulation.md).
    camera_clearance_m: a frame is taken only while the tool is this far (horizontally) from the
    camera's axis, so the arm is never in view; roi_half_size_m: half the side of the square
    around the pick station read out of the sensor (None: the whole sensor).
    slip_tolerance_m / _deg: a held brick moving or turning more than this in the hand has
    slipped; placed_tolerance_m / placed_tilt_deg: a brick settling farther from its target or
    tilted more is misplaced; disturbance_tolerance_m / collapse_tolerance_m: a settled brick
    moving more disturbs the column / means it collapsed. approach_clearance_m: the margin the
    pre-flight sweep asks of every move against placed bricks and the belt. grasp_hold: fix a
    grasped brick to the hand until it really slips (``sim.grasp_hold``; False: friction
    contacts alone, which let the brick creep when the hand turns hard).
    settle_hold_s: the arm holds still this long at the end of the pick descent before the pads
    touch the brick (the fingers closing the clearance count towards it) and at the end of the
    place descent before they open. release_clearance_m: the retreat starts once each pad is this
    far from the released brick's face (the fingers open on to the full opening as it rises).
    """

    cycle: CycleSettings = field(default_factory=CycleSettings)
    grasp_timeout_s: float = 0.4
    release_timeout_s: float = 0.2
    settle_hold_s: float = 0.03
    release_clearance_m: float = 0.002
    settle_timeout_s: float = 0.5
    max_attempts: int = 3
    perception_retries: int = 2
    slip_tolerance_m: float = 0.004
    slip_tolerance_deg: float = 2.0
    placed_tolerance_m: float = 0.01
    placed_tilt_deg: float = 3.0
    disturbance_tolerance_m: float = 0.002
    collapse_tolerance_m: float = 0.02
    pose_source: str = "perception"
    freeze_below_layers: int | None = 0
    camera_clearance_m: float = 0.22
    roi_half_size_m: float | None = 0.09
    approach_clearance_m: float = 0.002
    grasp_hold: bool = True

    @property
    def physics_model(self) -> str:
        """What the build's physics stands for, in words for summary.json and the dashboard."""
        if self.freeze_below_layers is None:
            return "dry: every brick dynamic, held by friction alone"
        return (f"set mortar: bricks more than {self.freeze_below_layers} layer(s) below the one being built are "
                "fixed where they settled")


@dataclass(frozen=True)
class Target:
    """One brick to place: id, layer, index, centre (3,) and yaw (rad), world frame. on_belt:
    False for a brick the belt does not deliver (shorter than the belt's bricks: a running
    bond's half brick), which is recorded as not tried."""

    brick_id: int
    layer: int
    index: int
    position_m: np.ndarray
    yaw_rad: float
    on_belt: bool = True

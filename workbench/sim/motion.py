"""Joint paths of the cycle for the arm in the cell: IK of the cycle's moves, grasp choice and
time parameterisation.

The moves and their keyframes come from ``workbench.planning.cycle``; this module turns them
into joint paths on the arm (each straight line's waypoints solved by IK, seeded along the
line) and times them within the joint limits (``planning.timing.along_path``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.planning import MOVES, along_path, blend_mask, straight_line, tool_yaw_options
from workbench.planning.cycle import CycleKeyframes, CycleSettings
from workbench.planning.kinematics import IKError

from .records import FailureReason

__all__ = ["CyclePlan", "MotionPlanner", "PlanningFailed"]

_MOVES = {move.name: move for move in MOVES}


class PlanningFailed(RuntimeError):
    """No grasp of the brick gives IK for every move of its cycle: ``reason`` is
    ``pick_unreachable`` or ``place_unreachable``."""

    def __init__(self, reason: FailureReason):
        super().__init__(str(reason))
        self.reason = reason


@dataclass(frozen=True)
class CyclePlan:
    """A cycle planned whole before the arm moves: its keyframes, the grasp (tool yaws at the
    pick and the place), the joint path (N, n) of each move of ``planning.cycle.MOVES`` up to the
    release (by name; the retreat is planned after it) and whether the carry runs in joint
    space (no straight line was found)."""

    keyframes: CycleKeyframes
    pick_yaw_rad: float
    place_yaw_rad: float
    legs: dict
    joint_space_carry: bool

    def points(self, *names) -> list[np.ndarray]:
        return [self.keyframes.point(name) for name in names]


class MotionPlanner:
    """IK and timing of the cycle's moves for ``arm`` (a ``sim.arm.SimulatedArm``) standing on
    ``layout``."""

    def __init__(self, arm, layout, cycle: CycleSettings, dt_s: float):
        self.arm = arm
        self.layout = layout
        self.cycle = cycle
        self.dt_s = dt_s

    # -- IK -------------------------------------------------------------------------------
    def wrist_angle_rad(self, tool_yaw_rad, xy_m):
        """The arm model's wrist model on its layout (``planning.arm_model.ArmModel``)."""
        return self.layout.wrist_angle_rad(self.arm.model, tool_yaw_rad, xy_m)

    def seed(self, position_m, tool_yaw_rad) -> np.ndarray:
        """An IK seed on the wanted branch: base turned to the target, wrist per the model."""
        rel = self.layout.world2robot_xy(position_m)
        q = self.arm.home_rad.copy()
        q[0] = np.arctan2(rel[1], rel[0])
        q[-1] = float(self.wrist_angle_rad(tool_yaw_rad, position_m))
        return q

    def ik(self, position_m, yaw_rad, q_seed) -> np.ndarray:
        """IK from q_seed, then from the model's seed for the pose (raises IKError)."""
        try:
            return self.arm.ik(position_m, yaw_rad, q_seed)
        except IKError:
            return self.arm.ik(position_m, yaw_rad, self.seed(position_m, yaw_rad))

    def line(self, start, end, yaw0, yaw1, q_seed) -> np.ndarray:
        """Joint path (N, dof) of a straight tool line; where the joints move fast (close to the
        base) the 2 cm waypoints look like a branch jump, so a failure is retried at 5 mm."""
        try:
            path = straight_line(start, end, yaw0, yaw1, max_step_m=self.cycle.cartesian_step_m)
            return self.arm.ik_path(path.positions_m, path.yaw_rad, q_seed)
        except IKError:
            fine = straight_line(start, end, yaw0, yaw1, max_step_m=0.005, max_step_rad=np.deg2rad(0.5))
            return self.arm.ik_path(fine.positions_m, fine.yaw_rad, q_seed)

    def move(self, plan_or_keys, name: str, pick_yaw_rad: float, place_yaw_rad: float, q_seed) -> np.ndarray:
        """Joint path of one move of ``planning.cycle.MOVES`` (keyframes from a plan or given)."""
        keys = getattr(plan_or_keys, "keyframes", plan_or_keys)
        move = _MOVES[name]
        yaw0, yaw1 = move.yaws(pick_yaw_rad, place_yaw_rad)
        return self.line(keys.point(move.start), keys.point(move.end), yaw0, yaw1, q_seed)

    @staticmethod
    def joint_leg(q_start, q_end, step_rad: float = 0.05) -> np.ndarray:
        """A straight line in joint space, (M, n) samples (free moves between Cartesian lines)."""
        n = int(max(2, np.ceil(np.max(np.abs(np.asarray(q_end) - np.asarray(q_start))) / step_rad) + 1))
        return np.linspace(q_start, q_end, n)

    # -- the cycle ------------------------------------------------------------------------
    def plan_cycle(self, keys: CycleKeyframes, brick_yaw_rad: float, target_yaw_rad: float,
                   refused_place_grasps: int = 0) -> CyclePlan:
        """Joint paths of the whole cycle up to the release, planned before the arm moves: for
        each grasp (tool yaw and its half turn, the wrist model's best first) the align point
        and every move from the pick descent to the place descent. The first grasp the arm's IK
        finds every move of is taken, so a grasp whose wrist runs out of range at the place (the
        model is an estimate) costs no brick. refused_place_grasps: that many of the first
        grasps are treated as unreachable at the place (fault injection). Raises
        PlanningFailed (pick_ or place_unreachable) when none works."""
        reason = FailureReason.PICK_UNREACHABLE
        error = None
        align, grasp, above, place = keys.align_m, keys.grasp_m, keys.above_m, keys.place_m
        options = tool_yaw_options(brick_yaw_rad, grasp, target_yaw_rad, place, self.wrist_angle_rad, self.arm.limits)
        for k, (pick_yaw, place_yaw, _) in enumerate(options):
            try:
                q_align = self.ik(align, pick_yaw, self.seed(align, pick_yaw))
                legs = {"pick_descent": self.move(keys, "pick_descent", pick_yaw, place_yaw, q_align)}
            except IKError as exc:
                error = exc
                continue
            try:
                legs["lift"] = self.move(keys, "lift", pick_yaw, place_yaw, legs["pick_descent"][-1])
                joint_space = False
                try:
                    legs["carry"] = self.move(keys, "carry", pick_yaw, place_yaw, legs["lift"][-1])
                except IKError:
                    # the straight line leaves the workspace (near the base, past a joint
                    # limit): carry in joint space between the two end poses instead
                    q_above = self.ik(above, place_yaw, self.seed(above, place_yaw))
                    legs["carry"] = self.joint_leg(legs["lift"][-1], q_above)
                    joint_space = True
                if k < refused_place_grasps:
                    raise IKError("refused by fault injection")
                legs["place_descent"] = self.move(keys, "place_descent", pick_yaw, place_yaw, legs["carry"][-1])
            except IKError as exc:
                reason, error = FailureReason.PLACE_UNREACHABLE, exc
                continue
            return CyclePlan(keys, pick_yaw, place_yaw, {"align": q_align, **legs}, joint_space)
        raise PlanningFailed(reason) from error

    def place_configurations(self, keys: CycleKeyframes, brick_yaw_rad: float, target_yaw_rad: float):
        """(q above the target, q at the target) of the first grasp of a brick lying at
        ``brick_yaw_rad`` (the task's order of grasps) whose IK reaches both, or None."""
        above, place = keys.above_m, keys.place_m
        for _, place_yaw, _ in tool_yaw_options(brick_yaw_rad, keys.grasp_m, target_yaw_rad, place,
                                                self.wrist_angle_rad, self.arm.limits):
            try:
                q_above = self.ik(above, place_yaw, self.seed(place, place_yaw))
                return q_above, self.arm.ik(place, place_yaw, q_above)
            except IKError:
                continue
        return None

    def place_reachable(self, keys: CycleKeyframes, brick_yaw_rad: float, target_yaw_rad: float) -> bool:
        """Whether some grasp of a brick lying at ``brick_yaw_rad`` reaches the point above the
        target and the target (IK, the task's order of grasps): the pre-flight's reach test."""
        return self.place_configurations(keys, brick_yaw_rad, target_yaw_rad) is not None

    # -- timing ---------------------------------------------------------------------------
    def timed(self, legs, corners, holding: bool = False, radii_m=None, after_radii_m=None):
        """Join joint paths end to start, drop the waypoints near the corners (tool positions,
        one where each leg meets the next) so the spline rounds them (within radii_m of each,
        default the cycle's blend radius; after_radii_m: on the leg leaving each corner
        instead, default the same), and time-parameterise the whole within the limits (and,
        holding a brick, within the hand's yaw acceleration limit)."""
        path = np.vstack([legs[0]] + [leg[1:] for leg in legs[1:]])
        tool = self.arm.tool_poses(path)
        joins = np.cumsum([len(leg) - 1 for leg in legs[:-1]])  # where each corner is in the path
        keep = blend_mask(tool[:, :3, 3], corners, self.cycle.blend_radius_m if radii_m is None else radii_m,
                          after_radii_m, joins)
        limits = self.arm.limits.scaled(self.cycle.velocity_scale, self.cycle.velocity_scale)
        coupled = None
        if holding and self.cycle.carry_yaw_acceleration_rad_s2 is not None:
            yaw = np.unwrap(np.arctan2(tool[keep, 1, 0], tool[keep, 0, 0]))
            coupled = (yaw, [100.0], [self.cycle.carry_yaw_acceleration_rad_s2])  # rate: the joints bound it
        return along_path(path[keep], self.dt_s, limits, coupled=coupled)

    # -- the three timed motions of a cycle -------------------------------------------------
    def pick_motion(self, plan: CyclePlan, q_start):
        """From configuration q_start (in joint space) to the align point, then the pick
        descent: one motion, the corner above the brick rounded (within the cycle's
        ``align_blend_radius_m``, default its blend radius)."""
        c = self.cycle
        return self.timed([self.joint_leg(q_start, plan.legs["align"]), plan.legs["pick_descent"]],
                          plan.points("align"),
                          radii_m=c.blend_radius_m if c.align_blend_radius_m is None else c.align_blend_radius_m)

    def carry_motion(self, plan: CyclePlan):
        """Lift, carry, place descent: one motion holding the brick, its corners rounded (the
        lift corner along the carry line as far as the cycle's ``lift_blend_out_m``)."""
        c = self.cycle
        out_m = c.lift_blend_radius_m if c.lift_blend_out_m is None else c.lift_blend_out_m
        return self.timed([plan.legs["lift"], plan.legs["carry"], plan.legs["place_descent"]],
                          plan.points("lift", "above"), holding=True,
                          radii_m=[c.lift_blend_radius_m, c.blend_radius_m], after_radii_m=[out_m, c.blend_radius_m])

    def return_motion(self, plan: CyclePlan, q_start, ready_tcp_m, ready_yaw_rad: float):
        """Retreat from the place (from q_start, where the release left the arm), then a
        straight line to the ready point raised to the retreat height, so the hand never sweeps
        down across the column's rim: one motion. Raises IKError."""
        retreat = plan.keyframes.retreat_m
        ready = np.array(ready_tcp_m, dtype=float)
        ready[2] = max(ready[2], retreat[2])
        q_up = self.move(plan, "retreat", plan.pick_yaw_rad, plan.place_yaw_rad, q_start)
        q_back = self.line(retreat, ready, plan.place_yaw_rad, ready_yaw_rad, q_up[-1])
        return self.timed([q_up, q_back], [retreat])

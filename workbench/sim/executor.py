"""The paper's task loop, brick by brick, in a ``SimWorld``.

For each target: wait for a brick at the pick station, take a depth frame and estimate the
brick's pose (a failed estimate is retried with a new frame), align over it, descend, grasp it
by friction, lift to q = p + eta*z, follow a straight Cartesian line to above the target,
descend, release, retreat and return. Every motion is time-parameterised within the Panda's
published limits (``workbench.planning.timing``): the three motions of a cycle (to the grasp, to
the release, back) are joint paths through IK waypoints, their corners rounded, timed by toppra;
the recovery moves after a fault are rest-to-rest ruckig moves. A brick that slips or drops is
detected, recorded, and the target retried with the next brick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from workbench.planning import (
    PANDA_FINGERS,
    along_path,
    blend_mask,
    hold,
    panda_wrist_angle_rad,
    point_to_point,
    straight_line,
    tool_yaw_options,
    wrap_half_turn_rad,
)

from .camera import CameraSpec, DepthCamera
from .conveyor import Conveyor, ConveyorSpec
from .records import BrickRecord
from .robot import IKError, PandaArm
from .sensing import estimate_pose, truth_pose

__all__ = ["TaskSettings", "Target", "Faults", "BuildCell", "BuildAborted"]


@dataclass(frozen=True)
class TaskSettings:
    """Task parameters (metres, seconds).

    eta_m: lift above the pick (the paper's q = p + eta*z); pick_approach_m / place_approach_m:
    height of the align point above the grasp and of the point above the target the straight
    line ends at; tcp_above_centre_m: grasp height of the tool centre above the brick centre
    (keeps the fingertips above the layer below); place_clearance_m: the brick is let go this
    far above its seat; cartesian_step_m: waypoint spacing of Cartesian lines; blend_radius_m:
    how far from a corner between two lines the path may round it instead of stopping.
    pose_source: "perception" (depth camera + estimator) or "truth" (the simulator's pose).
    freeze_below_layers: bricks more than this many layers below the one being built are fixed
    where they settled (0: every finished layer, as if its mortar had set; None keeps every
    brick dynamic; see docs/simulation.md).
    camera_clearance_m: a frame is taken only while the tool is this far (horizontally) from the
    camera's axis, so the arm is never in view; roi_half_size_m: half the side of the square
    around the pick station read out of the sensor (None: the whole sensor).
    carry_yaw_acceleration_rad_s2: limit on the hand's angular acceleration about the vertical
    while it carries a brick (None: the joint limits only). The friction grasp holds a brick's
    position but lets its yaw creep when the hand turns hard: at the joints' limits (up to about
    35 rad/s^2 of hand yaw) placed bricks were up to 0.26 deg off in a 27-brick build, at
    6 rad/s^2 0.12 deg; in 17-layer builds 6 and 5 rad/s^2 still left one brick in a hundred
    or so 0.45 to 0.49 deg off, 4 rad/s^2 under 0.2 deg in the same bricks (docs/simulation.md).
    approach_clearance_m: the margin the pre-flight sweep asks of every move against placed
    bricks and the belt.
    """

    eta_m: float = 0.25
    pick_approach_m: float = 0.10
    place_approach_m: float = 0.10
    tcp_above_centre_m: float = 0.004
    place_clearance_m: float = 0.0005
    cartesian_step_m: float = 0.02
    blend_radius_m: float = 0.03
    velocity_scale: float = 1.0
    grasp_timeout_s: float = 0.4
    release_timeout_s: float = 0.2
    settle_hold_s: float = 0.03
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
    carry_yaw_acceleration_rad_s2: float | None = 4.0
    approach_clearance_m: float = 0.002


@dataclass(frozen=True)
class Target:
    """One brick to place: id, layer, index, centre (3,) and yaw (rad), world frame."""

    brick_id: int
    layer: int
    index: int
    position_m: np.ndarray
    yaw_rad: float


@dataclass
class Faults:
    """Faults to inject, keyed by brick id (tests use these): push the brick in the hand
    sideways, drop it after the lift, blank depth frames (how many in a row), knock the column
    after placing a brick, and put a brick-sized obstacle in the middle of the carry line (for
    that many attempts: something left in the robot's way, which the pre-flight cannot know)."""

    push_in_hand: set = field(default_factory=set)
    drop_after_lift: set = field(default_factory=set)
    blank_frames: dict = field(default_factory=dict)
    knock_after_place: set = field(default_factory=set)
    obstacle_in_carry: dict = field(default_factory=dict)


class BuildAborted(RuntimeError):
    pass


class _Fault(RuntimeError):
    """A failed attempt at placing a brick, with the reason recorded."""


class _ProtectiveStop(_Fault):
    """The arm, or the brick it carries, touched something it must not: the arm was stopped."""

    def __init__(self):
        super().__init__("collision")


@dataclass(frozen=True)
class _CyclePlan:
    """The tool yaw at the place and the joint paths (N, 7) of align, descend, lift, carry and
    place (the carry in joint space when no straight line was found)."""

    place_yaw_rad: float
    legs: tuple
    joint_space_carry: bool


class BuildCell:
    """The robot cell: world, arm on its pedestal, belt, camera, and the placed bricks."""

    def __init__(self, world, layout, settings: TaskSettings = TaskSettings(), camera: CameraSpec | None = None,
                 conveyor: ConveyorSpec | None = None, seed: int = 0, faults: Faults | None = None):
        self.world = world
        self.layout = layout
        self.settings = settings
        self.faults = faults or Faults()
        self.seed = seed
        self.dims_m = np.asarray(world.material.dims_m, dtype=float)
        yaw = layout.robot_yaw_rad
        self.robot_yaw_rad = yaw
        self.base_xy_m = np.asarray(layout.robot_base_xy_m, dtype=float)
        pedestal_half = [0.12, 0.12, layout.robot_base_z_m / 2]
        if layout.robot_base_z_m > 0:
            p.createMultiBody(
                0, p.createCollisionShape(p.GEOM_BOX, halfExtents=pedestal_half, physicsClientId=world.client),
                p.createVisualShape(p.GEOM_BOX, halfExtents=pedestal_half, rgbaColor=[0.5, 0.5, 0.5, 1],
                                    physicsClientId=world.client),
                basePosition=[*self.base_xy_m, layout.robot_base_z_m / 2], physicsClientId=world.client,
            )
        self.arm = PandaArm(world, (*self.base_xy_m, layout.robot_base_z_m), yaw)
        self.conveyor_spec = conveyor or ConveyorSpec(
            start_xy_m=tuple(layout.belt_start_xy_m), stop_xy_m=tuple(layout.pick_xy_m), top_z_m=layout.belt_top_z_m
        )
        self.conveyor = Conveyor(world, self.conveyor_spec, seed=seed)
        # the camera looks at where a brick stopped by the sensor has its centre
        u = self.conveyor_spec.direction
        look_xy = np.asarray(self.conveyor_spec.stop_xy_m) - u * self.dims_m[0] / 2
        self.look_xyz_m = np.array([look_xy[0], look_xy[1], self.conveyor_spec.top_z_m])
        # a given CameraSpec sets resolution, height, noise and renderer; it always looks here
        self.camera_spec = replace(camera or CameraSpec(), target_m=tuple(self.look_xyz_m))
        self.camera = DepthCamera(world, self.camera_spec, seed=seed)
        # the sensor window read out around the pick station (None: the whole sensor)
        self.roi = _roi_around(self.camera, self.look_xyz_m, settings.roi_half_size_m)
        self.placed: dict[int, int] = {}  # brick id -> body
        self.settled: dict[int, np.ndarray] = {}  # brick id -> settled position
        self.frozen: set[int] = set()
        self.target_layer: dict[int, int] = {}
        self.events: list[str] = []
        self.held: int | None = None
        self._frame_pending: dict | None = None  # pose measured while the arm was away
        self._sensed_serial = 0
        self._perception_warm = False
        self.collisions = 0
        self._collision_bodies: set[int] = {self.conveyor.body}
        # the first unexpected contact since the last check (what touched what), and the
        # phase of the attempt it would stop (None: no motion of an attempt is guarded)
        self._contact: str | None = None
        self._guard: str | None = None
        self._carry_above_z: float | None = None  # carried-brick contacts count above this
        # ready pose: at lift height, out of the camera's view (0.23 m from its axis), just
        # outside a 0.31 m column footprint, between belt and column
        ready_robot = np.array([0.28, -0.22])
        ready_xy = self._robot2world(ready_robot)
        self.ready_tcp_m = np.array([*ready_xy, self.conveyor_spec.top_z_m + self.dims_m[2] / 2 + settings.eta_m])
        # hand square to the arm (wrist mid-range)
        self.ready_yaw_rad = float(yaw + np.arctan2(ready_robot[1], ready_robot[0]))
        self.q_ready = self.arm.ik(self.ready_tcp_m, self.ready_yaw_rad, self._seed(self.ready_tcp_m, self.ready_yaw_rad))
        self.arm.reset(self.q_ready, 0.04)
        self.opening_m = self.dims_m[1] / 2 + PANDA_FINGERS.clearance_m

    # -- geometry helpers -----------------------------------------------------------------
    def _robot2world(self, xy):
        c, s = np.cos(self.robot_yaw_rad), np.sin(self.robot_yaw_rad)
        return self.base_xy_m + np.array([c * xy[0] - s * xy[1], s * xy[0] + c * xy[1]])

    def _wrist(self, tool_yaw_rad, xy_m):
        """Joint 7 model in the robot's frame (see planning.grasp.panda_wrist_angle_rad)."""
        rel = _rotate(np.asarray(xy_m, dtype=float)[..., :2] - self.base_xy_m, -self.robot_yaw_rad)
        return panda_wrist_angle_rad(np.asarray(tool_yaw_rad) - self.robot_yaw_rad, rel)

    def _seed(self, position_m, tool_yaw_rad):
        """An IK seed on the wanted branch: base turned to the target, wrist per the model."""
        rel = _rotate(np.asarray(position_m, dtype=float)[:2] - self.base_xy_m, -self.robot_yaw_rad)
        q = self.arm.home_rad.copy()
        q[0] = np.arctan2(rel[1], rel[0])
        q[6] = float(self._wrist(tool_yaw_rad, position_m))
        return q

    def _ik(self, position_m, yaw_rad, q_seed):
        try:
            return self.arm.ik(position_m, yaw_rad, q_seed)
        except IKError:
            return self.arm.ik(position_m, yaw_rad, self._seed(position_m, yaw_rad))

    # -- stepping -------------------------------------------------------------------------
    def _step(self, n: int = 1):
        for _ in range(n):
            self.world.step()
            self._background()
            # every step while a motion is guarded: a knock shoves a carried brick past the
            # slip tolerance within a few steps, and the contact, not the slip, is the cause
            if self._guard is not None or self.world.steps % 8 == 0:
                self._check_collisions()

    def _background(self):
        conveyor = self.conveyor
        if (
            conveyor.riding is not None
            and conveyor.stopped
            and conveyor.serial != self._sensed_serial
            and self.held is None
        ):
            tcp, _ = self.arm.tcp_pose()
            if np.linalg.norm(tcp[:2] - self.look_xyz_m[:2]) > self.settings.camera_clearance_m:
                self._sensed_serial = conveyor.serial
                self._frame_pending = self._sense(conveyor.riding)

    def _check_collisions(self):
        for contact in p.getContactPoints(bodyA=self.arm.body, physicsClientId=self.world.client):
            other, link = contact[2], contact[3]
            if other == self.held:
                continue
            if other in self._collision_bodies or other in self.placed.values():
                self._touched(f"arm link {link}", other)
                return
        # the carried brick, until it comes down to its seat (where it sets down on the layer
        # below and may graze its neighbours)
        if self.held is not None and self._carry_above_z is not None \
                and self.arm.tcp_pose()[0][2] > self._carry_above_z:
            other = self._touching(self.held)
            if other is not None:
                self._touched("the carried brick", other)

    def _touched(self, what: str, other: int):
        self.collisions += 1
        if self._contact is None:
            self._contact = f"{what} touched {self._body_name(other)}"

    def _body_name(self, body: int) -> str:
        if body == self.conveyor.body:
            return "the belt"
        placed = [k for k, v in self.placed.items() if v == body]
        return f"placed brick {placed[0]}" if placed else "an obstacle"

    def run(self, trajectory, during=None, every: int = 12):
        """Follow a sampled joint trajectory, one set-point per physics step; ``during(i)`` is
        called every ``every`` steps (slip checks, fault injection). In a guarded phase of an
        attempt, an unexpected contact stops the arm where it is (a protective stop, as the
        real arm's collision detection does) and raises :class:`_ProtectiveStop`."""
        for i, (q, qd) in enumerate(zip(trajectory.q_rad[1:], trajectory.qd_rad_s[1:]), start=1):
            self.arm.command(q, qd)
            self._step()
            if self._contact is not None and self._guard is not None:
                self._protective_stop()
            if during is not None and i % every == 0:
                during(i)

    def _protective_stop(self):
        what, phase = self._contact, self._guard
        self._contact, self._guard = None, None
        self.events.append(f"brick {self._current_id}: protective stop in the {phase}: {what}")
        q = self.arm.joint_positions_rad()
        self.arm.command(q, np.zeros_like(q))
        self._step(int(0.1 / self.world.dt_s))
        raise _ProtectiveStop()

    # -- sensing --------------------------------------------------------------------------
    def _sense(self, body) -> dict:
        """Capture frames until the pose is estimated or the retries run out."""
        truth = truth_pose(self.world, body)
        out = {"body": body, "truth": truth, "estimate": None, "render_s": 0.0, "estimate_s": math.nan, "frames": 0}
        blanks = self.faults.blank_frames
        for _ in range(1 + self.settings.perception_retries):
            out["frames"] += 1
            if self.settings.pose_source == "truth":
                out["estimate"] = truth
                out["estimate_s"] = 0.0
                return out
            blank = blanks.get(self._current_id, 0) > 0
            if blank:
                blanks[self._current_id] -= 1
            frame = self.camera.capture(blank=blank, window_px=self.roi)
            out["render_s"] += frame.render_time_s
            if not self._perception_warm:
                # first call pays imports and caches; keep that out of the per-brick time
                try:
                    estimate_pose(frame, self.dims_m, seed=self.seed)
                except ValueError:
                    pass
                self._perception_warm = True
            try:
                estimate = estimate_pose(frame, self.dims_m, seed=self.seed)
            except ValueError as error:
                out["error"] = str(error)
                self._step(int(round(0.05 / self.world.dt_s)))  # a new frame after 50 ms
                continue
            out["estimate"] = estimate
            out["estimate_s"] = estimate.time_s
            return out
        return out

    # -- the task loop --------------------------------------------------------------------
    def build(self, targets, progress=None, stop=None) -> list[BrickRecord]:
        """Place every target in order; returns one record per target (never fewer)."""
        records = [BrickRecord(t.brick_id, t.layer, t.index) for t in targets]
        collapsed = False
        for target, record in zip(targets, records):
            if collapsed:
                record.reason = "column_collapsed"
                continue
            if stop is not None and stop():
                record.reason = "stopped"
                continue
            self._freeze_lower_layers(target.layer)
            self.target_layer[target.brick_id] = target.layer
            self._place_target(target, record)
            state = self._check_column()
            if state == "collapsed":
                collapsed = True
                self.events.append(f"column collapsed after brick {target.brick_id}")
            if progress is not None:
                progress(record)
        if self.conveyor.riding is not None:
            self._discard_belt_brick(self.conveyor.riding)
        self._final_drift(targets, records)
        return records

    def _place_target(self, target: Target, record: BrickRecord):
        self._current_id = target.brick_id
        reasons = []
        start_cycle = self.world.sim_time_s
        collisions_before = self.collisions
        for _ in range(self.settings.max_attempts):
            record.attempts += 1
            try:
                self._attempt(target, record)
                record.status = "placed"
                break
            except _Fault as fault:
                reasons.append(str(fault))
                self._recover()
                if str(fault) == "misplaced":
                    break  # the brick stays where it fell: another one cannot go there
        record.reason = ";".join(reasons)
        record.cycle_time_s = self.world.sim_time_s - start_cycle
        record.collisions = self.collisions - collisions_before

    def _wait_for_brick(self):
        if self.conveyor.riding is None:
            self.conveyor.spawn()
        limit = self.world.sim_time_s + 2 * self.conveyor_spec.length_m / self.conveyor_spec.speed_m_s + 1.0
        while self._frame_pending is None:
            if self.world.sim_time_s > limit:
                raise _Fault("belt_timeout")
            self._step()
        sensed, self._frame_pending = self._frame_pending, None
        return sensed

    def _attempt(self, target: Target, record: BrickRecord):
        s = self.settings
        dt = self.world.dt_s
        sensed = self._wait_for_brick()
        body = sensed["body"]
        record.render_time_s = sensed["render_s"]
        record.pose_estimation_time_s = sensed["estimate_s"]
        estimate = sensed["estimate"]
        if estimate is None:
            self._discard_belt_brick(body)
            raise _Fault("perception_failed")
        truth = sensed["truth"]
        record.perception_position_error_m = float(np.linalg.norm(estimate.position_m - truth.position_m))
        record.perception_yaw_error_deg = float(np.rad2deg(abs(wrap_half_turn_rad(estimate.yaw_rad - truth.yaw_rad))))

        # poses of the tool centre point
        up = np.array([0.0, 0.0, 1.0])
        grasp = estimate.position_m + up * s.tcp_above_centre_m
        align = grasp + up * s.pick_approach_m
        place = np.asarray(target.position_m, dtype=float) + up * (s.tcp_above_centre_m + s.place_clearance_m)
        above = place + up * s.place_approach_m
        # q = p + eta*z, raised to the height of the point above the target when the column is
        # taller: the line must not climb across the rim of the layer being built
        lift = grasp + up * max(s.eta_m, above[2] - grasp[2])
        retreat = above
        try:
            plan = self._plan_cycle(estimate.yaw_rad, target, grasp, align, lift, above, place)
        except _Fault:
            self._discard_belt_brick(body)
            raise
        place_yaw = plan.place_yaw_rad
        q_align, q_down, q_lift, q_carry, q_place = plan.legs
        if plan.joint_space_carry:
            self.events.append(f"brick {target.brick_id}: carried in joint space (no straight line)")
        limits = self.arm.limits.scaled(s.velocity_scale, s.velocity_scale)
        t_start = self.world.sim_time_s
        lower_bound = 0.0

        # align over the brick and descend: one motion, the corner above the brick rounded
        self.arm.set_fingers(self.opening_m)
        motion = self._blended([self._joint_leg(self.arm.q_rad, q_align), q_down], [align])
        lower_bound += motion.lower_bound_s
        self._contact, self._guard = None, "pick"
        try:
            self.run(motion)
        except _ProtectiveStop:
            self._discard_belt_brick(body)
            raise
        self._guard = None
        self.run(hold(q_down[-1], s.settle_hold_s, dt))

        # grasp
        self.arm.set_fingers(0.0)
        deadline = self.world.sim_time_s + s.grasp_timeout_s
        while self.world.sim_time_s < deadline:
            self._step()
            if self.arm.finger_contacts(body) == 2 and np.all(np.abs(self._finger_speeds()) < 1e-3):
                break
        if self.arm.finger_contacts(body) < 2:
            self._discard_belt_brick(body)
            raise _Fault("grasp_failed")
        self.held = body
        self.conveyor.release()
        self.conveyor.spawn()  # the next brick rides while this one is placed
        in_hand = self._in_hand(body)

        # lift to q = p + eta*z, straight line to above the target, descend: one motion
        motion = self._blended([q_lift, q_carry, q_place], [lift, above], carrying=True)
        lower_bound += motion.lower_bound_s
        lift_end = int(len(motion) * 0.25)
        obstacle = self._obstacle_in_carry(target.brick_id, lift, above)

        def during(i):
            if i >= lift_end:
                self._inject_after_lift(target.brick_id, body)
            self._check_slip(body, in_hand)

        self._contact, self._guard, self._carry_above_z = None, "carry", place[2] + 0.02
        try:
            self.run(motion, during)
        finally:
            self._guard = self._carry_above_z = None
            if obstacle is not None:
                self._collision_bodies.discard(obstacle)
                self.world.remove(obstacle)
        self._check_slip(body, in_hand)
        self.run(hold(q_place[-1], s.settle_hold_s, dt))

        # release
        self.arm.set_fingers(self.opening_m)
        deadline = self.world.sim_time_s + s.release_timeout_s
        while self.world.sim_time_s < deadline:
            self._step()
            if np.min(self.arm.finger_positions_m()) > self.opening_m - 0.001:
                break
        record.trajectory_time_s = self.world.sim_time_s - t_start
        record.trajectory_lower_bound_s = lower_bound
        self.held = None
        self.placed[target.brick_id] = body

        # retreat and return: one motion. The ready point is raised to the retreat height and
        # reached along a straight line, so the hand never sweeps down across the column's rim
        ready = self.ready_tcp_m.copy()
        ready[2] = max(ready[2], retreat[2])
        try:
            q_up = self._ik_line(place, retreat, place_yaw, place_yaw, q_place[-1])
            q_back = self._ik_line(retreat, ready, place_yaw, self.ready_yaw_rad, q_up[-1])
            self._contact, self._guard = None, "retreat"
            self.run(self._blended([q_up, q_back], [retreat]))
        except IKError:
            self.events.append(f"brick {target.brick_id}: no straight retreat, returned in joint space")
            self.run(point_to_point(self.arm.q_rad, self.q_ready, dt, limits))
        except _ProtectiveStop:
            # the brick is down: back off, then measure it where it lies (misplaced if moved)
            self._back_off()
        finally:
            self._guard = None
        self._settle(body)
        self._measure(target, record, body)
        if target.brick_id in self.faults.knock_after_place:
            p.applyExternalForce(body, -1, [20.0, 0.0, 0.0], self.world.pose(body)[0].tolist(), p.WORLD_FRAME,
                                 physicsClientId=self.world.client)
            self._step(int(0.5 / dt))
        if record.position_error_m > s.placed_tolerance_m or record.tilt_deg > s.placed_tilt_deg:
            raise _Fault("misplaced")

    def _plan_cycle(self, brick_yaw_rad, target, grasp, align, lift, above, place) -> _CyclePlan:
        """Joint paths of the whole cycle up to the release, planned before the arm moves: for
        each grasp (tool yaw and its half turn, the wrist model's best first), align and
        descend to the brick, lift, carry, descend to the seat. The first grasp the arm's IK
        finds every leg of is taken, so a grasp whose wrist runs out of range at the place
        (the model is an estimate) costs no brick. Raises _Fault (pick_ or place_unreachable)
        when none works."""
        reason = "pick_unreachable"
        error = None
        for pick_yaw, place_yaw, _ in tool_yaw_options(brick_yaw_rad, grasp, target.yaw_rad, place,
                                                       wrist_angle=self._wrist):
            try:
                q_align = self._ik(align, pick_yaw, self._seed(align, pick_yaw))
                q_down = self._ik_line(align, grasp, pick_yaw, pick_yaw, q_align)
            except IKError as exc:
                error = exc
                continue
            try:
                q_lift = self._ik_line(grasp, lift, pick_yaw, pick_yaw, q_down[-1])
                joint_space = False
                try:
                    q_carry = self._ik_line(lift, above, pick_yaw, place_yaw, q_lift[-1])
                except IKError:
                    # the straight line leaves the workspace (near the base, past a joint
                    # limit): carry in joint space between the two end poses instead
                    q_above = self._ik(above, place_yaw, self._seed(above, place_yaw))
                    q_carry = self._joint_leg(q_lift[-1], q_above)
                    joint_space = True
                q_place = self._ik_line(above, place, place_yaw, place_yaw, q_carry[-1])
            except IKError as exc:
                reason, error = "place_unreachable", exc
                continue
            return _CyclePlan(place_yaw, (q_align, q_down, q_lift, q_carry, q_place), joint_space)
        raise _Fault(reason) from error

    def _joint_leg(self, q_start, q_end, step_rad: float = 0.05):
        """A straight line in joint space, (M, 7) samples (free moves between Cartesian lines)."""
        n = int(max(2, np.ceil(np.max(np.abs(np.asarray(q_end) - np.asarray(q_start))) / step_rad) + 1))
        return np.linspace(q_start, q_end, n)

    def _blended(self, legs, corners, carrying: bool = False):
        """Join joint paths end to start, drop the waypoints near the corners (tool positions)
        so the spline rounds them, and time-parameterise the whole within the limits (and,
        carrying a brick, within the hand's yaw acceleration limit)."""
        path = np.vstack([legs[0]] + [leg[1:] for leg in legs[1:]])
        tool = self.arm.tool_poses(path)
        keep = blend_mask(tool[:, :3, 3], corners, self.settings.blend_radius_m)
        limits = self.arm.limits.scaled(self.settings.velocity_scale, self.settings.velocity_scale)
        coupled = None
        if carrying and self.settings.carry_yaw_acceleration_rad_s2 is not None:
            yaw = np.unwrap(np.arctan2(tool[keep, 1, 0], tool[keep, 0, 0]))
            coupled = (yaw, [100.0], [self.settings.carry_yaw_acceleration_rad_s2])  # rate: the joints bound it
        return along_path(path[keep], self.world.dt_s, limits, coupled=coupled)

    def _touching(self, body) -> int | None:
        """A placed brick or an obstacle that ``body`` touches, or None (the belt does not
        count: a brick leaves it at the lift)."""
        others = self._placed_bodies() | (self._collision_bodies - {self.conveyor.body})
        for contact in p.getContactPoints(bodyA=body, physicsClientId=self.world.client):
            if contact[2] in others:
                return contact[2]
        return None

    def _obstacle_in_carry(self, brick_id: int, lift, above) -> int | None:
        """Fault injection: a fixed brick-sized box midway along the carry line, or None."""
        left = self.faults.obstacle_in_carry.get(brick_id, 0)
        if left <= 0:
            return None
        self.faults.obstacle_in_carry[brick_id] = left - 1
        middle = 0.5 * (np.asarray(lift) + np.asarray(above)) - np.array([0.0, 0.0, self.settings.tcp_above_centre_m])
        body = self.world.spawn_brick(middle, 0.0, rgba=(0.2, 0.2, 0.8, 1.0), static=True)
        self._collision_bodies.add(body)
        return body

    def _placed_bodies(self):
        return set(self.placed.values())

    def _ik_line(self, start, end, yaw0, yaw1, q_seed):
        """Joint path (N, 7) of a straight tool line; where the joints move fast (close to the
        base) the 2 cm waypoints look like a branch jump, so a failure is retried at 5 mm."""
        try:
            return self.arm.ik_path(*self._line(start, end, yaw0, yaw1), q_seed)
        except IKError:
            fine = straight_line(start, end, yaw0, yaw1, max_step_m=0.005, max_step_rad=np.deg2rad(0.5))
            return self.arm.ik_path(fine.positions_m, fine.yaw_rad, q_seed)

    def _line(self, start, end, yaw0, yaw1):
        path = straight_line(start, end, yaw0, yaw1, max_step_m=self.settings.cartesian_step_m)
        return path.positions_m, path.yaw_rad

    def _finger_speeds(self):
        states = p.getJointStates(self.arm.body, [9, 10], physicsClientId=self.world.client)
        return np.array([st[1] for st in states])

    def _in_hand(self, body):
        """Pose of the held brick in the tool frame: (position (3,), rotation)."""
        tcp, tq = self.arm.tcp_pose()
        position, quaternion = self.world.pose(body)
        tool = Rotation.from_quat(tq)
        return tool.inv().apply(position - tcp), tool.inv() * Rotation.from_quat(quaternion)

    def _check_slip(self, body, in_hand):
        now, rotation = self._in_hand(body)
        moved = float(np.linalg.norm(now - in_hand[0]))
        # a brick pivoting between the pads keeps its centre: watch its attitude too
        turned_deg = float(np.rad2deg((rotation * in_hand[1].inv()).magnitude()))
        if turned_deg > 20.0:
            raise _Fault("dropped")
        if turned_deg > self.settings.slip_tolerance_deg:
            raise _Fault("slipped")
        # position, not contact count: a pad's contact points flicker from step to step
        if moved > 0.01:
            raise _Fault("dropped")
        if moved > self.settings.slip_tolerance_m:
            raise _Fault("slipped")

    def _inject_after_lift(self, brick_id, body):
        if brick_id in self.faults.push_in_hand:
            # the brick is shoved 6 mm along its length between the pads, as by a knock
            self.faults.push_in_hand.discard(brick_id)
            position, quaternion = self.world.pose(body)
            along = Rotation.from_quat(quaternion).apply([0.006, 0.0, 0.0])
            p.resetBasePositionAndOrientation(body, (position + along).tolist(), quaternion.tolist(),
                                              physicsClientId=self.world.client)
            self._step(2)
        if brick_id in self.faults.drop_after_lift:
            self.faults.drop_after_lift.discard(brick_id)
            self.arm.set_fingers(0.04)
            self._step(int(0.3 / self.world.dt_s))

    def _discard_belt_brick(self, body):
        self.world.remove(body)
        if self.conveyor.riding == body:
            self.conveyor.release()

    def _recover(self):
        """After a failed attempt: let go of and remove the brick, go back to the ready pose."""
        if self.held is not None:
            self.world.remove(self.held)
            self.held = None
        self._back_off()

    def _back_off(self):
        """Open the hand, rise 5 cm, go back to the ready pose (in joint space)."""
        dt = self.world.dt_s
        self.arm.set_fingers(self.opening_m)
        q_now = self.arm.joint_positions_rad()
        tcp, _ = self.arm.tcp_pose()
        try:
            q_up = self.arm.ik(tcp + np.array([0, 0, 0.05]), self._tool_yaw_now(), q_now)
            self.run(point_to_point(self.arm.q_rad, q_up, dt, self.arm.limits))
        except IKError:
            pass
        self.run(point_to_point(self.arm.q_rad, self.q_ready, dt, self.arm.limits))

    def _tool_yaw_now(self):
        _, tq = self.arm.tcp_pose()
        x = Rotation.from_quat(tq).apply([1.0, 0.0, 0.0])
        return float(np.arctan2(x[1], x[0]))

    def _settle(self, body):
        deadline = self.world.sim_time_s + self.settings.settle_timeout_s
        while self.world.sim_time_s < deadline:
            linear, angular = p.getBaseVelocity(body, physicsClientId=self.world.client)
            if np.linalg.norm(linear) < 1e-3 and np.linalg.norm(angular) < 1e-2:
                break
            self._step()

    def _measure(self, target, record, body):
        position, quaternion = self.world.pose(body)
        error = position - np.asarray(target.position_m)
        record.position_error_m = float(np.linalg.norm(error))
        record.position_error_xy_m = float(np.linalg.norm(error[:2]))
        record.position_error_z_m = float(error[2])
        rotation = Rotation.from_quat(quaternion)
        x = rotation.apply([1.0, 0.0, 0.0])
        yaw = np.arctan2(x[1], x[0])
        record.yaw_error_deg = float(np.rad2deg(abs(wrap_half_turn_rad(yaw - target.yaw_rad))))
        z_axis = rotation.apply([0.0, 0.0, 1.0])
        record.tilt_deg = float(np.rad2deg(np.arccos(np.clip(z_axis[2], -1.0, 1.0))))
        self.settled[target.brick_id] = position

    def _freeze_lower_layers(self, layer):
        if self.settings.freeze_below_layers is None:
            return
        for brick_id, body in list(self.placed.items()):
            if brick_id not in self.frozen and self.target_layer.get(brick_id, layer) < layer - self.settings.freeze_below_layers:
                self.placed[brick_id] = self.world.freeze(body)  # fixed where it settled
                self.frozen.add(brick_id)

    def _check_column(self) -> str:
        """'ok', 'disturbed' (a settled brick moved more than the tolerance) or 'collapsed'."""
        worst = 0.0
        for brick_id, body in self.placed.items():
            if brick_id in self.settled:
                moved = float(np.linalg.norm(self.world.pose(body)[0] - self.settled[brick_id]))
                worst = max(worst, moved)
        if worst > self.settings.collapse_tolerance_m:
            return "collapsed"
        if worst > self.settings.disturbance_tolerance_m:
            self.events.append(f"column disturbed: a brick moved {worst * 1e3:.1f} mm")
            for brick_id, body in self.placed.items():
                self.settled[brick_id] = self.world.pose(body)[0]
            return "disturbed"
        return "ok"

    def _final_drift(self, targets, records):
        by_id = {t.brick_id: t for t in targets}
        for record in records:
            body = self.placed.get(record.brick_id)
            if body is not None:
                position = self.world.pose(body)[0]
                record.drift_m = float(np.linalg.norm(position - np.asarray(by_id[record.brick_id].position_m)))


def _roi_around(camera, point_m, half_size_m):
    """(row_start, row_stop, col_start, col_stop) of the image square covering half_size_m
    around a point on the belt (where a stopped brick lies), or None for the whole image."""
    if half_size_m is None:
        return None
    world2cam = np.linalg.inv(camera.cam2world)
    centre = world2cam[:3, :3] @ np.asarray(point_m, dtype=float) + world2cam[:3, 3]
    K = camera.K
    u = K[0, 0] * centre[0] / centre[2] + K[0, 2]
    v = K[1, 1] * centre[1] / centre[2] + K[1, 2]
    # the brick top is 0.025 m nearer than the belt: use the nearer depth, the larger square
    half_px = K[0, 0] * half_size_m / (centre[2] - 0.03)
    h, w = camera.spec.height_px, camera.spec.width_px
    r0, r1 = int(max(0, np.floor(v - half_px))), int(min(h, np.ceil(v + half_px)))
    c0, c1 = int(max(0, np.floor(u - half_px))), int(min(w, np.ceil(u + half_px)))
    return (r0, r1, c0, c1)


def _rotate(xy, angle):
    c, s = np.cos(angle), np.sin(angle)
    xy = np.asarray(xy, dtype=float)
    return np.stack([c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1]], axis=-1)

"""The paper's task loop, brick by brick, in a ``BuildCell``.

For each target: wait for a brick at the pick station and its pose from the depth camera
(``sensing.PickSensor``), plan the whole cycle (``planning.cycle`` keyframes, IK for each move,
``motion.MotionPlanner``), then run its phases: the pick (align over the brick, descend), the
grasp, the carry (lift to q = p + eta*z, a straight line to above the target, descend), the
release, the retreat and return, and the check of where the brick settled. Every motion is
time-parameterised within the arm's joint limits; the recovery moves after a fault are
rest-to-rest moves. A phase that fails raises :class:`AttemptFailed` with its
``records.FailureReason``; the brick is recorded, discarded, and the target retried with the next
brick, up to ``max_attempts``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.design.geometry import wrap_half_turn_rad, yaw_from_quaternion_xyzw
from workbench.planning import hold, point_to_point
from workbench.planning.cycle import cycle_keyframes
from workbench.planning.kinematics import IKError

from .faults import FaultInjector, Faults
from .grasp_hold import GraspHold
from .guard import ContactGuard
from .measure import ColumnWatch, held_pose, measure_placement, slip_of, wait_until_at_rest
from .motion import CyclePlan, PlanningFailed
from .records import BrickRecord, BrickStatus, FailureReason
from .sensing import PickSensor, PoseEstimate
from .task_settings import Target
from .trajectory_log import TrajectoryLog

__all__ = ["AttemptFailed", "BuildTask", "closing_step"]


def closing_step(samples: int, lead_s: float, dt_s: float) -> int:
    """The set-point of a motion of ``samples`` set-points (the first its start, the last
    reached after ``samples - 1`` steps of dt_s) at which the fingers start closing, lead_s
    before it ends; at least 1 (the first step taken)."""
    return max(1, samples - 1 - int(round(lead_s / dt_s)))


class AttemptFailed(RuntimeError):
    """An attempt at placing a brick failed, for ``reason``."""

    def __init__(self, reason: FailureReason):
        super().__init__(str(reason))
        self.reason = reason


@dataclass
class _Attempt:
    """One attempt's brick and plan, and what its motions took."""

    target: Target
    record: BrickRecord
    body: int
    estimate: PoseEstimate
    plan: CyclePlan | None = None
    grasped: tuple | None = None  # the brick's pose in the hand just after the grasp
    started_s: float = 0.0
    lower_bound_s: float = 0.0


class BuildTask:
    """The task loop in ``cell`` (a ``BuildCell``; its ``RobotCell``'s task settings)."""

    def __init__(self, cell, faults: Faults | None = None, seed: int = 0):
        self.cell = cell
        self.settings = settings = cell.spec.task
        self.world = cell.world
        self.arm = cell.arm
        self.motion = cell.motion
        self.faults = FaultInjector(cell, faults)
        self.placed: dict[int, int] = {}  # brick id -> body
        self.cycles: dict[int, CyclePlan] = {}  # brick id -> the cycle that placed it
        self.events: list[str] = []
        self.frozen: set[int] = set()
        self.target_layer: dict[int, int] = {}
        self.current_id: int | None = None
        self.stopped: FailureReason | None = None  # why the last build ended early, if it did
        self.collapse: dict | None = None  # after which brick, in which layer, when the column fell
        self.guard = ContactGuard(cell)
        self.sensor = PickSensor(cell, settings.pose_source, settings.perception_retries, settings.camera_clearance_m,
                                 holding=lambda: self.guard.held is not None,
                                 blank_frame=lambda: self.faults.blank_frame(self.current_id), seed=seed)
        self.column = ColumnWatch(self.world, settings.disturbance_tolerance_m, settings.collapse_tolerance_m)
        self.log = TrajectoryLog(cell)
        self.hold = GraspHold(cell, self.events)
        cell.add_after_step(self.sensor.on_step)
        cell.add_after_step(self.hold.on_step)
        cell.add_after_step(self.guard.on_step)
        cell.add_after_step(self.log.on_step)

    # -- the loop -------------------------------------------------------------------------
    def build(self, targets, progress=None, stop=None) -> list[BrickRecord]:
        """Place every target in order; returns one record per target (never fewer).

        stop(): checked before each brick; a true value (or a ``FailureReason``: ``stopped``,
        ``interrupted``) ends the build there, the remaining targets recorded with status
        ``stopped`` and that reason. A KeyboardInterrupt during a brick ends it at once: that
        brick and the rest are recorded the same way (reason ``interrupted``), nothing is lost.
        """
        records = [BrickRecord(t.brick_id, t.layer, t.index) for t in targets]
        collapsed = False
        stopped: FailureReason | None = None
        for target, record in zip(targets, records):
            if collapsed:
                record.reason = FailureReason.COLUMN_COLLAPSED
                continue
            if stopped is None and stop is not None:
                why = stop()
                if why:
                    stopped = why if isinstance(why, FailureReason) else FailureReason.STOPPED
            if stopped is not None:
                record.status, record.reason = BrickStatus.STOPPED, stopped
                continue
            if not target.on_belt:
                record.reason = FailureReason.NOT_ON_BELT
                if progress is not None:
                    progress(record)
                continue
            self._freeze_lower_layers(target.layer)
            self.target_layer[target.brick_id] = target.layer
            try:
                self._place_target(target, record)
            except KeyboardInterrupt:
                stopped = FailureReason.INTERRUPTED
                self.events.append(f"interrupted while placing brick {target.brick_id}")
                if record.status != BrickStatus.PLACED:
                    record.status = BrickStatus.STOPPED
                    record.reason = ";".join([*filter(None, [record.reason]), stopped])
                continue
            if self.column.check(self.placed, self.events) == "collapsed":
                collapsed = True
                self.collapse = {"after_brick": int(target.brick_id), "layer": int(target.layer),
                                 "time_s": float(self.world.sim_time_s)}
                self.events.append(f"column collapsed after brick {target.brick_id} (layer {target.layer}) "
                                   f"at {self.world.sim_time_s:.2f} s")
            if progress is not None:
                progress(record)
        self.stopped = stopped
        if self.cell.conveyor.riding is not None:
            self._discard_belt_brick(self.cell.conveyor.riding)
        self.column.final_drift(self.placed, targets, records)
        return records

    def _place_target(self, target: Target, record: BrickRecord):
        self.current_id = target.brick_id
        reasons = []
        start_cycle = self.world.sim_time_s
        collisions_before = self.guard.collisions
        try:
            for _ in range(self.settings.max_attempts):
                record.attempts += 1
                self.log.start(target.brick_id, record.attempts, "wait")
                try:
                    self.cycles[target.brick_id] = self._attempt(target, record)
                    record.status = BrickStatus.PLACED
                    break
                except AttemptFailed as failure:
                    reasons.append(failure.reason)
                    self._recover()
                    if failure.reason is FailureReason.MISPLACED:
                        break  # the brick stays where it fell: another one cannot go there
        finally:  # an interrupted brick keeps what its attempts found
            self.log.stop()
            record.reason = ";".join(reasons)
            record.cycle_time_s = self.world.sim_time_s - start_cycle
            record.collisions = self.guard.collisions - collisions_before

    def _attempt(self, target: Target, record: BrickRecord) -> CyclePlan:
        """One attempt, phase by phase; returns the cycle it ran, raises AttemptFailed."""
        attempt = self._sense(target, record)
        self._plan(attempt)
        self._pick(attempt)
        self._grasp(attempt)
        self._carry(attempt)
        self._release(attempt)
        self._retreat(attempt)
        self._check_placement(attempt)
        return attempt.plan

    # -- the phases -----------------------------------------------------------------------
    def _sense(self, target: Target, record: BrickRecord) -> _Attempt:
        """Wait for a brick at the pick station and its pose; perception errors recorded."""
        if self.cell.conveyor.riding is None:
            self.cell.conveyor.spawn()
        spec = self.cell.conveyor_spec
        limit = self.world.sim_time_s + 2 * spec.length_m / spec.speed_m_s + 1.0
        sensed = self.sensor.take()
        while sensed is None:
            if self.world.sim_time_s > limit:
                raise AttemptFailed(FailureReason.BELT_TIMEOUT)
            self.cell.step()
            sensed = self.sensor.take()
        record.render_time_s = sensed.render_s
        record.pose_estimation_time_s = sensed.estimate_s
        if sensed.estimate is None:
            self._discard_belt_brick(sensed.body)
            raise AttemptFailed(FailureReason.PERCEPTION_FAILED)
        estimate, truth = sensed.estimate, sensed.truth
        record.perception_position_error_m = float(np.linalg.norm(estimate.position_m - truth.position_m))
        record.perception_yaw_error_deg = float(np.rad2deg(abs(wrap_half_turn_rad(estimate.yaw_rad - truth.yaw_rad))))
        return _Attempt(target, record, sensed.body, estimate)

    def _plan(self, a: _Attempt):
        """The whole cycle, IK for every move, before the arm moves."""
        keys = cycle_keyframes(self.settings.cycle, a.estimate.position_m, a.target.position_m)
        try:
            a.plan = self.motion.plan_cycle(keys, a.estimate.yaw_rad, a.target.yaw_rad,
                                            self.faults.refused_place_grasps(a.target.brick_id))
        except PlanningFailed as failure:
            self._discard_belt_brick(a.body)
            raise AttemptFailed(failure.reason) from failure
        if a.plan.joint_space_carry:
            self.events.append(f"brick {a.target.brick_id}: carried in joint space (no straight line)")

    def _pick(self, a: _Attempt):
        """Align over the brick and descend, open: one motion, the corner above the brick rounded."""
        plan, dt = a.plan, self.world.dt_s
        a.started_s = self.world.sim_time_s
        self.log.segment("pick")
        self.arm.set_fingers(self.cell.opening_m)
        motion = self.motion.pick_motion(plan, self.arm.q_rad)
        a.lower_bound_s += motion.lower_bound_s
        # The arm settles before the pads touch the brick. Closing the clearance takes the
        # fingers ``fingers_travel_s``: they set off that long less the settle hold before the
        # descent ends (``BuildCell.closing_lead_s``), the pads still beside the brick's faces
        # and clear of them, and touch it the settle hold after the arm stopped. Only what the
        # settle asks beyond the fingers' travel is held still after the descent (none, with
        # either hand).
        close_at = closing_step(len(motion), self.cell.closing_lead_s(self.settings.settle_hold_s), dt)

        def during(i):
            if i == close_at:
                self.arm.set_fingers(0.0)

        try:
            with self.guard.watching("pick"):
                self._follow(motion, during, every=1)
        except AttemptFailed:
            self._discard_belt_brick(a.body)
            raise
        still_s = max(0.0, self.settings.settle_hold_s - self.cell.fingers_travel_s(self.cell.opening_m))
        if still_s > 0:
            self.log.segment("settle")
            self._follow(hold(plan.legs["pick_descent"][-1], still_s, dt))

    def _grasp(self, a: _Attempt):
        """Close the fingers until both touch the brick and stop; the next brick is sent."""
        self.log.segment("grasp")
        self.arm.set_fingers(0.0)
        deadline = self.world.sim_time_s + self.settings.grasp_timeout_s
        while self.world.sim_time_s < deadline:
            self.cell.step()
            if self.arm.finger_contacts(a.body) == 2 and np.all(np.abs(self.arm.finger_speeds_m_s()) < 1e-3):
                break
        if self.arm.finger_contacts(a.body) < 2:
            self._discard_belt_brick(a.body)
            raise AttemptFailed(FailureReason.GRASP_FAILED)
        self.guard.held = a.body
        self.cell.conveyor.release()
        self.cell.conveyor.spawn()  # the next brick rides while this one is placed
        a.grasped = held_pose(self.world, self.arm, a.body)
        if self.settings.grasp_hold:
            self.hold.engage(a.body)

    def _carry(self, a: _Attempt):
        """Lift to q = p + eta*z, straight line to above the target, descend: one motion, its
        corners rounded, the hand's yaw acceleration limited; slip checked every 50 ms."""
        plan, brick_id = a.plan, a.target.brick_id
        lift, above, place = plan.points("lift", "above", "place")
        self.log.segment("carry")
        motion = self.motion.carry_motion(plan)
        a.lower_bound_s += motion.lower_bound_s
        lift_end = int(len(motion) * 0.25)
        obstacle = self.faults.obstacle_in_carry(brick_id, lift, above, self.settings.cycle.tcp_above_centre_m)
        if obstacle is not None:
            self.guard.obstacles.add(obstacle)

        def during(i):
            if i >= lift_end:
                self.faults.after_lift(brick_id, a.body)
            self._check_slip(a)

        try:
            with self.guard.watching("carry", carried_above_z=place[2] + 0.02):
                self._follow(motion, during)
        finally:
            if obstacle is not None:
                self.guard.obstacles.discard(obstacle)
                self.world.remove(obstacle)
        self._check_slip(a)
        self.log.segment("settle")
        self._follow(hold(plan.legs["place_descent"][-1], self.settings.settle_hold_s, self.world.dt_s))

    def _release(self, a: _Attempt):
        """Open the hand until both pads are clear of the brick's faces (``cell.released_m``);
        the trajectory time ends here. The fingers go on opening to the full opening while the
        hand retreats straight up, away from the brick."""
        self.log.segment("release")
        self.hold.release()
        self.arm.set_fingers(self.cell.opening_m)
        deadline = self.world.sim_time_s + self.settings.release_timeout_s
        while self.world.sim_time_s < deadline:
            self.cell.step()
            if np.min(self.arm.finger_positions_m()) > self.cell.released_m:
                break
        a.record.trajectory_time_s = self.world.sim_time_s - a.started_s
        a.record.trajectory_lower_bound_s = a.lower_bound_s
        self.guard.held = None
        self._place(a.target.brick_id, a.body)

    def _retreat(self, a: _Attempt):
        """Retreat and return to the ready pose: one motion (``MotionPlanner.return_motion``)."""
        plan, cell = a.plan, self.cell
        self.log.segment("retreat")
        try:
            motion = self.motion.return_motion(plan, plan.legs["place_descent"][-1], cell.ready_tcp_m, cell.ready_yaw_rad)
            with self.guard.watching("retreat"):
                self._follow(motion)
        except IKError:
            self.events.append(f"brick {a.target.brick_id}: no straight retreat, returned in joint space")
            self._follow(point_to_point(self.arm.q_rad, cell.q_ready, self.world.dt_s, self._limits()))
        except AttemptFailed:
            # a protective stop: the brick is down, so back off and measure it where it lies
            # (misplaced if it moved)
            self._back_off()

    def _check_placement(self, a: _Attempt):
        """Let the brick settle, measure it; misplaced if too far off or tilted."""
        self.log.segment("settle")
        s = self.settings
        wait_until_at_rest(self.cell, a.body, s.settle_timeout_s)
        self.column.settle(a.target.brick_id, measure_placement(self.world, a.body, a.target, a.record))
        # held as a multibody (for the grasp constraint), it rests as a plain rigid body
        a.body = self.world.as_rigid_body(a.body)
        self._place(a.target.brick_id, a.body)
        self.faults.knock_after_place(a.target.brick_id, a.body)
        if a.record.position_error_m > s.placed_tolerance_m or a.record.tilt_deg > s.placed_tilt_deg:
            raise AttemptFailed(FailureReason.MISPLACED)

    # -- motion and its checks ------------------------------------------------------------
    def _follow(self, trajectory, during=None, every: int = 12):
        """Follow a sampled joint trajectory, one set-point per physics step; ``during(i)`` is
        called every ``every`` steps (slip checks, fault injection). When the guard trips (an
        unexpected contact in a guarded motion) the arm stops where it is, as the real arm's
        collision detection stops it, and the attempt fails as ``collision``."""
        for i, (q, qd) in enumerate(zip(trajectory.q_rad[1:], trajectory.qd_rad_s[1:]), start=1):
            self.arm.command(q, qd)
            self.cell.step()
            if self.guard.tripped:
                self._protective_stop()
            if during is not None and i % every == 0:
                during(i)

    def _protective_stop(self):
        self.log.segment("protective_stop")
        phase, what = self.guard.trip()
        self.events.append(f"brick {self.current_id}: protective stop in the {phase}: {what}")
        q = self.arm.joint_positions_rad()
        self.arm.command(q, np.zeros_like(q))
        self.cell.step(int(0.1 / self.world.dt_s))
        raise AttemptFailed(FailureReason.COLLISION)

    def _check_slip(self, a: _Attempt):
        s = self.settings
        reason = slip_of(self.world, self.arm, a.body, a.grasped, s.slip_tolerance_m, s.slip_tolerance_deg)
        if reason is not None:
            raise AttemptFailed(reason)

    def _limits(self):
        scale = self.settings.cycle.velocity_scale
        return self.arm.limits.scaled(scale, scale)

    # -- recovery -------------------------------------------------------------------------
    def _discard_belt_brick(self, body):
        self.world.remove(body)
        if self.cell.conveyor.riding == body:
            self.cell.conveyor.release()

    def _recover(self):
        """After a failed attempt: let go of and remove the brick, go back to the ready pose."""
        self.hold.release()
        if self.guard.held is not None:
            self.world.remove(self.guard.held)
            self.guard.held = None
        self._back_off()

    def _back_off(self):
        """Open the hand, rise 5 cm, go back to the ready pose (in joint space)."""
        self.log.segment("recover")
        dt = self.world.dt_s
        self.arm.set_fingers(self.cell.opening_m)
        q_now = self.arm.joint_positions_rad()
        tcp, tq = self.arm.tcp_pose()
        try:
            q_up = self.arm.ik(tcp + np.array([0, 0, 0.05]), float(yaw_from_quaternion_xyzw(tq)), q_now)
            self._follow(point_to_point(self.arm.q_rad, q_up, dt, self.arm.limits))
        except IKError:
            pass
        self._follow(point_to_point(self.arm.q_rad, self.cell.q_ready, dt, self.arm.limits))

    def _place(self, brick_id: int, body: int):
        """Brick brick_id now lies in the column as ``body``."""
        self.placed[brick_id] = body
        self.guard.place(brick_id, body)

    def _freeze_lower_layers(self, layer):
        if self.settings.freeze_below_layers is None:
            return
        for brick_id, body in list(self.placed.items()):
            if brick_id not in self.frozen and \
                    self.target_layer.get(brick_id, layer) < layer - self.settings.freeze_below_layers:
                self._place(brick_id, self.world.freeze(body))  # fixed where it settled
                self.frozen.add(brick_id)

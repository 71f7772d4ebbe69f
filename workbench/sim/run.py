"""``simulate``: build a whole column in PyBullet and write what happened.

Layout, pre-flight check, brick-by-brick build, records, files. The same function serves the
CLI (``workbench simulate``) and notebooks.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field, replace

import numpy as np
from threadpoolctl import threadpool_limits

from workbench.design.column import Column
from workbench.design.errors import check_type
from workbench.interrupts import (
    BEFORE_THE_FIRST_BRICK,
    DURING_THE_BUILD,
    WHILE_WRITING,
    signal_received,
    signals_deferred,
)
from workbench.io.poses_csv import PoseTable, long_axis_yaw_deg
from workbench.io.run_folder import RunContent, write_run_folder
from workbench.planning import KEYFRAMES, build_order, choose_tool_yaws, cycle_keyframes
from workbench.planning.kinematics import IKError
from workbench.planning.layout import Layout
from workbench.planning.sweep import approach_sweep
from workbench.planning.sweep_report import SweepReport

from .cell import BuildCell
from .faults import Faults
from .motion import PlanningFailed
from .physics import BrickMaterial
from .preflight_report import PreflightReport
from .records import FailureReason, metrics_table, summarize
from .robot_cell import RobotCell
from .task import BuildTask
from .task_settings import Target
from .trajectory_log import trajectories_table, waypoints_table
from .world import SimWorld

__all__ = ["BuildPlan", "SimulationResult", "preflight", "check_buildable", "plan_build", "simulate"]


@dataclass
class SimulationResult:
    """records: one per target brick, in the column's order (brick_id = row of the column);
    summary: the summary.json content; order: brick ids in the order they were built;
    as_built: settled poses of the placed bricks as a ``workbench.io.poses_csv.PoseTable``
    (None when that module is missing); cycles: the cycle that placed each brick
    (``motion.CyclePlan`` by brick id: keyframes, grasp, joint paths); trajectory_log: what the
    arm was commanded, step by step (``trajectory_log.TrajectoryLog``); files: paths written."""

    records: list
    summary: dict
    order: np.ndarray
    layout: Layout
    preflight: PreflightReport
    as_built: object = None
    cycles: dict = field(default_factory=dict)
    trajectory_log: object = None
    files: dict = field(default_factory=dict)


def preflight(cell: BuildCell, targets, column, blocked_pairs=()) -> PreflightReport:
    """Check the cycles of ``targets`` (the bricks of ``column`` that will be built, in build
    order: the first bricks of the column's build order) before the arm moves: IK of every
    placement (tool down, at the point above the target and at the target) for a brick
    arriving straight along the belt and at either end of the belt's spawn yaw range (some grasp
    must reach, as the task tries them); and the approach sweep of every move of their cycles
    against the bricks placed before and the belt (``planning.sweep.approach_sweep``, at the
    task's clearance, for the grasp of a brick arriving straight). Both take the cycle's
    keyframes from ``planning.cycle``, as the task does; and the arm's links against its pedestal
    above and at every target (``near_pedestal``: closer than the task's clearance). Bricks that
    will not be built are not
    checked (their rows of the sweep's clearances are inf), nor are the bricks the belt does not
    deliver (``not_on_belt``), which are never placed."""
    settings = cell.spec.task
    station, cycle, motion = cell.station, settings.cycle, cell.motion
    belt_yaw, spawn_rad = station.belt_yaw_rad, station.max_spawn_yaw_rad
    pick_centre = station.pick_centre_m(cell.dims_m[2])
    built = np.array([t.brick_id for t in targets], dtype=int)
    unreachable, near_pedestal = [], []
    pick_tool, place_tool = np.empty(len(built)), np.empty(len(built))
    for k, target in enumerate(targets):
        if not target.on_belt:
            continue
        keys = cycle_keyframes(cycle, pick_centre, target.position_m)
        pick_tool[k], place_tool[k], _ = choose_tool_yaws(belt_yaw, station.pick_xy_m, target.yaw_rad, keys.place_m,
                                                          motion.wrist_angle_rad, cell.arm.limits)
        if not all(motion.place_reachable(keys, belt_yaw + d, target.yaw_rad) for d in (0.0, -spawn_rad, spawn_rad)):
            unreachable.append(target.brick_id)
        gap = _pedestal_clearance_m(cell, keys, belt_yaw, target.yaw_rad)
        if gap < settings.approach_clearance_m:
            near_pedestal.append((target.brick_id, gap))
    delivered = np.array([t.on_belt for t in targets], dtype=bool)
    sweep = _prefix_sweep(column, built[delivered], station, pick_tool[delivered], place_tool[delivered], cell.spec)
    missing = built[~delivered]
    _, w, h = (float(v) for v in column.brick_dims_m)
    sizes = tuple((float(length), w, h) for length in np.unique(np.round(column.lengths_m[missing], 9))[::-1])
    return PreflightReport(tuple(unreachable), tuple(blocked_pairs), cell.layout.reach_margin_m, sweep,
                           tuple(int(i) for i in missing), sizes, tuple(float(v) for v in cell.dims_m),
                           tuple(near_pedestal))


def _pedestal_clearance_m(cell: BuildCell, keys, brick_yaw_rad: float, target_yaw_rad: float) -> float:
    """How far the arm's moving links stay from its pedestal above the target and at it (for a
    brick arriving straight, the task's first grasp that reaches; inf without a pedestal or a
    grasp). The descent to the target is the lowest the arm comes near its base, and its lowest
    point the target: placing a low brick close to the base, the wrist comes down to the
    pedestal's top."""
    if cell.pedestal is None:
        return float("inf")
    q = cell.motion.place_configurations(keys, brick_yaw_rad, target_yaw_rad)
    if q is None:
        return float("inf")  # unreachable: the reach test reports it
    return min(cell.arm.clearance_at_m(q_i, cell.pedestal) for q_i in q)


def _prefix_sweep(column, built, station, pick_tool, place_tool, spec: RobotCell) -> SweepReport:
    """The approach sweep of the bricks ``built`` (ids, a prefix of the build order: whatever a
    brick can meet was placed before it, so the prefix alone is exact), reported by the
    column's brick ids; the cell's cycle, hand and clearance."""
    positions = np.asarray(column.positions_m)[built]
    sub = approach_sweep(positions, np.asarray(column.yaw_rad)[built], column.brick_dims_m, np.arange(len(built)),
                         station, pick_tool, place_tool, cycle=spec.cycle, clearance_m=spec.task.approach_clearance_m,
                         gripper=spec.gripper)
    if len(built) == len(column) and np.array_equal(built, np.arange(len(column))):
        return sub
    n = len(column)
    phase = np.full((n, sub.phase_clearance_m.shape[1]), np.inf)
    phase[built] = sub.phase_clearance_m
    blocked = tuple(replace(b, brick_id=int(built[b.brick_id]),
                            blocker_id=int(built[b.blocker_id]) if b.blocker_id >= 0 else b.blocker_id)
                    for b in sub.blocked)
    keys = sub.keyframes
    full = {}
    for name in KEYFRAMES:
        points = np.full((n, 3), np.nan)
        points[built] = keys.point(name)
        full[f"{name}_m"] = points
    return replace(sub, phase_clearance_m=phase, blocked=blocked, keyframes=type(keys)(**full))


def check_buildable(column, cell: RobotCell | None = None, material: BrickMaterial | None = None,
                    max_bricks: int | None = None) -> PreflightReport:
    """The pre-flight of ``simulate`` alone, in the cell (a ``RobotCell``, default the default
    one) set up as it would be, without building: reach and the approach sweep of the first
    max_bricks bricks of the build order (all by default)."""
    cell = cell or RobotCell()
    order_plan, targets, layout, material = _build_plan(column, cell, material, max_bricks)
    # nothing is rendered: the TinyRenderer saves loading the EGL plugin (0.3 s)
    with SimWorld(cell.physics, material, renderer="tiny") as world:
        built = BuildCell(world, cell, layout)
        return preflight(built, targets, column, order_plan.conflicts)


@dataclass(frozen=True)
class BuildPlan:
    """A build planned without physics: the pre-flight, and each brick's cycle planned (IK of
    every move) and timed within the joint limits as the task would run it, for a brick
    stopped straight at the pick station.

    order: (K,) brick ids in build order; trajectory_time_s: (K,) in that order, seconds from the
    ready pose to the release (the simulation's ``trajectory_time_s``: the pick and carry
    motions, the two settle holds, the fingers closing and opening); cycle_time_s: that plus the
    return to the ready pose (the belt brings the next brick meanwhile); NaN where no grasp
    reaches (``unplannable``) and for the bricks the belt does not deliver.
    """

    preflight: PreflightReport
    order: np.ndarray
    trajectory_time_s: np.ndarray
    cycle_time_s: np.ndarray
    unplannable: tuple

    @property
    def build_time_s(self) -> float:
        """The robot's planned time for the whole build (NaN when a brick is unplannable); the
        bricks the belt does not deliver (``preflight.not_on_belt``, NaN times) are not in it."""
        robot = ~np.isin(self.order, self.preflight.not_on_belt)
        return float(np.sum(self.cycle_time_s[robot])) if robot.any() else 0.0


def plan_build(column, cell: RobotCell | None = None, material: BrickMaterial | None = None,
               max_bricks: int | None = None) -> BuildPlan:
    """Pre-flight and the planned cycle time of every brick of ``column`` (the first
    max_bricks of the build order), in the cell (a ``RobotCell``, default the default one) set
    up as ``simulate`` would, without stepping the physics (a few ms of IK and timing per
    brick)."""
    cell = cell or RobotCell()
    order_plan, targets, layout, material = _build_plan(column, cell, material, max_bricks)
    with SimWorld(cell.physics, material, renderer="tiny") as world:  # nothing is rendered
        built = BuildCell(world, cell, layout)
        report = preflight(built, targets, column, order_plan.conflicts)
        times = np.array([_planned_times_s(built, target) if target.on_belt else (math.nan, math.nan)
                          for target in targets], dtype=float).reshape(-1, 2)
    order = np.array([t.brick_id for t in targets], dtype=int)
    on_belt = np.array([t.on_belt for t in targets], dtype=bool)
    return BuildPlan(report, order, times[:, 0], times[:, 1],
                     tuple(int(i) for i in order[np.isnan(times[:, 1]) & on_belt]))


def _planned_times_s(cell: BuildCell, target: Target) -> tuple[float, float]:
    """(trajectory, cycle) seconds of a target's planned cycle, NaN when it cannot be planned."""
    station, motion, task = cell.station, cell.motion, cell.spec.task
    keys = cycle_keyframes(task.cycle, station.pick_centre_m(cell.dims_m[2]), target.position_m)
    try:
        plan = motion.plan_cycle(keys, station.belt_yaw_rad, target.yaw_rad)
        pick = motion.pick_motion(plan, cell.q_ready)
        carry = motion.carry_motion(plan)
        back = motion.return_motion(plan, plan.legs["place_descent"][-1], cell.ready_tcp_m, cell.ready_yaw_rad)
    except (PlanningFailed, IKError):
        return float("nan"), float("nan")
    # the fingers set off before the descent ends and the arm settles while they close (sim.task)
    close_s = cell.fingers_travel_s(cell.opening_m) - cell.closing_lead_s(task.settle_hold_s)
    still_s = max(0.0, task.settle_hold_s - cell.fingers_travel_s(cell.opening_m)) + task.settle_hold_s
    trajectory = pick.duration_s + carry.duration_s + still_s + close_s + cell.fingers_travel_s(cell.released_m)
    return trajectory, trajectory + back.duration_s


def _build_plan(column, cell: RobotCell, material, max_bricks):
    """(build order plan, targets in build order, layout, brick material) of a column in a cell."""
    dims = np.asarray(column.brick_dims_m, dtype=float)
    material = material or BrickMaterial(dims_m=tuple(map(float, dims)))
    problems = cell.gripper.holding_problems(dims, material.mass_kg, cell.arm.payload_kg)
    if problems:
        raise ValueError(f"the {cell.arm.name} with the {cell.gripper.name} cannot carry these bricks: "
                         + "; ".join(problems))
    order_plan = build_order(column.positions_m, column.yaw_rad, column.layer, dims, cell.gripper.fingers,
                             lengths_m=column.lengths_m)
    order = order_plan.order if max_bricks is None else order_plan.order[:max_bricks]
    # The belt brings bricks of the material's size: a shorter one (a half brick) is not on it.
    on_belt = np.abs(column.lengths_m - material.dims_m[0]) <= 1e-9
    targets = [
        Target(int(i), int(column.layer[i]), int(column.index[i]), np.asarray(column.positions_m[i]),
               float(column.yaw_rad[i]), bool(on_belt[i]))
        for i in order
    ]
    return order_plan, targets, cell.layout(column.positions_m), material


def simulate(
    column,
    seed: int = 0,
    out_dir=None,
    progress: bool = True,
    cell: RobotCell | None = None,
    material: BrickMaterial | None = None,
    gui: bool = False,
    renderer: str = "auto",
    faults: Faults | None = None,
    max_bricks: int | None = None,
    stop=None,
    on_cell=None,
    on_brick=None,
) -> SimulationResult:
    """Build ``column`` (a ``workbench.design.Column``) brick by brick in a fresh PyBullet world.

    cell: the robot cell (``RobotCell``: arm, hand, mount, belt, camera, physics, task; default
    the default cell), recorded in ``summary["cell"]``; material: the bricks' contact
    properties (default ``BrickMaterial`` with the column's brick size). seed: seeds the belt
    (spawn yaw and offset), depth noise and the estimator; the same column, seed and settings
    give the same run. out_dir: when given, writes metrics.csv, summary.json, poses.csv,
    as_built.csv, trajectories.csv and waypoints.csv there (atomically; docs/simulation.md,
    "Records"). max_bricks: build only the first bricks of the build order (the rest are not
    targets). stop(): checked before each brick; when it returns True the remaining targets are
    recorded with status "stopped".
    SIGINT and SIGTERM (Ctrl-C, a kernel interrupt, a kill; ``workbench.interrupts``) never lose
    the build: during set-up, no brick is built; during the build, the brick being placed is
    finished (a second signal cuts it short); either way the remaining targets are recorded as
    stopped, reason "interrupted", every file is written and ``summary["interrupted"]`` is True.
    A signal while the files are written lets them finish, then raises KeyboardInterrupt.
    on_brick(record): called with each target's ``BrickRecord`` once it is decided (placed,
    failed or not tried), in build order: progress for a caller that shows its own.
    on_cell(cell): called with the ``BuildCell`` once the world is set up, before the first
    brick (live viewers hook the world's step callbacks here).
    """
    check_type("column", column, Column, "a Column, e.g. generate_column(design)")
    with signals_deferred(BEFORE_THE_FIRST_BRICK):
        result = _build(column, seed, progress, cell, material, gui, renderer, faults, max_bricks, stop, on_cell,
                        on_brick)
        if out_dir is not None:
            with signals_deferred(WHILE_WRITING):
                result.files = write_outputs(out_dir, result, column)
    if out_dir is not None and signal_received() and not result.summary["interrupted"]:
        raise KeyboardInterrupt  # it came while the finished build was written: the folder is whole
    return result


def _build(column, seed, progress, cell, material, gui, renderer, faults, max_bricks, stop, on_cell,
           on_brick=None) -> SimulationResult:
    """``simulate`` without its files: set up the world and the cell, pre-flight, build every
    target (stopping before the next one once a signal came), the result."""
    wall_start, cpu_start = time.perf_counter(), time.process_time()
    spec = cell or RobotCell()
    order_plan, targets, layout, material = _build_plan(column, spec, material, max_bricks)
    task, physics = spec.task, spec.physics
    order = np.array([t.brick_id for t in targets], dtype=int)
    world = SimWorld(physics, material, gui=gui, renderer=renderer)
    # One BLAS thread while the world runs: the simulator is single-threaded, and for the
    # estimator's few thousand points OpenBLAS's second thread costs more to wake than it
    # gives (in-loop pose estimation 0.4 ms faster at the median, less than half the CPU time).
    blas = threadpool_limits(limits=1, user_api="blas")
    bar = None
    try:
        cell = BuildCell(world, spec, layout, seed=seed)
        builder = BuildTask(cell, faults=faults, seed=seed)
        if on_cell is not None:
            on_cell(cell)
        report = preflight(cell, targets, column, order_plan.conflicts)
        if progress and not report.ok:
            print("pre-flight found problems:\n  " + "\n  ".join(report.lines()), file=sys.stderr, flush=True)
        if progress:
            bar = _progress_bar(len(targets))

        def callback(record):
            if bar is not None:
                bar.update(1)
                bar.set_postfix_str(f"{record.status} {record.reason}".strip())
            if on_brick is not None:
                on_brick(record)
        sim_start = world.sim_time_s
        with signals_deferred(DURING_THE_BUILD, stop_at_once=True):
            def stop_now():
                return FailureReason.INTERRUPTED if signal_received() else (stop() if stop is not None else None)

            built = builder.build(targets, progress=callback, stop=stop_now)
        sim_time = world.sim_time_s - sim_start
        as_built = _as_built(world, builder.placed, column)
        wall, cpu = time.perf_counter() - wall_start, time.process_time() - cpu_start
    finally:
        if bar is not None:
            bar.close()
        world.close()
        blas.restore_original_limits()

    by_id = {r.brick_id: r for r in built}
    records = [by_id[int(i)] for i in sorted(by_id)]
    summary = summarize(
        records,
        sim_time,
        wall,
        cpu_time_s=cpu,
        extra={
            "seed": int(seed),
            "design": getattr(getattr(column, "design", None), "name", None),
            "build_order": [int(i) for i in order],
            "preflight": report.as_dict(),
            "events": list(builder.events),
            "interrupted": builder.stopped is FailureReason.INTERRUPTED,
            "collapse": builder.collapse,
            "grasp_hold": {"engaged": task.grasp_hold, "yielded": builder.hold.yielded,
                           "released_early": builder.hold.broken},
            "renderer": world.renderer,
            "layout": {
                "robot_base_xy_m": list(layout.robot_base_xy_m),
                "robot_base_z_m": layout.robot_base_z_m,
                "robot_yaw_deg": float(np.rad2deg(layout.robot_yaw_rad)),
                "pick_xy_m": list(layout.pick_xy_m),
            },
            "physics": {
                "time_step_s": physics.time_step_s,
                "solver_iterations": physics.solver_iterations,
                "freeze_below_layers": task.freeze_below_layers,
                "model": task.physics_model,
            },
            "robot": {"arm": spec.arm.name, "gripper": spec.gripper.name},
            "cell": spec.to_dict(),
        },
    )
    return SimulationResult(records, summary, np.asarray(order), layout, report, as_built, dict(builder.cycles),
                            builder.log)


def run_content(result: SimulationResult, column) -> RunContent:
    """The run folder's content (``workbench.io.run_folder``) of a simulation of ``column``."""
    log = result.trajectory_log
    program = None
    if log is not None:
        keyframes = {b: {name: plan.keyframes.point(name) for name in KEYFRAMES} for b, plan in result.cycles.items()}
        program = log.cell.arm.controller_program(log.rows(), keyframes)
    return RunContent(targets=column, metrics=metrics_table(result.records), summary=result.summary,
                      waypoints=waypoints_table(result.cycles),
                      trajectories=None if log is None else trajectories_table(log), as_built=result.as_built,
                      program=program)


def write_outputs(out_dir, result: SimulationResult, column) -> dict:
    """Write the run folder into ``out_dir``; returns the files' paths by key (``"metrics"``, ...)."""
    return write_run_folder(out_dir, run_content(result, column))


def _as_built(world, placed: dict, column):
    """Settled poses of the placed bricks (body ids by brick id) at the end of the build, as a
    PoseTable."""
    poses = {brick_id: world.pose(body) for brick_id, body in placed.items()}
    # a body the solver blew up has no pose to write (its record keeps the NaN drift)
    ids = sorted(i for i, (position, quaternion) in poses.items()
                 if np.all(np.isfinite(position)) and np.all(np.isfinite(quaternion)))
    positions = np.empty((len(ids), 3))
    quaternions = np.empty((len(ids), 4))
    for row, brick_id in enumerate(ids):
        positions[row], quaternions[row] = poses[brick_id]
    ids_array = np.asarray(ids, dtype=int)
    return PoseTable(
        brick_id=ids_array,
        layer=np.asarray(column.layer)[ids_array] if len(ids) else np.zeros(0, int),
        index=np.asarray(column.index)[ids_array] if len(ids) else np.zeros(0, int),
        positions_m=positions,
        quaternions_xyzw=quaternions,
        yaw_deg=long_axis_yaw_deg(quaternions) if len(ids) else np.zeros(0),
        dims_m=np.broadcast_to(np.asarray(column.brick_dims_m, dtype=float), (len(ids), 3)),
    )


def _progress_bar(total: int):
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None
    # always seconds per brick (tqdm would switch to bricks per second on a fast stretch)
    return tqdm(total=total, desc="bricks", unit="brick", leave=True,
                bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}<{remaining}, {rate_inv_fmt}{postfix}]")

"""``simulate``: build a whole column in PyBullet and write what happened.

Layout, pre-flight check, brick-by-brick build, records, files. The same function serves the
CLI (``workbench simulate``) and notebooks.
"""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np
from threadpoolctl import threadpool_limits

from workbench.planning import PANDA_FINGERS, build_order, choose_tool_yaws, tool_yaw_options
from workbench.planning.layout import Layout, plan_layout
from workbench.planning.sweep import BELT_ID, GROUND_ID, SweepReport, approach_sweep

from .camera import CameraSpec
from .executor import BuildCell, Faults, Target, TaskSettings
from .records import summarize, write_metrics_csv, write_summary_json
from .robot import IKError
from .world import BrickMaterial, PhysicsSettings, SimWorld

__all__ = ["PreflightReport", "SimulationResult", "preflight", "simulate"]


@dataclass(frozen=True)
class PreflightReport:
    """Problems found before simulating: bricks whose placement (or the approach point above
    it) the arm cannot reach with a top-down grasp; pairs (i, j) of bricks of one layer that
    crowd each other's fingers whatever the order; and the approach sweep
    (``planning.sweep.SweepReport``: every move of every cycle against the bricks already
    placed and the belt), whose ``blocked`` entries name the brick, what it hits and in which
    move."""

    unreachable: tuple = ()
    blocked_pairs: tuple = ()
    reach_margin_m: float = math.nan
    sweep: SweepReport | None = None

    @property
    def blocked(self) -> tuple:
        return () if self.sweep is None else self.sweep.blocked

    @property
    def ok(self) -> bool:
        return not self.unreachable and not self.blocked_pairs and not self.blocked

    def as_dict(self) -> dict:
        return {
            "ok": self.ok,
            "unreachable": [int(i) for i in self.unreachable],
            "blocked_pairs": [[int(i), int(j)] for i, j in self.blocked_pairs],
            "reach_margin_m": float(self.reach_margin_m),
            "sweep": None if self.sweep is None else self.sweep.as_dict(),
        }

    def lines(self) -> list[str]:
        """One line per problem, for people: empty when the pre-flight passed."""
        out = [f"brick {i}: placement or the point above it out of reach" for i in self.unreachable]
        out += [f"bricks {i} and {j}: each crowds the other's fingers, no build order keeps both clear"
                for i, j in self.blocked_pairs]
        for b in self.blocked:
            what = {BELT_ID: "the belt", GROUND_ID: "the ground", b.brick_id: "itself"}.get(b.blocker_id,
                                                                                       f"brick {b.blocker_id}")
            out.append(f"brick {b.brick_id}: {b.phase} comes within {b.clearance_m * 1e3:.1f} mm of {what}")
        return out


@dataclass
class SimulationResult:
    """records: one per target brick, in the column's order (brick_id = row of the column);
    summary: the summary.json content; order: brick ids in the order they were built;
    as_built: settled poses of the placed bricks as a ``workbench.io.poses_csv.PoseTable``
    (None when that module is missing); files: paths written."""

    records: list
    summary: dict
    order: np.ndarray
    layout: Layout
    preflight: PreflightReport
    as_built: object = None
    files: dict = field(default_factory=dict)


def preflight(cell: BuildCell, targets, column, blocked_pairs=()) -> PreflightReport:
    """Check every placement with the cell's IK (tool down, at the point above the target and
    at the target) for a brick arriving straight along the belt and at either end of the belt's
    spawn yaw range (some grasp must reach, as the task tries them), and sweep every move of the
    cycles against the bricks placed before and the belt (``planning.sweep.approach_sweep``, at
    the task's clearance, for the grasp of a brick arriving straight). targets: every brick of
    ``column``, in build order."""
    s = cell.settings
    spec = cell.conveyor_spec
    belt_yaw = float(np.arctan2(spec.direction[1], spec.direction[0]))
    spawn_rad = math.radians(spec.max_yaw_deg)
    pick_xy = cell.look_xyz_m[:2]
    unreachable = []
    up = np.array([0.0, 0.0, 1.0])
    pick_yaws, place_yaws = [], []
    for target in targets:
        place = np.asarray(target.position_m) + up * s.tcp_above_centre_m
        pick_yaw, place_yaw, _ = choose_tool_yaws(belt_yaw, pick_xy, target.yaw_rad, place, wrist_angle=cell._wrist)
        pick_yaws.append(pick_yaw)
        place_yaws.append(place_yaw)
        if not all(_place_reachable(cell, belt_yaw + d, pick_xy, target, place)
                   for d in (0.0, -spawn_rad, spawn_rad)):
            unreachable.append(target.brick_id)
    order = np.array([t.brick_id for t in targets], dtype=int)
    pick_tool, place_tool = np.empty(len(order)), np.empty(len(order))
    pick_tool[order], place_tool[order] = pick_yaws, place_yaws
    sweep = approach_sweep(
        column.positions_m, column.yaw_rad, column.brick_dims_m, order, pick_xy, pick_tool,
        np.array([spec.start_xy_m, spec.end_xy_m]), spec.width_m, spec.top_z_m, place_tool,
        tcp_above_centre_m=s.tcp_above_centre_m, pick_approach_m=s.pick_approach_m,
        place_approach_m=s.place_approach_m, eta_m=s.eta_m, clearance_m=s.approach_clearance_m,
    )
    return PreflightReport(tuple(unreachable), tuple(blocked_pairs), cell.layout.reach_margin_m, sweep)


def _place_reachable(cell: BuildCell, brick_yaw_rad: float, pick_xy, target, place) -> bool:
    """Whether some grasp of a brick lying at ``brick_yaw_rad`` on the belt reaches the point
    above the target and the target (IK, the task's order of grasps)."""
    above = place + np.array([0.0, 0.0, cell.settings.place_approach_m])
    for _, place_yaw, _ in tool_yaw_options(brick_yaw_rad, pick_xy, target.yaw_rad, place, wrist_angle=cell._wrist):
        try:
            cell.arm.ik(place, place_yaw, cell._ik(above, place_yaw, cell._seed(place, place_yaw)))
            return True
        except IKError:
            continue
    return False


def simulate(
    column,
    seed: int = 0,
    out_dir=None,
    progress: bool = True,
    task: TaskSettings = TaskSettings(),
    physics: PhysicsSettings = PhysicsSettings(),
    material: BrickMaterial | None = None,
    camera: CameraSpec | None = None,
    layout: Layout | None = None,
    gui: bool = False,
    renderer: str = "auto",
    faults: Faults | None = None,
    max_bricks: int | None = None,
    stop=None,
    on_cell=None,
) -> SimulationResult:
    """Build ``column`` (a ``workbench.design.Column``) brick by brick in a fresh PyBullet world.

    seed: seeds the belt (spawn yaw and offset), depth noise and the estimator; the same
    column, seed and settings give the same run. out_dir: when given, writes metrics.csv,
    summary.json, poses.csv and as_built.csv there (atomically). max_bricks: build only the
    first bricks of the build order (the rest are not targets). stop(): checked before each
    brick; when it returns True the remaining targets are recorded as "stopped".
    on_cell(cell): called with the ``BuildCell`` once the world is set up, before the first
    brick (live viewers hook the world's step callbacks here).
    """
    wall_start, cpu_start = time.perf_counter(), time.process_time()
    dims = np.asarray(column.brick_dims_m, dtype=float)
    material = material or BrickMaterial(dims_m=tuple(map(float, dims)))
    order_plan = build_order(column.positions_m, column.yaw_rad, column.layer, dims, PANDA_FINGERS)
    order = order_plan.order if max_bricks is None else order_plan.order[:max_bricks]
    every_brick = [
        Target(int(i), int(column.layer[i]), int(column.index[i]), np.asarray(column.positions_m[i]),
               float(column.yaw_rad[i]))
        for i in order_plan.order
    ]
    targets = every_brick[: len(order)]
    if layout is None:
        layout = plan_layout(column.positions_m, tcp_above_centre_m=task.tcp_above_centre_m,
                             approach_m=task.place_approach_m)
    # One BLAS thread while the world runs: the simulator is single-threaded, and for the
    # estimator's few thousand points OpenBLAS's second thread costs more to wake than it
    # gives (in-loop pose estimation 0.4 ms faster at the median, less than half the CPU time).
    world = SimWorld(physics, material, gui=gui, renderer=renderer)
    blas = threadpool_limits(limits=1, user_api="blas")
    bar = None
    try:
        cell = BuildCell(world, layout, task, camera=camera, seed=seed, faults=faults)
        if on_cell is not None:
            on_cell(cell)
        report = preflight(cell, every_brick, column, order_plan.conflicts)
        if progress and not report.ok:
            print("pre-flight found problems:\n  " + "\n  ".join(report.lines()), file=sys.stderr, flush=True)
        callback = None
        if progress:
            bar = _progress_bar(len(targets))
            if bar is not None:
                def callback(record):
                    bar.update(1)
                    bar.set_postfix_str(f"{record.status} {record.reason}".strip())
        sim_start = world.sim_time_s
        built = cell.build(targets, progress=callback, stop=stop)
        sim_time = world.sim_time_s - sim_start
        as_built = _as_built(cell, column)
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
            "events": list(cell.events),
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
            },
        },
    )
    result = SimulationResult(records, summary, np.asarray(order), layout, report, as_built)
    if out_dir is not None:
        result.files = write_outputs(out_dir, result, column)
    return result


def write_outputs(out_dir, result: SimulationResult, column) -> dict:
    os.makedirs(out_dir, exist_ok=True)
    files = {
        "metrics": os.path.join(out_dir, "metrics.csv"),
        "summary": os.path.join(out_dir, "summary.json"),
    }
    write_metrics_csv(files["metrics"], result.records)
    write_summary_json(files["summary"], result.summary)
    try:
        from workbench.io.poses_csv import write_poses_csv
    except ImportError:
        return files
    files["poses"] = os.path.join(out_dir, "poses.csv")
    write_poses_csv(files["poses"], column)
    if result.as_built is not None:
        files["as_built"] = os.path.join(out_dir, "as_built.csv")
        write_poses_csv(files["as_built"], result.as_built)
    return files


def _as_built(cell: BuildCell, column):
    """Settled poses of the placed bricks at the end of the build, as a PoseTable."""
    try:
        from workbench.io.poses_csv import PoseTable, long_axis_yaw_deg
    except ImportError:
        return None
    ids = sorted(cell.placed)
    positions = np.empty((len(ids), 3))
    quaternions = np.empty((len(ids), 4))
    for row, brick_id in enumerate(ids):
        positions[row], quaternions[row] = cell.world.pose(cell.placed[brick_id])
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
    return tqdm(total=total, desc="bricks", unit="brick", leave=True)

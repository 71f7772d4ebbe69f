"""Per-brick records of a simulated build and the files they are written to.

One ``BrickRecord`` per target brick, always (a brick that could not be placed is a row with
status ``failed`` and its reason; one never tried has status ``stopped``). ``metrics_table`` and
``summarize`` give metrics.csv's rows and summary.json's dict, which ``workbench.io.run_folder``
writes.
Definitions: docs/simulation.md ("Records").
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, fields
from enum import StrEnum

import numpy as np

from workbench.io.run_folder import Table

__all__ = ["BrickStatus", "FailureReason", "BrickRecord", "METRIC_COLUMNS", "metrics_table", "read_metrics_csv", "summarize"]


class BrickStatus(StrEnum):
    """What became of a target brick (the ``status`` column): placed; failed (every attempt
    failed, or the column had collapsed); stopped (never tried: the run was stopped or
    interrupted first)."""

    PLACED = "placed"
    FAILED = "failed"
    STOPPED = "stopped"


class FailureReason(StrEnum):
    """Why an attempt at a brick failed, or why a target was not tried. The values are the
    strings of the ``reason`` column of metrics.csv (several attempts: joined by ``;``)."""

    PERCEPTION_FAILED = "perception_failed"  # no pose from any frame of the brick on the belt
    PICK_UNREACHABLE = "pick_unreachable"  # no grasp of the brick the arm's IK reaches
    PLACE_UNREACHABLE = "place_unreachable"  # the brick can be picked, but no grasp reaches its place
    GRASP_FAILED = "grasp_failed"  # the fingers closed without both touching the brick
    SLIPPED = "slipped"  # moved or turned in the hand beyond the slip tolerance
    DROPPED = "dropped"  # fell out of the hand
    COLLISION = "collision"  # protective stop before the release: the arm or its brick touched something
    MISPLACED = "misplaced"  # settled too far from its target or tilted (not retried: it lies there)
    BELT_TIMEOUT = "belt_timeout"  # no brick reached the pick station in time
    COLUMN_COLLAPSED = "column_collapsed"  # not tried: the column had collapsed
    NOT_ON_BELT = "not_on_belt"  # not tried: the belt delivers no brick of its size (a running bond's half brick)
    STOPPED = "stopped"  # not tried: the run was stopped by its caller
    INTERRUPTED = "interrupted"  # not tried, or cut short: the run was interrupted (SIGINT, SIGTERM)


@dataclass
class BrickRecord:
    """What happened to one target brick. Errors compare the settled brick with its target:
    position in 3D and in xy (m), yaw wrapped to [-90, 90] deg, tilt of the brick's z axis from
    vertical (deg). Times: trajectory from the start of the pick motion to release, cycle from
    the start of the attempt (waiting for the belt included) to the arm's return, both simulated
    seconds; pose estimation and rendering in wall seconds. Perception errors compare the
    estimate with the true pose on the belt. drift_m: distance of the brick's pose at the end of
    the build from its target."""

    brick_id: int
    layer: int
    index: int
    status: str = BrickStatus.FAILED
    attempts: int = 0
    reason: str = ""
    position_error_m: float = math.nan
    position_error_xy_m: float = math.nan
    position_error_z_m: float = math.nan
    yaw_error_deg: float = math.nan
    tilt_deg: float = math.nan
    trajectory_time_s: float = math.nan
    trajectory_lower_bound_s: float = math.nan
    cycle_time_s: float = math.nan
    pose_estimation_time_s: float = math.nan
    render_time_s: float = math.nan
    perception_position_error_m: float = math.nan
    perception_yaw_error_deg: float = math.nan
    drift_m: float = math.nan
    collisions: int = 0


METRIC_COLUMNS = [f.name for f in fields(BrickRecord)]
_STATS_COLUMNS = [
    "position_error_m",
    "position_error_xy_m",
    "position_error_z_m",
    "yaw_error_deg",
    "tilt_deg",
    "trajectory_time_s",
    "trajectory_lower_bound_s",
    "cycle_time_s",
    "pose_estimation_time_s",
    "render_time_s",
    "perception_position_error_m",
    "perception_yaw_error_deg",
    "drift_m",
]


def metrics_table(records) -> Table:
    """metrics.csv's table (``workbench.io.run_folder`` writes it): one row per record."""
    return Table(METRIC_COLUMNS, [[getattr(record, c) for c in METRIC_COLUMNS] for record in records])


def read_metrics_csv(path) -> list[BrickRecord]:
    types = {f.name: f.type for f in fields(BrickRecord)}
    out = []
    with open(path, newline="") as handle:
        for row in csv.DictReader(handle):
            values = {}
            for name, text in row.items():
                kind = types[name]
                if kind in ("int", int):
                    values[name] = int(text)
                elif kind in ("float", float):
                    values[name] = math.nan if text == "" else float(text)
                else:
                    values[name] = text
            out.append(BrickRecord(**values))
    return out


def _stats(values) -> dict:
    v = np.asarray([x for x in values if not math.isnan(x)], dtype=float)
    if v.size == 0:
        return {"n": 0, "mean": None, "median": None, "p95": None, "max": None}
    return {
        "n": int(v.size),
        "mean": float(v.mean()),
        "median": float(np.median(v)),
        "p95": float(np.percentile(v, 95)),
        "max": float(v.max()),
    }


def summarize(records, sim_time_s: float, wall_time_s: float, extra: dict | None = None,
              cpu_time_s: float | None = None) -> dict:
    """Per-metric mean / median / p95 / max over the records that have the metric (placed
    bricks for placement errors), success rate, times and the real-time factor (simulated over
    wall time). cpu_time_s, the process's CPU time over the same span, gives the factor the run
    would reach with a core to itself: on a shared machine the wall-time factor says more
    about the other jobs than about the simulator."""
    records = list(records)
    placed = [r for r in records if r.status == BrickStatus.PLACED]
    stopped = [r for r in records if r.status == BrickStatus.STOPPED]
    reasons: dict[str, int] = {}
    for r in records:
        if r.reason:
            for reason in r.reason.split(";"):
                reasons[reason] = reasons.get(reason, 0) + 1
    summary = {
        "bricks": len(records),
        "placed": len(placed),
        "failed": len(records) - len(placed) - len(stopped),
        "stopped": len(stopped),
        "success_rate": (len(placed) / len(records)) if records else 0.0,
        "attempts": int(sum(r.attempts for r in records)),
        "reasons": reasons,
        "sim_time_s": float(sim_time_s),
        "wall_time_s": float(wall_time_s),
        "real_time_factor": float(sim_time_s / wall_time_s) if wall_time_s > 0 else None,
        "cpu_time_s": None if cpu_time_s is None else float(cpu_time_s),
        "cpu_real_time_factor": float(sim_time_s / cpu_time_s) if cpu_time_s else None,
        "metrics": {name: _stats(getattr(r, name) for r in records) for name in _STATS_COLUMNS},
    }
    if extra:
        summary.update(extra)
    return summary

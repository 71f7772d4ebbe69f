"""What the robot did, as a program a robotics engineer can replay: the commanded joint set-points
and gripper opening of every physics step, by brick, attempt and segment of the cycle, and the
planned Cartesian keyframes of each placed brick's cycle.

``trajectories.csv``: ``brick_id, attempt, segment, t_s, q1_rad .. qn_rad, gripper_width_m``
(one ``q`` column per joint of the cell's arm)
(the commanded distance between the fingers, metres), simulated seconds from the start of the
simulation. Rows are written at ``rate_hz`` (every step at 0, the physics rate), always with
the first and last set-point of each segment, so a replay ends exactly where the arm stopped.
Segments: ``wait`` (for a brick on the belt), ``pick`` (to the align point and down),
``settle`` (holding still), ``grasp`` (closing), ``carry`` (lift, line, descent), ``release``,
``retreat`` (and return to the ready pose), ``recover`` (backing off after a fault),
``protective_stop``.

``waypoints.csv``: ``brick_id, keyframe, x_m, y_m, z_m, tool_yaw_deg`` of the cycle that placed
each brick (``planning.cycle``: grasp, align, lift, above, place, retreat), world frame, tool
centre point.
"""

from __future__ import annotations

import numpy as np

from workbench.io.run_folder import Table
from workbench.planning.cycle import KEYFRAMES, MOVES

__all__ = ["TrajectoryLog", "trajectory_columns", "WAYPOINT_COLUMNS", "trajectories_table", "waypoints_table"]


def trajectory_columns(dof: int) -> tuple[str, ...]:
    """trajectories.csv's header for an arm of ``dof`` joints."""
    return ("brick_id", "attempt", "segment", "t_s", *(f"q{i}_rad" for i in range(1, dof + 1)), "gripper_width_m")


WAYPOINT_COLUMNS = ("brick_id", "keyframe", "x_m", "y_m", "z_m", "tool_yaw_deg")


class TrajectoryLog:
    """Set-points of the arm in ``cell``, recorded after every physics step while a segment is
    open (``log.start(brick_id, attempt, segment)``); ``log.stop()`` closes it."""

    def __init__(self, cell):
        self.cell = cell
        self._open: tuple | None = None  # (brick_id, attempt, segment)
        self._rows: list[tuple] = []  # (brick_id, attempt, segment, t, q (dof,), gripper)

    def start(self, brick_id: int, attempt: int, segment: str):
        self._open = (int(brick_id), int(attempt), segment)

    def segment(self, segment: str):
        """Open the next segment of the same brick and attempt."""
        if self._open is not None:
            self._open = (self._open[0], self._open[1], segment)

    def stop(self):
        self._open = None

    def on_step(self):
        if self._open is not None:
            arm = self.cell.arm
            self._rows.append((*self._open, self.cell.world.sim_time_s, np.array(arm.q_rad), 2.0 * arm.finger_target_m))

    def __len__(self) -> int:
        return len(self._rows)

    def rows(self, rate_hz: float = 0.0) -> list[tuple]:
        """The recorded rows at ``rate_hz`` (0: every step), each segment's first and last kept."""
        rows = self._rows
        if not rows:
            return []
        keys = [r[:3] for r in rows]
        first = [i == 0 or keys[i] != keys[i - 1] for i in range(len(rows))]
        last = first[1:] + [True]
        period = 0.0 if rate_hz <= 0 else 1.0 / rate_hz
        out, next_t = [], -np.inf
        for row, a, b in zip(rows, first, last):
            t = row[3]
            if a or b or t >= next_t - 1e-9:
                out.append(row)
                next_t = t + period
        return out


def trajectories_table(log: TrajectoryLog, rate_hz: float = 60.0) -> Table:
    """trajectories.csv's table (see the module docstring; ``workbench.io.run_folder`` writes it)."""
    return Table(trajectory_columns(log.cell.arm.dof), [
        [brick_id, attempt, segment, float(t), *(float(v) for v in q), float(gripper)]
        for brick_id, attempt, segment, t, q, gripper in log.rows(rate_hz)
    ])


def _keyframe_yaws(plan) -> dict[str, float]:
    """The tool yaw at each keyframe of a planned cycle (rad): the yaw its moves hold there."""
    yaws = {}
    for move in MOVES:
        yaws[move.start], yaws[move.end] = move.yaws(plan.pick_yaw_rad, plan.place_yaw_rad)
    return yaws


def waypoints_table(cycles: dict) -> Table:
    """waypoints.csv's table of the cycles that placed the bricks (``motion.CyclePlan`` by brick id)."""
    rows = []
    for brick_id in sorted(cycles):
        plan = cycles[brick_id]
        yaws = _keyframe_yaws(plan)
        for name in KEYFRAMES:
            rows.append([brick_id, name, *(float(v) for v in plan.keyframes.point(name)), float(np.rad2deg(yaws[name]))])
    return Table(WAYPOINT_COLUMNS, rows)

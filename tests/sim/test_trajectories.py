"""trajectories.csv and waypoints.csv are the robot program of a build: replayed through the
arm's kinematics, they put the tool where the bricks were placed."""

import csv

import numpy as np
import pytest

from workbench.planning.kinematics import chain_from_urdf, yaw_base2world
from workbench.sim.arms import simulated_arm
from workbench.sim.robot_cell import RobotCell
from workbench.sim.run import simulate
from workbench.sim.task_settings import TaskSettings
from workbench.sim.trajectory_log import WAYPOINT_COLUMNS, trajectory_columns


@pytest.fixture(scope="module")
def run(one_layer_square, tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    task = TaskSettings(pose_source="truth")
    result = simulate(one_layer_square, seed=3, progress=False, max_bricks=3, cell=RobotCell(task=task), out_dir=out)
    return result, task, out


def _rows(path):
    with open(path, newline="") as handle:
        reader = csv.DictReader(handle)
        return reader.fieldnames, list(reader)


def test_the_trajectories_replay_to_the_placed_tool_poses(run):
    result, task, out = run
    header, rows = _rows(out / "trajectories.csv")
    assert tuple(header) == trajectory_columns(7)  # the Panda's seven joints
    assert trajectory_columns(6)[4:] == ("q1_rad", "q2_rad", "q3_rad", "q4_rad", "q5_rad", "q6_rad", "gripper_width_m")
    header, waypoints = _rows(out / "waypoints.csv")
    assert tuple(header) == WAYPOINT_COLUMNS
    layout = result.layout
    chain = _chain(RobotCell())
    base2world = yaw_base2world((*layout.robot_base_xy_m, layout.robot_base_z_m), layout.robot_yaw_rad)
    as_built = {int(b): p for b, p in zip(result.as_built.brick_id, result.as_built.positions_m)}
    placed = [r for r in result.records if r.status == "placed"]
    assert placed
    for record in placed:
        mine = [r for r in rows if int(r["brick_id"]) == record.brick_id and int(r["attempt"]) == record.attempts]
        carry = [r for r in mine if r["segment"] == "carry"]
        q_release = np.array([float(carry[-1][f"q{i}_rad"]) for i in range(1, 8)])
        tool = (base2world @ chain.fk(q_release))[:3, 3]
        place = next(w for w in waypoints if int(w["brick_id"]) == record.brick_id and w["keyframe"] == "place")
        planned = np.array([float(place[k]) for k in ("x_m", "y_m", "z_m")])
        np.testing.assert_allclose(tool, planned, atol=2e-5)  # the arm's IK tolerance
        # ... where the brick lies: its centre below the tool by the grasp height and the clearance
        below = task.cycle.tcp_above_centre_m + task.cycle.place_clearance_m
        assert np.linalg.norm(tool - [0, 0, below] - as_built[record.brick_id]) < 2e-3
        # the gripper closed on the brick for the carry and opened at the release
        width = {seg: float([r for r in mine if r["segment"] == seg][-1]["gripper_width_m"]) for seg in ("grasp", "release")}
        assert width["grasp"] == 0.0 and width["release"] > 0.05
        # the set-points move within the joint speed limits
        segments = [r["segment"] for r in mine]
        assert segments.index("pick") < segments.index("grasp") < segments.index("carry") < segments.index("retreat")
        t = np.array([float(r["t_s"]) for r in mine])
        q = np.array([[float(r[f"q{i}_rad"]) for i in range(1, 8)] for r in mine])
        assert np.all(np.diff(t) > 0)
        speed = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
        assert np.all(speed <= RobotCell().arm.limits.v_max_rad_s * 1.05)


def test_every_step_or_a_lower_rate(run):
    result, _, _ = run
    log = result.trajectory_log
    every = log.rows(0.0)
    assert len(every) == len(log)
    sixty = log.rows(60.0)
    assert len(every) / 6 < len(sixty) < len(every) / 3  # 240 Hz physics
    # every segment keeps its first and last set-point
    def ends(rows):
        keys = [r[:3] for r in rows]
        return [r[3] for i, r in enumerate(rows) if i == 0 or keys[i] != keys[i - 1]] + [rows[-1][3]]
    assert ends(sixty) == ends(every)


def _chain(cell):
    """The kinematic chain of the cell's arm, from the URDF it simulates."""
    arm = simulated_arm(cell.arm.name)
    with open(arm.urdf(cell.gripper, coarse_visuals=False)) as handle:
        return chain_from_urdf(handle.read(), arm.tcp_link_name)

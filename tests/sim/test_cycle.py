"""The cycle the simulator executes is the cycle the pre-flight sweep checks: both come from
``planning.cycle``, and these tests fail if either computes its own."""

import numpy as np
import pytest

from workbench.planning import KEYFRAMES, MOVES, CycleSettings, cycle_keyframes
from workbench.planning.kinematics import chain_from_urdf, yaw_base2world
from workbench.sim.arms import simulated_arm
from workbench.sim.robot_cell import RobotCell
from workbench.sim.run import simulate
from workbench.sim.task_settings import TaskSettings

KEYS = KEYFRAMES


@pytest.fixture(scope="module")
def run(one_layer_square):
    # an unusual cycle, so that a copy of the default numbers elsewhere would show
    cycle = CycleSettings(eta_m=0.21, pick_approach_m=0.07, place_approach_m=0.12, place_clearance_m=0.001)
    task = TaskSettings(cycle=cycle, pose_source="truth")
    return simulate(one_layer_square, seed=2, progress=False, max_bricks=3, cell=RobotCell(task=task)), task, one_layer_square


def test_the_executed_moves_go_through_the_cycles_keyframes(run):
    result, task, column = run
    layout = result.layout
    chain = _chain(RobotCell())
    base2world = yaw_base2world((*layout.robot_base_xy_m, layout.robot_base_z_m), layout.robot_yaw_rad)
    assert sorted(result.cycles) == sorted(int(i) for i in result.order)
    for brick_id, plan in result.cycles.items():
        keys = plan.keyframes
        # every keyframe from the brick's pick (the grasp) and its target, by the cycle's rule
        pick_centre = keys.grasp_m - [0.0, 0.0, task.cycle.tcp_above_centre_m]
        expected = cycle_keyframes(task.cycle, pick_centre, column.positions_m[brick_id])
        for name in KEYS:
            np.testing.assert_allclose(keys.point(name), expected.point(name), atol=1e-12, err_msg=name)
        # and the arm's joint paths start and end at them (IK within 10 um)
        for move in MOVES:
            if move.name not in plan.legs:
                continue  # the retreat is planned after the release
            path = plan.legs[move.name]
            ends = (base2world @ chain.fk(path[[0, -1]]))[:, :3, 3]
            np.testing.assert_allclose(ends[0], keys.point(move.start), atol=2e-5, err_msg=move.name)
            np.testing.assert_allclose(ends[1], keys.point(move.end), atol=2e-5, err_msg=move.name)


def test_the_sweep_checks_the_same_cycle(run):
    result, task, column = run
    sweep = result.preflight.sweep
    for brick_id, plan in result.cycles.items():
        # the place side is the same point for point; the pick side differs only by where the
        # brick stopped on the belt (the sweep assumes it straight at the station)
        for name in ("place", "above", "retreat"):
            np.testing.assert_array_equal(sweep.keyframes.point(name)[brick_id], plan.keyframes.point(name))
        for name in ("grasp", "align", "lift"):
            assert sweep.keyframes.point(name)[brick_id][2] == pytest.approx(plan.keyframes.point(name)[2], abs=1e-3)
            assert np.linalg.norm(sweep.keyframes.point(name)[brick_id][:2] - plan.keyframes.point(name)[:2]) < 0.03


def _chain(cell):
    """The kinematic chain of the cell's arm, from the URDF it simulates."""
    arm = simulated_arm(cell.arm.name)
    with open(arm.urdf(cell.gripper, coarse_visuals=False)) as handle:
        return chain_from_urdf(handle.read(), arm.tcp_link_name)

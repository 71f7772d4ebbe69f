"""Injected faults are detected, recorded with their reason and recovered from."""

import json

import numpy as np

from workbench.sim.faults import Faults
from workbench.sim.robot_cell import RobotCell
from workbench.sim.run import simulate
from workbench.sim.task_settings import TaskSettings


def _run(column, faults, max_bricks=2, tmp_path=None, task=None, **kwargs):
    cell = RobotCell(task=task) if task is not None else None
    return simulate(column, seed=1, progress=False, faults=faults, max_bricks=max_bricks, out_dir=tmp_path, cell=cell,
                    **kwargs)


def first_brick(result):
    first = int(result.order[0])
    return next(r for r in result.records if r.brick_id == first)


def first_id(column):
    from workbench.planning import build_order

    fingers = RobotCell().gripper.fingers
    return int(build_order(column.positions_m, column.yaw_rad, column.layer, column.brick_dims_m, fingers).order[0])


def test_brick_pushed_in_the_hand_is_a_slip_and_is_retried(one_layer_square):
    faults = Faults(push_in_hand={first_id(one_layer_square)})
    result = _run(one_layer_square, faults, max_bricks=1)
    record = first_brick(result)
    assert record.reason == "slipped"
    assert record.attempts == 2 and record.status == "placed"
    assert record.position_error_m < 3e-3


def test_dropped_brick_is_detected_and_retried(one_layer_square):
    order0 = first_id(one_layer_square)
    result = _run(one_layer_square, Faults(drop_after_lift={int(order0)}), max_bricks=1)
    record = first_brick(result)
    assert record.reason == "dropped"
    assert record.attempts == 2 and record.status == "placed"


def test_blank_frame_is_retried_with_a_new_frame(one_layer_square):
    order0 = first_id(one_layer_square)
    result = _run(one_layer_square, Faults(blank_frames={order0: 1}), max_bricks=1)
    record = first_brick(result)
    assert record.status == "placed" and record.attempts == 1 and record.reason == ""
    # every frame of the first brick blank: recorded, then the next brick is used
    result = _run(one_layer_square, Faults(blank_frames={order0: 3}), max_bricks=1)
    record = first_brick(result)
    assert record.reason == "perception_failed"
    assert record.attempts == 2 and record.status == "placed"


def test_failure_after_all_attempts_is_a_failed_row(one_layer_square, tmp_path):
    order0 = first_id(one_layer_square)
    task = TaskSettings(max_attempts=1)
    result = _run(one_layer_square, Faults(drop_after_lift={order0}), max_bricks=2, tmp_path=tmp_path, task=task)
    record = first_brick(result)
    assert record.status == "failed" and record.reason == "dropped"
    assert np.isnan(record.position_error_m)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["failed"] == 1 and summary["reasons"] == {"dropped": 1}
    assert summary["bricks"] == 2  # every target has a row
    assert len(result.records) == 2


def test_knocked_column_is_reported(one_layer_square):
    order0 = first_id(one_layer_square)
    result = _run(one_layer_square, Faults(knock_after_place={order0}), max_bricks=2,
                  task=TaskSettings(pose_source="truth"))
    assert any("column disturbed" in event or "collapsed" in event for event in result.summary["events"])


def test_stopped_run_leaves_consistent_files(one_layer_square, tmp_path):
    calls = []

    def stop():
        calls.append(1)
        return len(calls) > 1

    result = _run(one_layer_square, Faults(), max_bricks=3, tmp_path=tmp_path, stop=stop,
                  task=TaskSettings(pose_source="truth"))
    statuses = [r.status for r in result.records]
    assert statuses.count("placed") == 1 and statuses.count("stopped") == 2
    assert [r.reason for r in result.records if r.status == "stopped"] == ["stopped", "stopped"]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["placed"] == 1 and summary["stopped"] == 2 and summary["failed"] == 0
    assert summary["interrupted"] is False


def test_obstacle_in_the_carry_is_a_protective_stop_and_the_brick_is_retried(one_layer_square):
    order0 = first_id(one_layer_square)
    result = _run(one_layer_square, Faults(obstacle_in_carry={order0: 1}), max_bricks=1)
    record = first_brick(result)
    assert record.reason == "collision"
    assert record.attempts == 2 and record.status == "placed"
    assert record.collisions >= 1
    assert record.position_error_m < 3e-3
    stops = [e for e in result.summary["events"] if "protective stop" in e]
    assert len(stops) == 1 and stops[0].startswith(f"brick {order0}: protective stop in the carry")
    assert "an obstacle" in stops[0]


def test_obstacle_on_every_attempt_fails_the_target_with_its_reason(one_layer_square, tmp_path):
    order0 = first_id(one_layer_square)
    task = TaskSettings(max_attempts=2)
    result = _run(one_layer_square, Faults(obstacle_in_carry={order0: 2}), max_bricks=2, tmp_path=tmp_path,
                  task=task)
    record = first_brick(result)
    assert record.status == "failed" and record.reason == "collision;collision"
    # the next target is built as usual, and the failed one has its row
    others = [r for r in result.records if r.brick_id != order0]
    assert all(r.status == "placed" for r in others)
    rows = (tmp_path / "metrics.csv").read_text().splitlines()
    assert any(f"{order0}," in row and "collision;collision" in row for row in rows[1:])


def test_a_grasp_the_arm_cannot_place_is_replaced_before_the_pick(one_layer_square):
    # The wrist model's favourite grasp fails at the place (as when the wrist runs out of range):
    # the cycle is planned whole before the arm moves, so the next grasp is taken, no brick lost.
    order0 = first_id(one_layer_square)
    result = _run(one_layer_square, Faults(refused_place_grasps={order0: 1}), max_bricks=1)
    record = first_brick(result)
    assert record.status == "placed" and record.attempts == 1 and record.reason == ""
    # every grasp refused at the place: the brick is not picked, the target fails with its reason
    result = _run(one_layer_square, Faults(refused_place_grasps={order0: 99}), max_bricks=1,
                  task=TaskSettings(max_attempts=2))
    record = first_brick(result)
    assert record.status == "failed" and record.reason == "place_unreachable;place_unreachable"


def test_a_brick_pulled_harder_than_friction_holds_slips_despite_the_grasp_hold(one_layer_square):
    """The grasp constraint holds what friction would hold, and not much more: the pads'
    friction holds 80 N (1.0 x 2 x 40 N), the constraint adds at most 10 %: 60 N along the
    brick is held, 120 N pulls it out of the hand."""
    order0 = first_id(one_layer_square)
    held = first_brick(_run(one_layer_square, Faults(pull_in_hand={order0: 60.0}), max_bricks=1))
    assert held.status == "placed" and held.attempts == 1 and held.reason == ""
    result = _run(one_layer_square, Faults(pull_in_hand={order0: 120.0}), max_bricks=1)
    pulled = first_brick(result)
    assert pulled.reason in ("slipped", "dropped") and pulled.attempts == 2 and pulled.status == "placed"
    assert result.summary["grasp_hold"]["yielded"] > 0  # the constraint gave way, again and again

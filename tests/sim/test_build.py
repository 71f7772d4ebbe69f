import csv
import json

import numpy as np
import pytest

from workbench.design import generate_column, preset
from workbench.sim.records import METRIC_COLUMNS, read_metrics_csv
from workbench.sim.robot_cell import RobotCell
from workbench.sim.run import check_buildable, simulate
from workbench.sim.task_settings import TaskSettings


@pytest.mark.parametrize("name", ["square", "orthogonal"])
def test_one_layer_build_places_every_brick_within_bounds(name, tmp_path):
    column = generate_column(preset(name, layers=1))
    result = simulate(column, seed=0, out_dir=tmp_path, progress=False)
    records = result.records
    assert len(records) == len(column)
    assert [r.brick_id for r in records] == list(range(len(column)))
    assert all(r.status == "placed" for r in records), [(r.brick_id, r.reason) for r in records]
    errors = np.array([r.position_error_m for r in records])
    yaw = np.array([r.yaw_error_deg for r in records])
    assert np.median(errors) < 1e-3 and errors.max() < 3e-3
    assert np.median(yaw) < 0.1 and yaw.max() < 0.5
    assert all(r.tilt_deg < 0.5 for r in records)
    for r in records:
        assert r.trajectory_time_s >= r.trajectory_lower_bound_s > 0
        assert r.cycle_time_s > r.trajectory_time_s
        assert r.perception_position_error_m < 1e-3
        assert r.pose_estimation_time_s > 0 and r.render_time_s > 0
        assert r.drift_m < 3e-3
    assert result.preflight.ok
    # the files
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["success_rate"] == 1.0
    assert summary["bricks"] == len(column)
    assert summary["real_time_factor"] > 0
    assert summary["cpu_time_s"] > 0
    assert summary["cpu_real_time_factor"] == pytest.approx(summary["sim_time_s"] / summary["cpu_time_s"])
    for metric in ("position_error_m", "yaw_error_deg", "trajectory_time_s", "pose_estimation_time_s"):
        stats = summary["metrics"][metric]
        assert stats["median"] <= stats["p95"] <= stats["max"]
    with open(tmp_path / "metrics.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == len(column)
    assert list(rows[0]) == METRIC_COLUMNS
    assert [r.position_error_m for r in read_metrics_csv(tmp_path / "metrics.csv")] == list(errors)
    for name_ in ("poses.csv", "as_built.csv"):
        assert (tmp_path / name_).exists()


def test_same_seed_same_run(one_layer_square):
    a = simulate(one_layer_square, seed=3, progress=False, max_bricks=2, cell=_truth())
    b = simulate(one_layer_square, seed=3, progress=False, max_bricks=2, cell=_truth())
    for ra, rb in zip(a.records, b.records):
        assert ra.position_error_m == rb.position_error_m
        assert ra.trajectory_time_s == rb.trajectory_time_s


def _truth():
    return RobotCell(task=TaskSettings(pose_source="truth"))


def test_preflight_lists_unreachable_bricks():
    from workbench.design import Column

    column = generate_column(preset("square", layers=1))
    positions = np.array(column.positions_m)
    positions[3] = [2.0, 0.0, 0.0125]  # far outside the arm's reach
    far = Column(positions, column.yaw_rad, column.layer, column.index, column.brick_dims_m)
    layout = _layout_for(column)
    report = check_buildable(far, cell=RobotCell().fixed_at(layout))
    assert report.unreachable == (3,)
    assert report.as_dict()["ok"] is False


def _layout_for(column):
    return RobotCell().layout(column.positions_m)


def test_on_cell_sees_the_world_before_the_build(one_layer_square):
    seen = []
    result = simulate(one_layer_square, progress=False, max_bricks=1, cell=_truth(),
                      on_cell=lambda cell: seen.append((cell.world.sim_time_s, cell.conveyor.serial)))
    assert seen == [(0.0, 0)]  # no brick on the belt yet
    assert result.records[0].status == "placed"


def test_preflight_sweeps_the_approach_against_placed_bricks():
    """A brick moved into the finger path of a neighbour placed after it is reported by the sweep,
    with the blocker and the move, in summary.json and in plain words."""
    from workbench.design import Column

    column = generate_column(preset("square", layers=1))
    layout = _layout_for(column)
    clean = check_buildable(column, cell=RobotCell().fixed_at(layout))
    assert clean.ok and clean.sweep.ok
    assert np.all(clean.sweep.clearance_m >= 0.002)
    from workbench.planning import build_order

    fingers = RobotCell().gripper.fingers
    order = build_order(column.positions_m, column.yaw_rad, column.layer, column.brick_dims_m, fingers).order
    first, second = int(order[0]), int(order[1])
    positions = np.array(column.positions_m)
    # the second brick sits 15 mm beside the first, parallel to it: its open fingers come down on it
    yaw = float(column.yaw_rad[first])
    across = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
    positions[second] = positions[first] + across * (column.brick_dims_m[1] + 0.015)
    yaws = np.array(column.yaw_rad)
    yaws[second] = yaw
    crowded = Column(positions, yaws, column.layer, column.index, column.brick_dims_m)
    report = check_buildable(crowded, cell=RobotCell().fixed_at(layout))
    assert not report.ok
    hits = [b for b in report.blocked if {b.brick_id, b.blocker_id} == {first, second}]
    assert hits and all(b.clearance_m < 0.002 for b in hits)
    assert any(f"brick {b.brick_id}:" in line and "mm of brick" in line for b in hits for line in report.lines())
    assert report.as_dict()["ok"] is False
    assert report.as_dict()["sweep"]["blocked"]


def test_preflight_checks_only_what_will_be_built():
    """--max-bricks: the bricks left out are not pre-flighted (a far brick that is never built
    is no problem of this run), and summary.json says what was checked."""
    from workbench.design import Column

    column = generate_column(preset("square", layers=2))
    order = check_buildable(column).sweep.clearance_m  # every brick swept
    assert np.all(np.isfinite(order))
    first_layer = int(np.sum(column.layer == 0))
    positions = np.array(column.positions_m)
    last = int(np.flatnonzero(column.layer == 1)[-1])
    positions[last] = [2.0, 0.0, positions[last, 2]]  # out of reach, but in the second layer
    far = Column(positions, column.yaw_rad, column.layer, column.index, column.brick_dims_m)
    layout = _layout_for(column)
    assert last in check_buildable(far, cell=RobotCell().fixed_at(layout)).unreachable
    report = check_buildable(far, cell=RobotCell().fixed_at(layout), max_bricks=first_layer)
    assert report.ok
    swept = np.isfinite(report.sweep.clearance_m)
    assert swept.sum() == first_layer and not swept[column.layer == 1].any()
    result = simulate(far, progress=False, cell=_truth().fixed_at(layout), max_bricks=1)
    assert result.summary["preflight"]["ok"] is True
    assert sum(c is not None for c in result.summary["preflight"]["sweep"]["clearance_m"]) == 1


def test_planned_build_times_agree_with_the_simulated_build(one_layer_square):
    """plan_build times each cycle without physics; the simulated build of the same bricks runs
    those motions (from where the brick really stopped on the belt): the two agree."""
    from workbench.sim.run import plan_build

    plan = plan_build(one_layer_square, cell=_truth(), max_bricks=4)
    assert plan.preflight.ok and plan.unplannable == ()
    assert len(plan.order) == 4 and np.all(plan.cycle_time_s > plan.trajectory_time_s)
    assert plan.build_time_s == pytest.approx(plan.cycle_time_s.sum())
    result = simulate(one_layer_square, progress=False, max_bricks=4, cell=_truth())
    by_id = {r.brick_id: r for r in result.records}
    simulated = np.array([by_id[int(i)].trajectory_time_s for i in plan.order])
    # the brick arrives turned by up to 20 deg and off-centre, which the plan cannot know
    assert np.all(np.abs(simulated - plan.trajectory_time_s) < 0.15 * simulated)
    assert abs(np.median(simulated) - np.median(plan.trajectory_time_s)) < 0.1 * np.median(simulated)
    # a brick out of reach has no plan: NaN, listed, and the build time says so
    from workbench.design import Column

    positions = np.array(one_layer_square.positions_m)
    first = int(plan.order[0])
    positions[first] = [2.0, 0.0, positions[first, 2]]
    far = Column(positions, one_layer_square.yaw_rad, one_layer_square.layer, one_layer_square.index,
                 one_layer_square.brick_dims_m)
    plan = plan_build(far, cell=_truth().fixed_at(_layout_for(one_layer_square)), max_bricks=2)
    assert plan.unplannable == (first,) and np.isnan(plan.build_time_s)


def test_the_physics_model_is_named_and_dry_bricks_fall_where_mortar_holds_them():
    """Frozen finished layers stand for set mortar, and the run says so. Three bricks stepping
    out by 45 mm each: each stands on the one below, but the top two together hang past the
    bottom brick's end (a harmonic stack built one step too far). With mortar the second is
    fixed before the third comes, and all three stand; dry, the third tips the second over."""
    from workbench.design import Column

    h = 0.025
    positions = np.array([[0.0, 0.0, h / 2], [0.045, 0.0, 1.5 * h], [0.09, 0.0, 2.5 * h]])
    steps = Column(positions, np.zeros(3), np.arange(3), np.zeros(3, int), (0.10, 0.05, h))
    mortar = simulate(steps, progress=False, cell=_truth())
    assert mortar.summary["physics"]["model"].startswith("set mortar")
    assert [r.status for r in mortar.records] == ["placed"] * 3
    dry = simulate(steps, progress=False, cell=RobotCell(task=TaskSettings(pose_source="truth", freeze_below_layers=None)))
    assert dry.summary["physics"]["model"].startswith("dry")
    assert dry.records[2].reason == "misplaced"
    assert dry.records[1].drift_m > 0.003  # the second brick was dragged off its seat
    assert any("column disturbed" in e for e in dry.summary["events"])


def test_half_bricks_are_named_by_the_preflight_and_recorded_as_not_on_the_belt(tmp_path):
    """The belt brings one brick size: a running bond's half bricks are said before the build,
    recorded (never dropped) as not tried, and left out of the robot's planned time."""
    from workbench.sim.run import plan_build

    column = generate_column(preset("parallel", bond="running", layers=2))
    halves = np.flatnonzero(column.lengths_m < column.brick_dims_m[0])
    assert len(halves) == 4
    report = check_buildable(column)
    assert not report.ok and report.not_on_belt == tuple(int(i) for i in halves)
    assert any("4 bricks are 47.5 x 50 x 25 mm" in line and "the belt brings only 100 x 50 x 25 mm" in line
               for line in report.lines())
    plan = plan_build(column)
    assert np.isfinite(plan.build_time_s) and not plan.unplannable
    robot = ~np.isin(plan.order, halves)
    assert plan.build_time_s == pytest.approx(float(np.sum(plan.cycle_time_s[robot])))
    result = simulate(column, seed=0, out_dir=tmp_path, progress=False, cell=_truth())
    by_id = {r.brick_id: r for r in result.records}
    assert len(result.records) == len(column)
    assert all(by_id[int(i)].status == "failed" and by_id[int(i)].reason == "not_on_belt" for i in halves)
    assert all(by_id[i].status == "placed" for i in range(8))  # the whole first course is built
    assert json.loads((tmp_path / "summary.json").read_text())["reasons"]["not_on_belt"] == 4

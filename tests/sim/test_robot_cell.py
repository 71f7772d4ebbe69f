"""The robot cell as one scenario: a JSON round trip, clear errors on bad input, the same build
from a cell read back, and no module but the arm's own naming the arm built in."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

from workbench.planning.layout import Mount
from workbench.sim.robot_cell import RobotCell
from workbench.sim.task_settings import TaskSettings

WORKBENCH = Path(__file__).resolve().parents[2] / "workbench"


def test_the_default_cell_round_trips_through_json():
    cell = RobotCell()
    text = cell.to_json()
    back = RobotCell.from_json(text)
    assert back.to_dict() == cell.to_dict() and back == cell and hash(back) == hash(cell)  # compared as data
    assert back != RobotCell(mount=Mount(ready_xy_m=(0.3, -0.2)))
    assert json.loads(back.to_json()) == json.loads(text)
    assert set(cell.to_dict()) == {"arm", "gripper", "mount", "belt", "camera", "physics", "task"}
    assert "target_m" not in cell.to_dict()["camera"]  # the cell aims its camera


def test_a_changed_cell_round_trips_exactly():
    from dataclasses import replace

    base = RobotCell()
    cell = replace(base, task=TaskSettings(pose_source="truth", freeze_below_layers=None, roi_half_size_m=None),
                   mount=Mount(pedestal_height_m=0.2, base_xy_m=(0.1, -0.7), base_yaw_rad=1.2345678901234567),
                   gripper=replace(base.gripper, force_n=35.5, pad_size_m=(0.02, 0.012, 0.03)))
    back = RobotCell.from_json(cell.to_json())
    assert back.to_dict() == cell.to_dict()
    assert back.mount.base_yaw_rad == 1.2345678901234567 and back.mount.fixed
    assert back.task.freeze_below_layers is None and back.task.roi_half_size_m is None
    assert back.gripper.pad_size_m == (0.02, 0.012, 0.03)
    assert back.gripper.fingers.thickness_m == pytest.approx(0.013)
    assert np.array_equal(back.arm.limits.q_max_rad, cell.arm.limits.q_max_rad)


def test_a_partial_cell_takes_the_rest_from_the_default():
    cell = RobotCell.from_dict({"task": {"pose_source": "truth", "cycle": {"eta_m": 0.2}}, "physics": {
        "solver_iterations": 60}})
    assert cell.task.pose_source == "truth" and cell.cycle.eta_m == 0.2
    assert cell.physics.solver_iterations == 60 and isinstance(cell.physics.solver_iterations, int)
    assert cell.gripper == RobotCell().gripper


@pytest.mark.parametrize("data, message", [
    ({"robot": {}}, r"unknown section\(s\) \['robot'\]"),
    ({"belt": {"speed": 1.0}}, r"unknown field\(s\) cell\.belt\.speed"),
    ({"belt": {"speed_m_s": -0.3}}, r"cell\.belt\.speed_m_s must be in \(0, 5\], got -0\.3"),
    ({"gripper": {"force_n": 0}}, r"cell\.gripper\.force_n must be in \(0, 1000\]"),
    ({"physics": {"solver_iterations": 2.5}}, r"cell\.physics\.solver_iterations must be an integer"),
    ({"physics": {"sleeping": "yes"}}, r"cell\.physics\.sleeping must be true or false"),
    ({"task": {"pose_source": "guess"}}, r"cell\.task\.pose_source must be one of \['perception', 'truth'\]"),
    ({"task": {"cycle": {"eta_m": -1}}}, r"cell\.task\.cycle: eta_m must be >= 0"),
    ({"camera": {"target_m": [0, 0, 0]}}, r"unknown field\(s\) cell\.camera\.target_m"),
    ({"camera": {"far_m": 0.01}}, r"cell\.camera\.far_m must exceed"),
    ({"mount": {"base_xy_m": [0.1, 0.2]}}, r"give both or neither"),
    ({"mount": {"distances_m": []}}, r"cell\.mount\.distances_m must be a non-empty list"),
    ({"mount": {"ready_xy_m": [0.3]}}, r"cell\.mount\.ready_xy_m must be two finite numbers"),
    ({"belt": {"start_xy_m": [0.3, -0.45]}}, r"must be distinct points"),
    ({"arm": {"name": "robby"}}, r"arm must be one of \["),
    ({"arm": {"home_rad": [0.0, 0.0]}}, r"cell\.arm: home_rad must have 7 joint angles"),
    ({"arm": {"reach": {"z_m": [0.0, 0.0], "r_min_m": [0.3, 0.3], "r_max_m": [0.7, 0.7]}}}, r"z_m must increase"),
    ({"gripper": {"pad_size_m": [0.02, 0.0, 0.03]}}, r"cell\.gripper: pad_size_m must be three lengths > 0"),
])
def test_bad_cell_input_names_the_field_and_its_range(data, message):
    with pytest.raises(ValueError, match=message):
        RobotCell.from_dict(data)


def test_bad_json_is_a_value_error():
    with pytest.raises(ValueError, match="not valid JSON"):
        RobotCell.from_json("{arm: ")
    with pytest.raises(ValueError, match="must be a JSON object"):
        RobotCell.from_json("[1, 2]")


def test_a_cell_read_back_builds_the_same_column(one_layer_square, tmp_path):
    from workbench.sim.run import simulate

    cell = RobotCell(task=TaskSettings(pose_source="truth"))
    default = simulate(one_layer_square, seed=4, progress=False, max_bricks=2, cell=cell, out_dir=tmp_path)
    again = simulate(one_layer_square, seed=4, progress=False, max_bricks=2, cell=RobotCell.from_json(cell.to_json()))
    for a, b in zip(default.records, again.records):
        assert a.status == b.status and a.position_error_m == b.position_error_m
        assert a.trajectory_time_s == b.trajectory_time_s and a.yaw_error_deg == b.yaw_error_deg
    assert default.summary["cell"] == cell.to_dict()
    with open(tmp_path / "summary.json") as handle:
        assert RobotCell.from_dict(json.load(handle)["cell"]).to_dict() == cell.to_dict()


@pytest.mark.parametrize("pattern, own", [
    (r"panda|franka", ("planning/panda.py", "sim/panda.py")),
    # the UR family: its closed-form IK and its controller's program language are its own too;
    # warm-up compiles that IK
    (r"ur5|rg2|universal robots", ("planning/ur5.py", "sim/ur5.py", "planning/ur_ik.py", "io/urscript.py",
                                   "warmup.py")),
])
def test_no_module_but_the_arms_own_names_the_arm_built_in(pattern, own):
    """An arm built in is named only by its own modules and the arms' registry: a cell with
    another arm changes nothing else (the command line and the designer offer the registry's)."""
    own = {WORKBENCH / path for path in (*own, "sim/arms.py")}
    naming = [str(path.relative_to(WORKBENCH)) for path in sorted(WORKBENCH.rglob("*.py"))
              if path not in own and re.search(pattern, path.read_text(), re.IGNORECASE)]
    assert naming == []


def test_the_cell_needs_no_simulator():
    import subprocess
    import sys

    code = ("import sys; from workbench.sim.robot_cell import RobotCell; "
            "c = RobotCell.from_json(RobotCell().to_json()); c.layout([[0.0, 0.0, 0.0125]]); "
            "print('pybullet' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_each_arm_runs_its_own_cycle():
    """The UR5's cell rounds its lift corner wider (planning.ur5.UR5_CYCLE); the Panda's keeps
    the cycle's defaults; a cell read back from a partial dict takes the named arm's cycle."""
    from workbench.planning.cycle import CycleSettings
    from workbench.planning.ur5 import UR5_CYCLE

    assert RobotCell.for_arm("ur5").task.cycle == UR5_CYCLE
    assert RobotCell.for_arm("panda").task.cycle == CycleSettings()
    assert UR5_CYCLE.lift_blend_radius_m > CycleSettings().lift_blend_radius_m
    assert RobotCell.from_dict({"arm": {"name": "ur5"}}).task.cycle == UR5_CYCLE
    # the brick still turns down 5 cm above its seat (at 3 cm it touched its neighbours)
    assert UR5_CYCLE.place_approach_m - UR5_CYCLE.blend_radius_m >= 0.05 - 1e-12
    # and still rises straight off the belt before the lift corner
    assert UR5_CYCLE.eta_m - UR5_CYCLE.lift_blend_radius_m >= 0.05 - 1e-12
    # its rounding reaches further along the carry line, high above the belt and the rim
    assert UR5_CYCLE.lift_blend_out_m > UR5_CYCLE.lift_blend_radius_m

"""The paper's cell, a UR5 with an RG2, in PyBullet: its closed-form IK where PyBullet puts the
tool, a short build in it, and the build's program.script read back against the simulation
(the set-points, the keyframes by the arm's own DH kinematics, the base and the TCP)."""

import csv

import numpy as np
import pytest

from workbench.design import generate_column, preset
from workbench.io.urscript import parse_urscript
from workbench.planning.cartesian import tool_rotation_matrix
from workbench.planning.kinematics import IKError, yaw_base2world
from workbench.planning.ur5 import FLANGE2TCP, ROOT2DH, UR5_DH_A_M, UR5_DH_D_M
from workbench.planning.ur_ik import dh_fk
from workbench.sim.robot_cell import RobotCell

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def test_the_closed_form_puts_pybullets_tool_where_it_was_asked():
    from workbench.sim.physics import BrickMaterial
    from workbench.sim.ur5 import UR5Arm
    from workbench.sim.world import SimWorld
    from workbench.sim._pybullet import p
    from scipy.spatial.transform import Rotation

    cell = RobotCell.for_arm("ur5")
    with SimWorld(cell.physics, BrickMaterial(), renderer="tiny") as world:
        arm = UR5Arm(world, cell.arm, cell.gripper, (0.1, -0.2, 0.15), 0.4)
        for target, yaw in (((0.5, 0.1, 0.3), 0.2), ((0.3, 0.4, 0.2), -1.0), ((0.45, -0.3, 0.05), 2.5)):
            q = arm.ik(np.array(target), yaw)
            for j, v in zip(arm.arm_joints, q):
                p.resetJointState(arm.body, j, float(v), physicsClientId=world.client)
            position, quaternion = arm.tcp_pose()  # PyBullet's own forward kinematics
            assert np.allclose(position, target, atol=1e-6)
            assert np.allclose(Rotation.from_quat(quaternion).as_matrix(), tool_rotation_matrix(yaw), atol=1e-6)
        with pytest.raises(IKError, match="does not reach"):
            arm.ik(np.array([2.0, 0.0, 0.3]), 0.0)


@pytest.mark.parametrize("off_centre_m", [0.0, 0.001])
def test_the_rg2s_linkage_centres_the_brick_and_holds_it_still(off_centre_m):
    from workbench.sim._pybullet import p
    from workbench.sim.measure import held_pose
    from workbench.sim.physics import BrickMaterial
    from workbench.sim.ur5 import UR5Arm
    from workbench.sim.world import SimWorld

    cell = RobotCell.for_arm("ur5")
    with SimWorld(cell.physics, BrickMaterial(), renderer="tiny") as world:
        arm = UR5Arm(world, cell.arm, cell.gripper, (0.0, 0.0, 0.3), 0.0)
        target = np.array([0.5, 0.0, 0.4])
        q = arm.ik(target, 0.0)
        arm.reset(q, 0.031)
        body = world.spawn_brick(list(target + [0.0, off_centre_m, 0.004]), 0.0, maximal_coordinates=False)
        p.setGravity(0, 0, 0, physicsClientId=world.client)  # the brick floats until it is held
        arm.set_fingers(0.0)
        for _ in range(120):
            arm.command(q, np.zeros(6))
            world.step()
        p.setGravity(0, 0, -9.81, physicsClientId=world.client)
        fingers, held = arm.finger_positions_m(), held_pose(world, arm, body)[0]
        assert arm.finger_contacts(body) == 2
        assert abs(fingers[0] - fingers[1]) < 1e-4 and abs(held[1]) < 1e-4  # one opening, the brick centred
        for k in range(360):  # a second of swinging the base and turning the wrist
            s = 0.5 - 0.5 * np.cos(np.pi * k / 360)
            arm.command(q + np.array([1.2 * s, 0, 0, 0, 0, 1.0 * s]), np.zeros(6))
            world.step()
        assert np.linalg.norm(held_pose(world, arm, body)[0] - held) < 2e-5


@pytest.fixture(scope="module")
def ur5_run(tmp_path_factory):
    from workbench.pipeline import simulate_to_folder

    out = tmp_path_factory.mktemp("ur5")
    column = generate_column(preset("square"))
    result, _ = simulate_to_folder(column, out, "square", seed=0, progress=False, max_bricks=4,
                                   cell=RobotCell.for_arm("ur5"))
    return result, out


def test_the_ur5_builds_and_the_run_names_its_arm_and_hand(ur5_run):
    result, out = ur5_run
    s = result.summary
    assert s["placed"] == 4 and s["robot"] == {"arm": "ur5", "gripper": "OnRobot RG2"}
    assert s["metrics"]["position_error_m"]["max"] < 1e-3  # the target
    assert (out / "program.script").is_file()


def _rows(path):
    with open(path) as handle:
        rows = list(csv.DictReader(handle))
    return np.array([[float(r[f"q{i}_rad"]) for i in range(1, 7)] for r in rows]), rows


def test_the_program_is_the_simulated_build(ur5_run):
    result, out = ur5_run
    program = parse_urscript((out / "program.script").read_text())
    d, a = np.array(UR5_DH_D_M), np.array(UR5_DH_A_M)
    layout = result.summary["layout"]
    base = yaw_base2world((*layout["robot_base_xy_m"], layout["robot_base_z_m"]), np.deg2rad(layout["robot_yaw_deg"]))
    dh2world = base @ ROOT2DH
    from scipy.spatial.transform import Rotation

    assert np.allclose(program["base2world"][:3], dh2world[:3, 3], atol=1e-6)
    header = Rotation.from_quat(program["base2world"][3:]).as_matrix()
    assert np.allclose(header, dh2world[:3, :3], atol=1e-6)
    assert np.allclose(program["tcp"], [0, 0, FLANGE2TCP[2, 3], 0, 0, 0])

    # every servoj is a set-point the simulation commanded, in its order (trajectories.csv is
    # written at 60 Hz, the program at 125 Hz: compare with the log itself)
    log = np.array([r[4] for r in result.trajectory_log.rows()])
    servo = [(b, k, q, t) for b, k, kind, q, t in program["steps"] if kind == "servoj"]
    i = 0
    for _, _, q, _ in servo:
        while i < len(log) and np.max(np.abs(log[i] - q)) > 1e-6:
            i += 1
        assert i < len(log), "a servoj set-point the simulation never commanded (or out of order)"
    rows = result.trajectory_log.rows()
    total = sum(t for *_, kind, _, t in program["steps"] if kind in ("servoj", "sleep"))
    assert total == pytest.approx(rows[-1][3] - rows[0][3], abs=0.05)
    assert max(t for *_, t in servo) < 0.00834  # the controller's 8 ms, within a physics step

    # each placed brick's motions in the keyframes' order, each ending where waypoints.csv says
    with open(out / "waypoints.csv") as handle:
        points = {(int(r["brick_id"]), r["keyframe"]): np.array([float(r[c]) for c in ("x_m", "y_m", "z_m")])
                  for r in csv.DictReader(handle)}
    for brick in {b for b, _ in points}:
        labels = [k for b, k, *_ in servo if b == brick]
        assert list(dict.fromkeys(labels)) == ["align", "grasp", "lift", "above", "place", "retreat"]
        for name in ("grasp", "place"):
            last = [q for b, k, q, _ in servo if b == brick and k == name][-1]
            tcp = (dh2world @ dh_fk(last, d, a) @ FLANGE2TCP)[:3, 3]  # the controller's kinematics
            assert np.linalg.norm(tcp - points[(brick, name)]) < 2e-5, (brick, name)
    grips = [k for b, k, kind, *_ in program["steps"] if kind == "grip"]
    assert grips.count("0.0") == 4  # one squeeze per brick
    # each squeeze starts in its thread during the grasp motion, as the simulated hand set off
    text = (out / "program.script").read_text()
    assert text.count("gripping = run grip_while_moving()") == 4 == text.count("join gripping")
    steps = program["steps"]
    for i, (b, label, kind, *_) in enumerate(steps):
        if kind == "grip" and label == "0.0":
            assert steps[i - 1][1] == "grasp" and steps[i + 1][1] == "grasp" and steps[i + 1][2] == "servoj"


def test_bricks_the_rg2_cannot_hold_are_refused_before_the_build():
    from workbench.sim.run import check_buildable

    column = generate_column(preset("square", brick_width_m=0.12, brick_length_m=0.24, layers=1))
    with pytest.raises(ValueError, match="OnRobot RG2 cannot carry these bricks: the hand opens 110 mm"):
        check_buildable(column, RobotCell.for_arm("ur5"))


def test_the_command_line_picks_the_robot_and_names_a_conflict(tmp_path, capsys):
    from workbench.cli import main

    cell = tmp_path / "cell.json"
    cell.write_text('{"arm": {"name": "panda"}}')
    assert main(["simulate", "square", "--robot", "ur5", "--cell", str(cell), "--out", str(tmp_path / "run")]) == 2
    assert "--robot ur5 and --cell's arm 'panda' disagree" in capsys.readouterr().err
    cell.write_text('{"arm": {"name": "ur5"}, "gripper": {"force_n": 50}}')  # the RG2 squeezes 3 to 40 N
    assert main(["simulate", "square", "--cell", str(cell), "--out", str(tmp_path / "run")]) == 2
    assert "--cell: cell.gripper: force_n must be in [3, 40] N" in capsys.readouterr().err


def test_the_explore_stages_build_with_the_robot_they_are_given():
    import json

    from workbench.design import DesignError
    from workbench.explore.stages import StageSettings, evaluate

    with pytest.raises(DesignError, match="robot must be one of panda, ur5, got 'kuka'"):
        StageSettings(robot="kuka")
    design = json.dumps(preset("square", layers=2).to_dict())
    rows = {arm: evaluate(design, ("geometry", "buildable"), StageSettings(robot=arm, max_bricks=2))
            for arm in ("panda", "ur5")}
    assert all(r["buildable"] for r in rows.values())
    # the same bricks, another arm: another layout and another planned time
    assert rows["ur5"]["build_time_s"] != rows["panda"]["build_time_s"]


def _on_the_old_pedestal(cell):
    """The UR5's cell on the 0.24 m square pedestal it stood on before."""
    from dataclasses import replace

    return replace(cell, mount=replace(cell.mount, pedestal_half_xy_m=0.12))


def test_the_preflight_finds_the_arm_meeting_its_pedestal():
    # placing orthogonal's brick 8 (first course, 0.317 m from the base) the UR5's wrist came
    # down onto the corner of a 0.24 m pedestal; its own pedestal keeps it clear
    from workbench.sim.run import check_buildable

    column = generate_column(preset("orthogonal", layers=17))  # the layout is the whole column's
    old = check_buildable(column, _on_the_old_pedestal(RobotCell.for_arm("ur5")), max_bricks=18)
    assert not old.ok and [i for i, _ in old.near_pedestal] == [8, 17]
    assert old.near_pedestal[0][1] < 0 and "brick 8: the arm meets its pedestal" in old.lines()[0]
    assert old.as_dict()["near_pedestal"][0][0] == 8
    new = check_buildable(column, RobotCell.for_arm("ur5"), max_bricks=18)
    assert new.ok and new.near_pedestal == ()


def test_an_arm_link_on_the_pedestal_is_a_protective_stop():
    from workbench.sim._pybullet import p
    from workbench.sim.cell import BuildCell
    from workbench.sim.guard import ContactGuard
    from workbench.sim.physics import BrickMaterial
    from workbench.sim.world import SimWorld

    column = generate_column(preset("orthogonal", layers=17))
    spec = _on_the_old_pedestal(RobotCell.for_arm("ur5"))
    with SimWorld(spec.physics, BrickMaterial(), renderer="tiny") as world:
        cell = BuildCell(world, spec, spec.layout(column.positions_m))
        guard = ContactGuard(cell)
        world.step()
        guard.check()  # the base stands on the pedestal: no contact of its own
        assert guard.contact is None and cell.arm.clearance_at_m(cell.q_ready, cell.pedestal) > 0.01
        place = np.asarray(column.positions_m[8]) + [0.0, 0.0, spec.cycle.tcp_above_centre_m]
        q = cell.arm.ik(place, float(column.yaw_rad[8]), cell.q_ready)
        assert cell.arm.clearance_at_m(q, cell.pedestal) < 0
        for j, v in zip(cell.arm.arm_joints, q):
            p.resetJointState(cell.arm.body, j, float(v), physicsClientId=world.client)
        cell.arm.command(q, np.zeros(6))
        world.step()
        guard.check()
        assert guard.contact == "arm link 4 touched the pedestal"  # wrist_1_link


def test_the_ur5_places_the_first_course_next_to_its_base():
    # orthogonal's brick 8: from the 0.24 m pedestal the wrist pushed the arm 26 mm off and the
    # brick slipped three times; now placed within the target
    from workbench.sim.run import simulate

    column = generate_column(preset("orthogonal", layers=17))
    result = simulate(column, seed=0, progress=False, cell=RobotCell.for_arm("ur5"), max_bricks=9)
    brick = result.records[8]
    assert brick.status == "placed" and brick.attempts == 1 and brick.collisions == 0
    assert brick.position_error_m < 1e-3

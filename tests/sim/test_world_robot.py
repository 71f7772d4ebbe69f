import numpy as np
import pytest

from workbench.planning import tool_quaternions_xyzw
from workbench.planning.kinematics import IKError
from workbench.planning.panda import PANDA_ARM, PANDA_HAND, PANDA_LIMITS, PANDA_TOP_DOWN_REACH
from workbench.sim.belt import ConveyorSpec
from workbench.sim.conveyor import Conveyor
from workbench.sim.panda import PandaArm
from workbench.sim.world import SimWorld


def test_importing_the_package_connects_nothing():
    import subprocess
    import sys

    code = "import workbench, workbench.sim, sys; print('pybullet' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.fixture(scope="module")
def arm():
    world = SimWorld(renderer="tiny")
    arm = PandaArm(world, PANDA_ARM, PANDA_HAND, base_xyz_m=(0.0, 0.0, 0.15))
    yield arm
    world.close()


def test_numpy_kinematics_match_pybullet(arm):
    """The chain read from the URDF puts the tool where PyBullet's own FK does, turned base included."""
    import pybullet as p

    ARM_JOINTS, TCP_LINK = PandaArm.arm_joints, PandaArm.tcp_link

    world = SimWorld(renderer="tiny")
    try:
        turned = PandaArm(world, PANDA_ARM, PANDA_HAND, base_xyz_m=(0.3, -0.2, 0.15), base_yaw_rad=0.7)
        rng = np.random.default_rng(3)
        for arm_under_test in (arm, turned):
            lo, hi = arm_under_test.limits.q_min_rad, arm_under_test.limits.q_max_rad
            qs = rng.uniform(lo, hi, size=(8, 7))
            batch = arm_under_test.tool_poses(qs)[:, :3, 3]
            for q, tcp_batch in zip(qs, batch):
                for j, value in zip(ARM_JOINTS, q):
                    p.resetJointState(arm_under_test.body, j, float(value), physicsClientId=arm_under_test.client)
                state = p.getLinkState(arm_under_test.body, TCP_LINK, computeForwardKinematics=True,
                                       physicsClientId=arm_under_test.client)
                tcp, quat = arm_under_test.fk(q)
                assert np.allclose(tcp, state[4], atol=1e-9)
                assert np.allclose(tcp_batch, state[4], atol=1e-9)
                assert abs(abs(np.dot(quat, state[5])) - 1.0) < 1e-6  # PyBullet reports float32 orientations
            arm_under_test.reset(arm_under_test.home_rad, PANDA_HAND.max_finger_m)
    finally:
        world.close()


def test_ik_is_accurate_and_within_limits(arm):
    rng = np.random.default_rng(0)
    for _ in range(10):
        r = rng.uniform(0.35, 0.65)
        azimuth = rng.uniform(-1.5, 1.5)
        position = np.array([r * np.cos(azimuth), r * np.sin(azimuth), 0.15 + rng.uniform(-0.1, 0.3)])
        yaw = azimuth + rng.uniform(-1.0, 1.0)
        q = arm.ik(position, yaw)
        assert PANDA_LIMITS.within_position(q)
        tcp, quat = arm.fk(q)
        assert np.linalg.norm(tcp - position) < 1e-5
        from scipy.spatial.transform import Rotation

        error = Rotation.from_quat(quat) * Rotation.from_quat(tool_quaternions_xyzw([yaw])[0]).inv()
        assert error.magnitude() < np.deg2rad(0.01)


def test_reach_envelope_is_reachable(arm):
    for z_rel, r_min, r_max in zip(PANDA_TOP_DOWN_REACH.z_m, PANDA_TOP_DOWN_REACH.r_min_m, PANDA_TOP_DOWN_REACH.r_max_m):
        for r in (r_min, r_max):
            arm.ik([r, 0.0, 0.15 + z_rel], 0.0)


def test_ik_reports_unreachable_poses(arm):
    with pytest.raises(IKError):
        arm.ik([1.5, 0.0, 0.2], 0.0)


def test_conveyor_carries_a_seeded_brick_to_the_sensor():
    poses = []
    for _ in range(2):
        with SimWorld(renderer="tiny") as world:
            spec = ConveyorSpec(start_xy_m=(-0.3, -0.4), stop_xy_m=(0.2, -0.4), speed_m_s=0.3)
            belt = Conveyor(world, spec, seed=7)
            brick = belt.spawn()
            start = world.pose(brick)[0]
            while not belt.stopped:
                world.step()
                assert world.sim_time_s < 3.0
            travel_s = world.sim_time_s
            world.step(48)
            position, _ = world.pose(brick)
            poses.append(position)
            # stopped with its front edge at the beam: centre within a brick length upstream
            assert 0.2 - 0.06 < position[0] < 0.2
            assert abs(position[1] + 0.4) < spec.max_lateral_offset_m + 1e-3
            assert position[2] == pytest.approx(spec.top_z_m + 0.0125, abs=5e-4)
            # it rode at the belt speed
            assert travel_s == pytest.approx((position[0] - start[0]) / spec.speed_m_s, rel=0.1)
    assert np.allclose(poses[0], poses[1])


def test_bricks_collide_as_slightly_undersized_boxes():
    """Two bricks set corner to corner at zero clearance do not touch: the collision box is
    joint_clearance_m shorter and narrower; the visual (what the camera sees) is full size."""
    import pybullet as p

    from workbench.sim.physics import BrickMaterial

    with SimWorld(renderer="tiny") as world:
        body = world.spawn_brick([0.0, 0.0, 0.0125], 0.0, static=True)
        for start, face in (([0.2, 0.0, 0.0125], [0.04975, 0.0, 0.0125]), ([0.0, 0.1, 0.0125], [0.0, 0.02475, 0.0125]),
                            ([0.0, 0.0, 0.2], [0.0, 0.0, 0.025])):
            hit = p.rayTest(start, [0.0, 0.0, 0.0125], physicsClientId=world.client)[0]
            assert hit[0] == body and np.allclose(hit[3], face, atol=1e-7)
        visual = p.getVisualShapeData(body, physicsClientId=world.client)[0][3]
        assert np.allclose(visual, [0.10, 0.05, 0.025])
    with pytest.raises(ValueError, match="joint_clearance_m must be in"):
        BrickMaterial(joint_clearance_m=-0.001)


def test_a_sleeping_brick_wakes_when_touched():
    """Resting bricks sleep (PhysicsSettings.sleeping) but still answer a moving body: a brick
    slid into one at rest for 3 s pushes it along."""
    import pybullet as p

    with SimWorld(renderer="tiny") as world:
        resting = world.spawn_brick([0.0, 0.0, 0.0125], 0.0)
        world.step(240 * 3)
        before = world.pose(resting)[0]
        mover = world.spawn_brick([-0.2, 0.0, 0.0125], 0.0)
        p.resetBaseVelocity(mover, [1.5, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=world.client)
        world.step(240)
        assert world.pose(resting)[0][0] - before[0] > 0.005


def test_the_simulated_pads_are_the_hands_model():
    """The flat pads in the URDF come from the gripper model: the Panda hand's are the measured
    21 x 14 x 36 mm boxes, and another pad size changes the URDF (and the sweep) alike."""
    from dataclasses import replace

    from workbench.sim.panda import panda_urdf

    with open(panda_urdf(PANDA_HAND)) as handle:
        text = handle.read()
    assert text.count('<origin rpy="0 0 0" xyz="0 0.007 0.036"/>') == 1
    assert text.count('<origin rpy="0 0 3.14159265359" xyz="0 -0.007 0.036"/>') == 1
    assert text.count('<box size="0.021 0.014 0.036"/>') == 2
    smaller = replace(PANDA_HAND, pad_size_m=(0.018, 0.012, 0.03))
    with open(panda_urdf(smaller)) as handle:
        text = handle.read()
    assert text.count('<box size="0.018 0.012 0.03"/>') == 2 and 'xyz="0 0.006 ' in text
    assert smaller.tool_boxes(0.03)[0, 3] * 2 == pytest.approx(0.012 + smaller.pad_margin_m)

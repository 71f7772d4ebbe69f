import numpy as np
import pytest

import workbench
from workbench.planning import PANDA_LIMITS, tool_quaternions_xyzw
from workbench.planning.layout import PANDA_TOP_DOWN_REACH
from workbench.sim.conveyor import Conveyor, ConveyorSpec
from workbench.sim.robot import IKError, PandaArm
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
    arm = PandaArm(world, base_xyz_m=(0.0, 0.0, 0.15))
    yield arm
    arm.close()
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

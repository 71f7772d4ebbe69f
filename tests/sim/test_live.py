"""The live feed: URDF link frames and moving bricks reach a viewer at the set rate."""

import numpy as np
import pytest

from workbench.sim.live import LiveFeed, box_bodies
from workbench.planning.panda import PANDA_ARM, PANDA_HAND
from workbench.sim.panda import PandaArm
from workbench.sim.world import SimWorld


class RecordingView:
    def __init__(self):
        self.calls = []

    def update(self, time_s, link_poses, brick_poses):
        self.calls.append((time_s, link_poses, brick_poses))


def test_feed_sends_link_frames_and_only_moving_bricks():
    with SimWorld() as world:
        arm = PandaArm(world, PANDA_ARM, PANDA_HAND, base_xyz_m=(0.2, -0.1, 0.15), base_yaw_rad=0.3)
        brick = world.spawn_brick((0.5, 0.0, 0.2), 0.0)  # falls to the ground, then rests
        view = RecordingView()
        feed = LiveFeed(world, view, arm.body, rate_hz=30.0)  # the ground is found static by itself
        assert world.ground in feed.static and brick not in feed.static
        world.step(int(2.0 / world.dt_s))
        times = [c[0] for c in view.calls]
        assert len(times) == pytest.approx(60, abs=2)  # 2 s at 30 Hz
        assert np.all(np.diff(times) >= 1 / 30 - 1e-9)
        links = view.calls[-1][1]
        assert {"panda_link0", "panda_link7", "panda_hand", "panda_leftfinger"} <= set(links)
        # The base's URDF frame, not its inertial frame, sits at the requested base pose.
        assert np.allclose(links["panda_link0"][:3, 3], (0.2, -0.1, 0.15), atol=1e-6)
        assert np.allclose(links["panda_link0"][:3, 0], (np.cos(0.3), np.sin(0.3), 0), atol=1e-6)
        moved = [c[2] for c in view.calls if brick in c[2]]
        assert 3 <= len(moved) < 30  # sent while falling, not once at rest
        assert brick not in view.calls[-1][2]
        assert feed.wall_time_s > 0


def test_box_bodies_reads_the_belt_shape():
    import pybullet as p

    with SimWorld() as world:
        shape = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.5, 0.1, 0.02], rgbaColor=[0.2, 0.2, 0.2, 1],
                                    physicsClientId=world.client)
        body = p.createMultiBody(0, -1, shape, basePosition=[1, 2, 0.3], physicsClientId=world.client)
        ((name, size, pose, rgb),) = box_bodies(world, [body])
        assert size == pytest.approx((1.0, 0.2, 0.04))
        assert np.allclose(pose[:3, 3], (1, 2, 0.3)) and rgb == 0x333333

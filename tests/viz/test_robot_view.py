"""The build view: URDF visuals, throttled live updates, a replayable recording."""

from pathlib import Path

import numpy as np
import pybullet_data

from workbench.viz.robot_view import BuildView, rpy_xyz_to_matrix, urdf_visuals
from workbench.viz.server import MeshcatServer

PANDA = Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf"


def test_rpy_matches_urdf_convention():
    # URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll).
    m = rpy_xyz_to_matrix((np.pi / 2, 0, 0), (1, 2, 3))
    assert np.allclose(m[:3, :3] @ [0, 1, 0], [0, 0, 1]) and np.allclose(m[:3, 3], [1, 2, 3])
    m = rpy_xyz_to_matrix((0, 0, np.pi / 2), (0, 0, 0))
    assert np.allclose(m[:3, :3] @ [1, 0, 0], [0, 1, 0])


def test_panda_urdf_visuals_resolve_to_mesh_files():
    visuals = urdf_visuals(PANDA)
    links = {v.link for v in visuals}
    assert {"panda_link0", "panda_link7", "panda_hand", "panda_leftfinger"} <= links
    assert all(v.mesh_path.exists() for v in visuals)


def test_live_updates_are_throttled_and_every_frame_recorded(fake_vis):
    view = BuildView(fake_vis, PANDA, (0.1, 0.05, 0.025), max_live_hz=1e-6, record_fps=10)
    for k in range(50):  # 5 simulated seconds at 10 Hz
        view.update(0.1 * k, {"panda_link1": np.eye(4)}, {3: np.eye(4)} if k % 10 == 0 else None)
    assert view.live_sends == 1  # the first; the rest waited for the (tiny) rate
    assert len(view.frames) == 50
    view.update(5.0, {"panda_link1": np.eye(4)}, force=True)
    assert view.live_sends == 2
    sent = [p for kind, p, _ in fake_vis.log if kind == "set_transform"]
    assert "build/robot/panda_link1" in sent and "build/bricks/3" in sent


def test_robot_loads_and_recording_replays_in_meshcat():
    with MeshcatServer() as server:
        vis = server.visualizer()
        view = BuildView(vis, PANDA, (0.1, 0.05, 0.025), record_fps=10).load_robot()
        view.add_box("belt", (1.0, 0.2, 0.02), np.eye(4))
        for k in range(20):
            pose = np.eye(4)
            pose[0, 3] = 0.01 * k
            view.update(0.1 * k, {"panda_link0": np.eye(4), "panda_hand": pose}, {0: pose}, force=True)
        assert view.send_recording() == 20
        assert len(vis.static_html()) > 100_000  # the robot meshes are in the scene

"""numpy kinematics of a URDF chain: parsing, FK known answers, Jacobian, IK."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.planning.panda import PANDA_LIMITS
from workbench.planning.kinematics import IKError, chain_from_urdf, rotation_vector, solve_ik, yaw_base2world

TWO_LINK = """<robot name="planar">
  <link name="base"/><link name="upper"/><link name="fore"/><link name="tip"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="wrist" type="fixed"><parent link="fore"/><child link="tip"/>
    <origin xyz="0.3 0 0" rpy="0 0 1.5707963267948966"/></joint>
</robot>"""


def _panda_chain():
    import os

    import pybullet_data

    with open(os.path.join(pybullet_data.getDataPath(), "franka_panda", "panda.urdf")) as handle:
        return chain_from_urdf(handle.read(), "panda_grasptarget")


def test_planar_arm_known_answers():
    chain = chain_from_urdf(TWO_LINK, "tip")
    assert chain.names == ("shoulder", "elbow") and chain.dof == 2
    T = chain.fk([0.0, 0.0])
    assert np.allclose(T[:3, 3], [0.8, 0.0, 0.1])
    assert np.allclose(T[:3, 0], [0.0, 1.0, 0.0])  # the fixed joint's quarter turn
    T = chain.fk([np.pi / 2, -np.pi / 2])
    assert np.allclose(T[:3, 3], [0.3, 0.5, 0.1])
    batch = chain.fk(np.array([[0.0, 0.0], [np.pi / 2, -np.pi / 2]]))
    assert batch.shape == (2, 4, 4) and np.allclose(batch[1], T)


def test_panda_home_reach_and_chain():
    chain = _panda_chain()
    assert chain.names == tuple(f"panda_joint{k}" for k in range(1, 8))
    # all joints at zero: the arm points straight up; flange 0.107 m and the tool 0.105 m more
    T = chain.fk(np.zeros(7))
    assert np.allclose(T[:3, 3], [0.088, 0.0, 0.333 + 0.316 + 0.384 - 0.107 - 0.105], atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-2.8, 2.8), min_size=7, max_size=7))
def test_jacobian_matches_differenced_fk(q):
    chain = _panda_chain()
    q = np.clip(np.array(q), PANDA_LIMITS.q_min_rad, PANDA_LIMITS.q_max_rad)
    J, tip = chain.jacobian(q)
    h = 1e-7
    for j in range(7):
        dq = q.copy()
        dq[j] += h
        moved = chain.fk(dq)
        assert np.allclose((moved[:3, 3] - tip[:3, 3]) / h, J[:3, j], atol=1e-5)
        assert np.allclose(rotation_vector(moved[:3, :3] @ tip[:3, :3].T) / h, J[3:, j], atol=1e-5)


@settings(max_examples=25, deadline=None)
@given(st.floats(0.35, 0.7), st.floats(-1.4, 1.4), st.floats(0.0, 0.4), st.floats(-1.0, 1.0), st.floats(-np.pi, np.pi))
def test_ik_reaches_top_down_poses_on_a_turned_base(radius_m, azimuth_rad, z_m, yaw_rel_rad, base_yaw_rad):
    chain = _panda_chain()
    base2world = yaw_base2world([0.2, -0.1, 0.15], base_yaw_rad)
    local = np.array([radius_m * np.cos(azimuth_rad), radius_m * np.sin(azimuth_rad), z_m - 0.15])
    target = base2world[:3, :3] @ local + base2world[:3, 3]
    yaw = base_yaw_rad + azimuth_rad + yaw_rel_rad
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])  # tool z down, x along yaw
    seed = np.array([azimuth_rad, -0.5, 0.0, -2.2, 0.0, 1.7, np.pi / 4 - yaw_rel_rad])
    seed = np.clip(seed, PANDA_LIMITS.q_min_rad, PANDA_LIMITS.q_max_rad)
    q = solve_ik(chain, base2world, target, R, seed, PANDA_LIMITS, seed)
    assert PANDA_LIMITS.within_position(q)
    T = base2world @ chain.fk(q)
    assert np.linalg.norm(T[:3, 3] - target) < 1e-5
    assert np.linalg.norm(rotation_vector(R @ T[:3, :3].T)) < np.deg2rad(0.01)


def test_ik_out_of_reach_raises():
    chain = _panda_chain()
    R = np.diag([1.0, -1.0, -1.0])
    with pytest.raises(IKError, match="did not converge"):
        solve_ik(chain, np.eye(4), [1.5, 0.0, 0.2], R, PANDA_LIMITS.q_min_rad * 0 + 0.1, PANDA_LIMITS, np.zeros(7))


def test_bad_chains_and_inputs_are_errors():
    with pytest.raises(ValueError, match="tip_link 'nowhere'"):
        chain_from_urdf(TWO_LINK, "nowhere")
    with pytest.raises(ValueError, match="does not descend"):
        chain_from_urdf(TWO_LINK, "tip", root_link="elsewhere")
    prismatic = TWO_LINK.replace('name="elbow" type="revolute"', 'name="elbow" type="prismatic"')
    with pytest.raises(ValueError, match="elbow.*prismatic"):
        chain_from_urdf(prismatic, "tip")
    with pytest.raises(ValueError, match="q_rad must have 2"):
        chain_from_urdf(TWO_LINK, "tip").fk([0.0, 0.0, 0.0])


def test_joint_axes_other_than_z():
    """An elbow about y (and one about -x) turns the tip as a rotation about that axis does."""
    for axis, expected in (("0 1 0", [0.5, 0.0, 0.1 - 0.3]), ("-1 0 0", [0.8, 0.0, 0.1])):
        chain = chain_from_urdf(TWO_LINK.replace('<axis xyz="0 0 1"/></joint>\n  <joint name="wrist"',
                                                 f'<axis xyz="{axis}"/></joint>\n  <joint name="wrist"'), "tip")
        assert np.allclose(chain.fk([0.0, np.pi / 2])[:3, 3], expected)

"""The Franka Panda with its parallel-jaw hand, a friction grasp and accurate IK.

The arm is the pybullet_data Panda. Kinematics run in numpy on the URDF's chain
(``planning.kinematics``), so solving never touches the simulated arm: IK is iterated from the
last solution until the tool pose is within 10 um and 0.01 deg.
The tool centre point is the URDF's ``panda_grasptarget`` frame, 0.105 m below the hand; its
orientation is ``planning.tool_quaternions_xyzw`` (tool z down, fingers moving along tool y).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from workbench.planning import PANDA_LIMITS, JointLimits
from workbench.planning.cartesian import tool_rotation_matrix
from workbench.planning.kinematics import IKError, chain_from_urdf, solve_ik, yaw_base2world

from ._pybullet import p, pybullet_data

__all__ = ["GripperSettings", "PandaArm", "IKError", "PANDA_HOME_RAD"]

ARM_JOINTS = list(range(7))
FINGER_JOINTS = [9, 10]
TCP_LINK = 11
TCP_LINK_NAME = "panda_grasptarget"
PANDA_HOME_RAD = np.array([0.0, -0.5, 0.0, -2.2, 0.0, 1.7, np.pi / 4])
_MAX_TORQUE_NM = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]


_URDF_VARIANTS: dict = {}


def panda_urdf(flat_pads: bool = True, coarse_visuals: bool = False) -> str:
    """Path of pybullet_data's panda.urdf, or of a copy with these changes:

    flat_pads: the finger collision shapes become flat boxes. The shipped finger collision mesh
    touches a brick at a point or two near one edge of the pad, and the two fingers are mirror
    images, so squeezing makes a couple that turns the brick in the hand (measured: 0.3 to
    0.9 deg at 40 N, worse at 100 N). Flat 21 x 14 x 36 mm pads, centred on the finger, press
    evenly.
    coarse_visuals: every link is drawn with its collision mesh. Headless, the depth camera is
    the only thing that draws the arm, and the detailed meshes (about 10 MB of OBJ) cost it
    more than the rest of the scene; the camera is kept clear of the arm anyway.
    Links, joints and limits are never changed.
    """
    data = pybullet_data.getDataPath()
    shipped = os.path.join(data, "franka_panda", "panda.urdf")
    key = (bool(flat_pads), bool(coarse_visuals))
    if key == (False, False):
        return shipped
    if key in _URDF_VARIANTS:
        return _URDF_VARIANTS[key]
    import tempfile

    with open(shipped) as handle:
        text = handle.read()
    if flat_pads:
        mesh = '<mesh filename="package://meshes/collision/finger.obj"/>'
        left = '<collision>\n      <geometry>\n        ' + mesh
        right = '<collision>\n      <origin rpy="0 0 3.14159265359" xyz="0 0 0"/>\n      <geometry>\n        ' + mesh
        if text.count(left) != 1 or text.count(right) != 1:
            raise RuntimeError("unexpected panda.urdf layout; cannot replace the finger pads")
        text = text.replace(left, '<collision>\n      <origin rpy="0 0 0" xyz="0 0.007 0.036"/>\n      <geometry>\n'
                            '        <box size="0.021 0.014 0.036"/>')
        text = text.replace(right, '<collision>\n      <origin rpy="0 0 3.14159265359" xyz="0 -0.007 0.036"/>\n'
                            '      <geometry>\n        <box size="0.021 0.014 0.036"/>')
    if coarse_visuals:
        if text.count("package://meshes/visual/") < 8:
            raise RuntimeError("unexpected panda.urdf layout; cannot replace the visual meshes")
        text = text.replace("package://meshes/visual/", "package://meshes/collision/")
    text = text.replace("package://meshes/", os.path.join(data, "franka_panda", "meshes") + "/")
    if "directory" not in _URDF_VARIANTS:
        _URDF_VARIANTS["directory"] = tempfile.mkdtemp(prefix="workbench-panda-")
    path = os.path.join(_URDF_VARIANTS["directory"], f"panda_pads{int(flat_pads)}_coarse{int(coarse_visuals)}.urdf")
    with open(path, "w") as handle:
        handle.write(text)
    _URDF_VARIANTS[key] = path
    return path


@dataclass(frozen=True)
class GripperSettings:
    """Finger contact and force settings of the friction grasp (docs/simulation.md).

    force_n: squeeze per finger; the fingers are coupled by a gear constraint so the brick is
    held centred; spinning friction stops a long brick pivoting between the finger pads.
    """

    force_n: float = 40.0
    lateral_friction: float = 1.0
    spinning_friction: float = 0.05
    finger_speed_m_s: float = 0.2
    open_clearance_m: float = 0.006
    flat_pads: bool = True
    # the URDF's finger contacts are soft (30 kN/m): the brick then rocks about the vertical
    # between the pads when the wrist turns (0.3 to 0.9 deg); 300 kN/m holds it within 0.1 deg
    contact_stiffness_n_m: float = 3e5
    contact_damping: float = 300.0


class PandaArm:
    """A Panda in ``world`` with its base at ``base_xyz_m`` (facing world +x, rotated by
    ``base_yaw_rad``)."""

    def __init__(
        self,
        world,
        base_xyz_m=(0.0, 0.0, 0.0),
        base_yaw_rad: float = 0.0,
        gripper: GripperSettings = GripperSettings(),
        limits: JointLimits = PANDA_LIMITS,
        home_rad=PANDA_HOME_RAD,
    ):
        self.world = world
        self.client = world.client
        self.gripper = gripper
        self.limits = limits
        self.base_xyz_m = np.asarray(base_xyz_m, dtype=float)
        self.base_yaw_rad = float(base_yaw_rad)
        self.home_rad = np.asarray(home_rad, dtype=float)
        orientation = p.getQuaternionFromEuler([0, 0, self.base_yaw_rad])
        # no self-collision: motions are planned, and testing the links against each other
        # every step costs more than all the bricks
        urdf = panda_urdf(gripper.flat_pads, coarse_visuals=not world.gui)
        self.body = p.loadURDF(urdf, self.base_xyz_m.tolist(), orientation, useFixedBase=True,
                               physicsClientId=self.client)
        with open(urdf) as handle:
            self.chain = chain_from_urdf(handle.read(), TCP_LINK_NAME)
        self.base2world = yaw_base2world(self.base_xyz_m, self.base_yaw_rad)
        for j in FINGER_JOINTS:
            p.changeDynamics(
                self.body, j, lateralFriction=gripper.lateral_friction, spinningFriction=gripper.spinning_friction,
                frictionAnchor=True, contactStiffness=gripper.contact_stiffness_n_m,
                contactDamping=gripper.contact_damping, physicsClientId=self.client,
            )
        gear = p.createConstraint(
            self.body, FINGER_JOINTS[0], self.body, FINGER_JOINTS[1], p.JOINT_GEAR, [1, 0, 0], [0, 0, 0], [0, 0, 0],
            physicsClientId=self.client,
        )
        p.changeConstraint(gear, gearRatio=-1, erp=0.1, maxForce=50, physicsClientId=self.client)
        self.finger_target_m = 0.04
        s = world.settings
        self._gains = ([s.arm_position_gain] * 7, [s.arm_velocity_gain] * 7)
        self.reset(self.home_rad, 0.04)

    # -- state ----------------------------------------------------------------------------
    def reset(self, q_rad, finger_m: float = 0.04):
        """Teleport the arm (used only at start-up)."""
        for j, q in zip(ARM_JOINTS, q_rad):
            p.resetJointState(self.body, j, float(q), physicsClientId=self.client)
        for j in FINGER_JOINTS:
            p.resetJointState(self.body, j, float(finger_m), physicsClientId=self.client)
        self.command(np.asarray(q_rad, dtype=float), np.zeros(7))
        self.set_fingers(finger_m)

    def joint_positions_rad(self) -> np.ndarray:
        states = p.getJointStates(self.body, ARM_JOINTS, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def finger_positions_m(self) -> np.ndarray:
        states = p.getJointStates(self.body, FINGER_JOINTS, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def finger_speeds_m_s(self) -> np.ndarray:
        states = p.getJointStates(self.body, FINGER_JOINTS, physicsClientId=self.client)
        return np.array([s[1] for s in states])

    def tcp_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,), quaternion xyzw (4,)) of the simulated arm's tool centre point."""
        state = p.getLinkState(self.body, TCP_LINK, computeForwardKinematics=True, physicsClientId=self.client)
        return np.asarray(state[4]), np.asarray(state[5])

    # -- commands -------------------------------------------------------------------------
    def command(self, q_rad, qd_rad_s):
        """Servo the arm joints to q with velocity feed-forward qd (one physics step's set-point)."""
        q = np.asarray(q_rad, dtype=float)
        p.setJointMotorControlArray(
            self.body, ARM_JOINTS, p.POSITION_CONTROL, targetPositions=q.tolist(),
            targetVelocities=np.asarray(qd_rad_s, dtype=float).tolist(), forces=_MAX_TORQUE_NM,
            positionGains=self._gains[0], velocityGains=self._gains[1], physicsClientId=self.client,
        )
        self.q_rad = q

    def set_fingers(self, opening_per_finger_m: float, force_n: float | None = None):
        """Drive both fingers towards an opening (per finger, 0 to 0.04 m) with a force limit."""
        self.finger_target_m = float(np.clip(opening_per_finger_m, 0.0, 0.04))
        force = self.gripper.force_n if force_n is None else force_n
        for j in FINGER_JOINTS:
            p.setJointMotorControl2(
                self.body, j, p.POSITION_CONTROL, targetPosition=self.finger_target_m, force=force,
                maxVelocity=self.gripper.finger_speed_m_s, physicsClientId=self.client,
            )

    def finger_contacts(self, body: int) -> int:
        """Number of finger pads touching ``body`` (0, 1 or 2)."""
        return sum(1 for j in FINGER_JOINTS if self.world.contacts(self.body, body, link=j))

    # -- the grasp constraint -------------------------------------------------------------
    def hold(self, body: int, max_force_n: float) -> int:
        """Fix ``body`` to the tool at its present pose in the hand (a constraint that can pull
        with at most max_force_n); returns the constraint id. See ``sim.grasp_hold``."""
        # a constraint's parent frame is relative to the link's centre of mass, not its URDF frame
        state = p.getLinkState(self.body, TCP_LINK, computeForwardKinematics=True, physicsClientId=self.client)
        com, tq = np.asarray(state[0]), np.asarray(state[1])
        position, quaternion = self.world.pose(body)
        tool2world = Rotation.from_quat(tq)
        rel_position = tool2world.inv().apply(position - com)
        rel_quaternion = (tool2world.inv() * Rotation.from_quat(quaternion)).as_quat()
        constraint = p.createConstraint(
            self.body, TCP_LINK, body, -1, p.JOINT_FIXED, [0, 0, 0], rel_position.tolist(), [0, 0, 0],
            parentFrameOrientation=rel_quaternion.tolist(), physicsClientId=self.client,
        )
        p.changeConstraint(constraint, maxForce=float(max_force_n), physicsClientId=self.client)
        return constraint

    def let_go(self, constraint: int):
        """Remove a grasp constraint made by ``hold``."""
        p.removeConstraint(constraint, physicsClientId=self.client)

    # -- kinematics -----------------------------------------------------------------------
    def fk(self, q_rad) -> tuple[np.ndarray, np.ndarray]:
        """Tool pose at q: (position (3,), quaternion xyzw (4,)), world frame."""
        T = self.tool_poses(q_rad)
        return T[:3, 3], Rotation.from_matrix(T[:3, :3]).as_quat()

    def tool_poses(self, q_rad) -> np.ndarray:
        """Tool frames at configurations: (..., 7) -> (..., 4, 4), world frame."""
        return self.base2world @ self.chain.fk(q_rad)

    def ik(
        self,
        position_m,
        yaw_rad: float,
        q_seed_rad=None,
        tolerance_m: float = 1e-5,
        tolerance_rad: float = np.deg2rad(0.01),
        max_iterations: int = 100,
    ) -> np.ndarray:
        """Joint angles (7,) putting the tool at position_m pointing down with the given yaw.

        ``planning.kinematics.solve_ik`` from q_seed_rad (default: the home pose), so the
        solution stays on the seed's branch; the redundancy is resolved towards the home posture
        (elbow up, upper arm leaning out) with the base and wrist joints of the seed (the middle
        of the ranges would put joint 2 at 0, where joints 1 and 3 line up). PyBullet's own
        null-space IK is not used: from a far seed it lands on twisted branches. Raises IKError
        when the pose is out of reach or only reachable outside the published joint limits.
        """
        q_seed = np.array(self.home_rad if q_seed_rad is None else q_seed_rad, dtype=float)
        rest = self.home_rad.copy()
        rest[[0, 6]] = q_seed[[0, 6]]
        R_target = tool_rotation_matrix(float(yaw_rad))
        return solve_ik(self.chain, self.base2world, position_m, R_target, q_seed, self.limits, rest,
                        tolerance_m=tolerance_m, tolerance_rad=tolerance_rad, max_iterations=max_iterations)

    def ik_path(self, positions_m, yaw_rad, q_seed_rad, max_joint_step_rad: float = 0.25) -> np.ndarray:
        """IK of every waypoint of a Cartesian path, each seeded by the previous one:
        (N, 3), (N,) -> (N, 7). Raises IKError if the arm would have to jump between branches."""
        q = np.asarray(q_seed_rad, dtype=float)
        out = np.empty((len(positions_m), 7))
        for i, (position, yaw) in enumerate(zip(positions_m, yaw_rad)):
            q_next = self.ik(position, yaw, q)
            if i > 0 and np.max(np.abs(q_next - q)) > max_joint_step_rad:
                raise IKError("the path crosses a singularity or a branch change")
            out[i] = q = q_next
        return out

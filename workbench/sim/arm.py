"""An arm with a parallel-jaw hand in a ``SimWorld``: the interface the cell, the motion
planner and the task use, whichever arm it is.

Kinematics run in numpy on the URDF's chain (``planning.kinematics``), so solving never
touches the simulated arm: IK is iterated from the last solution until the tool pose is within
10 um and 0.01 deg. The tool centre point is the URDF's tool link; its orientation is
``planning.tool_quaternions_xyzw`` (tool z down, fingers moving along tool y).

An arm is a subclass (one per arm, registered in ``sim.arms``) that names its URDF and its
parts: ``arm_joints``, ``finger_joints``, ``tcp_link`` (indices; or ``arm_joint_names`` and
``finger_joint_names``, found in the loaded URDF with the tcp link by ``tcp_link_name``),
``max_torque_nm`` (one per arm joint), ``urdf(gripper, coarse_visuals)`` (the path of the URDF
to load, its pads built from the gripper model), ``viewer_urdf()`` (the URDF whose meshes the
viewers draw) and ``couple_fingers()`` (whatever keeps the fingers moving together).
"""

from __future__ import annotations

import os

import numpy as np
from scipy.spatial.transform import Rotation

from workbench.planning.arm_model import ArmModel
from workbench.planning.cartesian import tool_rotation_matrix
from workbench.planning.gripper import GripperModel
from workbench.planning.kinematics import IKError, chain_from_urdf, solve_ik, yaw_base2world

from ._pybullet import p

__all__ = ["SimulatedArm", "IKError", "urdf_variant"]

_VARIANT_DIRECTORY: list = []  # this process's folder of generated URDFs, made on first use


def urdf_variant(variants: dict, key, stem: str, make) -> str:
    """The path of a generated URDF: ``make()``'s text, written once per ``key`` (into
    ``variants``, the arm module's cache) in a temporary folder of this process."""
    if key not in variants:
        import tempfile

        if not _VARIANT_DIRECTORY:
            _VARIANT_DIRECTORY.append(tempfile.mkdtemp(prefix="workbench-arm-"))
        path = os.path.join(_VARIANT_DIRECTORY[0], f"{stem}_{len(variants)}.urdf")
        with open(path, "w") as handle:
            handle.write(make())
        variants[key] = path
    return variants[key]


class SimulatedArm:
    """The arm ``model`` with the hand ``gripper`` in ``world``, its base at ``base_xyz_m``
    (facing world +x, rotated by ``base_yaw_rad``)."""

    arm_joints: tuple
    finger_joints: tuple
    tcp_link: int
    tcp_link_name: str
    max_torque_nm: tuple

    def __init__(self, world, model: ArmModel, gripper: GripperModel, base_xyz_m=(0.0, 0.0, 0.0),
                 base_yaw_rad: float = 0.0):
        self.world = world
        self.client = world.client
        self.model = model
        self.gripper = gripper
        self.limits = model.limits
        self.base_xyz_m = np.asarray(base_xyz_m, dtype=float)
        self.base_yaw_rad = float(base_yaw_rad)
        self.home_rad = np.asarray(model.home_rad, dtype=float)
        orientation = p.getQuaternionFromEuler([0, 0, self.base_yaw_rad])
        # no self-collision: motions are planned, and testing the links against each other
        # every step costs more than all the bricks
        urdf = self.urdf(gripper, coarse_visuals=not world.gui)
        self.body = p.loadURDF(urdf, self.base_xyz_m.tolist(), orientation, useFixedBase=True,
                               physicsClientId=self.client)
        if getattr(self, "arm_joint_names", None):
            self._find_joints()
        self.dof = len(self.arm_joints)
        self.mount_links = self._links_fixed_to_base()
        with open(urdf) as handle:
            self.chain = chain_from_urdf(handle.read(), self.tcp_link_name)
        self.base2world = yaw_base2world(self.base_xyz_m, self.base_yaw_rad)
        for j in self.finger_joints:
            p.changeDynamics(
                self.body, j, lateralFriction=gripper.lateral_friction, spinningFriction=gripper.spinning_friction,
                frictionAnchor=True, contactStiffness=gripper.contact_stiffness_n_m,
                contactDamping=gripper.contact_damping, physicsClientId=self.client,
            )
        self.couple_fingers()
        self.finger_target_m = gripper.max_finger_m
        s = world.settings
        self._gains = ([s.arm_position_gain] * self.dof, [s.arm_velocity_gain] * self.dof)
        self.reset(self.home_rad, gripper.max_finger_m)

    def controller_program(self, rows, keyframes: dict) -> str | None:
        """The build as the arm's own controller's program (``program.script`` of the run), or
        None where the trajectory log is the program (``trajectories.csv``)."""
        return None

    def _find_joints(self) -> None:
        """The indices of ``arm_joint_names``, ``finger_joint_names`` and the tcp link."""
        info = [p.getJointInfo(self.body, j, physicsClientId=self.client)
                for j in range(p.getNumJoints(self.body, physicsClientId=self.client))]
        joints = {i[1].decode(): i[0] for i in info}
        links = {i[12].decode(): i[0] for i in info}
        missing = [n for n in (*self.arm_joint_names, *self.finger_joint_names) if n not in joints]
        if missing or self.tcp_link_name not in links:
            raise RuntimeError(f"the arm's URDF lacks {missing or self.tcp_link_name}")
        self.arm_joints = tuple(joints[n] for n in self.arm_joint_names)
        self.finger_joints = tuple(joints[n] for n in self.finger_joint_names)
        self.tcp_link = links[self.tcp_link_name]

    def _links_fixed_to_base(self) -> frozenset:
        """The base (-1) and the links joined to it by fixed joints only: they stand on the
        mount (touching the pedestal is how the arm stands), the others move."""
        info = [p.getJointInfo(self.body, j, physicsClientId=self.client)
                for j in range(p.getNumJoints(self.body, physicsClientId=self.client))]
        fixed = {-1}
        for i in info:  # a joint's parent link has a lower index than its child
            if i[2] == p.JOINT_FIXED and i[16] in fixed:
                fixed.add(i[0])
        return frozenset(fixed)

    def clearance_at_m(self, q_rad, other: int, max_m: float = 0.1) -> float:
        """The least distance (m) of the arm's moving links (all but ``mount_links``) from body
        ``other`` were the arm at configuration q_rad (negative: they would overlap; inf:
        farther than max_m). The arm is put back where it was, at the same joint speeds."""
        states = p.getJointStates(self.body, self.arm_joints, physicsClientId=self.client)
        try:
            for j, q in zip(self.arm_joints, q_rad):
                p.resetJointState(self.body, j, float(q), physicsClientId=self.client)
            return self.world.clearance_m(self.body, other, max_m, self.mount_links)
        finally:
            for j, (q, qd, *_) in zip(self.arm_joints, states):
                p.resetJointState(self.body, j, q, qd, physicsClientId=self.client)

    # -- state ----------------------------------------------------------------------------
    def reset(self, q_rad, finger_m: float):
        """Teleport the arm and open each finger to finger_m (used only at start-up)."""
        for j, q in zip(self.arm_joints, q_rad):
            p.resetJointState(self.body, j, float(q), physicsClientId=self.client)
        for j in self.finger_joints:
            p.resetJointState(self.body, j, float(finger_m), physicsClientId=self.client)
        self.command(np.asarray(q_rad, dtype=float), np.zeros(self.dof))
        self.set_fingers(finger_m)

    def joint_positions_rad(self) -> np.ndarray:
        states = p.getJointStates(self.body, self.arm_joints, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def finger_positions_m(self) -> np.ndarray:
        states = p.getJointStates(self.body, self.finger_joints, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def finger_speeds_m_s(self) -> np.ndarray:
        states = p.getJointStates(self.body, self.finger_joints, physicsClientId=self.client)
        return np.array([s[1] for s in states])

    def tcp_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,), quaternion xyzw (4,)) of the simulated arm's tool centre point."""
        state = p.getLinkState(self.body, self.tcp_link, computeForwardKinematics=True, physicsClientId=self.client)
        return np.asarray(state[4]), np.asarray(state[5])

    # -- commands -------------------------------------------------------------------------
    def command(self, q_rad, qd_rad_s):
        """Servo the arm joints to q with velocity feed-forward qd (one physics step's set-point)."""
        q = np.asarray(q_rad, dtype=float)
        p.setJointMotorControlArray(
            self.body, self.arm_joints, p.POSITION_CONTROL, targetPositions=q.tolist(),
            targetVelocities=np.asarray(qd_rad_s, dtype=float).tolist(), forces=list(self.max_torque_nm),
            positionGains=self._gains[0], velocityGains=self._gains[1], physicsClientId=self.client,
        )
        self.q_rad = q

    def set_fingers(self, opening_per_finger_m: float, force_n: float | None = None):
        """Drive the fingers towards an opening (per finger, 0 to ``gripper.max_finger_m``)
        with a force limit (default the gripper's squeeze)."""
        self.finger_target_m = float(np.clip(opening_per_finger_m, 0.0, self.gripper.max_finger_m))
        force = self.gripper.force_n if force_n is None else force_n
        for j in self.finger_joints:
            p.setJointMotorControl2(
                self.body, j, p.POSITION_CONTROL, targetPosition=self.finger_target_m, force=force,
                maxVelocity=self.gripper.finger_speed_m_s, physicsClientId=self.client,
            )

    def finger_contacts(self, body: int) -> int:
        """Number of finger pads touching ``body`` (0 to the number of fingers)."""
        return sum(1 for j in self.finger_joints if self.world.contacts(self.body, body, link=j))

    # -- the grasp constraint -------------------------------------------------------------
    def hold(self, body: int, max_force_n: float) -> int:
        """Fix ``body`` to the tool at its present pose in the hand (a constraint that can pull
        with at most max_force_n); returns the constraint id. See ``sim.grasp_hold``."""
        # a constraint's parent frame is relative to the link's centre of mass, not its URDF frame
        state = p.getLinkState(self.body, self.tcp_link, computeForwardKinematics=True, physicsClientId=self.client)
        com, tq = np.asarray(state[0]), np.asarray(state[1])
        position, quaternion = self.world.pose(body)
        tool2world = Rotation.from_quat(tq)
        rel_position = tool2world.inv().apply(position - com)
        rel_quaternion = (tool2world.inv() * Rotation.from_quat(quaternion)).as_quat()
        constraint = p.createConstraint(
            self.body, self.tcp_link, body, -1, p.JOINT_FIXED, [0, 0, 0], rel_position.tolist(), [0, 0, 0],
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
        """Tool frames at configurations: (..., n) -> (..., 4, 4), world frame."""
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
        """Joint angles (n,) putting the tool at position_m pointing down with the given yaw.

        ``planning.kinematics.solve_ik`` from q_seed_rad (default: the home pose), so the
        solution stays on the seed's branch; the redundancy is resolved towards the home posture
        with the base and last (wrist) joints of the seed (the middle of the ranges can line
        joints up). PyBullet's own null-space IK is not used: from a far seed it lands on
        twisted branches. Raises IKError when the pose is out of reach or only reachable outside
        the joint limits.
        """
        q_seed = np.array(self.home_rad if q_seed_rad is None else q_seed_rad, dtype=float)
        rest = self.home_rad.copy()
        rest[[0, -1]] = q_seed[[0, -1]]
        R_target = tool_rotation_matrix(float(yaw_rad))
        return solve_ik(self.chain, self.base2world, position_m, R_target, q_seed, self.limits, rest,
                        tolerance_m=tolerance_m, tolerance_rad=tolerance_rad, max_iterations=max_iterations)

    def ik_path(self, positions_m, yaw_rad, q_seed_rad, max_joint_step_rad: float = 0.25) -> np.ndarray:
        """IK of every waypoint of a Cartesian path, each seeded by the previous one:
        (N, 3), (N,) -> (N, n). Raises IKError if the arm would have to jump between branches."""
        q = np.asarray(q_seed_rad, dtype=float)
        out = np.empty((len(positions_m), self.dof))
        for i, (position, yaw) in enumerate(zip(positions_m, yaw_rad)):
            q_next = self.ik(position, yaw, q)
            if i > 0 and np.max(np.abs(q_next - q)) > max_joint_step_rad:
                raise IKError("the path crosses a singularity or a branch change")
            out[i] = q = q_next
        return out

"""Feed a viewer from a running simulation: robot link frames and brick poses at a set rate.

The viewer is any object with ``update(time_s, link_poses, brick_poses)`` taking plain 4x4
arrays (e.g. :class:`workbench.viz.robot_view.BuildView`); this module is the only side that
reads PyBullet, so the viewer stays simulator-free.
"""

from __future__ import annotations

import time

import numpy as np

from ._pybullet import p


def pose_matrix(position, quaternion_xyzw) -> np.ndarray:
    """(4, 4) transform from a position and a scalar-last quaternion."""
    m = np.eye(4)
    m[:3, :3] = np.asarray(p.getMatrixFromQuaternion(quaternion_xyzw)).reshape(3, 3)
    m[:3, 3] = position
    return m


class LiveFeed:
    """Samples the world every ``1 / rate_hz`` simulated seconds and sends the poses to ``view``.

    robot_body : the arm's body id; static_bodies : bodies never shown as bricks, besides every
    body that is static when the feed starts (ground, belt, pedestal: mass 0). Bricks are all
    other single-link bodies; a brick is sent when it moved more than ``min_move_m`` (or turned)
    since its last send, so a standing column costs nothing.
    """

    def __init__(self, world, view, robot_body: int, static_bodies=(), rate_hz: float = 30.0,
                 min_move_m: float = 2e-4):
        self.world, self.view, self.robot = world, view, robot_body
        self.client = world.client
        self.static = set(static_bodies) | {robot_body} | set(static_body_ids(world))
        self.period_s = 1.0 / rate_hz
        self.min_move_m = min_move_m
        self._next_t = -np.inf
        self._last_brick: dict[int, np.ndarray] = {}
        self.wall_time_s = 0.0
        c = self.client
        self._joints = list(range(p.getNumJoints(robot_body, physicsClientId=c)))
        self._names = [p.getJointInfo(robot_body, j, physicsClientId=c)[12].decode() for j in self._joints]
        base_name = p.getBodyInfo(robot_body, physicsClientId=c)[0].decode()
        # PyBullet reports the base's inertial frame; the URDF frame sits at its inverse offset.
        com_pos, com_orn = p.getBasePositionAndOrientation(robot_body, physicsClientId=c)
        local_pos, local_orn = p.getDynamicsInfo(robot_body, -1, physicsClientId=c)[3:5]
        inv_pos, inv_orn = p.invertTransform(local_pos, local_orn)
        pos, orn = p.multiplyTransforms(com_pos, com_orn, inv_pos, inv_orn)
        self._base = (base_name, pose_matrix(pos, orn))
        world.add_step_callback(self._on_step)

    def link_poses(self) -> dict[str, np.ndarray]:
        out = {self._base[0]: self._base[1]}
        states = p.getLinkStates(self.robot, self._joints, computeForwardKinematics=True, physicsClientId=self.client)
        for name, s in zip(self._names, states):
            out[name] = pose_matrix(s[4], s[5])
        return out

    def brick_poses(self) -> dict[int, np.ndarray]:
        out = {}
        c = self.client
        for i in range(p.getNumBodies(physicsClientId=c)):
            body = p.getBodyUniqueId(i, physicsClientId=c)
            if body in self.static or p.getNumJoints(body, physicsClientId=c) > 0:
                continue
            pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=c)
            m = pose_matrix(pos, orn)
            last = self._last_brick.get(body)
            if last is None or np.abs(m[:3, 3] - last[:3, 3]).max() > self.min_move_m or \
                    np.abs(m[:3, :3] - last[:3, :3]).max() > 1e-3:
                out[body] = m
                self._last_brick[body] = m
        return out

    def _on_step(self, world) -> None:
        t = world.sim_time_s
        if t < self._next_t:
            return
        self._next_t = t + self.period_s
        t0 = time.perf_counter()
        self.view.update(t, self.link_poses(), self.brick_poses())
        self.wall_time_s += time.perf_counter() - t0


def static_body_ids(world) -> list[int]:
    """Bodies of mass 0 without joints: the scenery (ground, belt, pedestal)."""
    c = world.client
    ids = [p.getBodyUniqueId(i, physicsClientId=c) for i in range(p.getNumBodies(physicsClientId=c))]
    return [b for b in ids if p.getNumJoints(b, physicsClientId=c) == 0 and p.getDynamicsInfo(b, -1, physicsClientId=c)[0] == 0]


def box_bodies(world, bodies) -> list[tuple[str, tuple[float, float, float], np.ndarray, int]]:
    """Static box-shaped bodies (belt, pedestal) as (name, size (3,), pose (4, 4), rgb int) for a viewer."""
    out = []
    for body in bodies:
        for shape in p.getVisualShapeData(body, physicsClientId=world.client):
            if shape[2] != p.GEOM_BOX:
                continue
            size = tuple(float(v) for v in shape[3])
            pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=world.client)
            # Visual frame offset within the body (shape[5], shape[6]) on top of the body pose.
            wpos, worn = p.multiplyTransforms(pos, orn, shape[5], shape[6])
            r, g, b = (int(round(255 * c)) for c in shape[7][:3])
            out.append((f"body{body}_{shape[1]}", size, pose_matrix(wpos, worn), (r << 16) + (g << 8) + b))
    return out

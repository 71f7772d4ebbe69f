"""A belt conveyor: bricks spawn at the belt start and ride at the belt speed until a ray
sensor across the belt at the pick station sees them; then the belt stops.

The belt is a static box; the motion of a brick riding on it is imposed each physics step
(velocity along the belt, friction holding it down), which is how a belt drives a load that
does not slip on it. Lateral offset and yaw at spawn are seeded.
"""

from __future__ import annotations

import numpy as np

from ._pybullet import p
from .belt import ConveyorSpec

__all__ = ["Conveyor"]


class Conveyor:
    """The belt body, its drive and the stop sensor, in a ``SimWorld``."""

    def __init__(self, world, spec: ConveyorSpec, seed: int = 0):
        self.world = world
        self.spec = spec
        self.rng = np.random.default_rng(seed)
        client = world.client
        u = spec.direction
        half_length = (spec.length_m + spec.overrun_m) / 2
        centre = np.asarray(spec.start_xy_m) + u * half_length
        half = [half_length, spec.width_m / 2, spec.top_z_m / 2]
        yaw = float(np.arctan2(u[1], u[0]))
        self.body = p.createMultiBody(
            0,
            p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client),
            p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[0.2, 0.2, 0.22, 1], physicsClientId=client),
            basePosition=[centre[0], centre[1], spec.top_z_m / 2],
            baseOrientation=p.getQuaternionFromEuler([0, 0, yaw]),
            physicsClientId=client,
        )
        p.changeDynamics(self.body, -1, lateralFriction=world.material.lateral_friction, physicsClientId=client)
        self.riding: int | None = None
        self.stopped = False
        # PyBullet reuses the ids of removed bodies, so bricks are told apart by a serial number
        self.serial = 0
        # the drive runs every physics step: its geometry is worked out once
        v = np.array([-u[1], u[0]])
        stop = np.asarray(spec.stop_xy_m, dtype=float)
        z = spec.top_z_m + 0.5 * world.material.dims_m[2]
        reach = v * (spec.width_m / 2 + 0.02)
        self._ray = ([*(stop - reach), z], [*(stop + reach), z])
        self._belt_velocity = (u * spec.speed_m_s).tolist()
        world.add_step_callback(self._drive)

    def spawn(self) -> int:
        """Drop a new brick at the belt start with a seeded random lateral offset and yaw."""
        spec = self.spec
        u = spec.direction
        v = np.array([-u[1], u[0]])
        length = self.world.material.dims_m[0]
        offset = self.rng.uniform(-spec.max_lateral_offset_m, spec.max_lateral_offset_m)
        yaw = np.arctan2(u[1], u[0]) + np.deg2rad(self.rng.uniform(-spec.max_yaw_deg, spec.max_yaw_deg))
        xy = np.asarray(spec.start_xy_m) + u * length + v * offset
        z = spec.top_z_m + self.world.material.dims_m[2] / 2 + 0.0005
        # a multibody: the grasp constraint holds it rigidly (``SimWorld.spawn_brick``)
        self.riding = self.world.spawn_brick([xy[0], xy[1], z], yaw, maximal_coordinates=False)
        self.stopped = False
        self.serial += 1
        return self.riding

    def sensor_blocked(self) -> bool:
        """True when the ray across the belt at the pick station hits the riding brick (the
        one just picked may still be in the beam while it is lifted away)."""
        hit = p.rayTest(*self._ray, physicsClientId=self.world.client)[0]
        return self.riding is not None and hit[0] == self.riding

    def _drive(self, world):
        if self.riding is None or self.stopped:
            return
        if self.sensor_blocked():
            self.stopped = True
            p.resetBaseVelocity(self.riding, [0, 0, 0], [0, 0, 0], physicsClientId=world.client)
            return
        velocity, _ = p.getBaseVelocity(self.riding, physicsClientId=world.client)
        vx, vy = self._belt_velocity
        p.resetBaseVelocity(self.riding, [vx, vy, velocity[2]], [0, 0, 0], physicsClientId=world.client)

    def release(self):
        """The brick on the belt has been picked: stop driving it."""
        self.riding = None
        self.stopped = False

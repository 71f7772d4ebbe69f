"""The simulation session: one PyBullet client, its physics settings, the ground and the bricks.

Everything else in ``workbench.sim`` takes a ``SimWorld`` and talks to PyBullet through its
``client`` id, so two worlds (or the kinematic copy the IK uses) never share state.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._pybullet import p, pybullet_data, quiet_c_output
from .physics import BrickMaterial, PhysicsSettings

__all__ = ["SimWorld"]


@dataclass
class SimWorld:
    """One PyBullet client with a ground plane; ``gui=True`` opens the viewer.

    Use as a context manager or call ``close()``; the client is connected in ``__post_init__``,
    never at import time.
    """

    settings: PhysicsSettings = field(default_factory=PhysicsSettings)
    material: BrickMaterial = field(default_factory=BrickMaterial)
    gui: bool = False
    renderer: str = "auto"

    def __post_init__(self):
        if self.renderer not in ("auto", "egl", "tiny"):
            raise ValueError("renderer must be 'auto', 'egl' or 'tiny'")
        self.client = p.connect(p.GUI if self.gui else p.DIRECT)
        if self.client < 0:
            raise RuntimeError("could not connect to PyBullet")
        # the EGL plugin only draws bodies created after it is loaded, so it comes first
        if self.renderer in ("auto", "egl") and not self.gui:
            with quiet_c_output():
                loaded = _load_egl(self.client)
            if not loaded and self.renderer == "egl":
                raise RuntimeError("the EGL renderer plugin could not be loaded")
            self.renderer = "egl" if loaded else "tiny"
            self._egl_plugin = _EGL_PLUGINS.pop(self.client, None)
        elif self.renderer == "auto":
            self.renderer = "tiny"
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self.client)
        p.setGravity(0, 0, -self.settings.gravity_m_s2, physicsClientId=self.client)
        p.setPhysicsEngineParameter(
            fixedTimeStep=self.settings.time_step_s,
            numSolverIterations=self.settings.solver_iterations,
            physicsClientId=self.client,
        )
        self.ground = p.loadURDF("plane.urdf", physicsClientId=self.client)
        p.changeDynamics(self.ground, -1, lateralFriction=self.material.lateral_friction, physicsClientId=self.client)
        self.sim_time_s = 0.0
        self.steps = 0
        self._egl_plugin = getattr(self, "_egl_plugin", None)
        self._brick_shapes = None
        self._step_callbacks = []

    # -- lifetime -------------------------------------------------------------------------
    def close(self):
        if self.client is not None and p.isConnected(self.client):
            with quiet_c_output():
                if self._egl_plugin is not None:
                    p.unloadPlugin(self._egl_plugin, physicsClientId=self.client)
                p.disconnect(self.client)
        self.client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- time -----------------------------------------------------------------------------
    @property
    def dt_s(self) -> float:
        return self.settings.time_step_s

    def add_step_callback(self, callback):
        """Call ``callback(world)`` before every physics step (the belt drive uses this)."""
        self._step_callbacks.append(callback)

    def step(self, n: int = 1):
        for _ in range(int(n)):
            for callback in self._step_callbacks:
                callback(self)
            p.stepSimulation(physicsClientId=self.client)
            self.steps += 1
            self.sim_time_s = self.steps * self.settings.time_step_s

    # -- bricks ---------------------------------------------------------------------------
    def spawn_brick(self, position_m, yaw_rad: float, rgba=(0.72, 0.33, 0.22, 1.0), quaternion_xyzw=None,
                    static: bool = False, maximal_coordinates: bool = True) -> int:
        """A brick centred at position_m (3,), long axis along yaw (or oriented by a quaternion);
        dynamic unless ``static``. maximal_coordinates: a plain rigid body (cheaper to step)
        rather than a one-link multibody; a brick the hand will hold by a grasp constraint must
        be a multibody (Bullet's constraints from the arm to a rigid body are soft: a hanging
        brick sags 0.85 mm, to a multibody none). Returns its body id."""
        half = np.asarray(self.material.dims_m, dtype=float) / 2
        shrink = np.array([1.0, 1.0, 0.0]) * self.material.joint_clearance_m / 2
        collision = p.createCollisionShape(p.GEOM_BOX, halfExtents=(half - shrink).tolist(), physicsClientId=self.client)
        visual = p.createVisualShape(p.GEOM_BOX, halfExtents=half.tolist(), rgbaColor=rgba, physicsClientId=self.client)
        orientation = quaternion_xyzw if quaternion_xyzw is not None else p.getQuaternionFromEuler([0, 0, float(yaw_rad)])
        body = p.createMultiBody(
            baseMass=0.0 if static else self.material.mass_kg,
            baseCollisionShapeIndex=collision,
            baseVisualShapeIndex=visual,
            basePosition=list(map(float, position_m)),
            baseOrientation=list(map(float, orientation)),
            # a brick is one rigid body: in maximal coordinates the solver treats it as such
            # instead of as a one-link multibody, and a step with a column of them costs about
            # a third less (docs/simulation.md)
            useMaximalCoordinates=bool(maximal_coordinates),
            physicsClientId=self.client,
        )
        p.changeDynamics(
            body,
            -1,
            lateralFriction=self.material.lateral_friction,
            spinningFriction=self.material.spinning_friction,
            rollingFriction=self.material.rolling_friction,
            restitution=self.material.restitution,
            activationState=p.ACTIVATION_STATE_ENABLE_SLEEPING if self.settings.sleeping else p.ACTIVATION_STATE_WAKE_UP,
            physicsClientId=self.client,
        )
        return body

    def pose(self, body: int) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,), quaternion xyzw (4,)) of a body's base in the world frame."""
        position, orientation = p.getBasePositionAndOrientation(body, physicsClientId=self.client)
        return np.asarray(position), np.asarray(orientation)

    def as_rigid_body(self, body: int) -> int:
        """Replace a brick (a multibody: one that was held) by a plain rigid brick at its pose,
        at rest; returns the new id. For a brick resting in place: a multibody costs the solver
        more every step (``spawn_brick``)."""
        position, quaternion = self.pose(body)
        self.remove(body)
        return self.spawn_brick(position, 0.0, quaternion_xyzw=quaternion)

    def freeze(self, body: int) -> int:
        """Replace a dynamic brick by a static one at its current pose; returns the new id.

        Setting a body's mass to zero is not enough: the collision world still treats it as
        dynamic and keeps testing it against every neighbour. A body created static is skipped
        against other static bodies, so frozen layers cost nothing per step.
        """
        position, quaternion = self.pose(body)
        self.remove(body)
        return self.spawn_brick(position, 0.0, quaternion_xyzw=quaternion, static=True, rgba=(0.62, 0.30, 0.22, 1.0))

    def remove(self, body: int):
        p.removeBody(body, physicsClientId=self.client)

    def set_pose(self, body: int, position_m, quaternion_xyzw):
        """Teleport a body (fault injection only: a real knock moves a brick like this)."""
        p.resetBasePositionAndOrientation(body, list(map(float, position_m)), list(map(float, quaternion_xyzw)),
                                          physicsClientId=self.client)

    def push(self, body: int, force_n):
        """Apply a force (3,), world frame, at the body's centre for the next step."""
        p.applyExternalForce(body, -1, list(map(float, force_n)), self.pose(body)[0].tolist(), p.WORLD_FRAME,
                             physicsClientId=self.client)

    def velocity(self, body: int) -> tuple[np.ndarray, np.ndarray]:
        """(linear (3,) m/s, angular (3,) rad/s) of a body's base, world frame."""
        linear, angular = p.getBaseVelocity(body, physicsClientId=self.client)
        return np.asarray(linear), np.asarray(angular)

    def contacts(self, body: int, other: int | None = None, link: int | None = None) -> list[tuple[int, int]]:
        """Contacts of ``body`` (with ``other`` only, and of its ``link`` only, when given) after
        the last step: [(other body, link of body)], one per contact point."""
        if other is None:
            points = p.getContactPoints(bodyA=body, physicsClientId=self.client)
        else:
            points = p.getContactPoints(body, other, -1 if link is None else link, -1, physicsClientId=self.client)
        return [(c[2], c[3]) for c in points]

    def clearance_m(self, body: int, other: int, max_m: float, skip_links=()) -> float:
        """The least distance (m) between ``body``'s links (but those in skip_links) and
        ``other`` at their present poses, negative where they overlap; inf when nothing is
        within max_m."""
        points = p.getClosestPoints(body, other, float(max_m), physicsClientId=self.client)
        return min((c[8] for c in points if c[3] not in skip_links), default=float("inf"))

    def add_static_box(self, half_extents_m, position_m, rgba=(0.5, 0.5, 0.5, 1.0)) -> int:
        """A fixed box (a pedestal, an obstacle), centred at position_m (3,); returns its body id."""
        half = list(map(float, half_extents_m))
        return p.createMultiBody(
            0, p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=self.client),
            p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=list(rgba), physicsClientId=self.client),
            basePosition=list(map(float, position_m)), physicsClientId=self.client,
        )


def _load_egl(client: int) -> bool:
    """Load PyBullet's EGL renderer (on this machine Mesa's llvmpipe, 4 to 6 times faster than
    the TinyRenderer); False when the plugin or an EGL library is missing."""
    import pkgutil

    try:
        egl = pkgutil.get_loader("eglRenderer")
    except Exception:
        return False
    if egl is None:
        return False
    plugin = p.loadPlugin(egl.get_filename(), "_eglRendererPlugin", physicsClientId=client)
    if plugin < 0:
        return False
    _EGL_PLUGINS[client] = plugin
    return True


_EGL_PLUGINS: dict = {}

"""The robot cell built: the scene a build runs in.

A ``BuildCell`` builds a ``RobotCell`` in one ``SimWorld``: the arm on its pedestal where the
layout puts it, the belt to the pick station, the depth camera above the station, and the arm's
ready pose. It steps the physics and calls the hooks that watch every step (the sensor waiting
for a brick, the contact guard); what happens in the cell is the task's (``workbench.sim.task``).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .arms import simulated_arm
from .camera import DepthCamera, window_around
from .conveyor import Conveyor
from .motion import MotionPlanner
from .robot_cell import RobotCell

__all__ = ["BuildCell", "closing_lead_s"]


def closing_lead_s(travel_s: float, settle_hold_s: float) -> float:
    """Seconds before the arm stops that fingers travelling travel_s to the brick set off, so
    that they touch it settle_hold_s after the arm stopped: the arm settles while they close."""
    return max(0.0, travel_s - settle_hold_s)


class BuildCell:
    """World, arm on its pedestal (``pedestal``: its body, None on the floor), belt, camera, the
    motion planner of the arm, its ready pose.

    world: a ``SimWorld`` (made with the cell's physics); spec: the ``RobotCell``; layout: its
    ``planning.layout.Layout`` for the column (``spec.layout``); seed: belt and depth noise.
    The camera always looks at the pick station; the sensor window read out is the square of
    half side ``spec.task.roi_half_size_m`` around it (None: the whole sensor).
    """

    def __init__(self, world, spec: RobotCell, layout, seed: int = 0):
        self.world = world
        self.spec = spec
        self.layout = layout
        cycle = spec.cycle
        self.dims_m = np.asarray(world.material.dims_m, dtype=float)
        self.base_xy_m = np.asarray(layout.robot_base_xy_m, dtype=float)
        self.pedestal: int | None = None  # the body the arm stands on (None: on the floor)
        if layout.robot_base_z_m > 0:
            half = spec.mount.pedestal_half_xy_m
            self.pedestal = world.add_static_box([half, half, layout.robot_base_z_m / 2],
                                                 [*self.base_xy_m, layout.robot_base_z_m / 2])
        self.arm = simulated_arm(spec.arm.name)(world, spec.arm, spec.gripper, (*self.base_xy_m, layout.robot_base_z_m),
                                                layout.robot_yaw_rad)
        self.motion = MotionPlanner(self.arm, layout, cycle, world.dt_s)
        self.conveyor_spec = spec.belt.placed(layout)
        self.conveyor = Conveyor(world, self.conveyor_spec, seed=seed)
        self.station = self.conveyor_spec.station(self.dims_m[0])
        # the camera looks at where a brick stopped by the sensor has its centre
        self.look_xyz_m = np.array([*self.station.pick_xy_m, self.conveyor_spec.top_z_m])
        self.camera_spec = replace(spec.camera, target_m=tuple(self.look_xyz_m))
        self.camera = DepthCamera(world, self.camera_spec, seed=seed)
        self.roi = window_around(self.camera, self.look_xyz_m, spec.task.roi_half_size_m)
        ready_robot_xy = np.asarray(spec.mount.ready_xy_m, dtype=float)
        ready_xy = layout.robot2world_xy(ready_robot_xy)
        self.ready_tcp_m = np.array([*ready_xy, self.conveyor_spec.top_z_m + self.dims_m[2] / 2 + cycle.eta_m])
        # hand square to the arm (wrist mid-range)
        self.ready_yaw_rad = float(layout.robot_yaw_rad + np.arctan2(ready_robot_xy[1], ready_robot_xy[0]))
        self.q_ready = self.arm.ik(self.ready_tcp_m, self.ready_yaw_rad,
                                   self.motion.seed(self.ready_tcp_m, self.ready_yaw_rad))
        self.arm.reset(self.q_ready, spec.gripper.max_finger_m)
        # open: each finger this far out from the tool axis, just clear of the brick's faces
        self.opening_m = self.dims_m[1] / 2 + spec.gripper.clearance_m
        # released: each finger this far out, its pad clear of the brick it let go
        self.released_m = min(self.dims_m[1] / 2 + spec.task.release_clearance_m, self.opening_m - 0.001)
        self._after_step = []

    def fingers_travel_s(self, finger_m: float) -> float:
        """Seconds the fingers take between touching the brick's faces and finger_m out from
        the tool axis, at the hand's finger speed."""
        return max(0.0, finger_m - self.dims_m[1] / 2) / self.spec.gripper.finger_speed_m_s

    def closing_lead_s(self, settle_hold_s: float) -> float:
        """How long before the pick descent ends the fingers start closing: the clearance
        takes them ``fingers_travel_s(opening_m)``, so starting that much less settle_hold_s
        early they touch the brick settle_hold_s after the arm stopped (0 when the clearance
        takes less than the settle: they close once the arm is still)."""
        return closing_lead_s(self.fingers_travel_s(self.opening_m), settle_hold_s)

    def add_after_step(self, hook):
        """Call ``hook()`` after every physics step (in the order added)."""
        self._after_step.append(hook)

    def step(self, n: int = 1):
        """Advance the physics by n steps, each followed by the after-step hooks."""
        for _ in range(n):
            self.world.step()
            for hook in self._after_step:
                hook()

"""The belt conveyor's geometry and drive settings, without a simulator (``sim.conveyor``
simulates it)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from workbench.planning.cycle import PickStation

__all__ = ["ConveyorSpec"]


@dataclass(frozen=True)
class ConveyorSpec:
    """Belt geometry: it runs from ``start_xy_m`` towards ``stop_xy_m`` (the pick station,
    where the ray sensor crosses the belt); top surface at ``top_z_m``. A cell's belt
    (``RobotCell.belt``) is given in the robot's base frame and ``placed`` in the world by the
    layout; the simulated ``Conveyor`` takes it in the world frame.

    speed_m_s: belt speed; max_lateral_offset_m and max_yaw_deg bound the uniform random pose
    of a brick dropped at the start; overrun_m: how far the belt runs past the sensor, so a
    stopped brick rests fully on it.
    """

    start_xy_m: tuple = (-0.30, -0.45)
    stop_xy_m: tuple = (0.30, -0.45)
    top_z_m: float = 0.10
    width_m: float = 0.14
    speed_m_s: float = 0.3
    max_lateral_offset_m: float = 0.015
    max_yaw_deg: float = 20.0
    overrun_m: float = 0.08

    @property
    def direction(self) -> np.ndarray:
        d = np.asarray(self.stop_xy_m, dtype=float) - np.asarray(self.start_xy_m, dtype=float)
        return d / np.linalg.norm(d)

    @property
    def end_xy_m(self) -> np.ndarray:
        """(2,) the belt's far end on its centre line."""
        return np.asarray(self.stop_xy_m, dtype=float) + self.direction * self.overrun_m

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(np.subtract(self.stop_xy_m, self.start_xy_m)))

    def placed(self, layout) -> "ConveyorSpec":
        """This belt where a ``planning.layout.Layout`` put it (world frame): from its belt
        start to its pick station."""
        return replace(self, start_xy_m=tuple(layout.belt_start_xy_m), stop_xy_m=tuple(layout.pick_xy_m),
                       top_z_m=layout.belt_top_z_m)

    def stopped_brick_xy_m(self, brick_length_m: float) -> np.ndarray:
        """(2,) centre of a brick stopped by the sensor (its front end at the beam)."""
        return np.asarray(self.stop_xy_m, dtype=float) - self.direction * brick_length_m / 2

    def station(self, brick_length_m: float) -> PickStation:
        """The belt and pick station as the planner sees them (the belt box as ``Conveyor``
        builds it, running ``overrun_m`` past the sensor)."""
        return PickStation(np.array([self.start_xy_m, self.end_xy_m], dtype=float), float(self.width_m),
                           float(self.top_z_m), self.stopped_brick_xy_m(brick_length_m),
                           float(np.deg2rad(self.max_yaw_deg)))

"""The pick-and-place cycle of one brick: its settings, keyframes and moves, in one place.

The simulator executes this cycle (``workbench.sim.task``) and the pre-flight approach sweep
checks it (``workbench.planning.sweep``); both take their points from :func:`cycle_keyframes`
and their moves from :data:`MOVES`, so a change here changes both.

Tool centre point (TCP) keyframes, world frame, metres (``up`` is +z):

- ``grasp``  = brick centre on the belt + up * tcp_above_centre_m (fingertips above the belt);
- ``align``  = grasp + up * pick_approach_m (the open hand comes down from here);
- ``place``  = target centre + up * (tcp_above_centre_m + place_clearance_m) (let go just
  above the seat);
- ``above``  = place + up * place_approach_m;
- ``lift``   = grasp + up * max(eta_m, above_z - grasp_z): the paper's q = p + eta*z, raised
  to the height of ``above`` when the column is taller, so the carry never climbs across the
  rim of the layer being built;
- ``retreat`` = above.

The moves between them, in order (:data:`MOVES`): the open hand descends from ``align`` to
``grasp``; holding the brick, it lifts to ``lift``, carries it along a straight line to
``above`` (the tool yaw turning from the pick to the place yaw) and descends to ``place``; it
opens and retreats to ``retreat``. The simulator's task (``workbench.sim.task``) joins them into three timed motions, the
corners between their moves rounded: the approach from wherever the arm is (in joint space)
plus the pick descent; lift, carry and place descent; retreat plus the return to the ready pose. Those free moves
from and back to the ready pose stay above ``above`` and are not part of the checked cycle.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

__all__ = ["CycleSettings", "CycleKeyframes", "KEYFRAMES", "Move", "MOVES", "PickStation", "cycle_keyframes"]


@dataclass(frozen=True)
class CycleSettings:
    """Geometry and timing of the cycle (metres, seconds, radians).

    eta_m: lift above the pick; pick_approach_m / place_approach_m: height of ``align`` above
    the grasp and of ``above`` above the place; tcp_above_centre_m: grasp height of the TCP
    above the brick centre (keeps the fingertips above the layer below); place_clearance_m: the
    brick is let go this far above its seat; cartesian_step_m: waypoint spacing of the
    straight lines; blend_radius_m: how far from a corner between two moves the path may round
    it instead of stopping (the corner above the target: the brick stays at least
    place_approach_m - blend_radius_m above its seat while it turns down); lift_blend_radius_m:
    the same at the lift point, high above the belt, where nothing is near (the brick rises
    eta_m - lift_blend_radius_m straight off the belt); lift_blend_out_m: how far along the
    carry line, past the lift point, that corner's rounding reaches (None: lift_blend_radius_m;
    the line runs high above the belt and the column's rim there); align_blend_radius_m: the
    same at the align point, the corner above the brick on the belt, where nothing else is near
    (None: blend_radius_m; the open hand comes down the last pick_approach_m -
    align_blend_radius_m straight onto the brick); velocity_scale:
    fraction of the joint velocity and acceleration limits used; carry_yaw_acceleration_rad_s2:
    a limit on the hand's angular acceleration about the vertical while it holds a brick (None:
    the joint limits only). With friction contacts alone the brick's yaw crept in the hand when
    the hand turned hard, and the carry was slowed to 4 rad/s^2; the grasp constraint
    (``sim.grasp_hold``) holds it, so the carry turns at the joints' limits (docs/simulation.md).
    """

    eta_m: float = 0.25
    pick_approach_m: float = 0.10
    place_approach_m: float = 0.10
    tcp_above_centre_m: float = 0.004
    place_clearance_m: float = 0.0005
    cartesian_step_m: float = 0.02
    blend_radius_m: float = 0.05
    lift_blend_radius_m: float = 0.12
    lift_blend_out_m: float | None = None
    align_blend_radius_m: float | None = None
    velocity_scale: float = 1.0
    carry_yaw_acceleration_rad_s2: float | None = None

    def __post_init__(self):
        for name in ("eta_m", "pick_approach_m", "place_approach_m", "place_clearance_m", "blend_radius_m",
                     "lift_blend_radius_m"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be >= 0 (a finite number), got {value!r}")
        for name in ("cartesian_step_m", "velocity_scale"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0 (a finite number), got {value!r}")
        if not np.isfinite(self.tcp_above_centre_m):
            raise ValueError(f"tcp_above_centre_m must be finite, got {self.tcp_above_centre_m!r}")
        for name in ("lift_blend_out_m", "align_blend_radius_m"):
            value = getattr(self, name)
            if value is not None and not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be None or >= 0 (a finite number), got {value!r}")
        a = self.carry_yaw_acceleration_rad_s2
        if a is not None and not (np.isfinite(a) and a > 0):
            raise ValueError(f"carry_yaw_acceleration_rad_s2 must be None or a number > 0, got {a!r}")


@dataclass(frozen=True)
class PickStation:
    """Where bricks are picked, as the planner sees it (world frame, metres).

    belt_xy_m: (2, 2) ends of the belt's centre line (start, far end); belt_width_m, belt_top_z_m:
    the belt as a box standing on the ground; pick_xy_m: (2,) centre of a brick stopped at the
    pick station; belt_yaw_rad: direction the belt runs (a brick arrives along it, within the
    spawn yaw range of +-max_spawn_yaw_rad).
    """

    belt_xy_m: np.ndarray
    belt_width_m: float
    belt_top_z_m: float
    pick_xy_m: np.ndarray
    max_spawn_yaw_rad: float = 0.0

    @property
    def belt_yaw_rad(self) -> float:
        d = np.asarray(self.belt_xy_m[1], dtype=float) - np.asarray(self.belt_xy_m[0], dtype=float)
        return float(np.arctan2(d[1], d[0]))

    def pick_centre_m(self, brick_height_m: float) -> np.ndarray:
        """(3,) centre of a brick lying at the pick station."""
        return np.array([*np.asarray(self.pick_xy_m, dtype=float), self.belt_top_z_m + brick_height_m / 2])


@dataclass(frozen=True)
class CycleKeyframes:
    """TCP keyframes of cycles, each (..., 3), world frame, metres (see the module docstring)."""

    grasp_m: np.ndarray
    align_m: np.ndarray
    lift_m: np.ndarray
    above_m: np.ndarray
    place_m: np.ndarray
    retreat_m: np.ndarray

    def point(self, name: str) -> np.ndarray:
        return getattr(self, f"{name}_m")


#: The keyframes' names, in the order of ``CycleKeyframes``' fields (``point(name)``).
KEYFRAMES = tuple(f.name.removesuffix("_m") for f in fields(CycleKeyframes))


@dataclass(frozen=True)
class Move:
    """One move of the cycle: a straight TCP line between two keyframes. holding: the fingers
    are closed on the brick; turning: the tool yaw turns from the pick to the place yaw along
    it (otherwise it keeps the yaw of the end it belongs to: ``at_pick``)."""

    name: str
    start: str
    end: str
    holding: bool
    turning: bool = False
    at_pick: bool = False

    def yaws(self, pick_yaw_rad, place_yaw_rad):
        """(start, end) tool yaws of this move."""
        if self.turning:
            return pick_yaw_rad, place_yaw_rad
        yaw = pick_yaw_rad if self.at_pick else place_yaw_rad
        return yaw, yaw


MOVES = (
    Move("pick_descent", "align", "grasp", holding=False, at_pick=True),
    Move("lift", "grasp", "lift", holding=True, at_pick=True),
    Move("carry", "lift", "above", holding=True, turning=True),
    Move("place_descent", "above", "place", holding=True),
    Move("retreat", "place", "retreat", holding=False),
)


def cycle_keyframes(settings: CycleSettings, pick_centre_m, place_centre_m) -> CycleKeyframes:
    """Keyframes of the cycles moving bricks from pick_centre_m to place_centre_m, (..., 3)
    each (broadcast): the brick's centre on the belt and its target centre, world frame."""
    s = settings
    up = np.array([0.0, 0.0, 1.0])
    pick, target = np.broadcast_arrays(np.asarray(pick_centre_m, dtype=float), np.asarray(place_centre_m, dtype=float))
    grasp = pick + up * s.tcp_above_centre_m
    align = grasp + up * s.pick_approach_m
    place = target + up * (s.tcp_above_centre_m + s.place_clearance_m)
    above = place + up * s.place_approach_m
    lift = grasp + up * np.maximum(s.eta_m, above[..., 2] - grasp[..., 2])[..., None]
    return CycleKeyframes(grasp, align, lift, above, place, above.copy())

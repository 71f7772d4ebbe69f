"""Grasp choice and build order for a parallel-jaw, top-down brick grasp.

The fingers close across the brick's width, on the midpoints of its two largest side faces
(length x height). The open fingers need room beside those faces, so a brick whose side faces
would be crowded by a brick already placed must be placed before it: that is the build order.
Tool yaw conventions follow ``cartesian.tool_quaternions_xyzw`` (tool x along the brick's long
axis, fingers moving along tool y).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from shapely.geometry import Polygon

from workbench.design.geometry import rectangle_corners_xy, wrap_half_turn_rad

from .gripper import FingerGeometry
from .limits import JointLimits

__all__ = [
    "finger_footprints",
    "BuildOrder",
    "build_order",
    "choose_tool_yaws",
    "tool_yaw_options",
]


def finger_footprints(center_xy, yaw_rad: float, brick_dims_m, fingers: FingerGeometry):
    """(2, 4, 2) corners of the two open fingers' footprints beside a brick's long faces."""
    width = float(brick_dims_m[1])
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    across = np.array([-s, c])
    offset = width / 2 + fingers.clearance_m + fingers.thickness_m / 2
    center = np.asarray(center_xy, dtype=float)[:2]
    return np.stack(
        [
            rectangle_corners_xy(center + sign * offset * across, yaw_rad, fingers.length_m, fingers.thickness_m)
            for sign in (-1.0, 1.0)
        ]
    )


@dataclass(frozen=True)
class BuildOrder:
    """order: (N,) brick indices in placement order (layer by layer); conflicts: (i, j) pairs
    where brick j crowds the fingers of brick i and brick i crowds those of j, so no order
    keeps both clear (empty when the design is buildable with this gripper)."""

    order: np.ndarray
    conflicts: tuple


def build_order(positions_m, yaw_rad, layer, brick_dims_m, fingers: FingerGeometry, lengths_m=None) -> BuildOrder:
    """Order bricks layer by layer so no brick is placed beside a finger's path.

    positions_m: (N, 3); yaw_rad, layer: (N,); lengths_m: (N,) each brick's length (None: all
    ``brick_dims_m[0]``, the half bricks of a running bond are shorter). Within a layer, brick i goes before brick j
    whenever j's footprint overlaps i's finger footprints; ties keep the given order (a stable
    topological sort). Bricks of lower layers are under the fingertips, not beside them.
    """
    positions = np.asarray(positions_m, dtype=float)
    yaw = np.asarray(yaw_rad, dtype=float)
    layers = np.asarray(layer)
    width = float(brick_dims_m[1])
    length = np.full(len(yaw), float(brick_dims_m[0])) if lengths_m is None else np.asarray(lengths_m, dtype=float)
    order: list[int] = []
    conflicts: list[tuple[int, int]] = []
    for k in np.unique(layers):
        members = [int(i) for i in np.flatnonzero(layers == k)]
        bodies = {i: Polygon(rectangle_corners_xy(positions[i], yaw[i], length[i], width)) for i in members}
        pads = {
            i: [Polygon(c) for c in finger_footprints(positions[i], yaw[i], brick_dims_m, fingers)] for i in members
        }
        # before[j] = bricks that must be placed before j
        before = {j: set() for j in members}
        for i in members:
            for j in members:
                if i != j and any(pad.intersects(bodies[j]) for pad in pads[i]):
                    before[j].add(i)
        for i in members:
            for j in members:
                if i < j and i in before[j] and j in before[i]:
                    conflicts.append((i, j))
                    before[i].discard(j)
        remaining = list(members)
        while remaining:
            ready = [j for j in remaining if not (before[j] & set(remaining))]
            if not ready:  # a longer cycle: break it at the first brick, record it
                j = remaining[0]
                conflicts.extend((i, j) for i in before[j] & set(remaining))
                ready = [j]
            order.append(ready[0])
            remaining.remove(ready[0])
    return BuildOrder(np.asarray(order, dtype=int), tuple(conflicts))


#: Longest hand turn a fallback grasp may ask for (the quarter-turn grasps come first).
MAX_FALLBACK_TURN_RAD = 2.0 * np.pi / 3.0


def tool_yaw_options(
    pick_yaw_rad: float,
    pick_xy_m,
    place_yaw_rad: float,
    place_xy_m,
    wrist_angle,
    limits: JointLimits,
) -> list[tuple[float, float, float]]:
    """The grasps for picking a brick at one yaw and placing it at another, best first.

    First the grasps in which the hand turns by the smallest angle that maps the picked brick
    onto the target (at most a quarter turn, thanks to the half-turn symmetry), a half turn of
    the tool apart (the wrist model may put tool yaw + pi and - pi at different joint angles),
    ordered by how far they keep the wrist from its limits at both ends (the model's estimate;
    the arm's IK has the last word). Then, as fallbacks, the same grasps turning the other way
    round, where that turn is at most ``MAX_FALLBACK_TURN_RAD`` (a target a quarter turn from
    the brick can be reached turning either way, and one way may keep the wrist in range when
    the other does not). Returns [(pick_tool_yaw_rad, place_tool_yaw_rad, wrist_margin_rad)];
    a negative margin means the model puts the wrist outside its range. wrist_angle(tool_yaw,
    xy): the arm's wrist model (the last joint's angle, world tool yaw and xy); limits: the
    arm's joint limits (the last joint's range).
    """
    turn = float(wrap_half_turn_rad(place_yaw_rad - pick_yaw_rad))
    other_way = turn - np.copysign(np.pi, turn) if turn != 0.0 else np.pi
    lo, hi = float(limits.q_min_rad[-1]), float(limits.q_max_rad[-1])

    def ranked(t):
        options = []
        for flip in (0.0, np.pi, -np.pi):
            pick_tool = float(pick_yaw_rad) + flip
            place_tool = pick_tool + t
            q7 = np.array([wrist_angle(pick_tool, pick_xy_m), wrist_angle(place_tool, place_xy_m)], dtype=float)
            options.append((pick_tool, place_tool, float(np.min(np.minimum(q7 - lo, hi - q7)))))
        # stable: on a tie the earlier flip first, as choose_tool_yaws always did
        return sorted(options, key=lambda o: -round(o[2], 12))

    fallback = ranked(other_way) if abs(other_way) <= MAX_FALLBACK_TURN_RAD else []
    return ranked(turn) + fallback


def choose_tool_yaws(
    pick_yaw_rad: float,
    pick_xy_m,
    place_yaw_rad: float,
    place_xy_m,
    wrist_angle,
    limits: JointLimits,
) -> tuple[float, float, float]:
    """The best quarter-turn grasp of :func:`tool_yaw_options`: (pick_tool_yaw_rad,
    place_tool_yaw_rad, wrist_margin_rad)."""
    return tool_yaw_options(pick_yaw_rad, pick_xy_m, place_yaw_rad, place_xy_m, wrist_angle, limits)[0]

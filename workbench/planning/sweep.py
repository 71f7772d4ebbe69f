"""Pre-flight approach sweep: does the hand, and the brick it carries, stay clear of the bricks
already placed, the belt and the ground on every move of the task loop?

Geometry: the hand (``gripper.GripperModel.tool_boxes``), the carried brick and every obstacle
are z-boxes (``planning.zbox``: exact clearances). A vertical move of a z-box sweeps a z-box
(its z interval stretched), so descents and retreats are checked exactly; the carry line turns
the hand, so it is sampled and every sample's boxes are inflated by how far any of their points
can move before the next sample (a conservative check). Found: ``planning.sweep_report``.

Moves of one brick's cycle: those of ``planning.cycle`` (``MOVES``, keyframes from
``cycle_keyframes``, the same the simulator executes), grouped into four phases:

- ``pick``: the open fingers descend from ``align`` to ``grasp`` beside the brick lying on the
  belt, then lift it (fingers closed on it) to ``lift``;
- ``carry``: the straight line from ``lift`` to ``above``, the tool yaw turning linearly from the
  pick to the place tool yaw (``cartesian.straight_line``);
- ``descend``: holding the brick, vertically from ``above`` to ``place``;
- ``retreat``: fingers open (``FingerGeometry.clearance_m`` beside the faces), vertically back
  to ``retreat``.

Obstacles of brick i: every brick placed before it (designed poses), the brick itself once
released (retreat) and while lying on the belt (pick descent), the belt, the ground (z = 0).
The carried brick is set down on the layer below (lifted off the belt): whatever lies wholly
below its seat can only meet its bottom face, where it is meant to, and is not tested against
it. It also ends touching the neighbours whose faces or corners the design makes meet its own
(the polygon presets' corner bricks touch): such a contact is no collision unless the move
pushes into it. The fingers and the hand are held to the full clearance against everything.

Not modelled: the arm above the gripper's body boxes (the links that turn with the wrist; the
runtime contact test in the simulation still counts every link), the pedestal (the simulator's
pre-flight checks the arm's links against it, ``sim.run.preflight``), the next brick riding the belt, the moves from and back to the ready pose (never
lower than ``above``), the corners the simulator rounds (within ``blend_radius_m`` of ``above``, the lift
corner, the pick's within ``align_blend_radius_m`` of ``align``) and the
deviation of the joint-space spline from the straight carry line between IK waypoints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from workbench.design.geometry import wrap_half_turn_rad

from .cycle import KEYFRAMES, MOVES, CycleKeyframes, CycleSettings, PickStation, cycle_keyframes
from .gripper import GripperModel
from .sweep_report import BELT_ID, GROUND_ID, PHASES, Blocked, SweepReport
from .zbox import aabb_half_xy, aabbs_within, box_clearance_m, pairs_within, tool_boxes_to_world

__all__ = ["approach_sweep"]

# the sweep's phase of each move of the cycle
_PHASE_OF_MOVE = {"pick_descent": "pick", "lift": "pick", "carry": "carry", "place_descent": "descend",
                  "retreat": "retreat"}

_BRICKS_PER_BATCH = 256
# bricks this close are touching by design (designed layers and corners meet exactly, up to
# rounding)
_CONTACT_TOLERANCE_M = 1e-6


def approach_sweep(
    positions_m,
    yaw_rad,
    dims_m,
    order,
    station: PickStation,
    pick_tool_yaw_rad,
    place_tool_yaw_rad=None,
    *,
    cycle: CycleSettings = CycleSettings(),
    clearance_m: float = 0.002,
    horizon_m: float = 0.05,
    step_m: float = 0.005,
    step_rad: float = np.deg2rad(2.0),
    gripper: GripperModel,
) -> SweepReport:
    """Check every move of every brick's cycle against what is in place at that moment.

    positions_m: (N, 3) designed brick centres, yaw_rad: (N,) their long-axis yaws, dims_m:
    (length, width, height), world frame; order: (N,) brick ids in build order (a permutation).
    station: the belt and the pick station (its ``pick_xy_m`` (2,), or (N, 2) one per brick:
    the centre of the brick lying on the belt when picked); pick_tool_yaw_rad: scalar or (N,)
    tool yaw at the pick (along that brick's long axis). place_tool_yaw_rad: (N,) tool yaw at
    the place, as ``choose_tool_yaws`` returns it (the carry turns linearly from the pick yaw to
    it); None: the pick yaw turned by the smaller angle onto the brick (the same up to a half
    turn, which the model does not see). cycle: the cycle's settings, as the simulator runs it;
    clearance_m: the margin a move needs; horizon_m: clearances beyond it are reported as inf;
    step_m, step_rad: sampling of the carry line.
    """
    x = _Inputs.checked(
        positions_m, yaw_rad, dims_m, order, station.pick_xy_m, pick_tool_yaw_rad, station.belt_xy_m,
        station.belt_width_m, station.belt_top_z_m, place_tool_yaw_rad, cycle, clearance_m, horizon_m,
        step_m, step_rad, gripper,
    )
    n = len(x.order)
    trees = cKDTree(x.positions), cKDTree(x.positions[:, :2])
    found = []
    # batches of bricks bound the memory when many carry samples need checking
    for ids in np.array_split(np.arange(n), max(1, -(-n // _BRICKS_PER_BATCH))):
        boxes = _moving_boxes(x, _cycle_poses(x, ids))
        pairs = [_against_ground(boxes), _against_belt(x, boxes), _against_picked_brick(x, boxes),
                 _against_placed(x, boxes, trees)]
        found.append(_closest(x, *(np.concatenate(column) for column in zip(*pairs))))
    rank, phase, blocker, distance = (np.concatenate(column) for column in zip(*found))

    phase_clearance = np.full((n, len(PHASES)), np.inf)
    np.minimum.at(phase_clearance, (x.order[rank], phase), distance)
    hit = np.flatnonzero(distance < clearance_m)
    hit = hit[np.lexsort((blocker[hit], phase[hit], rank[hit]))]
    blocked = tuple(Blocked(int(x.order[rank[i]]), int(blocker[i]), PHASES[phase[i]], float(distance[i])) for i in hit)
    return SweepReport(phase_clearance, blocked, float(clearance_m), float(horizon_m), x.keyframes)


def _closest(x: _Inputs, owner, phase, blocker, distance):
    """The smallest clearance within the horizon per (build rank, phase, blocker), sorted by
    those keys: four (K,) arrays. Cutting at the horizon makes the result independent of how
    loosely the prefilters cut."""
    near = distance < x.horizon
    blockers = len(x.order) - GROUND_ID  # blocker ids run from GROUND_ID to N - 1
    key = (x.rank[owner[near]] * len(PHASES) + phase[near]) * blockers + (blocker[near] - GROUND_ID)
    by_key = np.argsort(key, kind="stable")
    key = key[by_key]
    first = np.flatnonzero(np.diff(key, prepend=-1))
    closest = np.minimum.reduceat(distance[near][by_key], first) if len(first) else np.zeros(0)
    key = key[first]
    return key // blockers // len(PHASES), key // blockers % len(PHASES), key % blockers + GROUND_ID, closest


@dataclass(frozen=True)
class _Inputs:
    """Validated inputs, arrays by brick id; rank: (N,) position of each brick in the order;
    designed, lying: (N, 7) z-boxes of the bricks at their designed poses and lying on the belt
    where they are picked."""

    positions: np.ndarray
    yaw: np.ndarray
    dims: np.ndarray
    order: np.ndarray
    rank: np.ndarray
    pick_xy: np.ndarray
    pick_yaw: np.ndarray
    place_yaw: np.ndarray
    belt_box: np.ndarray
    designed: np.ndarray
    lying: np.ndarray
    belt_top: float
    tcp_above: float
    keyframes: CycleKeyframes
    horizon: float
    step_m: float
    step_rad: float
    gripper: GripperModel

    @classmethod
    def checked(cls, positions_m, yaw_rad, dims_m, order, pick_xy_m, pick_tool_yaw_rad, belt_xy_m, belt_width_m,
                belt_top_z_m, place_tool_yaw_rad, cycle, clearance_m, horizon_m, step_m, step_rad, gripper):
        positions = _finite("positions_m", positions_m)
        if positions.ndim != 2 or positions.shape[1] != 3:
            raise ValueError(f"positions_m must have shape (N, 3), got {positions.shape}")
        n = positions.shape[0]
        yaw = _shaped("yaw_rad", yaw_rad, (n,))
        dims = _shaped("dims_m", dims_m, (3,))
        if np.any(dims <= 0):
            raise ValueError(f"dims_m must be positive (length, width, height), got {dims.tolist()}")
        fingers = gripper.fingers
        if dims[1] > fingers.max_opening_m:
            raise ValueError(f"dims_m width must be at most the hand's opening {fingers.max_opening_m} m, "
                             f"got {dims[1]}")
        order = np.asarray(order)
        if order.shape != (n,) or not np.issubdtype(order.dtype, np.integer) or not np.array_equal(
            np.sort(order), np.arange(n)
        ):
            raise ValueError(f"order must be a permutation of the {n} brick ids 0..{n - 1}")
        rank = np.empty(n, dtype=int)
        rank[order] = np.arange(n)
        if not _fits(pick_xy_m, (n, 2)):
            raise ValueError(f"pick_xy_m must have shape (2,) or ({n}, 2), got {np.shape(pick_xy_m)}")
        pick_xy = np.broadcast_to(_finite("pick_xy_m", pick_xy_m), (n, 2))
        if not _fits(pick_tool_yaw_rad, (n,)):
            raise ValueError(f"pick_tool_yaw_rad must be a scalar or have shape ({n},), "
                             f"got {np.shape(pick_tool_yaw_rad)}")
        pick_yaw = np.broadcast_to(_finite("pick_tool_yaw_rad", pick_tool_yaw_rad), (n,))
        if place_tool_yaw_rad is None:
            place_yaw = pick_yaw + wrap_half_turn_rad(yaw - pick_yaw)
        else:
            place_yaw = _shaped("place_tool_yaw_rad", place_tool_yaw_rad, (n,))
            if np.any(np.abs(wrap_half_turn_rad(place_yaw - yaw)) > 1e-6):
                raise ValueError("place_tool_yaw_rad must equal yaw_rad modulo pi (tool x along the brick's long axis)")
        belt = _shaped("belt_xy_m", belt_xy_m, (2, 2))
        belt_length = float(np.linalg.norm(belt[1] - belt[0]))
        if belt_length <= 0:
            raise ValueError("belt_xy_m must be two distinct points (the ends of the belt's centre line)")
        _at_least("belt_width_m", belt_width_m, 0.0, strict=True)
        _at_least("belt_top_z_m", belt_top_z_m, 0.0)
        direction = belt[1] - belt[0]
        belt_box = np.array([*(belt[0] + belt[1]) / 2, np.arctan2(direction[1], direction[0]), belt_length / 2,
                             float(belt_width_m) / 2, 0.0, float(belt_top_z_m)])
        if not abs(cycle.tcp_above_centre_m) <= dims[2] / 2:
            raise ValueError(f"tcp_above_centre_m must be within +-{dims[2] / 2} m (half the brick height), "
                             f"got {cycle.tcp_above_centre_m}")
        _at_least("clearance_m", clearance_m, 0.0)
        _at_least("horizon_m", horizon_m, float(clearance_m), strict=True)
        _at_least("step_m", step_m, 0.0, strict=True)
        _at_least("step_rad", step_rad, 0.0, strict=True)
        half = np.broadcast_to(dims[:2] / 2, (n, 2))
        designed = np.column_stack([positions[:, :2], yaw, half, positions[:, 2] - dims[2] / 2,
                                    positions[:, 2] + dims[2] / 2])
        lying = np.column_stack([pick_xy, pick_yaw, half, np.full((n, 2), [belt_top_z_m, belt_top_z_m + dims[2]])])
        pick_centre = np.column_stack([pick_xy, np.full(n, belt_top_z_m + dims[2] / 2)])
        keyframes = cycle_keyframes(cycle, pick_centre, positions)
        return cls(positions, yaw, dims, order, rank, np.array(pick_xy), np.array(pick_yaw), place_yaw, belt_box,
                   designed, lying, float(belt_top_z_m), float(cycle.tcp_above_centre_m), keyframes,
                   float(horizon_m), float(step_m), float(step_rad), gripper)


def _finite(name, value) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite")
    return array


def _shaped(name, value, shape) -> np.ndarray:
    array = _finite(name, value)
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    return array


def _fits(value, shape) -> bool:
    """Whether value is one row of shape (broadcast to all) or the full shape."""
    got = np.shape(value)
    return got == shape or got == shape[1:]


def _at_least(name, value, low, strict=False):
    ok = np.isfinite(value) and (value > low if strict else value >= low)
    if not ok:
        raise ValueError(f"{name} must be {'>' if strict else '>='} {low}, got {value}")


@dataclass(frozen=True)
class _Poses:
    """Flattened TCP poses of all cycles, (P,) arrays: owner brick id, phase index, TCP (P, 3)
    at the bottom of the move, yaw, rise (vertical sweep up from there), carrying (fingers
    closed on the brick, else open), seated (the move starts or ends with the carried brick on
    the belt or at its designed pose), step_xy / step_z / step_rad (sampling step of the carry
    line, 0 for the exact vertical sweeps)."""

    owner: np.ndarray
    phase: np.ndarray
    tcp: np.ndarray
    yaw: np.ndarray
    rise: np.ndarray
    carrying: np.ndarray
    seated: np.ndarray
    step_xy: np.ndarray
    step_z: np.ndarray
    step_rad: np.ndarray


def _cycle_poses(x: _Inputs, ids) -> _Poses:
    """The poses of the cycles of bricks ids (M,)."""
    m = len(ids)
    pick_yaw, place_yaw = x.pick_yaw[ids], x.place_yaw[ids]
    key = {name: x.keyframes.point(name)[ids] for name in KEYFRAMES}
    moves = {move.name: move for move in MOVES}
    lift, above = key["lift"], key["above"]

    # the carry line, sampled as cartesian.straight_line does (both ends, uniform in s); a
    # line whose lowest point (above, the line never climbs) keeps every box beyond the horizon
    # of everything is left out
    delta = above - lift
    turn = place_yaw - pick_yaw
    steps = np.maximum.reduce([
        np.ones(m), np.ceil(np.linalg.norm(delta, axis=1) / x.step_m), np.ceil(np.abs(turn) / x.step_rad)
    ]).astype(int)
    lowest = above[:, 2] + np.min(_tool_kinds(x)[True][:, 4]) - x.step_m / 2
    sampled = np.flatnonzero(lowest < _highest_m(x, ids, np.full(m, PHASES.index("carry"))) + x.horizon)
    k = np.repeat(sampled, steps[sampled] + 1)  # the brick of each sample, within the batch
    first = np.repeat(np.cumsum(steps[sampled] + 1) - (steps[sampled] + 1), steps[sampled] + 1)
    s = (np.arange(len(k)) - first) / steps[k]

    def vertical(name):
        """A vertical move as a z-box sweep from its lower end up to its upper end."""
        move = moves[name]
        start, end = key[move.start], key[move.end]
        if not np.allclose(start[:, :2], end[:, :2], rtol=0.0, atol=1e-12):
            raise ValueError(f"the cycle's {name} move is not vertical")
        yaw = pick_yaw if move.at_pick else place_yaw
        phase = PHASES.index(_PHASE_OF_MOVE[name])
        return dict(owner=ids, phase=np.full(m, phase), tcp=np.where((start[:, 2] < end[:, 2])[:, None], start, end),
                    yaw=yaw, rise=np.abs(end[:, 2] - start[:, 2]), carrying=np.full(m, move.holding),
                    seated=np.full(m, move.holding), step_xy=np.zeros(m), step_z=np.zeros(m), step_rad=np.zeros(m))

    groups = [vertical(name) for name in ("pick_descent", "lift")] + [
        dict(owner=ids[k], phase=np.full(len(k), PHASES.index("carry")), tcp=lift[k] + s[:, None] * delta[k],
             yaw=pick_yaw[k] + s * turn[k], rise=np.zeros(len(k)), carrying=np.ones(len(k), dtype=bool),
             seated=np.zeros(len(k), dtype=bool), step_xy=(np.linalg.norm(delta[:, :2], axis=1) / steps)[k],
             step_z=(np.abs(delta[:, 2]) / steps)[k], step_rad=(np.abs(turn) / steps)[k]),
    ] + [vertical(name) for name in ("place_descent", "retreat")]
    return _Poses(**{name: np.concatenate([g[name] for g in groups]) for name in groups[0]})


@dataclass(frozen=True)
class _Boxes:
    """Flattened world z-boxes of the poses that may come within the horizon of something:
    boxes (B, 7); owner, phase, carrying (of the pose); seat (B, 7): for the carried brick of a
    seated move, the brick at its seat (lying on the belt when picked, at its designed pose when
    placed); has_seat (B,) marks those rows."""

    boxes: np.ndarray
    owner: np.ndarray
    phase: np.ndarray
    carrying: np.ndarray
    seat: np.ndarray
    has_seat: np.ndarray


def _tool_kinds(x: _Inputs) -> dict:
    """Tool-frame boxes (K, 6) with the fingers open (False) and closed on the brick, which is
    then the last box (True)."""
    length, width, height = x.dims
    fingers = x.gripper.fingers
    brick = np.array([[0.0, 0.0, length / 2, width / 2, -x.tcp_above - height / 2, -x.tcp_above + height / 2]])
    # the task opens each finger to width/2 + clearance (set_fingers clips at the stroke)
    opening = min(width / 2 + fingers.clearance_m, fingers.max_opening_m / 2)
    return {False: x.gripper.tool_boxes(opening), True: np.vstack([x.gripper.tool_boxes(width / 2), brick])}


def _highest_m(x: _Inputs, owner, phase) -> np.ndarray:
    """(P,) top of the highest thing a pose of brick owner's cycle could come near: the bricks
    placed so far (for the retreat, the one just released too), the belt and the brick on it,
    the ground."""
    tops = np.maximum.accumulate(x.positions[x.order, 2] + x.dims[2] / 2)
    before = np.concatenate([[-np.inf], tops[:-1]])
    rank = x.rank[owner]
    so_far = np.where(phase == PHASES.index("retreat"), tops[rank], before[rank])
    return np.maximum(so_far, x.belt_top + x.dims[2])


def _moving_boxes(x: _Inputs, poses: _Poses) -> _Boxes:
    highest = _highest_m(x, poses.owner, poses.phase)
    parts = []
    for carrying, tool in _tool_kinds(x).items():
        reach = np.hypot(np.abs(tool[:, 0]) + tool[:, 2], np.abs(tool[:, 1]) + tool[:, 3])
        # anything lower than a box's bottom by more than the horizon is beyond it: whole poses
        # first (most carry samples go), then each of their boxes
        lowest = poses.tcp[:, 2] + np.min(tool[:, 4]) - poses.step_z / 2
        sel = np.flatnonzero((poses.carrying == carrying) & (lowest < highest + x.horizon))
        # a sample of the carry stands for the poses up to half a step either side: no point
        # of a box moves farther than half the step plus its radius times half the turn
        grow_xy = (poses.step_xy[sel, None] + reach[None, :] * poses.step_rad[sel, None]) / 2
        grow_z = np.broadcast_to(poses.step_z[sel, None] / 2, grow_xy.shape)
        bottom = poses.tcp[sel, 2:3] + tool[None, :, 4] - grow_z
        pose_index, kind = np.nonzero(bottom < highest[sel, None] + x.horizon)
        p = sel[pose_index]
        world = tool_boxes_to_world(tool[kind][:, None, :], poses.tcp[p], poses.yaw[p], poses.rise[p])[:, 0, :]
        world[:, 3:5] += grow_xy[pose_index, kind, None]
        world[:, 5] -= grow_z[pose_index, kind]
        world[:, 6] += grow_z[pose_index, kind]
        owner, phase = poses.owner[p], poses.phase[p]
        has_seat = poses.seated[p] & carrying & (kind == len(tool) - 1)
        seat = np.where((phase == PHASES.index("pick"))[:, None], x.lying[owner], x.designed[owner])
        parts.append((world, owner, phase, np.full(len(p), carrying), seat, has_seat))
    return _Boxes(*(np.concatenate(column) for column in zip(*parts)))


def _found(boxes: _Boxes, index, blocker, distance):
    return boxes.owner[index], boxes.phase[index], np.broadcast_to(blocker, index.shape).astype(int), distance


def _designed_contact(boxes: _Boxes, index, obstacle, distance) -> np.ndarray:
    """Whether boxes[index], the carried brick of a seated move, meets the obstacle z-boxes
    (len(index), 7) only as designed: wholly below its seat, or touching the seat without the
    move pushing into it (distance is the move's clearance)."""
    seat = boxes.seat[index]
    contact = boxes.has_seat[index] & (obstacle[:, 6] <= seat[:, 5] + _CONTACT_TOLERANCE_M)
    maybe = np.flatnonzero(boxes.has_seat[index] & ~contact & (distance >= -_CONTACT_TOLERANCE_M))
    contact[maybe] = np.abs(box_clearance_m(seat[maybe], obstacle[maybe])) <= _CONTACT_TOLERANCE_M
    return contact


def _against_ground(boxes: _Boxes):
    distance = boxes.boxes[:, 5]  # the ground is the half-space z <= 0
    keep = ~(boxes.has_seat & (boxes.seat[:, 5] >= -_CONTACT_TOLERANCE_M))  # wholly below the seat
    return _found(boxes, np.flatnonzero(keep), GROUND_ID, distance[keep])


def _against_belt(x: _Inputs, boxes: _Boxes):
    belt = np.broadcast_to(x.belt_box, boxes.boxes.shape)
    index = np.flatnonzero(aabbs_within(boxes.boxes, belt, x.horizon))
    distance = box_clearance_m(boxes.boxes[index], x.belt_box)
    keep = ~_designed_contact(boxes, index, belt[index], distance)
    return _found(boxes, index[keep], BELT_ID, distance[keep])


def _against_picked_brick(x: _Inputs, boxes: _Boxes):
    """The open fingers coming down beside the brick on the belt."""
    index = np.flatnonzero((boxes.phase == PHASES.index("pick")) & ~boxes.carrying)
    owner = boxes.owner[index]
    return _found(boxes, index, owner, box_clearance_m(boxes.boxes[index], x.lying[owner]))


def _against_placed(x: _Inputs, boxes: _Boxes, trees):
    """Bricks placed before each box's owner (and the owner itself after its release);
    trees: KD trees of the brick centres in 3D and in xy."""
    placed = x.designed
    index, other = _near_placed(x, boxes.boxes, trees)
    owner = boxes.owner[index]
    released = (other == owner) & (boxes.phase[index] == PHASES.index("retreat"))
    keep = (x.rank[other] < x.rank[owner]) | released
    index, other = index[keep], other[keep]
    keep = aabbs_within(boxes.boxes[index], placed[other], x.horizon)
    index, other = index[keep], other[keep]
    distance = box_clearance_m(boxes.boxes[index], placed[other])
    keep = ~_designed_contact(boxes, index, placed[other], distance)
    return _found(boxes, index[keep], other[keep], distance[keep])


def _near_placed(x: _Inputs, b, trees):
    """Pairs (box, brick) that may be within the horizon: (index into b, brick id), by
    bounding spheres around the brick centres; a box taller than wide (the lift from the belt
    to the top of a tall column) is bounded by a vertical cylinder instead."""
    length, width, height = x.dims
    half_xy = np.hypot(*aabb_half_xy(b))
    half_z = (b[:, 6] - b[:, 5]) / 2
    mid_z = (b[:, 5] + b[:, 6]) / 2
    disc = half_xy + np.hypot(length, width) / 2 + x.horizon
    tall = half_z > disc
    short = np.flatnonzero(~tall)
    i, j = pairs_within(np.column_stack([b[short, :2], mid_z[short]]),
                         np.hypot(half_xy[short], half_z[short]) + np.linalg.norm(x.dims) / 2 + x.horizon, trees[0])
    index, other = [short[i]], [j]
    tall = np.flatnonzero(tall)
    i, j = pairs_within(b[tall, :2], disc[tall], trees[1])
    near_z = np.abs(x.positions[j, 2] - mid_z[tall[i]]) <= half_z[tall[i]] + height / 2 + x.horizon
    index.append(tall[i[near_z]])
    other.append(j[near_z])
    return np.concatenate(index), np.concatenate(other)

"""Pre-flight approach sweep: does the hand, and the brick it carries, stay clear of the bricks
already placed, the belt and the ground on every move of the task loop?

Geometry. The tool always points straight down and every brick is a box turned only about z,
so every solid here is a *z-box*: a rectangle turned by a yaw about z, extruded over a z
interval. Boxes are (..., 7) arrays ``(x_m, y_m, yaw_rad, half_length_m, half_width_m,
z_low_m, z_high_m)`` in the world frame, the half length along the yaw. The signed distance
of two z-boxes is exact: the 2D signed distance of the rectangles (separating axes when they
overlap, corner distances when apart) combined with the gap of the z intervals. A vertical move
of a z-box sweeps a z-box (its z interval stretched), so descents and retreats are checked
exactly; the carry line turns the hand, so it is sampled and every sample's boxes are inflated
by how far any of their points can move before the next sample (a conservative check).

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

Not modelled: the arm above ``panda_link7`` (``panda_link6`` starts 0.16 m above the TCP,
whatever joint 7 does; the runtime contact test in the simulation still counts every link),
the pedestal, the next brick riding the belt, the moves from and back to the ready pose (never
lower than ``above``), the corners the simulator rounds (within ``blend_radius_m`` of ``above``) and the
deviation of the joint-space spline from the straight carry line between IK waypoints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from workbench.design.geometry import rectangle_signed_distance_m, wrap_half_turn_rad

from .cycle import MOVES, CycleKeyframes, CycleSettings, PickStation, cycle_keyframes
from .grasp import PANDA_FINGERS, FingerGeometry

__all__ = [
    "PHASES",
    "BELT_ID",
    "GROUND_ID",
    "GripperModel",
    "PANDA_GRIPPER",
    "box_clearance_m",
    "tool_boxes_to_world",
    "Blocked",
    "SweepReport",
    "approach_sweep",
]

PHASES = ("pick", "carry", "descend", "retreat")
# the sweep's phase of each move of the cycle
_PHASE_OF_MOVE = {"pick_descent": "pick", "lift": "pick", "carry": "carry", "place_descent": "descend",
                  "retreat": "retreat"}
BELT_ID = -1
GROUND_ID = -2

_BRICKS_PER_BATCH = 256
# bricks this close are touching by design (designed layers and corners meet exactly, up to
# rounding)
_CONTACT_TOLERANCE_M = 1e-6


@dataclass(frozen=True)
class GripperModel:
    """The Panda hand as z-boxes in the tool frame: tool pointing down, tool x along the brick's
    long axis, the fingers moving along tool y; heights are measured up from the TCP.

    fingers: pad length (along x), thickness (along y) and fingertip depth below the TCP
    (``planning.grasp``); pad_height_m: how far each pad reaches up from the fingertip;
    body_boxes_m: ``(half_x_m, half_y_m, bottom_m, top_m)`` boxes centred on the tool axis.
    Every box has a mirror twin or is centred, so the model is symmetric under a half turn about
    the tool axis: a tool yaw and that yaw + pi give the same clearances (the wrist choice of
    ``choose_tool_yaws`` does not matter here).
    """

    fingers: FingerGeometry = PANDA_FINGERS
    pad_height_m: float = 0.036
    body_boxes_m: tuple = ((0.0327, 0.1050, 0.0380, 0.1320), (0.0449, 0.0890, 0.1041, 0.1611))

    def tool_boxes(self, opening_m: float) -> np.ndarray:
        """(2 + B, 6) boxes in the tool frame, rows (x_m, y_m, half_x_m, half_y_m, bottom_m,
        top_m): the two finger pads with their inner faces opening_m from the tool axis (the
        finger joint position), then the body boxes."""
        f = self.fingers
        bottom = -f.tip_below_tcp_m
        top = bottom + self.pad_height_m
        y = opening_m + f.thickness_m / 2
        pads = [(0.0, s * y, f.length_m / 2, f.thickness_m / 2, bottom, top) for s in (-1.0, 1.0)]
        body = [(0.0, 0.0, hx, hy, lo, hi) for hx, hy, lo, hi in self.body_boxes_m]
        return np.array(pads + body, dtype=float)


# Measured on pybullet_data's franka_panda (collision meshes with trimesh, the URDF's joint
# origins, PyBullet's getClosestPoints for its 1 mm collision margin on meshes), rounded out to
# 0.1 mm (tests/planning/test_sweep.py re-measures):
# - pads: the flat 21 x 14 x 36 mm boxes of sim.robot.panda_urdf(flat_pads=True), inner face at
#   the finger joint position, 7.4 mm below to 28.6 mm above the TCP; taken from PANDA_FINGERS
#   (15 mm thick, tip 7 mm below the TCP) and 36 mm tall;
# - hand: convex hull of hand.obj, x +-0.0316, y -0.1040..0.1004, 0.0390..0.1309 m above the
#   TCP (panda_grasptarget is 0.105 m below the hand origin), + 1 mm margin, y made symmetric;
# - flange: convex hull of link7.obj in the hand frame (0.107 m above it, turned 45 deg),
#   x +-0.0439, y -0.0539..0.0879 (the drive housing on one side), 0.1052..0.1600 m above the
#   TCP, + 1 mm margin, y made symmetric.
PANDA_GRIPPER = GripperModel()


def box_clearance_m(a, b) -> np.ndarray:
    """Signed distance between z-boxes a and b, (..., 7) each (broadcast): the separating
    distance when apart, minus the penetration depth (the shortest move that separates them)
    when they overlap. Exact."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    dxy = rectangle_signed_distance_m(a, b)
    dz = np.maximum(a[..., 5] - b[..., 6], b[..., 5] - a[..., 6])
    # the Minkowski difference of two z-boxes is a rectangle times an interval: apart in either
    # factor, the distances add in quadrature; overlapping in both, the shallower one separates
    outside = np.maximum(dxy, dz)
    return np.where(outside > 0, np.hypot(np.maximum(dxy, 0.0), np.maximum(dz, 0.0)), outside)


def tool_boxes_to_world(tool_boxes, tcp_m, yaw_rad, rise_m=0.0) -> np.ndarray:
    """Tool-frame boxes (K, 6) (``GripperModel.tool_boxes``), or (P, K, 6) one set per pose, at
    TCP poses -> world z-boxes (P, K, 7).

    tcp_m: (P, 3); yaw_rad: (P,) tool yaw (tool x at yaw, tool y at yaw - pi/2, as in
    ``cartesian.tool_quaternions_xyzw``); rise_m: (P,) or scalar >= 0, a vertical sweep from the
    pose up by that much (the boxes' z intervals stretched).
    """
    boxes = np.asarray(tool_boxes, dtype=float)
    tcp = np.atleast_2d(np.asarray(tcp_m, dtype=float))
    yaw = np.broadcast_to(np.asarray(yaw_rad, dtype=float), tcp.shape[:1])[:, None]
    rise = np.broadcast_to(np.asarray(rise_m, dtype=float), tcp.shape[:1])[:, None]
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.empty((tcp.shape[0], boxes.shape[-2], 7))
    out[..., 0] = tcp[:, 0:1] + c * boxes[..., 0] + s * boxes[..., 1]
    out[..., 1] = tcp[:, 1:2] + s * boxes[..., 0] - c * boxes[..., 1]
    out[..., 2] = yaw
    out[..., 3] = boxes[..., 2]
    out[..., 4] = boxes[..., 3]
    out[..., 5] = tcp[:, 2:3] + boxes[..., 4]
    out[..., 6] = tcp[:, 2:3] + rise + boxes[..., 5]
    return out


@dataclass(frozen=True)
class Blocked:
    """A move of brick_id's cycle closer than the required clearance to blocker_id (a brick
    id, itself: on the belt when picked or once released; ``BELT_ID``; ``GROUND_ID``)."""

    brick_id: int
    blocker_id: int
    phase: str
    clearance_m: float


@dataclass(frozen=True)
class SweepReport:
    """phase_clearance_m: (N, 4) smallest clearance of each brick's moves (rows by brick id,
    columns ``PHASES``), metres, negative = penetration depth; ``inf`` where nothing lies within
    horizon_m. blocked: every (brick, blocker, phase) closer than required_clearance_m, with its
    smallest clearance, in build order, then phase, then blocker. keyframes: the cycles checked
    (``planning.cycle.CycleKeyframes``, (N, 3) arrays by brick id)."""

    phase_clearance_m: np.ndarray
    blocked: tuple
    required_clearance_m: float
    horizon_m: float
    keyframes: CycleKeyframes | None = None

    @property
    def clearance_m(self) -> np.ndarray:
        """(N,) smallest clearance over a brick's whole cycle, by brick id."""
        return np.min(self.phase_clearance_m, axis=1, initial=np.inf)

    @property
    def ok(self) -> bool:
        return not self.blocked

    @property
    def blocked_bricks(self) -> tuple:
        """Ids of the bricks with a blocked move, in build order."""
        return tuple(dict.fromkeys(b.brick_id for b in self.blocked))

    def as_dict(self) -> dict:
        """JSON-ready; clearances beyond the horizon are null."""

        def metres(value):
            return float(value) if np.isfinite(value) else None

        return {
            "ok": self.ok,
            "required_clearance_m": float(self.required_clearance_m),
            "horizon_m": float(self.horizon_m),
            "min_clearance_m": metres(np.min(self.clearance_m, initial=np.inf)),
            "phase_min_clearance_m": {
                phase: metres(np.min(self.phase_clearance_m[:, k], initial=np.inf)) for k, phase in enumerate(PHASES)
            },
            "blocked_bricks": [int(i) for i in self.blocked_bricks],
            "blocked": [
                {"brick_id": int(b.brick_id), "blocker_id": int(b.blocker_id), "phase": b.phase,
                 "clearance_m": float(b.clearance_m)}
                for b in self.blocked
            ],
            "clearance_m": [metres(c) for c in self.clearance_m],
        }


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
    gripper: GripperModel = PANDA_GRIPPER,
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
    key = {name: x.keyframes.point(name)[ids] for name in ("grasp", "align", "lift", "above", "place", "retreat")}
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
    index = np.flatnonzero(_aabbs_within(boxes.boxes, belt, x.horizon))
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
    keep = _aabbs_within(boxes.boxes[index], placed[other], x.horizon)
    index, other = index[keep], other[keep]
    distance = box_clearance_m(boxes.boxes[index], placed[other])
    keep = ~_designed_contact(boxes, index, placed[other], distance)
    return _found(boxes, index[keep], other[keep], distance[keep])


def _near_placed(x: _Inputs, b, trees):
    """Pairs (box, brick) that may be within the horizon: (index into b, brick id), by
    bounding spheres around the brick centres; a box taller than wide (the lift from the belt
    to the top of a tall column) is bounded by a vertical cylinder instead."""
    length, width, height = x.dims
    half_xy = np.hypot(*_aabb_half_xy(b))
    half_z = (b[:, 6] - b[:, 5]) / 2
    mid_z = (b[:, 5] + b[:, 6]) / 2
    disc = half_xy + np.hypot(length, width) / 2 + x.horizon
    tall = half_z > disc
    short = np.flatnonzero(~tall)
    i, j = _pairs_within(np.column_stack([b[short, :2], mid_z[short]]),
                         np.hypot(half_xy[short], half_z[short]) + np.linalg.norm(x.dims) / 2 + x.horizon, trees[0])
    index, other = [short[i]], [j]
    tall = np.flatnonzero(tall)
    i, j = _pairs_within(b[tall, :2], disc[tall], trees[1])
    near_z = np.abs(x.positions[j, 2] - mid_z[tall[i]]) <= half_z[tall[i]] + height / 2 + x.horizon
    index.append(tall[i[near_z]])
    other.append(j[near_z])
    return np.concatenate(index), np.concatenate(other)


def _pairs_within(centres, radii, tree):
    """(i, j): centre i within radii[i] of the tree's point j. Radii are binned (25 % wide) so
    each bin is one vectorised ``sparse_distance_matrix`` query."""
    if len(centres) == 0:
        return np.zeros(0, int), np.zeros(0, int)
    bins = np.floor(np.log(radii / np.min(radii)) / np.log(1.25)).astype(int)
    out_i, out_j = [], []
    for k in np.unique(bins):
        sel = np.flatnonzero(bins == k)
        pairs = cKDTree(centres[sel]).sparse_distance_matrix(tree, float(np.max(radii[sel])), output_type="ndarray")
        ok = pairs["v"] <= radii[sel][pairs["i"]]
        out_i.append(sel[pairs["i"][ok]])
        out_j.append(pairs["j"][ok])
    return np.concatenate(out_i), np.concatenate(out_j)


def _aabb_half_xy(b):
    """(half x, half y) of the axis-aligned bounding rectangles of z-boxes (M, 7)."""
    c, s = np.abs(np.cos(b[:, 2])), np.abs(np.sin(b[:, 2]))
    return c * b[:, 3] + s * b[:, 4], s * b[:, 3] + c * b[:, 4]


def _aabbs_within(a, b, gap_m) -> np.ndarray:
    """(M,) whether the axis-aligned bounding boxes of z-boxes a and b (M, 7) are within gap_m
    in every axis (if not, the boxes are farther apart than gap_m)."""
    ax, ay = _aabb_half_xy(a)
    bx, by = _aabb_half_xy(b)
    return ((np.abs(a[:, 0] - b[:, 0]) <= ax + bx + gap_m) & (np.abs(a[:, 1] - b[:, 1]) <= ay + by + gap_m)
            & (a[:, 5] <= b[:, 6] + gap_m) & (b[:, 5] <= a[:, 6] + gap_m))

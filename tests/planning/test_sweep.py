import dataclasses
import json
import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial import ConvexHull
from shapely.geometry import MultiPoint, Point

from workbench.design import generate_column, preset
from workbench.design.presets import PRESETS
from workbench.planning import (
    BELT_ID,
    GROUND_ID,
    PHASES,
    CycleSettings,
    PickStation,
    approach_sweep,
    box_clearance_m,
    build_order,
    choose_tool_yaws,
    tool_boxes_to_world,
)
from workbench.design.geometry import wrap_half_turn_rad
from workbench.design.geometry import rectangle_corners_xy as rectangle_corners
from workbench.planning.panda import PANDA_HAND

PANDA_FINGERS = PANDA_HAND.fingers

DIMS = np.array([0.10, 0.05, 0.025])
H = DIMS[2]
BELT_TOP = 0.10
PICK_XY = np.array([0.0, -0.6])
BELT_XY = np.array([[-0.6, -0.6], [0.08, -0.6]])
BELT_WIDTH = 0.14
DESCEND, RETREAT, PICK, CARRY = (PHASES.index(p) for p in ("descend", "retreat", "pick", "carry"))
TIP = PANDA_FINGERS.tip_below_tcp_m
PAD = PANDA_FINGERS.thickness_m
OPEN = PANDA_FINGERS.clearance_m


CYCLE_KEYS = {f.name for f in dataclasses.fields(CycleSettings)}
STATION_KEYS = ("belt_xy_m", "belt_width_m", "belt_top_z_m", "pick_xy_m")


def sweep_args(**kw):
    """approach_sweep's station, cycle and keywords from flat keywords (the tests' cases); the
    cycle lets the brick go at its seat (no place clearance) unless a case says otherwise."""
    station = dict(belt_xy_m=BELT_XY, belt_width_m=BELT_WIDTH, belt_top_z_m=BELT_TOP, pick_xy_m=PICK_XY)
    station.update({k: kw.pop(k) for k in STATION_KEYS if k in kw})
    cycle = dict(place_clearance_m=0.0)
    cycle.update({k: kw.pop(k) for k in list(kw) if k in CYCLE_KEYS})
    kw["station"] = PickStation(**station)
    kw["cycle"] = CycleSettings(**cycle)
    kw.setdefault("pick_tool_yaw_rad", 0.0)
    kw.setdefault("gripper", PANDA_HAND)
    return kw


def sweep(positions, yaw, order, **kw):
    return approach_sweep(np.asarray(positions, float), np.asarray(yaw, float), DIMS, np.asarray(order),
                          **sweep_args(**kw))


def box(x, y, yaw, half_length, half_width, z_low, z_high):
    return np.array([x, y, yaw, half_length, half_width, z_low, z_high], dtype=float)


def blocked_by(report):
    return {(b.brick_id, b.blocker_id, b.phase): b.clearance_m for b in report.blocked}


# -- box_clearance_m -----------------------------------------------------------------------

def test_box_clearance_known_answers():
    a = box(0, 0, 0, 0.05, 0.025, 0, 0.025)
    assert box_clearance_m(a, box(0.13, 0, 0, 0.05, 0.025, 0, 0.025)) == pytest.approx(0.03)
    # corner to corner, apart in x and y
    assert box_clearance_m(a, box(0.13, 0.09, 0, 0.05, 0.025, 0, 0.025)) == pytest.approx(np.hypot(0.03, 0.04))
    # overlapping by 1 cm along y (the shallower way out), 9 cm along x
    assert box_clearance_m(a, box(0.01, 0.04, 0, 0.05, 0.025, 0, 0.025)) == pytest.approx(-0.01)
    # stacked: apart in z only, then apart in xy and z
    assert box_clearance_m(a, box(0, 0, 0.3, 0.05, 0.025, 0.03, 0.05)) == pytest.approx(0.005)
    assert box_clearance_m(a, box(0.13, 0, 0, 0.05, 0.025, 0.029, 0.05)) == pytest.approx(np.hypot(0.03, 0.004))
    # overlapping in xy and z: the shallower of the two separates
    assert box_clearance_m(a, box(0, 0, 0, 0.05, 0.025, 0.02, 0.05)) == pytest.approx(-0.005)
    # a square turned 45 deg, its corner 1 cm from a face
    d = 0.05 + 0.01 + 0.02 * np.sqrt(2)
    assert box_clearance_m(a, box(d, 0, np.pi / 4, 0.02, 0.02, 0, 0.025)) == pytest.approx(0.01)


def minkowski_signed_distance(a, b):
    """Signed distance of two rectangles from their Minkowski difference (shapely)."""
    pa = rectangle_corners(a[:2], a[2], 2 * a[3], 2 * a[4])
    pb = rectangle_corners(b[:2], b[2], 2 * b[3], 2 * b[4])
    difference = MultiPoint((pb[:, None, :] - pa[None, :, :]).reshape(-1, 2)).convex_hull
    origin = Point(0, 0)
    if difference.contains(origin):
        return -difference.exterior.distance(origin)
    return difference.distance(origin)


rectangles = st.tuples(
    st.floats(-0.1, 0.1), st.floats(-0.1, 0.1), st.floats(-4, 4), st.floats(0.001, 0.06), st.floats(0.001, 0.06)
)


@given(rectangles, rectangles)
def test_rectangle_distance_matches_the_minkowski_difference(ra, rb):
    a, b = box(*ra, 0, 1), box(*rb, 0, 1)
    d = box_clearance_m(a, b)
    assert d == pytest.approx(minkowski_signed_distance(a, b), abs=1e-9)
    assert d == pytest.approx(box_clearance_m(b, a), abs=1e-12)


@given(rectangles, rectangles, st.floats(-0.05, 0.05), st.floats(0.005, 0.05), st.floats(0.005, 0.05))
def test_penetration_depth_is_the_shallowest_way_out(ra, rb, z_b, height_a, height_b):
    a, b = box(*ra, 0, height_a), box(*rb, z_b, z_b + height_b)
    d = float(box_clearance_m(a, b))
    corners = lambda r: np.array([[*c, z] for c in rectangle_corners(r[:2], r[2], 2 * r[3], 2 * r[4]) for z in r[5:]])
    hull = ConvexHull((corners(b)[:, None, :] - corners(a)[None, :, :]).reshape(-1, 3))
    offsets = hull.equations[:, 3]  # the origin's signed distances to the facet planes
    if np.all(offsets < -1e-9):  # inside the Minkowski difference: overlapping by the nearest facet
        assert d == pytest.approx(np.max(offsets), abs=1e-9)
    else:
        assert d >= -1e-9


def test_box_clearance_broadcasts():
    a = np.stack([box(0, 0, 0, 0.05, 0.025, 0, 0.025), box(1, 0, 0, 0.05, 0.025, 0, 0.025)])
    b = box(0.13, 0, 0, 0.05, 0.025, 0, 0.025)
    assert np.allclose(box_clearance_m(a, b), [0.03, 0.77])


# -- the gripper model ---------------------------------------------------------------------

def test_tool_boxes_put_the_pads_beside_the_brick():
    boxes = PANDA_HAND.tool_boxes(0.031)
    assert boxes.shape == (4, 6)
    inner = np.abs(boxes[:2, 1]) - boxes[:2, 3]
    assert np.allclose(inner, 0.031)
    assert np.allclose(boxes[:2, 3] * 2, PANDA_FINGERS.thickness_m)
    assert np.allclose(boxes[:2, 2] * 2, PANDA_FINGERS.length_m)
    assert np.allclose(boxes[:2, 4], -PANDA_FINGERS.tip_below_tcp_m)
    # the body boxes are centred: the model looks the same after a half turn
    world = tool_boxes_to_world(boxes, [[0.3, 0.2, 0.5]], [0.4])[0]
    turned = tool_boxes_to_world(boxes, [[0.3, 0.2, 0.5]], [0.4 + np.pi])[0]
    assert np.allclose(world[[1, 0, 2, 3], :2], turned[:, :2])


def test_tool_boxes_to_world_follows_the_tool_frame():
    # tool y is yaw - pi/2 (cartesian.tool_quaternions_xyzw): at yaw 0 it is world -y
    boxes = np.array([[0.01, 0.02, 0.005, 0.005, -0.01, 0.03]])
    world = tool_boxes_to_world(boxes, [[1.0, 2.0, 0.5]], [0.0], rise_m=[0.1])[0, 0]
    assert np.allclose(world, [1.01, 1.98, 0.0, 0.005, 0.005, 0.49, 0.63])


def urdf_origins(path):
    """{joint name: (xyz (3,), rpy (3,))} of a URDF."""
    out = {}
    for joint in ET.parse(path).getroot().iter("joint"):
        origin = joint.find("origin")
        out[joint.get("name")] = tuple(np.array(origin.get(k, "0 0 0").split(), float) for k in ("xyz", "rpy"))
    return out


def rot_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def body_boxes_contain(points_tool, margin_m):
    """(M,) whether each point (tool frame: x, y, height above the TCP), grown by margin_m, lies
    in one of the model's body boxes."""
    inside = np.zeros(len(points_tool), bool)
    for hx, hy, lo, hi in PANDA_HAND.body_boxes_m:
        inside |= ((np.abs(points_tool[:, 0]) + margin_m <= hx + 1e-6)
                   & (np.abs(points_tool[:, 1]) + margin_m <= hy + 1e-6)
                   & (points_tool[:, 2] - margin_m >= lo - 1e-6) & (points_tool[:, 2] + margin_m <= hi + 1e-6))
    return inside


def test_model_contains_the_panda_collision_meshes():
    pybullet_data = pytest.importorskip("pybullet_data")
    trimesh = pytest.importorskip("trimesh")
    root = os.path.join(pybullet_data.getDataPath(), "franka_panda")
    joints = urdf_origins(os.path.join(root, "panda.urdf"))
    tcp_in_hand = joints["panda_grasptarget_hand"][0][2]
    hand_turn = joints["panda_hand_joint"][1][2]
    flange = joints["panda_joint8"][0][2]

    def hull(name):
        return trimesh.load(os.path.join(root, "meshes", "collision", name), force="mesh").convex_hull.vertices

    def in_tool(points_hand):  # tool frame = hand frame moved to the TCP; heights point up
        return np.column_stack([points_hand[:, 0], points_hand[:, 1], tcp_in_hand - points_hand[:, 2]])

    hand = in_tool(hull("hand.obj"))
    link7 = in_tool((hull("link7.obj") - [0, 0, flange]) @ rot_z(-hand_turn).T)
    # PyBullet adds a 1 mm collision margin around mesh hulls
    assert body_boxes_contain(hand, 0.001).all()
    assert body_boxes_contain(link7, 0.001).all()
    # link6 (the last link not modelled) starts above the model, whatever joint 7 does
    xyz, rpy = joints["panda_joint7"]
    assert np.allclose(rpy, [np.pi / 2, 0, 0])
    link6_z7 = -(hull("link6.obj")[:, 1] - xyz[1])  # z in link7's frame: -y of link6's
    assert tcp_in_hand + flange - np.max(link6_z7) > 0.16 - 1e-3


def test_model_contains_the_simulated_flat_pads():
    pytest.importorskip("pybullet")
    from workbench.sim.panda import panda_urdf

    path = panda_urdf(PANDA_HAND)
    joints = urdf_origins(path)
    links = {link.get("name"): link for link in ET.parse(path).getroot().iter("link")}
    collision = links["panda_leftfinger"].find("collision")
    size = np.array(collision.find("geometry/box").get("size").split(), float)
    centre = np.array(collision.find("origin").get("xyz").split(), float)
    finger_z = joints["panda_finger_joint1"][0][2]
    tcp_in_hand = joints["panda_grasptarget_hand"][0][2]
    pad_bottom = tcp_in_hand - (finger_z + centre[2] + size[2] / 2)
    pad_top = tcp_in_hand - (finger_z + centre[2] - size[2] / 2)
    model = PANDA_HAND.tool_boxes(0.03)[1]
    assert centre[1] - size[1] / 2 == pytest.approx(0.0)  # inner face at the joint position
    assert model[1] - model[3] == pytest.approx(0.03)
    assert 2 * model[2] >= size[0] - 1e-9 and 2 * model[3] >= size[1] - 1e-9
    assert model[5] >= pad_top - 1e-9
    # PANDA_FINGERS puts the fingertip 7 mm below the TCP; the flat pad reaches 7.4 mm
    assert model[4] == pytest.approx(pad_bottom, abs=0.5e-3)


def test_model_contains_what_pybullet_collides_with():
    p = pytest.importorskip("pybullet")
    from workbench.planning import tool_quaternions_xyzw
    from workbench.sim.panda import panda_urdf

    client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(panda_urdf(PANDA_HAND), [0, 0, 0], useFixedBase=True, physicsClientId=client)
        target, quat = [0.5, 0.0, 0.3], tool_quaternions_xyzw([0.0])[0].tolist()
        for _ in range(40):
            q = p.calculateInverseKinematics(body, 11, target, quat, maxNumIterations=200, residualThreshold=1e-9,
                                             physicsClientId=client)
            for j, value in enumerate(q[:7]):
                p.resetJointState(body, j, value, physicsClientId=client)
        opening = 0.031
        for j in (9, 10):
            p.resetJointState(body, j, opening, physicsClientId=client)
        state = p.getLinkState(body, 11, computeForwardKinematics=True, physicsClientId=client)
        tcp = np.array(state[4])
        assert np.allclose(tcp, target, atol=1e-5) and np.allclose(np.abs(state[5]), np.abs(quat), atol=1e-5)
        probe_radius = 0.0005
        probe = p.createMultiBody(0, p.createCollisionShape(p.GEOM_SPHERE, radius=probe_radius,
                                                            physicsClientId=client), physicsClientId=client)
        model = tool_boxes_to_world(PANDA_HAND.tool_boxes(opening), tcp[None], [0.0])[0]

        def inside_pybullet(point):
            p.resetBasePositionAndOrientation(probe, point.tolist(), [0, 0, 0, 1], physicsClientId=client)
            contacts = p.getClosestPoints(body, probe, 0.0, physicsClientId=client)
            return any(c[3] in (6, 8, 9, 10) and c[8] < -probe_radius for c in contacts)

        # the probe sees the links: the pad centres (tool y is world -y here) and the palm
        for centre in ([0, opening + 0.007, 0.0106], [0, -opening - 0.007, 0.0106], [0, 0, 0.08]):
            assert inside_pybullet(tcp + np.array(centre) * [1, -1, 1])
        rng = np.random.default_rng(0)
        # heights above the TCP below link6, the first link not modelled
        points = tcp + rng.uniform([-0.08, -0.14, -0.03], [0.08, 0.14, 0.155], (1500, 3))
        for point in points:
            outside = np.min(box_clearance_m(model, box(*point[:2], 0, 0, 0, point[2], point[2])))
            # the fingertip is 0.4 mm lower than PANDA_FINGERS says
            assert outside < 0.0005 or not inside_pybullet(point), point - tcp
    finally:
        p.disconnect(client)


# -- known answers -------------------------------------------------------------------------

def side_by_side(gap_m):
    """Brick 0 and a neighbour whose long face is gap_m from brick 0's, same layer."""
    return np.array([[0.0, 0.0, H / 2], [0.0, DIMS[1] + gap_m, H / 2]]), np.zeros(2)


def test_neighbour_inside_the_closed_fingers_blocks_descent_and_retreat():
    positions, yaw = side_by_side(0.010)
    report = sweep(positions, yaw, [1, 0])
    found = blocked_by(report)
    assert found[(0, 1, "descend")] == pytest.approx(0.010 - PAD)
    assert found[(0, 1, "retreat")] == pytest.approx(0.010 - PAD - OPEN)
    assert report.blocked_bricks == (0,) and not report.ok
    assert report.phase_clearance_m[0, RETREAT] == pytest.approx(0.010 - PAD - OPEN)
    # placed the other way round, the neighbour is the one that cannot be set down
    found = blocked_by(sweep(positions, yaw, [0, 1]))
    assert set(found) == {(1, 0, "descend"), (1, 0, "retreat")}


def test_neighbour_beside_the_open_fingers_blocks_only_the_retreat():
    positions, yaw = side_by_side(0.022)
    report = sweep(positions, yaw, [1, 0])
    assert blocked_by(report) == {(0, 1, "retreat"): pytest.approx(0.022 - PAD - OPEN)}
    # closed on the brick, the fingers keep 7 mm from the neighbour
    assert report.phase_clearance_m[0, DESCEND] == pytest.approx(0.022 - PAD)


def test_neighbour_clear_of_the_open_fingers():
    positions, yaw = side_by_side(0.030)
    report = sweep(positions, yaw, [1, 0])
    assert report.ok
    # the nearest thing on the way out is the brick just released, beside the open fingers
    assert report.phase_clearance_m[0, RETREAT] == pytest.approx(OPEN)
    assert report.phase_clearance_m[0, PICK] == pytest.approx(OPEN)


def plus_layer():
    """A bar of 5 along x and two arms of 2 along y butting on its middle brick (id 2)."""
    gap = 0.005
    bar = [(i * (0.10 + gap), 0.0, 0.0) for i in range(-2, 3)]
    arm_start = 0.025 + gap + 0.05
    arms = [(0.0, s * (arm_start + k * 0.105), np.pi / 2) for s in (1, -1) for k in range(2)]
    bricks = bar + arms
    return np.array([[x, y, H / 2] for x, y, _ in bricks]), np.array([b[2] for b in bricks])


def test_plus_layer_needs_the_bar_before_the_arms():
    positions, yaw = plus_layer()
    order = build_order(positions, yaw, np.zeros(len(yaw), int), DIMS, PANDA_FINGERS).order
    assert sweep(positions, yaw, order).ok
    # arms first: the middle bar brick's fingers land on the arms' ends (5 mm from its faces)
    found = blocked_by(sweep(positions, yaw, [5, 6, 7, 8, 0, 1, 2, 3, 4]))
    assert set(found) == {(2, arm, phase) for arm in (5, 7) for phase in ("descend", "retreat")}
    assert found[(2, 5, "descend")] == pytest.approx(0.005 - PAD)
    # open, a pad would be 16 mm into the arm across but only 15.5 mm deep: the way out is up
    assert found[(2, 5, "retreat")] == pytest.approx(-(H - (H / 2 + 0.004 - TIP)))


def carry_over(top_gap_m):
    """Brick 0 carried along a level line 0.6 m up; brick 1, placed before, under the line
    with its top top_gap_m below the carried brick."""
    place_z = 0.5
    line_z = place_z + 0.004 + 0.10  # above the target: the lift rises to it
    carried_bottom = line_z - 0.004 - H / 2
    positions = np.array([[0.5, 0.0, place_z], [0.25, 0.0, carried_bottom - top_gap_m - H / 2]])
    return sweep(positions, np.zeros(2), [1, 0], pick_xy_m=(0.0, 0.0), belt_xy_m=[[-0.6, 0.0], [0.08, 0.0]])


def test_brick_under_the_carry_line_is_hit():
    report = carry_over(0.001)
    assert blocked_by(report) == {(0, 1, "carry"): pytest.approx(0.001)}
    report = carry_over(0.003)
    assert report.ok
    # level, without turning: the samples' growth is horizontal only, the answer exact
    assert report.phase_clearance_m[0, CARRY] == pytest.approx(0.003)


def test_belt_and_ground_clearance():
    positions = np.array([[0.3, 0.2, H / 2]])
    # required 2 cm: every pick clearance is listed
    found = blocked_by(sweep(positions, [0.0], [0], clearance_m=0.02, horizon_m=0.03))
    assert found[(0, BELT_ID, "pick")] == pytest.approx(H / 2 + 0.004 - TIP)
    assert found[(0, 0, "pick")] == pytest.approx(OPEN)  # the brick on the belt
    assert found[(0, GROUND_ID, "descend")] == pytest.approx(H / 2 + 0.004 - TIP)
    # the tool centre 6 mm below the brick centre: the fingertips go 0.5 mm into belt and ground
    found = blocked_by(sweep(positions, [0.0], [0], tcp_above_centre_m=-0.006))
    assert found[(0, BELT_ID, "pick")] == pytest.approx(H / 2 - 0.006 - TIP)
    assert found[(0, GROUND_ID, "descend")] == pytest.approx(H / 2 - 0.006 - TIP)
    assert found[(0, GROUND_ID, "retreat")] == pytest.approx(H / 2 - 0.006 - TIP)


def test_carried_brick_may_touch_what_the_design_makes_it_touch():
    # corner bricks of the polygon presets touch; the layer below carries the brick
    positions = np.array([[0.0, 0.0, H / 2], [0.075, 0.075, H / 2], [0.0, 0.0, 1.5 * H]])
    yaw = np.array([0.0, np.pi / 2, 0.3])
    corner = box_clearance_m(box(0, 0, 0, 0.05, 0.025, 0, H), box(0.075, 0.075, np.pi / 2, 0.05, 0.025, 0, H))
    assert corner == pytest.approx(0.0, abs=1e-12)
    assert sweep(positions, yaw, [0, 1, 2]).ok
    # ... but not what it would push into: corners overlapping by 1 mm are a collision
    positions[1, :2] -= 0.001
    assert blocked_by(sweep(positions, yaw, [0, 1, 2])) == {(1, 0, "descend"): pytest.approx(-0.001)}


def test_empty_column():
    report = sweep(np.zeros((0, 3)), np.zeros(0), np.zeros(0, int))
    assert report.ok and report.clearance_m.shape == (0,)
    assert report.as_dict()["min_clearance_m"] is None


# -- properties ----------------------------------------------------------------------------

scenes = st.tuples(
    st.lists(st.tuples(st.floats(-0.12, 0.12), st.floats(-0.12, 0.12), st.integers(0, 2), st.floats(-1.6, 1.6)),
             min_size=1, max_size=5),
    st.floats(-1.6, 1.6),
)


def scene_arrays(scene):
    bricks, _ = scene
    positions = np.array([[x, y, (k + 0.5) * H] for x, y, k, _ in bricks])
    yaw = np.array([b[3] for b in bricks])
    return positions, yaw


def retreat_by_sampling(positions, yaw, order, brick, step_m=5e-5):
    """The retreat clearance of one brick, the open hand sampled every step_m on the way up."""
    opening = DIMS[1] / 2 + OPEN
    heights = np.arange(0.0, 0.10 + step_m / 2, step_m)
    tcp = positions[brick] + [0, 0, 0.004] + heights[:, None] * [0, 0, 1]
    place_yaw = 0.0 + wrap_half_turn_rad(yaw[brick] - 0.0)
    hand = tool_boxes_to_world(PANDA_HAND.tool_boxes(opening), tcp, np.full(len(tcp), place_yaw))
    rank = list(order).index(brick)
    placed = [np.array([*positions[j, :2], yaw[j], 0.05, 0.025, positions[j, 2] - H / 2, positions[j, 2] + H / 2])
              for j in order[:rank + 1]]
    belt = box(*(BELT_XY[0] + BELT_XY[1]) / 2, 0.0, 0.34, BELT_WIDTH / 2, 0.0, BELT_TOP)
    distances = [box_clearance_m(hand, obstacle) for obstacle in placed + [belt]] + [hand[..., 5]]
    return float(np.min(distances))


@given(scenes)
def test_vertical_sweeps_are_exact(scene):
    positions, yaw = scene_arrays(scene)
    order = np.argsort(positions[:, 2], kind="stable")
    report = sweep(positions, yaw, order, horizon_m=1.0)
    for brick in order:
        sampled = retreat_by_sampling(positions, yaw, order, brick)
        exact = report.phase_clearance_m[brick, RETREAT]
        # the swept boxes hold every sample, and no sample is more than half a step off
        assert exact <= sampled + 1e-12
        assert sampled - exact <= 5e-5


@given(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), st.floats(-0.06, 0.06), st.floats(-0.04, 0.04),
       st.floats(0.0, 1.6))
def test_sampled_carry_is_conservative(place_yaw, pick_yaw, offset_m, height_m, obstacle_yaw):
    # brick 0 is carried from (0, -0.4) to above (0.4, 0.1, ...) at a slant, turning; brick 1
    # (placed before) sits near the middle of the line
    target = np.array([0.4, 0.1, 0.2])
    lift = np.array([0.0, -0.4, BELT_TOP + H / 2 + 0.004 + 0.25])
    above = target + [0, 0, 0.104]
    middle = (lift + above) / 2
    obstacle = middle + [offset_m, offset_m, height_m - 0.03]
    positions = np.array([target, obstacle])
    report = sweep(positions, [place_yaw, obstacle_yaw], [1, 0], pick_xy_m=lift[:2], pick_tool_yaw_rad=pick_yaw,
                   belt_xy_m=[[-0.6, -0.4], [0.08, -0.4]], horizon_m=1.0)
    # the same line, sampled 25x finer without growing the boxes
    place_tool = pick_yaw + wrap_half_turn_rad(place_yaw - pick_yaw)
    s = np.linspace(0, 1, 6001)
    tcp = lift + s[:, None] * (above - lift)
    tool_yaw = pick_yaw + s * (place_tool - pick_yaw)
    brick = [0, 0, 0.05, 0.025, -0.004 - H / 2, -0.004 + H / 2]
    tool = np.vstack([PANDA_HAND.tool_boxes(DIMS[1] / 2), brick])
    hand = tool_boxes_to_world(tool, tcp, tool_yaw)
    fine = float(np.min(box_clearance_m(hand, box(*obstacle[:2], obstacle_yaw, 0.05, 0.025, obstacle[2] - H / 2,
                                                  obstacle[2] + H / 2))))
    coarse = report.phase_clearance_m[0, CARRY]
    assert coarse <= fine + 1e-9
    assert coarse >= fine - 0.01


def transform(scene_positions, yaw, angle, shift):
    R = rot_z(angle)[:2, :2]
    positions = scene_positions.copy()
    positions[:, :2] = scene_positions[:, :2] @ R.T + shift
    return positions, yaw + angle, R, shift


@given(scenes, st.floats(-np.pi, np.pi), st.floats(-2, 2), st.floats(-2, 2))
def test_moving_the_whole_cell_changes_nothing(scene, angle, tx, ty):
    positions, yaw = scene_arrays(scene)
    pick_yaw = scene[1]
    order = np.argsort(positions[:, 2], kind="stable")
    # the pick station close to the column, so the belt and the carry matter too
    pick, belt = np.array([0.0, -0.25]), np.array([[-0.6, -0.25], [0.08, -0.25]])
    before = sweep(positions, yaw, order, pick_xy_m=pick, pick_tool_yaw_rad=pick_yaw, belt_xy_m=belt, horizon_m=1.0,
                   clearance_m=0.01)
    moved, moved_yaw, R, shift = transform(positions, yaw, angle, np.array([tx, ty]))
    after = sweep(moved, moved_yaw, order, pick_xy_m=pick @ R.T + shift, pick_tool_yaw_rad=pick_yaw + angle,
                  belt_xy_m=belt @ R.T + shift, horizon_m=1.0, clearance_m=0.01)
    assert np.allclose(before.phase_clearance_m, after.phase_clearance_m, atol=1e-9)
    assert [(b.brick_id, b.blocker_id, b.phase) for b in before.blocked] == [
        (b.brick_id, b.blocker_id, b.phase) for b in after.blocked
    ]


@given(scenes)
def test_a_half_turn_of_the_hand_changes_nothing(scene):
    positions, yaw = scene_arrays(scene)
    pick_yaw = scene[1]
    order = np.argsort(positions[:, 2], kind="stable")
    kw = dict(pick_xy_m=(0.0, -0.25), belt_xy_m=[[-0.6, -0.25], [0.08, -0.25]], horizon_m=1.0)
    place = pick_yaw + wrap_half_turn_rad(yaw - pick_yaw)
    default = sweep(positions, yaw, order, pick_tool_yaw_rad=pick_yaw, **kw)
    flipped = sweep(positions, yaw, order, pick_tool_yaw_rad=pick_yaw + np.pi, place_tool_yaw_rad=place + np.pi, **kw)
    assert np.allclose(default.phase_clearance_m, flipped.phase_clearance_m, atol=1e-9)


def test_as_dict_is_json_ready():
    positions, yaw = side_by_side(0.010)
    data = sweep(positions, yaw, [1, 0]).as_dict()
    assert json.loads(json.dumps(data)) == data
    assert data["ok"] is False and data["blocked_bricks"] == [0]
    assert data["blocked"][0] == {"brick_id": 0, "blocker_id": 1, "phase": "descend",
                                  "clearance_m": pytest.approx(0.010 - PAD)}
    assert data["phase_min_clearance_m"]["carry"] is None  # nothing within the horizon


# -- bad input -----------------------------------------------------------------------------

@pytest.mark.parametrize(
    "change, message",
    [
        (dict(clearance_m=-0.001), "clearance_m must be >= 0"),
        (dict(horizon_m=0.001), "horizon_m must be > 0.002"),
        (dict(order=[0, 0]), "order must be a permutation"),
        (dict(order=[0]), "order must be a permutation"),
        (dict(order=[0.0, 1.0]), "order must be a permutation"),
        (dict(yaw=[0.0]), r"yaw_rad must have shape \(2,\)"),
        (dict(positions=[[0, 0], [0, 1]]), r"positions_m must have shape \(N, 3\)"),
        (dict(dims_m=[0.1, -0.05, 0.025]), "dims_m must be positive"),
        (dict(dims_m=[0.1, 0.09, 0.025]), "width must be at most"),
        (dict(pick_xy_m=[0.0, 0.0, 0.0]), r"pick_xy_m must have shape \(2,\) or \(2, 2\)"),
        (dict(pick_tool_yaw_rad=[0.0, 0.0, 0.0]), "pick_tool_yaw_rad must be a scalar"),
        (dict(place_tool_yaw_rad=[0.0, 0.3]), "place_tool_yaw_rad must equal yaw_rad modulo pi"),
        (dict(belt_width_m=0.0), "belt_width_m must be > 0"),
        (dict(belt_xy_m=[[0, 0], [0, 0]]), "belt_xy_m must be two distinct points"),
        (dict(belt_top_z_m=-0.1), "belt_top_z_m must be >= 0"),
        (dict(tcp_above_centre_m=0.02), "tcp_above_centre_m must be within"),
        (dict(step_m=0.0), "step_m must be > 0"),
        (dict(eta_m=-1.0), "eta_m must be >= 0"),
        (dict(positions=[[0, 0, np.nan], [0, 1, 0]]), "positions_m must be finite"),
    ],
)
def test_bad_input_names_the_parameter(change, message):
    positions, yaw = side_by_side(0.03)
    args = dict(positions=positions, yaw=yaw, dims_m=DIMS, order=[1, 0])
    args.update(change)
    positions, yaw, dims, order = (np.asarray(args.pop(k)) for k in ("positions", "yaw", "dims_m", "order"))
    with pytest.raises(ValueError, match=message):
        approach_sweep(positions.astype(float), yaw.astype(float), dims, order, **sweep_args(**args))


# -- the presets ---------------------------------------------------------------------------

def preset_sweep(name, layers=17, **kw):
    """The sweep as the simulation sets it up: build order, layout, the belt of the cell built on
    that layout, tool yaws by the wrist model of the arm on that layout, the task's cycle."""
    from workbench.sim.robot_cell import RobotCell

    cell = RobotCell()
    column = generate_column(preset(name, layers=layers))
    dims = np.asarray(column.brick_dims_m)
    order = build_order(column.positions_m, column.yaw_rad, column.layer, dims, cell.gripper.fingers).order
    layout = cell.layout(column.positions_m)
    station = cell.belt.placed(layout).station(dims[0])
    pick_yaw, place_yaw = np.empty(len(column)), np.empty(len(column))
    for i in range(len(column)):
        place = column.positions_m[i] + [0, 0, 0.004]
        pick_yaw[i], place_yaw[i], _ = choose_tool_yaws(station.belt_yaw_rad, station.pick_xy_m, column.yaw_rad[i],
                                                        place, lambda t, xy: layout.wrist_angle_rad(cell.arm, t, xy),
                                                        cell.arm.limits)
    kw.setdefault("gripper", cell.gripper)
    return column, approach_sweep(column.positions_m, column.yaw_rad, dims, order, station, pick_yaw, place_yaw, **kw)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_has_a_clear_approach(name):
    column, report = preset_sweep(name)
    assert report.ok, report.blocked[:5]
    phase_min = report.phase_clearance_m.min(axis=0)
    # the open fingers beside the brick on the belt and the one just released
    assert phase_min[PICK] == pytest.approx(OPEN) and phase_min[RETREAT] == pytest.approx(OPEN)
    # set down with every neighbour at least 5 mm (the rows' gap) from the brick or the fingers
    assert phase_min[DESCEND] >= 0.005 - 1e-9
    # the line to above the target stays more than the horizon above the column
    assert np.isinf(phase_min[CARRY])

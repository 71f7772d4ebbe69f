import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from workbench.planning import (
    build_order,
    choose_tool_yaws,
    distance_to_line_m,
    finger_footprints,
    straight_line,
    tool_quaternions_xyzw,
    tool_yaw_options,
)
from workbench.design.geometry import wrap_half_turn_rad
from workbench.planning.grasp import MAX_FALLBACK_TURN_RAD
from workbench.planning.panda import PANDA_ARM, PANDA_HAND, PANDA_LIMITS

PANDA_FINGERS = PANDA_HAND.fingers
# the Panda's wrist model for a base at the origin facing +x
panda_wrist_angle_rad = PANDA_ARM.wrist_angle_rad
PANDA_WRIST = (panda_wrist_angle_rad, PANDA_LIMITS)

DIMS = np.array([0.10, 0.05, 0.025])


def test_straight_line_stays_on_line_and_respects_steps():
    p0, p1 = np.array([0.5, -0.2, 0.3]), np.array([0.1, 0.4, 0.55])
    path = straight_line(p0, p1, 0.3, -1.2, max_step_m=0.01, max_step_rad=np.deg2rad(2))
    assert np.allclose(path.positions_m[0], p0) and np.allclose(path.positions_m[-1], p1)
    assert np.max(distance_to_line_m(path.positions_m, p0, p1)) < 1e-12
    steps = np.linalg.norm(np.diff(path.positions_m, axis=0), axis=1)
    assert np.max(steps) <= 0.01 + 1e-12
    assert np.max(np.abs(np.diff(path.yaw_rad))) <= np.deg2rad(2) + 1e-12
    assert path.yaw_rad[0] == pytest.approx(0.3) and path.yaw_rad[-1] == pytest.approx(-1.2)
    # uniform progress: the yaw turns in proportion to the distance travelled
    travelled = np.linalg.norm(path.positions_m - p0, axis=1) / np.linalg.norm(p1 - p0)
    assert np.allclose((path.yaw_rad - 0.3) / (-1.5), travelled)
    assert path.length_m == pytest.approx(np.linalg.norm(p1 - p0))


def test_yaw_interpolation_is_the_quaternion_slerp():
    from scipy.spatial.transform import Slerp

    path = straight_line([0, 0, 0], [0.1, 0, 0], 0.2, 1.0)
    quats = path.quaternions_xyzw
    slerp = Slerp([0, 1], Rotation.from_quat(quats[[0, -1]]))(path.s)
    assert np.allclose(np.abs(np.sum(slerp.as_quat() * quats, axis=1)), 1.0)


def test_tool_points_down():
    z = Rotation.from_quat(tool_quaternions_xyzw([0.0, 1.0, -2.0])).apply([0, 0, 1])
    assert np.allclose(z, [0, 0, -1])


def test_wrap_half_turn():
    assert wrap_half_turn_rad(np.pi) == pytest.approx(0.0)
    assert wrap_half_turn_rad(-np.pi / 2) == pytest.approx(np.pi / 2)
    assert wrap_half_turn_rad(np.deg2rad(100)) == pytest.approx(np.deg2rad(-80))


def test_choose_tool_yaws_keeps_wrist_inside_and_turns_little():
    rng = np.random.default_rng(1)
    for _ in range(200):
        pick_yaw, place_yaw = rng.uniform(-np.pi / 2, np.pi / 2, 2)
        pick_xy, place_xy = rng.uniform(-0.6, 0.6, (2, 2))
        pick_tool, place_tool, margin = choose_tool_yaws(pick_yaw, pick_xy, place_yaw, place_xy, *PANDA_WRIST)
        assert abs(place_tool - pick_tool) <= np.pi / 2 + 1e-12
        assert wrap_half_turn_rad(pick_tool - pick_yaw) == pytest.approx(0.0, abs=1e-12)
        assert wrap_half_turn_rad(place_tool - place_yaw) == pytest.approx(0.0, abs=1e-12)
        q7 = panda_wrist_angle_rad(np.array([pick_tool, place_tool]), np.array([pick_xy, place_xy]))
        if margin >= 0:
            assert np.all(np.abs(q7) <= 2.8973 + 1e-9)


def test_tool_yaw_options_are_the_half_turn_grasps_best_first():
    rng = np.random.default_rng(2)
    seen_fallbacks = 0
    for _ in range(300):
        pick_yaw, place_yaw = rng.uniform(-np.pi / 2, np.pi / 2, 2)
        pick_xy, place_xy = rng.uniform(-0.6, 0.6, (2, 2))
        options = tool_yaw_options(pick_yaw, pick_xy, place_yaw, place_xy, *PANDA_WRIST)
        assert options[0] == choose_tool_yaws(pick_yaw, pick_xy, place_yaw, place_xy, *PANDA_WRIST)
        first, fallback = options[:3], options[3:]
        # the quarter-turn grasps, best wrist margin first, a half turn of the tool apart
        margins = [m for _, _, m in first]
        assert margins == sorted(margins, reverse=True)
        assert len({round(place - pick, 9) for pick, place, _ in first}) == 1
        assert np.allclose(np.diff(sorted(pick for pick, _, _ in first)), np.pi)
        turn = first[0][1] - first[0][0]
        assert abs(turn) <= np.pi / 2 + 1e-12
        # the other way round only where that turn is short enough
        assert len(fallback) in (0, 3)
        if fallback:
            seen_fallbacks += 1
            other = fallback[0][1] - fallback[0][0]
            assert abs(other) <= MAX_FALLBACK_TURN_RAD + 1e-12
            assert abs(abs(turn - other) - np.pi) < 1e-9
            # either way the brick lands on its target (a brick is symmetric under a half turn)
            assert wrap_half_turn_rad(fallback[0][1] - place_yaw) == pytest.approx(0.0, abs=1e-9)
        else:
            assert abs(turn) < np.pi - MAX_FALLBACK_TURN_RAD + 1e-9
    assert seen_fallbacks > 0


def plus_layer():
    """A bar of 5 along x and two arms of 2 along y butting on its middle brick, gap 0.005."""
    gap = 0.005
    bar = [(i * (0.10 + gap), 0.0, 0.0) for i in range(-2, 3)]
    arm_start = 0.025 + gap + 0.05
    arms = [(0.0, s * (arm_start + k * 0.105), np.pi / 2) for s in (1, -1) for k in range(2)]
    # arms listed first to prove the order is computed, not inherited
    bricks = arms + bar
    positions = np.array([[x, y, 0.0125] for x, y, _ in bricks])
    yaw = np.array([b[2] for b in bricks])
    return positions, yaw


def test_build_order_places_the_bar_before_the_arms():
    positions, yaw = plus_layer()
    result = build_order(positions, yaw, np.zeros(len(yaw), int), DIMS, PANDA_FINGERS)
    assert result.conflicts == ()
    order = list(result.order)
    assert sorted(order) == list(range(9))
    middle_bar = 6  # bar index 2 of 5, after the four arm bricks
    for arm in (0, 2):  # the arm bricks that butt on the bar's middle brick
        assert order.index(middle_bar) < order.index(arm)


def test_parallel_rows_leave_room_for_the_fingers():
    # rows 0.079 m apart: the 0.029 m gap must fit one finger with its clearance
    positions = np.array([[x, y, 0.0125] for y in (0.0, 0.079) for x in (-0.105, 0.0, 0.105)])
    yaw = np.zeros(6)
    result = build_order(positions, yaw, np.zeros(6, int), DIMS, PANDA_FINGERS)
    assert result.conflicts == ()
    assert list(result.order) == list(range(6))
    pads = finger_footprints(positions[0], 0.0, DIMS, PANDA_FINGERS)
    assert np.max(pads[:, :, 1]) < 0.079 - 0.025
    assert PANDA_FINGERS.clearance_m > 0


def test_build_order_reports_impossible_pairs():
    # two bricks side by side with a 2 mm gap: neither can be gripped after the other
    positions = np.array([[0.0, 0.0, 0.0125], [0.0, 0.052, 0.0125]])
    result = build_order(positions, np.zeros(2), np.zeros(2, int), DIMS, PANDA_FINGERS)
    assert result.conflicts == ((0, 1),)


def test_tool_rotation_matrix_and_quaternion_are_rz_yaw_rx_pi():
    from scipy.spatial.transform import Rotation

    from workbench.planning.cartesian import tool_quaternions_xyzw, tool_rotation_matrix

    yaws = np.linspace(-4.0, 4.0, 17)
    expected = (Rotation.from_euler("z", yaws[:, None]) * Rotation.from_euler("x", np.pi)).as_matrix()  # scipy's own
    np.testing.assert_allclose(tool_rotation_matrix(yaws), expected, atol=1e-12)
    np.testing.assert_allclose(Rotation.from_quat(tool_quaternions_xyzw(yaws)).as_matrix(), expected, atol=1e-12)
    for yaw, R in zip(yaws, expected):
        np.testing.assert_allclose(tool_rotation_matrix(yaw), R, atol=1e-12)

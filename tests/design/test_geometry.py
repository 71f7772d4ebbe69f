"""The planar conversions of design/geometry.py: one home per transform, checked by property."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from workbench.design.geometry import wrap_half_turn_deg, wrap_half_turn_rad

angles_deg = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False)


@given(angles_deg)
def test_the_half_turn_wraps_agree_and_land_in_the_half_open_range(a_deg):
    deg = float(wrap_half_turn_deg(a_deg))
    rad = float(wrap_half_turn_rad(np.radians(a_deg)))
    assert -90.0 < deg <= 90.0 and -np.pi / 2 < rad <= np.pi / 2
    # the same axis: equal up to rounding, or the two ends of the range (+-90 deg)
    d = abs(deg - np.degrees(rad))
    assert d < 1e-7 or abs(d - 180.0) < 1e-7
    # a half turn is the identity on an axis
    assert abs(float(wrap_half_turn_deg(a_deg + 180.0)) - deg) < 1e-7 or abs(deg) > 90.0 - 1e-7


def test_known_values():
    np.testing.assert_array_equal(wrap_half_turn_deg([-90.0, 90.0, 91.0, -91.0, 180.0, 270.0, 0.0]),
                                  [90, 90, -89, 89, 0, 90, 0])
    np.testing.assert_allclose(wrap_half_turn_rad([-np.pi / 2, np.pi, 3 * np.pi / 4]), [np.pi / 2, 0.0, -np.pi / 4],
                               atol=1e-15)


@given(st.floats(-10, 10), st.floats(-10, 10), st.floats(-7, 7))
def test_rotate_xy_keeps_lengths_and_turns_counter_clockwise(x, y, yaw):
    from workbench.design.geometry import rotate_xy

    out = rotate_xy([x, y], yaw)
    assert abs(np.hypot(*out) - np.hypot(x, y)) < 1e-9
    np.testing.assert_allclose(rotate_xy(out, -yaw), [x, y], atol=1e-9)
    np.testing.assert_allclose(rotate_xy([1.0, 0.0], np.pi / 2), [0.0, 1.0], atol=1e-15)


def test_the_pose_matrix_is_rotate_xy_with_a_translation():
    from workbench.design.geometry import rotate_xy, yaw_to_pose_matrix

    yaws = np.array([0.0, 0.3, -2.0])
    positions = np.array([[1.0, 2.0, 3.0], [0.0, -1.0, 0.5], [0.2, 0.1, 0.0]])
    T = yaw_to_pose_matrix(positions, yaws)
    assert T.shape == (3, 4, 4)
    p = np.array([0.4, -0.7])
    for Ti, yaw, pos in zip(T, yaws, positions):
        np.testing.assert_allclose((Ti @ [*p, 0.0, 1.0])[:2], rotate_xy(p, yaw) + pos[:2], atol=1e-15)
        np.testing.assert_allclose(Ti[:3, :3] @ Ti[:3, :3].T, np.eye(3), atol=1e-15)
    assert yaw_to_pose_matrix([0.0, 0.0, 1.0], 0.5).shape == (4, 4)

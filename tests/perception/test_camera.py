"""Pinhole model: conventions, round trips and input checks."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.perception.camera import (
    backproject_depth,
    backproject_pixels,
    check_intrinsics,
    check_pose,
    intrinsics,
    look_at_cam2world,
    project_points,
    transform_points,
)


def test_principal_point_defaults_to_image_middle():
    K = intrinsics(640, 480, 618.62)
    assert K[0, 2] == 320.0 and K[1, 2] == 240.0 and K[0, 0] == K[1, 1] == 618.62


def test_pixel_centres_are_at_half_integers():
    # The optical axis passes through the corner shared by the four middle pixels, so the
    # middle pixel (row 240, col 320) looks half a pixel right of and below the axis.
    K = intrinsics(640, 480, 500.0)
    p = backproject_pixels(np.array([240]), np.array([320]), np.array([2.0]), K)[0]
    np.testing.assert_allclose(p, [0.5 / 500 * 2, 0.5 / 500 * 2, 2.0])
    np.testing.assert_allclose(project_points(p[None], K)[0], [320.5, 240.5])


@settings(max_examples=40)
@given(
    rows=st.lists(st.integers(0, 479), min_size=1, max_size=20),
    z=st.floats(0.1, 5.0),
    skew=st.floats(-2.0, 2.0),
)
def test_backprojection_inverts_projection(rows, z, skew):
    K = intrinsics(640, 480, 600.0, 610.0, 321.3, 239.1)
    K[0, 1] = skew
    r = np.array(rows)
    c = (r * 7) % 640
    p = backproject_pixels(r, c, np.full(len(r), z), K)
    np.testing.assert_allclose(p[:, 2], z)
    np.testing.assert_allclose(project_points(p, K), np.column_stack([c + 0.5, r + 0.5]), atol=1e-9)


def test_backproject_depth_skips_nan_and_zero():
    K = intrinsics(4, 3, 10.0)
    depth = np.full((3, 4), 1.0)
    depth[0, 0] = np.nan
    depth[1, 2] = 0.0
    depth[2, 3] = -1.0
    points, rows, cols = backproject_depth(depth, K)
    assert len(points) == 9
    assert (0, 0) not in set(zip(rows, cols)) and (1, 2) not in set(zip(rows, cols))


def test_straight_down_camera_axes():
    cam2world = look_at_cam2world([0.0, 0.0, 1.0], [0.0, 0.0, 0.0])
    # A map view: image right = world +x, image up = world +y, forward = world -z.
    np.testing.assert_allclose(cam2world[:3, :3], np.diag([1.0, -1.0, -1.0]), atol=1e-12)
    p = transform_points(np.linalg.inv(cam2world), [[0.1, 0.2, 0.0]])[0]
    assert p[0] > 0 and p[1] < 0 and p[2] == pytest.approx(1.0)


@pytest.mark.parametrize(
    "K, match",
    [
        (np.eye(2), "shape"),
        (np.diag([0.0, 1.0, 1.0]), "focal"),
        (np.array([[1.0, 0, 0], [0, 1, 0], [0, 0, 2.0]]), "last row"),
        (np.array([[1.0, 0, 0], [0.5, 1, 0], [0, 0, 1.0]]), "upper triangular"),
        (np.full((3, 3), np.nan), "finite"),
    ],
)
def test_bad_intrinsics_raise(K, match):
    with pytest.raises(ValueError, match=match):
        check_intrinsics(K)


@pytest.mark.parametrize(
    "T, match",
    [
        (np.eye(3), "shape"),
        (np.diag([1.0, 1.0, 1.0, 2.0]), "last row"),
        (np.diag([2.0, 1.0, 1.0, 1.0]), "orthonormal"),
        (np.diag([-1.0, 1.0, 1.0, 1.0]), "det"),
    ],
)
def test_bad_pose_raises(T, match):
    with pytest.raises(ValueError, match=match):
        check_pose(T)


def test_intrinsics_rejects_bad_size():
    with pytest.raises(ValueError, match="width_px"):
        intrinsics(0, 480, 600.0)

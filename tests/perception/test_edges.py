"""Sub-pixel side location from the depth profile (the default rectangle refinement)."""

import numpy as np
import pytest

from workbench.perception import estimate_brick_pose
from workbench.design.geometry import wrap_half_turn_deg
from workbench.perception.camera import intrinsics
from workbench.perception.synthetic import BRICK_DIMS_M, DepthNoise, apply_noise, brick2world, camera_above, render_depth

from .conftest import noisy_scene, pose_errors


@pytest.mark.parametrize("seed", range(6))
def test_profile_beats_the_hull_on_noisy_images(seed):
    # The hull rectangle leans towards the camera's nadir: pixels of the visible side faces pass
    # as top-face inliers. The profile fit models those faces.
    scene, depth = noisy_scene(300 + seed, 640, 480, DepthNoise(0.002, 0.02))
    hull = estimate_brick_pose(depth, scene.K, scene.cam2world, BRICK_DIMS_M, refine=None)
    prof = estimate_brick_pose(depth, scene.K, scene.cam2world, BRICK_DIMS_M)
    assert pose_errors(prof, scene)[0] < 0.5e-3
    assert pose_errors(prof, scene)[0] <= pose_errors(hull, scene)[0] + 0.05e-3
    # the measured top face is the brick's, to a fraction of a pixel (~1 mm here)
    np.testing.assert_allclose(prof.extents_m, BRICK_DIMS_M[:2], atol=0.5e-3)


def test_clean_extents_are_sub_pixel():
    scene, depth = noisy_scene(17, 320, 240)  # about 1.9 mm pixels
    est = estimate_brick_pose(depth, scene.K, scene.cam2world, BRICK_DIMS_M)
    np.testing.assert_allclose(est.extents_m, BRICK_DIMS_M[:2], atol=0.3e-3)


def test_belt_depth_does_not_matter():
    # A brick on a 15 mm pad: the belt is further below the top than one brick height.
    K = intrinsics(640, 480, 618.62)
    cam2world = camera_above((0.0, 0.0, 0.0), 0.6)
    b2w = brick2world((0.08, -0.05, 0.015 + BRICK_DIMS_M[2] / 2), 37.0)
    depth = render_depth(K, (480, 640), cam2world, [(b2w, BRICK_DIMS_M)], belt_z_m=0.0)
    depth = apply_noise(depth, DepthNoise(0.001, 0.01), 2)
    est = estimate_brick_pose(depth, K, cam2world, BRICK_DIMS_M)
    assert np.linalg.norm(est.position_m - b2w[:3, 3]) < 0.2e-3
    assert abs(float(wrap_half_turn_deg(est.yaw_deg - 37.0))) < 0.1


@pytest.mark.parametrize("yaw", [1.0, 45.0, 89.6])
@pytest.mark.parametrize("xy", [(0.12, 0.07), (-0.1, 0.05)])
def test_near_axis_yaw_from_the_long_sides_halves(yaw, xy):
    # Near the pixel axes a binary outline resolves about a pixel over the brick's length
    # (0.6 deg here); the depths of the visible side faces resolve much more.
    K = intrinsics(640, 480, 618.62)
    cam2world = camera_above((0.0, 0.0, 0.0), 0.55)
    b2w = brick2world((*xy, BRICK_DIMS_M[2] / 2), yaw)
    depth = render_depth(K, (480, 640), cam2world, [(b2w, BRICK_DIMS_M)])
    est = estimate_brick_pose(depth, K, cam2world, BRICK_DIMS_M)
    hull = estimate_brick_pose(depth, K, cam2world, BRICK_DIMS_M, refine=None)
    err = abs(float(wrap_half_turn_deg(est.yaw_deg - yaw)))
    assert err < 0.05
    assert err <= abs(float(wrap_half_turn_deg(hull.yaw_deg - yaw))) + 0.01

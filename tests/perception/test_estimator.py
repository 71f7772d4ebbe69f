"""estimate_brick_pose on analytic depth images: known answers, properties, refusals."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.perception import BrickPoseEstimate, PerceptionError, estimate_brick_pose
from workbench.design.geometry import wrap_half_turn_deg
from workbench.perception.camera import intrinsics
from workbench.perception.synthetic import (
    BRICK_DIMS_M,
    DepthNoise,
    apply_noise,
    brick2world,
    camera_above,
    random_brick_scene,
    render_depth,
)

from .conftest import noisy_scene, pose_errors

LOW = DepthNoise(sigma_m=0.001, dropout_fraction=0.01)
HIGH = DepthNoise(sigma_m=0.003, dropout_fraction=0.05, flying_fraction=0.5)


def estimate(scene, depth, **kwargs):
    return estimate_brick_pose(depth, scene.K, scene.cam2world, scene.brick_dims_m, **kwargs)


@pytest.mark.parametrize("width", [640, 320])
@pytest.mark.parametrize("tilt", [(0.0, 0.0), (10.0, 20.0)])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_clean_images_give_the_exact_pose(width, tilt, seed):
    scene, depth = noisy_scene(seed, width, width * 3 // 4, tilt_deg=tilt)
    est = estimate(scene, depth)
    pos, yaw = pose_errors(est, scene)
    assert pos < 0.3e-3 and yaw < 0.2
    np.testing.assert_allclose(est.normal, [0, 0, 1], atol=1e-5)
    np.testing.assert_allclose(est.extents_m, BRICK_DIMS_M[:2], atol=2.5 * width / 640 * 1e-3 * 2)
    assert est.inlier_ratio > 0.7 and est.residual_m < 1e-6  # the rest: visible side faces


@pytest.mark.parametrize("width", [640, 320])
@pytest.mark.parametrize("tilt", [(0.0, 0.0), (10.0, 20.0)])
def test_low_noise_known_answers(width, tilt):
    for seed in range(4):
        scene, depth = noisy_scene(100 + seed, width, width * 3 // 4, LOW, tilt_deg=tilt)
        pos, yaw = pose_errors(estimate(scene, depth), scene)
        assert pos < 1.0e-3, seed
        assert yaw < 0.5, seed


def test_high_noise_with_flying_pixels_known_answers():
    for seed in range(4):
        scene, depth = noisy_scene(200 + seed, 640, 480, HIGH)
        est = estimate(scene, depth)
        pos, yaw = pose_errors(est, scene)
        assert pos < 2.0e-3 and yaw < 1.0, seed
        assert est.sigma_m == pytest.approx(0.003, rel=0.3)


@settings(max_examples=12)
@given(seed=st.integers(0, 10**6), method=st.sampled_from(["mlesac", "msac", "ransac"]),
       quant=st.sampled_from([0.0, 0.001]), tilt=st.floats(0.0, 20.0))
def test_any_pose_is_recovered(seed, method, quant, tilt):
    noise = DepthNoise(sigma_m=0.001, dropout_fraction=0.02, quantisation_m=quant)
    scene, depth = noisy_scene(seed, 320, 240, noise, tilt_deg=(tilt, tilt))
    est = estimate(scene, depth, method=method)
    pos, yaw = pose_errors(est, scene)
    assert pos < 1.5e-3 and yaw < 1.0
    assert -90.0 < est.yaw_deg <= 90.0
    assert est.method == method
    # the centre sits half a brick height below the top face, along the normal
    np.testing.assert_allclose(est.top_centre_m - est.position_m, est.normal * BRICK_DIMS_M[2] / 2)


def test_yaw_convention_and_wrap():
    np.testing.assert_allclose(wrap_half_turn_deg([-90.0, 90.0, 91.0, -91.0, 180.0, 270.0]), [90, 90, -89, 89, 0, 90])
    K = intrinsics(640, 480, 618.62)
    cam2world = camera_above((0, 0, 0), 0.6)
    for yaw in (-89.5, -45.0, 0.0, 30.0, 90.0):
        depth = render_depth(K, (480, 640), cam2world, [(brick2world((0.1, 0.06, 0.0125), yaw), BRICK_DIMS_M)])
        est = estimate_brick_pose(depth, K, cam2world, BRICK_DIMS_M)
        assert abs(float(wrap_half_turn_deg(est.yaw_deg - yaw))) < 0.1
        assert -90.0 < est.yaw_deg <= 90.0


def test_raised_belt_and_other_brick_size():
    dims = (0.2, 0.1, 0.05)
    K = intrinsics(320, 240, 309.31)
    cam2world = camera_above((0, 0, 0.8), 0.9)
    b2w = brick2world((-0.03, 0.02, 0.8 + 0.025), -20.0)
    depth = apply_noise(render_depth(K, (240, 320), cam2world, [(b2w, dims)], belt_z_m=0.8), LOW, 3)
    est = estimate_brick_pose(depth, K, cam2world, dims)
    assert np.linalg.norm(est.position_m - b2w[:3, 3]) < 1e-3
    assert abs(float(wrap_half_turn_deg(est.yaw_deg + 20.0))) < 0.5


def test_zero_dropouts_equal_nan_dropouts():
    scene = random_brick_scene(9, 320, 240)
    a = apply_noise(scene.depth_m, DepthNoise(0.001, 0.03), 1)
    b = apply_noise(scene.depth_m, DepthNoise(0.001, 0.03, dropout_value=0.0), 1)
    ea, eb = estimate(scene, a), estimate(scene, b)
    np.testing.assert_array_equal(ea.position_m, eb.position_m)


def test_roi_gives_the_same_pose():
    scene, depth = noisy_scene(4, 640, 480, LOW)
    full = estimate(scene, depth)
    uv = scene.K @ np.linalg.inv(scene.cam2world)[:3] @ np.append(scene.position_m, 1.0)
    c, r = (uv[:2] / uv[2]).astype(int)
    roi = (max(r - 90, 0), min(r + 90, 480), max(c - 90, 0), min(c + 90, 640))
    part = estimate(scene, depth, roi=roi)
    assert np.linalg.norm(part.position_m - full.position_m) < 0.2e-3


def test_renderer_pixel_offset_is_handled_by_K():
    # A renderer that samples pixel (row, col) at (col + 0, row + 1) instead of the centre, like
    # PyBullet's TinyRenderer (docs/simulation.md, "Camera model"): shift the principal point, not the estimator.
    # (col + 0.5 - cx') = (col - cx) and (row + 0.5 - cy') = (row + 1 - cy).
    K = intrinsics(640, 480, 618.62)
    shifted = K.copy()
    shifted[0, 2] += 0.5
    shifted[1, 2] -= 0.5
    cam2world = camera_above((0, 0, 0), 0.6)
    b2w = brick2world((0.02, -0.03, 0.0125), 25.0)
    depth = render_depth(shifted, (480, 640), cam2world, [(b2w, BRICK_DIMS_M)])
    naive = estimate_brick_pose(depth, K, cam2world, BRICK_DIMS_M)
    fixed = estimate_brick_pose(depth, shifted, cam2world, BRICK_DIMS_M)
    assert np.linalg.norm(naive.position_m - b2w[:3, 3]) > 0.4e-3  # half a pixel of bias
    assert np.linalg.norm(fixed.position_m - b2w[:3, 3]) < 0.1e-3


def test_result_is_frozen_timed_and_seeded():
    scene, depth = noisy_scene(6, 320, 240, LOW)
    a, b = estimate(scene, depth, seed=3), estimate(scene, depth, seed=3)
    assert isinstance(a, BrickPoseEstimate)
    np.testing.assert_array_equal(a.position_m, b.position_m)
    assert a.yaw_deg == b.yaw_deg
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.yaw_deg = 0.0
    t = a.times
    stages = [t.filter_s, t.backproject_s, t.plane_fit_s, t.rectangle_s]
    assert all(s >= 0 for s in stages) and t.total_s >= sum(stages) * (1 - 1e-9)
    assert a.n_inliers <= a.n_points
    T = a.brick2world
    np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], a.position_m)


@pytest.mark.parametrize("method", ["msac", "ransac"])
@pytest.mark.parametrize("projection", ["ray", "orthogonal"])
@pytest.mark.parametrize("refine", ["profile", "outline", None])
def test_options(method, projection, refine):
    scene, depth = noisy_scene(7, 640, 480, LOW)
    pos, yaw = pose_errors(estimate(scene, depth, method=method, projection=projection, refine=refine), scene)
    assert pos < 1.5e-3 and yaw < 1.0


def test_statistical_outlier_removal_option():
    scene, depth = noisy_scene(8, 320, 240, HIGH)
    pos, yaw = pose_errors(estimate(scene, depth, remove_outliers=True), scene)
    assert pos < 2e-3 and yaw < 1.5


# --- refusals: never a silent wrong pose ---------------------------------------------------


@pytest.fixture(scope="module")
def base():
    return noisy_scene(12, 320, 240, LOW)


@pytest.mark.parametrize("fill", [np.nan, 0.0])
def test_all_invalid_raises(base, fill):
    scene, _ = base
    with pytest.raises(PerceptionError, match="valid depth"):
        estimate(scene, np.full((240, 320), fill))


def test_nothing_in_view_raises(base):
    scene, _ = base
    belt = apply_noise(render_depth(scene.K, (240, 320), scene.cam2world, belt_z_m=0.0), LOW, 0)
    with pytest.raises(PerceptionError):
        estimate(scene, belt)


def test_too_few_points_raises(base):
    scene, depth = base
    sparse = np.where(np.random.default_rng(0).random(depth.shape) < 0.995, np.nan, depth)
    with pytest.raises(PerceptionError):
        estimate(scene, sparse)


def test_every_point_an_outlier_raises(base):
    scene, _ = base
    junk = np.random.default_rng(1).uniform(0.3, 0.7, (240, 320))  # no surface anywhere
    with pytest.raises(PerceptionError):
        estimate(scene, junk)


def test_two_touching_bricks_raise():
    K = intrinsics(320, 240, 309.31)
    cam2world = camera_above((0, 0, 0), 0.6)
    a = brick2world((0.0, 0.0, 0.0125), 0.0)
    b = brick2world((0.0, 0.05, 0.0125), 0.0)
    depth = render_depth(K, (240, 320), cam2world, [(a, BRICK_DIMS_M), (b, BRICK_DIMS_M)])
    with pytest.raises(PerceptionError, match="does not match the brick"):
        estimate_brick_pose(depth, K, cam2world, BRICK_DIMS_M)


def test_wrong_brick_size_raises(base):
    scene, depth = base
    with pytest.raises(PerceptionError, match="does not match"):
        estimate_brick_pose(depth, scene.K, scene.cam2world, (0.12, 0.06, 0.025))


def test_camera_looking_sideways_raises(base):
    scene, depth = base
    side = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0.5], [0, 0, 0, 1]])
    with pytest.raises(PerceptionError, match="look down"):
        estimate_brick_pose(depth, scene.K, side, BRICK_DIMS_M)


@pytest.mark.parametrize(
    "change, match",
    [
        ({"depth_m": np.zeros(10)}, "depth_m"),
        ({"depth_m": np.zeros((240, 320), dtype=np.int32)}, "float"),
        ({"K": np.eye(2)}, "K"),
        ({"cam2world": np.eye(3)}, "cam2world"),
        ({"brick_dims_m": (0.1, 0.05)}, "brick_dims_m"),
        ({"brick_dims_m": (0.05, 0.1, 0.025)}, "length >= width"),
        ({"brick_dims_m": (0.1, -0.05, 0.025)}, "brick_dims_m"),
        ({"method": "lmeds"}, "method"),
        ({"roi": (0, 1000, 0, 10)}, "roi"),
        ({"projection": "sideways"}, "projection"),
        ({"refine": True}, "refine"),
        ({"max_tilt_deg": 0.0}, "max_tilt_deg"),
        ({"min_inlier_ratio": 1.5}, "min_inlier_ratio"),
        ({"extent_tolerance_m": -1.0}, "extent_tolerance_m"),
    ],
)
def test_bad_arguments_raise_value_error(base, change, match):
    scene, depth = base
    args = {"depth_m": depth, "K": scene.K, "cam2world": scene.cam2world, "brick_dims_m": scene.brick_dims_m}
    args.update(change)
    with pytest.raises(ValueError, match=match):
        estimate_brick_pose(**args)

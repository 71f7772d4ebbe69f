"""Analytic renderer and sensor noise models."""

import numpy as np
import pytest

from workbench.perception.camera import backproject_depth, intrinsics, transform_points
from workbench.perception.synthetic import (
    BRICK_DIMS_M,
    DepthNoise,
    apply_noise,
    brick2world,
    camera_above,
    random_brick_scene,
    render_depth,
)

K = intrinsics(160, 120, 618.62 / 4)


@pytest.mark.parametrize("tilt_deg", [0.0, 15.0])
def test_belt_points_lie_on_the_belt(tilt_deg):
    cam2world = camera_above((0.02, -0.01, 0.3), 0.6, tilt_deg, 40.0)
    depth = render_depth(K, (120, 160), cam2world, belt_z_m=0.3)
    assert np.all(np.isfinite(depth))
    points, _, _ = backproject_depth(depth, K)
    np.testing.assert_allclose(transform_points(cam2world, points)[:, 2], 0.3, atol=1e-12)
    if tilt_deg == 0.0:
        np.testing.assert_allclose(depth, 0.6)


def test_brick_top_face_depth_and_surfaces():
    cam2world = camera_above((0.0, 0.0, 0.0), 0.5, 10.0, -30.0)
    l, w, h = BRICK_DIMS_M
    b2w = brick2world((0.03, 0.02, h / 2), 33.0)
    depth = render_depth(K, (120, 160), cam2world, [(b2w, BRICK_DIMS_M)], belt_z_m=0.0)
    world = transform_points(cam2world, backproject_depth(depth, K)[0])
    local = transform_points(np.linalg.inv(b2w), world)
    on_belt = np.isclose(world[:, 2], 0.0, atol=1e-9)
    on_box = np.any(np.isclose(np.abs(local), np.array([l, w, h]) / 2, atol=1e-9), axis=1) & np.all(
        np.abs(local) <= np.array([l, w, h]) / 2 + 1e-9, axis=1)
    assert np.all(on_belt | on_box)
    assert np.count_nonzero(np.isclose(world[:, 2], h, atol=1e-9)) > 50  # the top face is seen


def test_nothing_hit_is_nan():
    cam2world = camera_above((0.0, 0.0, 0.0), 0.5)
    depth = render_depth(K, (120, 160), cam2world, belt_z_m=None)
    assert np.all(np.isnan(depth))


def test_random_scene_is_seeded_and_in_view():
    a, b = random_brick_scene(7, 160, 120), random_brick_scene(7, 160, 120)
    np.testing.assert_array_equal(a.depth_m, b.depth_m)
    assert a.yaw_deg == b.yaw_deg and -90.0 < a.yaw_deg <= 90.0
    assert a.position_m[2] == pytest.approx(BRICK_DIMS_M[2] / 2)
    h = BRICK_DIMS_M[2]
    world = transform_points(a.cam2world, backproject_depth(a.depth_m, a.K)[0])
    assert np.count_nonzero(np.isclose(world[:, 2], h)) > 0


def test_noise_is_seeded():
    scene = random_brick_scene(3, 160, 120)
    noise = DepthNoise(0.002, 0.05, 0.001, 0.5)
    np.testing.assert_array_equal(apply_noise(scene.depth_m, noise, 5), apply_noise(scene.depth_m, noise, 5))
    assert not np.array_equal(apply_noise(scene.depth_m, noise, 5), apply_noise(scene.depth_m, noise, 6),
                              equal_nan=True)


def test_gaussian_dropout_and_quantisation_statistics():
    depth = np.full((200, 200), 0.6)
    noisy = apply_noise(depth, DepthNoise(sigma_m=0.003), 1)
    assert np.std(noisy - depth) == pytest.approx(0.003, rel=0.05)
    dropped = apply_noise(depth, DepthNoise(dropout_fraction=0.1), 2)
    assert np.mean(np.isnan(dropped)) == pytest.approx(0.1, abs=0.01)
    zeros = apply_noise(depth, DepthNoise(dropout_fraction=0.1, dropout_value=0.0), 2)
    assert np.mean(zeros == 0.0) == pytest.approx(0.1, abs=0.01)
    quant = apply_noise(depth, DepthNoise(sigma_m=0.004, quantisation_m=0.001), 3)
    np.testing.assert_allclose(quant / 0.001, np.round(quant / 0.001), atol=1e-9)


def test_flying_pixels_only_at_depth_edges_and_between_neighbours():
    scene = random_brick_scene(11, 160, 120)
    clean = scene.depth_m
    flown = apply_noise(clean, DepthNoise(flying_fraction=1.0, edge_threshold_m=0.005), 4)
    changed = ~np.isclose(flown, clean)
    assert changed.any()
    padded = np.pad(clean, 1, mode="edge")
    lo = np.minimum.reduce([padded[:-2, 1:-1], padded[2:, 1:-1], padded[1:-1, :-2], padded[1:-1, 2:], clean])
    hi = np.maximum.reduce([padded[:-2, 1:-1], padded[2:, 1:-1], padded[1:-1, :-2], padded[1:-1, 2:], clean])
    assert np.all(hi[changed] - lo[changed] > 0.005)  # at an edge
    assert np.all((flown[changed] >= lo[changed] - 1e-12) & (flown[changed] <= hi[changed] + 1e-12))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"sigma_m": -1.0}, "sigma_m"),
        ({"dropout_fraction": 1.0}, "dropout_fraction"),
        ({"flying_fraction": 1.5}, "flying_fraction"),
        ({"quantisation_m": np.inf}, "quantisation_m"),
        ({"dropout_value": 5.0}, "dropout_value"),
    ],
)
def test_bad_noise_parameters_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DepthNoise(**kwargs)

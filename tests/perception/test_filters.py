"""ROI checks, the raised-region filter and statistical outlier removal."""

import numpy as np
import pytest

from workbench.perception import PerceptionError
from workbench.perception.camera import backproject_pixels, transform_points
from workbench.perception.filters import check_roi, raised_component, statistical_outlier_mask
from workbench.perception.synthetic import BRICK_DIMS_M, DepthNoise, apply_noise, brick2world, render_depth

from .conftest import noisy_scene


def test_roi_none_is_whole_image():
    assert check_roi(None, (480, 640)) == (0, 480, 0, 640)
    assert check_roi((10, 20, 30, 40), (480, 640)) == (10, 20, 30, 40)


@pytest.mark.parametrize("roi", [(0, 500, 0, 10), (-1, 10, 0, 10), (5, 6, 0, 10), (0, 10, 0), "abc",
                                 (0.5, 10, 0, 10)])
def test_bad_roi_raises(roi):
    with pytest.raises(ValueError, match="roi"):
        check_roi(roi, (480, 640))


@pytest.mark.parametrize("width", [640, 320])
def test_component_is_the_brick_top(width):
    scene, depth = noisy_scene(5, width, width * 3 // 4, DepthNoise(0.001, 0.02))
    region = raised_component(depth, scene.K, scene.cam2world, scene.brick_dims_m)
    world = transform_points(scene.cam2world, backproject_pixels(region.rows, region.cols, region.depth_m, scene.K))
    h = scene.brick_dims_m[2]
    assert np.all(world[:, 2] > region.threshold_m - 1e-9)  # nothing of the belt
    assert region.threshold_m == pytest.approx(h / 2, abs=0.002)
    assert region.top_level_m == pytest.approx(h, abs=0.002)
    l, w = scene.brick_dims_m[:2]
    # the whole top face is there (area of the region's pixels on the belt plane ~ l * w)
    footprint = (scene.cam2world[2, 3] - h) / scene.K[0, 0]
    assert len(region.rows) * footprint**2 == pytest.approx(l * w * 0.98, rel=0.12)


def test_belt_only_is_rejected():
    scene, _ = noisy_scene(1, 320, 240)
    depth = render_depth(scene.K, (240, 320), scene.cam2world, belt_z_m=0.0)
    depth = apply_noise(depth, DepthNoise(0.001), 0)
    with pytest.raises(PerceptionError, match="border|nothing raised"):
        raised_component(depth, scene.K, scene.cam2world, BRICK_DIMS_M)


def test_brick_cut_by_the_image_border_is_rejected():
    scene, _ = noisy_scene(1, 320, 240)
    # put the brick where it sticks out of the left image border
    ray = scene.cam2world[:3, :3] @ np.linalg.solve(scene.K, [2.0, 120.0, 1.0])
    o = scene.cam2world[:3, 3]
    centre = o + ray * ((BRICK_DIMS_M[2] / 2 - o[2]) / ray[2])
    depth = render_depth(scene.K, (240, 320), scene.cam2world, [(brick2world(centre, 0.0), BRICK_DIMS_M)])
    with pytest.raises(PerceptionError, match="border"):
        raised_component(depth, scene.K, scene.cam2world, BRICK_DIMS_M)


def test_roi_restricts_the_search():
    scene, depth = noisy_scene(2, 320, 240)
    full = raised_component(depth, scene.K, scene.cam2world, scene.brick_dims_m)
    r0, r1 = full.rows.min() - 10, full.rows.max() + 11
    c0, c1 = full.cols.min() - 10, full.cols.max() + 11
    inside = raised_component(depth, scene.K, scene.cam2world, scene.brick_dims_m, (r0, r1, c0, c1))
    np.testing.assert_array_equal(np.sort(inside.rows * 1000 + inside.cols), np.sort(full.rows * 1000 + full.cols))
    with pytest.raises(PerceptionError, match="border"):
        raised_component(depth, scene.K, scene.cam2world, scene.brick_dims_m, (r0 + 15, r1, c0, c1))


def test_all_invalid_depth_is_rejected():
    scene, _ = noisy_scene(2, 320, 240)
    for value in (np.nan, 0.0):
        with pytest.raises(PerceptionError, match="valid depth"):
            raised_component(np.full((240, 320), value), scene.K, scene.cam2world, BRICK_DIMS_M)


def test_statistical_outlier_removal_drops_far_points(rng):
    pts = rng.uniform(0, 0.1, (2000, 3)) * [1, 1, 0.01]
    far = rng.uniform(0.3, 0.5, (20, 3))
    keep = statistical_outlier_mask(np.vstack([pts, far]), k=8, std_ratio=2.0)
    assert not keep[-20:].any()
    assert keep[:-20].mean() > 0.95


def test_statistical_outlier_removal_open3d_agrees(rng):
    pytest.importorskip("open3d")
    pts = np.vstack([rng.normal(0, 0.01, (1500, 3)), rng.uniform(0.2, 0.4, (15, 3))])
    a = statistical_outlier_mask(pts, k=10, std_ratio=2.0)
    b = statistical_outlier_mask(pts, k=10, std_ratio=2.0, backend="open3d")
    assert np.mean(a == b) > 0.97
    assert not b[-15:].any()


@pytest.mark.parametrize("kwargs, match", [({"k": 0}, "k must"), ({"std_ratio": 0.0}, "std_ratio"),
                                           ({"backend": "pcl"}, "backend")])
def test_statistical_outlier_bad_parameters(kwargs, match, rng):
    with pytest.raises(ValueError, match=match):
        statistical_outlier_mask(rng.normal(size=(50, 3)), **kwargs)

"""Robust plane fitting: MLESAC, MSAC and RANSAC recover known planes; degenerate input raises."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.perception import PerceptionError
from workbench.perception.plane_fit import METHODS, fit_plane, fit_plane_lstsq, plane_residuals


def planar_cloud(rng, normal, offset, n=2000, sigma=0.001, outlier_share=0.3, extent=0.1):
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    a = np.cross(normal, [1.0, 0, 0] if abs(normal[0]) < 0.9 else [0, 1.0, 0])
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    uv = rng.uniform(-extent / 2, extent / 2, (n, 2))
    pts = offset * normal + uv[:, :1] * a + uv[:, 1:] * b + rng.normal(0, sigma, (n, 1)) * normal
    k = int(outlier_share * n)
    pts[:k] += rng.uniform(-0.03, 0.03, (k, 3))
    truth = np.ones(n, bool)
    truth[:k] = False
    return pts, normal, truth


def angle_deg(a, b):
    return np.degrees(np.arccos(min(1.0, abs(float(np.dot(a, b))))))


@pytest.mark.parametrize("method", METHODS)
def test_known_plane_with_outliers(method, rng):
    pts, normal, truth = planar_cloud(rng, [0.1, -0.2, 1.0], 0.4)
    fit = fit_plane(pts, method, rng=0)
    assert angle_deg(fit.normal, normal) < 0.5
    assert abs(abs(fit.offset_m) - 0.4) < 5e-4
    assert fit.sigma_m == pytest.approx(0.001, rel=0.25)
    # nearly every true inlier is kept; the few outliers that are kept lie on the plane anyway
    assert np.mean(fit.inlier_mask[truth]) > 0.95
    assert np.all(np.abs(plane_residuals(pts[fit.inlier_mask], fit.normal, fit.offset_m)) <= fit.threshold_m)
    assert fit.residual_rms_m < 0.0015


@settings(max_examples=30)
@given(
    nx=st.floats(-1, 1), ny=st.floats(-1, 1), nz=st.floats(0.2, 1),
    offset=st.floats(-1, 1), sigma=st.floats(0.0002, 0.003), share=st.floats(0.0, 0.4),
    seed=st.integers(0, 2**16), method=st.sampled_from(METHODS),
)
def test_random_planes_are_recovered(nx, ny, nz, offset, sigma, share, seed, method):
    rng = np.random.default_rng(seed)
    pts, normal, truth = planar_cloud(rng, [nx, ny, nz], offset, n=800, sigma=sigma, outlier_share=share)
    fit = fit_plane(pts, method, rng=seed)
    assert angle_deg(fit.normal, normal) < 1.5
    d = plane_residuals(pts[truth], fit.normal, fit.offset_m)
    assert abs(np.mean(d)) < 3 * sigma
    assert 0.0 < fit.inlier_ratio <= 1.0


def test_mlesac_mixing_estimates_the_inlier_share(rng):
    pts, _, _ = planar_cloud(rng, [0, 0, 1], 0.0, n=3000, sigma=0.001, outlier_share=0.4)
    # outliers are offset uniformly over +-3 cm along the normal: a 6 cm window
    fit = fit_plane(pts, "mlesac", outlier_range_m=0.06, rng=1)
    assert fit.mixing == pytest.approx(0.6, abs=0.07)


def test_normal_constraint_picks_the_horizontal_plane(rng):
    big, _, _ = planar_cloud(rng, [np.sin(0.5), 0, np.cos(0.5)], 0.0, n=3000, outlier_share=0.0)
    small, _, _ = planar_cloud(rng, [0, 0, 1], 0.05, n=2000, outlier_share=0.0)
    pts = np.vstack([big, small])
    free = fit_plane(pts, rng=0)
    assert angle_deg(free.normal, [np.sin(0.5), 0, np.cos(0.5)]) < 1.0
    constrained = fit_plane(pts, normal_hint=[0, 0, 1], max_normal_angle_deg=10.0, rng=0)
    assert angle_deg(constrained.normal, [0, 0, 1]) < 1.0
    assert constrained.normal[2] > 0  # oriented along the hint
    assert constrained.offset_m == pytest.approx(0.05, abs=5e-4)


def test_same_seed_same_fit(rng):
    pts, _, _ = planar_cloud(rng, [0, 0.3, 1], 0.1)
    a, b = fit_plane(pts, rng=42), fit_plane(pts, rng=42)
    np.testing.assert_array_equal(a.normal, b.normal)
    np.testing.assert_array_equal(a.inlier_mask, b.inlier_mask)


def test_given_sigma_is_used(rng):
    pts, _, _ = planar_cloud(rng, [0, 0, 1], 0.0, sigma=0.001)
    fit = fit_plane(pts, sigma_m=0.002, threshold_sigmas=2.0)
    assert fit.sigma_m == 0.002 and fit.threshold_m == pytest.approx(0.004)


def test_lstsq_plane_is_exact_on_exact_points(rng):
    pts, normal, _ = planar_cloud(rng, [1, 2, 3], 0.2, n=50, sigma=0.0, outlier_share=0.0)
    n, c = fit_plane_lstsq(pts)
    assert angle_deg(n, normal) < 1e-6 and abs(abs(c) - 0.2) < 1e-9


def test_too_few_points_raise():
    with pytest.raises(PerceptionError, match="too few points"):
        fit_plane(np.zeros((5, 3)))


def test_collinear_points_raise():
    pts = np.outer(np.linspace(0, 1, 50), [1.0, 2.0, 3.0])
    with pytest.raises(PerceptionError, match="degenerate|collinear"):
        fit_plane(pts)
    with pytest.raises(PerceptionError, match="collinear"):
        fit_plane_lstsq(pts)


def test_unsatisfiable_normal_constraint_raises(rng):
    pts, _, _ = planar_cloud(rng, [1, 0, 0], 0.0, outlier_share=0.0)
    with pytest.raises(PerceptionError, match="normal constraint"):
        fit_plane(pts, normal_hint=[0, 0, 1], max_normal_angle_deg=5.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"method": "lmeds"}, "method"),
        ({"sigma_m": 0.0}, "sigma_m"),
        ({"threshold_sigmas": -1.0}, "threshold_sigmas"),
        ({"confidence": 1.0}, "confidence"),
        ({"normal_hint": [0, 0, 0]}, "normal_hint"),
        ({"normal_hint": [0, 0, 1], "max_normal_angle_deg": 120.0}, "max_normal_angle_deg"),
        ({"max_hypotheses": 0}, "max_hypotheses"),
        ({"refine_points": 2}, "refine_points"),
    ],
)
def test_bad_parameters_raise_value_error(kwargs, match, rng):
    pts, _, _ = planar_cloud(rng, [0, 0, 1], 0.0, n=100)
    with pytest.raises(ValueError, match=match):
        fit_plane(pts, **kwargs)


def test_refinement_on_a_strided_subset_still_classifies_every_point(rng):
    # 20,000 points, refinement on about 2,000: the plane is as good, and every point,
    # not only the subset, gets its inlier flag.
    pts, normal, truth = planar_cloud(rng, [0.1, -0.2, 1.0], 0.4, n=20_000, outlier_share=0.2)
    full = fit_plane(pts, refine_points=50_000, rng=3)
    sub = fit_plane(pts, refine_points=2_000, rng=3)
    assert sub.inlier_mask.shape == (20_000,)
    assert angle_deg(sub.normal, normal) < 0.1
    assert sub.offset_m == pytest.approx(0.4, abs=2e-4)
    assert abs(sub.offset_m - full.offset_m) < 1e-4
    # the planted outliers that land within the band are indistinguishable; the rest are found
    assert np.mean(sub.inlier_mask[truth]) > 0.98
    # both re-estimate sigma, from different points: only flags near the band's edge differ
    assert np.mean(sub.inlier_mask == full.inlier_mask) > 0.98


def test_non_finite_points_raise():
    pts = np.zeros((20, 3))
    pts[3, 1] = np.nan
    with pytest.raises(ValueError, match="finite"):
        fit_plane(pts)
    with pytest.raises(ValueError, match="shape"):
        fit_plane(np.zeros((20, 2)))

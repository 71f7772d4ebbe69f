"""Convex hull and minimum-area rectangle (rotating calipers), and the edge refinement."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.perception import PerceptionError
from workbench.perception.rectangle import (
    Rectangle,
    convex_hull,
    min_area_rectangle,
    pixel_hull,
    min_area_rectangle_bruteforce,
    refine_rectangle_edges,
)


def rect_points(rng, centre, angle, length, width, n=300, corners=True):
    u = np.array([np.cos(angle), np.sin(angle)])
    v = np.array([-u[1], u[0]])
    st_ = rng.uniform(-0.5, 0.5, (n, 2)) * [length, width]
    if corners:
        st_ = np.vstack([st_, [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]] * np.array([length, width])])
    return np.asarray(centre) + st_[:, :1] * u + st_[:, 1:] * v


def axis_angle_error(a, b):
    d = (a - b + np.pi / 2) % np.pi - np.pi / 2
    return abs(d)


@settings(max_examples=60)
@given(
    cx=st.floats(-1, 1), cy=st.floats(-1, 1), angle=st.floats(-np.pi, np.pi),
    length=st.floats(0.02, 0.3), ratio=st.floats(0.2, 0.9), seed=st.integers(0, 2**16),
)
def test_recovers_a_rectangle_from_its_corners_and_interior(cx, cy, angle, length, ratio, seed):
    rng = np.random.default_rng(seed)
    width = ratio * length
    r = min_area_rectangle(rect_points(rng, (cx, cy), angle, length, width))
    np.testing.assert_allclose(r.extents, [length, width], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(r.centre, [cx, cy], atol=1e-9)
    assert axis_angle_error(r.angle_rad, angle) < 1e-9
    assert -np.pi / 2 < r.angle_rad <= np.pi / 2


@settings(max_examples=80)
@given(pts=st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=3, max_size=60),
       seed=st.integers(0, 100))
def test_calipers_match_brute_force_and_enclose_all_points(pts, seed):
    p = np.array(pts) + np.random.default_rng(seed).normal(0, 1e-3, (len(pts), 2))
    try:
        fast = min_area_rectangle(p)
    except PerceptionError:
        with pytest.raises(PerceptionError):
            min_area_rectangle_bruteforce(p)
        return
    slow = min_area_rectangle_bruteforce(p)
    assert fast.area == pytest.approx(slow.area, rel=1e-9, abs=1e-15)
    # every point inside the rectangle (up to rounding)
    u = fast.axis
    v = np.array([-u[1], u[0]])
    d = p - fast.centre
    assert np.all(np.abs(d @ u) <= fast.extents[0] / 2 + 1e-9)
    assert np.all(np.abs(d @ v) <= fast.extents[1] / 2 + 1e-9)
    # never worse than the axis-aligned box
    assert fast.area <= np.prod(np.ptp(p, axis=0)) + 1e-12
    assert fast.extents[0] >= fast.extents[1]


def test_large_hulls_match_brute_force(rng):
    # hundreds of hull vertices (a brick's hull has ten to twenty)
    a = np.sort(rng.uniform(0, 2 * np.pi, 600))
    p = np.column_stack([0.3 * np.cos(a), 0.1 * np.sin(a)]) + [0.2, -0.1]
    assert len(convex_hull(p)) > 200
    fast, slow = min_area_rectangle(p), min_area_rectangle_bruteforce(p)
    np.testing.assert_allclose(fast.extents, slow.extents, rtol=1e-12)
    np.testing.assert_allclose(fast.centre, slow.centre, atol=1e-12)
    assert axis_angle_error(fast.angle_rad, slow.angle_rad) < 1e-9


@pytest.mark.parametrize("seed", range(40))
def test_pixel_hull_is_the_convex_hull_of_the_pixels(seed):
    rng = np.random.default_rng(seed)
    h, w = rng.integers(2, 40, 2)
    yy, xx = np.mgrid[0:h, 0:w]
    a = rng.uniform(0, np.pi)
    mask = (np.abs((xx - w / 2) * np.cos(a) + (yy - h / 2) * np.sin(a)) < rng.uniform(1, 15)) & (
        np.abs(-(xx - w / 2) * np.sin(a) + (yy - h / 2) * np.cos(a)) < rng.uniform(1, 15))
    mask &= rng.random(mask.shape) > rng.uniform(0, 0.3)  # dropouts: a ragged outline
    rows, cols = np.nonzero(mask)
    pts = np.column_stack([cols, rows]).astype(float)
    if len(pts) == 0:
        return
    if len(pts) < 3 or np.linalg.matrix_rank(pts - pts[0]) < 2:  # collinear: no area
        assert len(pixel_hull(rows, cols)) < 3
        return
    idx = pixel_hull(rows, cols)
    assert {tuple(q) for q in pts[idx]} == {tuple(q) for q in convex_hull(pts)}
    # in order, strictly convex: every turn the same way (clockwise in (col, row) coordinates)
    e = np.roll(pts[idx], -1, axis=0) - pts[idx]
    assert np.all(e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1) < 0)


def test_hull_is_counter_clockwise_and_drops_interior_points(rng):
    p = rect_points(rng, (0, 0), 0.3, 2.0, 1.0)
    h = convex_hull(p)
    assert len(h) == 4
    x, y = h[:, 0], h[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) == pytest.approx(2.0)


def test_corners_are_counter_clockwise():
    r = Rectangle(np.array([1.0, 2.0]), np.array([1.0, 0.0]), np.array([4.0, 2.0]))
    np.testing.assert_allclose(r.corners, [[-1, 1], [3, 1], [3, 3], [-1, 3]])


@pytest.mark.parametrize("pts", [np.zeros((2, 2)), np.outer(np.arange(10.0), [1, 2]), np.ones((5, 2))])
def test_degenerate_point_sets_raise(pts):
    with pytest.raises(PerceptionError):
        min_area_rectangle(pts)


def test_bad_shapes_raise_value_error():
    with pytest.raises(ValueError, match="shape"):
        min_area_rectangle(np.zeros((5, 3)))
    with pytest.raises(ValueError, match="finite"):
        convex_hull(np.array([[0, 0], [1, 0], [np.nan, 1.0]]))


def boundary_samples(rng, centre, angle, length, width, per_side=80, noise=0.0):
    u = np.array([np.cos(angle), np.sin(angle)])
    v = np.array([-u[1], u[0]])
    out = []
    for s_, t_, along in [(1, 0, v), (-1, 0, v), (0, 1, u), (0, -1, u)]:
        base = np.asarray(centre) + s_ * length / 2 * u + t_ * width / 2 * v
        span = width if s_ else length
        k = rng.uniform(-0.45, 0.45, per_side) * span
        normal = s_ * u + t_ * v
        out.append(base + k[:, None] * along + rng.normal(0, noise, per_side)[:, None] * normal)
    return np.vstack(out)


def test_edge_refinement_recovers_a_perturbed_rectangle(rng):
    truth_angle, centre = 0.4, np.array([0.01, -0.02])
    pts = boundary_samples(rng, centre, truth_angle, 0.1, 0.05, noise=0.0003)
    start = Rectangle(centre + [0.0008, -0.0005], np.array([np.cos(0.41), np.sin(0.41)]),
                      np.array([0.101, 0.0495]))
    r = refine_rectangle_edges(pts, start, gate=0.004, corner_margin=0.002)
    assert axis_angle_error(r.angle_rad, truth_angle) < np.deg2rad(0.05)
    np.testing.assert_allclose(r.centre, centre, atol=1e-4)
    np.testing.assert_allclose(r.extents, [0.1, 0.05], atol=3e-4)


def test_edge_refinement_ignores_gross_outliers(rng):
    pts = boundary_samples(rng, (0, 0), 0.0, 0.1, 0.05, noise=0.0002)
    pts = np.vstack([pts, [[0.052, 0.0], [0.053, 0.01], [0.0, 0.0275]]])  # a few bumps
    start = min_area_rectangle(pts)
    r = refine_rectangle_edges(pts, start, gate=0.005, corner_margin=0.002)
    np.testing.assert_allclose(r.centre, [0, 0], atol=1.5e-4)


def test_edge_refinement_falls_back_without_points_on_every_side(rng):
    start = Rectangle(np.zeros(2), np.array([1.0, 0.0]), np.array([0.1, 0.05]))
    pts = boundary_samples(rng, (0, 0), 0.0, 0.1, 0.05)[:160]  # two sides only
    assert refine_rectangle_edges(pts, start, gate=0.004, corner_margin=0.002) is start

"""Layer families: known answers from the paper's equations and geometric invariants."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from workbench.design import PRESETS, generate_column, layer_zero, preset
from workbench.design.checks import check_column
from workbench.design.polygon import bricks_on_polygon, regular_polygon_vertices, star_vertices
from workbench.design.polynomial import polynomial_layout

L, W, H = 0.10, 0.05, 0.025


def test_presets_have_the_papers_brick_counts_and_dimensions():
    per_layer = {"parallel": 8, "orthogonal": 9, "triangle": 6, "square": 8, "concave-decagon": 10}
    for name, design in PRESETS.items():
        assert design.brick_dims_m == (L, W, H)
        assert design.layers == 17 and design.phi_deg == 4.0
        c = generate_column(design)
        n = len(c) // 17
        if name in per_layer:
            assert n == per_layer[name]
        else:
            assert 8 <= n <= 11  # "about 9" for the polynomial loop
        assert len(c) == 17 * n


def test_triangle_side_is_the_papers_equation():
    # m = B*l + tau*w + lambda*(B - 1), tau = 1/tan(theta/2), theta = 60 deg, B = 2, lambda = 0.01
    _, _, side, _ = bricks_on_polygon(regular_polygon_vertices(3), 2, L, W, 0.01)
    assert side == pytest.approx(2 * L + W / math.tan(math.radians(30)) + 0.01, abs=1e-12)
    assert side == pytest.approx(0.2966, abs=1e-4)  # the reference drawing's 0.297


def test_square_side_is_the_papers_equation():
    _, _, side, _ = bricks_on_polygon(regular_polygon_vertices(4), 2, L, W, 0.01)
    assert side == pytest.approx(2 * L + W * 1.0 + 0.01, abs=1e-12)  # tau = 1 at 90 deg


def test_star_side_uses_cot_at_both_corner_kinds():
    # 5 points, inner/outer radius 0.5: tip angle alpha from the triangle tip-inner-inner.
    p, r = 5, 0.5
    alpha = 2 * math.atan(r * math.sin(math.pi / p) / (1 - r * math.cos(math.pi / p)))
    beta = (2 * p - 2) * math.pi / p - alpha  # interior angles of a 2p-gon sum to (2p - 2) pi
    assert math.degrees(beta) > 180  # reflex
    expected = L + 0.5 * W * (1 / math.tan(alpha / 2) + abs(1 / math.tan(beta / 2)))
    _, _, side, _ = bricks_on_polygon(star_vertices(p, r), 1, L, W, 0.01)
    assert side == pytest.approx(expected, abs=1e-12)
    assert side == pytest.approx(0.164, abs=5e-4)  # the reference drawing's decagon side


def test_corner_gap_lengthens_each_side_by_its_two_setbacks():
    # square, 90 deg corners: each end set back g / (2 sin 45 deg) more
    g = 0.004
    _, _, side0, _ = bricks_on_polygon(regular_polygon_vertices(4), 2, L, W, 0.01)
    _, _, side, _ = bricks_on_polygon(regular_polygon_vertices(4), 2, L, W, 0.01, corner_gap_m=g)
    assert side - side0 == pytest.approx(2 * g / (2 * math.sin(math.pi / 4)), abs=1e-12)


@given(
    family=st.sampled_from(["polygon", "star"]),
    n=st.integers(3, 9),
    bricks=st.integers(1, 3),
    ratio=st.floats(0.3, 0.8),
    gap=st.floats(0.002, 0.02),
    corner_gap=st.floats(0.0005, 0.015),
)
def test_corner_gap_is_the_closest_distance_at_every_corner(family, n, bricks, ratio, gap, corner_gap):
    # Convex corners and a star's reflex ones alike: the two bricks at a corner end exactly
    # corner_gap_m apart at their closest; no pair of a layer is closer than the smaller joint.
    d = preset("square").replace(family=family, sides=n, points=n, radius_ratio=ratio,
                                 bricks_per_side=bricks, gap_m=gap, corner_gap_m=corner_gap, layers=1)
    r = check_column(generate_column(d))
    assert r.overlaps == () and r.touching_pairs == ()
    want = min(gap, corner_gap) if bricks > 1 else corner_gap
    assert r.min_joint_gap_m == pytest.approx(want, abs=1e-9)


def test_regular_polygon_bricks_sit_on_the_sides_with_gap_between_them():
    c, yaw, side, _ = bricks_on_polygon(regular_polygon_vertices(4), 3, L, W, 0.02)
    # Consecutive bricks on a side: centres l + gap apart, same heading.
    d = np.linalg.norm(c[1] - c[0])
    assert d == pytest.approx(L + 0.02)
    assert yaw[0] == yaw[1] == yaw[2]
    # All bricks are at the apothem distance from the centre (side centerline), middle brick exactly.
    apothem = side / (2 * math.tan(math.pi / 4))
    assert np.linalg.norm(c[1]) == pytest.approx(apothem)


def test_orthogonal_arms_clear_the_bar_by_the_gap():
    d = preset("orthogonal")
    c, yaw = layer_zero(d)
    bar, arms = c[:5], c[5:]
    assert np.allclose(bar[:, 1], bar[0, 1])
    # Arm bricks are along y; the nearest one's end face sits gap_m beyond the bar's side face.
    nearest = np.min(np.abs(arms[:, 1] - bar[0, 1]))
    assert nearest - L / 2 == pytest.approx(W / 2 + d.gap_m)


def test_parallel_rows_are_0079_apart():
    c, _ = layer_zero(preset("parallel"))
    assert np.unique(np.round(c[:, 1], 9)).size == 2
    assert np.ptp(c[:, 1]) == pytest.approx(0.079)


@given(
    name=st.sampled_from(sorted(PRESETS)),
    layers=st.integers(1, 25),
    phi=st.floats(-30, 30, allow_nan=False),
    base_x=st.floats(-3, 3),
    base_y=st.floats(-3, 3),
    base_yaw=st.floats(-180, 180),
)
def test_layer_k_is_layer_zero_rotated_about_the_centroid(name, layers, phi, base_x, base_y, base_yaw):
    d = preset(name, layers=layers, phi_deg=phi, base_xy_m=(base_x, base_y), base_yaw_deg=base_yaw)
    c = generate_column(d)
    n = len(c) // layers
    assert len(c) == layers * n
    axis = np.array([base_x, base_y])
    p0 = c.positions_m[:n, :2] - axis
    assert np.allclose(p0.mean(axis=0), 0, atol=1e-12)  # the column axis is layer 0's centroid
    for k in range(layers):
        a = math.radians(k * phi)
        rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        pk = c.positions_m[k * n:(k + 1) * n]
        assert np.allclose(pk[:, :2] - axis, p0 @ rot.T, atol=1e-9)
        assert np.allclose(pk[:, 2], H / 2 + k * H)
        dyaw = (c.yaw_rad[k * n:(k + 1) * n] - c.yaw_rad[:n] - a + np.pi / 2) % np.pi - np.pi / 2
        assert np.allclose(dyaw, 0, atol=1e-9)
        assert np.all(c.layer[k * n:(k + 1) * n] == k)
        assert np.array_equal(c.index[k * n:(k + 1) * n], np.arange(n))
    assert np.all(c.yaw_rad > -np.pi / 2) and np.all(c.yaw_rad <= np.pi / 2)


def test_square_with_seven_sides_is_a_heptagon():
    c = generate_column(preset("square", sides=7, layers=1))
    assert len(c) == 14
    r = np.linalg.norm(c.positions_m[:, :2], axis=1)
    assert np.allclose(r, r[0])  # all bricks equidistant from the axis with B = 2 symmetric


def _f(coeffs, x):
    return np.polynomial.Polynomial(coeffs)(x)


@given(
    depth=st.floats(0.05, 0.3),
    half=st.floats(0.2, 0.45),
    kappa=st.floats(0.0, 0.05),
)
def test_polynomial_bricks_are_chords_of_the_loop_with_rule_gaps(depth, half, kappa):
    c2 = depth / half**2
    coeffs = (-depth, 0.0, c2)  # c2 * (x^2 - half^2): zero at +-half, depth at 0
    lay = polynomial_layout(coeffs, (-half, half), L, W, kappa)
    c, yaw = lay.centres_xy, lay.yaw_rad
    u = np.stack([np.cos(yaw), np.sin(yaw)], 1)
    ends = np.concatenate([c - 0.5 * L * u, c + 0.5 * L * u])
    # Both chord ends lie on the loop |y| = |f(x)| (polyline sampling error is below 1 um).
    assert np.allclose(np.abs(ends[:, 1]), np.abs(_f(coeffs, ends[:, 0])), atol=2e-6)
    # The leftover is spread over the gaps; where a brick sliding over a tip makes the closing
    # residual jump, what cannot be spread is reported, and it is never negative (no overlap).
    assert lay.extra_gap_m >= 0 and lay.closing_leftover_m >= 0
    # Closing gap (last brick's end to the first brick's start at the tip x = a) is at least
    # its rule plus the spread: what could not be spread stays there as the reported leftover.
    travel = u * np.sign(np.einsum("ij,ij->i", u, np.roll(c, -1, axis=0) - c))[:, None]
    last_end = c[-1] + 0.5 * L * travel[-1]
    first_start = c[0] - 0.5 * L * travel[0]
    assert np.allclose(first_start, [-half, 0.0], atol=1e-9)
    turn = np.arccos(np.clip(np.dot(travel[-1], travel[0]), -1, 1))
    gap = np.linalg.norm(first_start - last_end)
    rule = W * np.sin(turn / 2) + kappa + lay.extra_gap_m
    assert gap == pytest.approx(rule + lay.closing_leftover_m, abs=1e-6)


def test_polynomial_gaps_follow_the_papers_margin_rule():
    lay = polynomial_layout((-0.09, 0.0, 1.0), (-0.3, 0.3), L, W, 0.012)
    c, yaw = lay.centres_xy, lay.yaw_rad
    # Recover each chord's direction of travel along the counter-clockwise loop.
    nxt = np.roll(c, -1, axis=0)
    u = np.stack([np.cos(yaw), np.sin(yaw)], 1)
    u *= np.sign(np.einsum("ij,ij->i", u, nxt - c))[:, None]
    start, end = c - 0.5 * L * u, c + 0.5 * L * u
    gap = np.linalg.norm(np.roll(start, -1, axis=0) - end, axis=1)
    turn = np.arccos(np.clip(np.einsum("ij,ij->i", u, np.roll(u, -1, axis=0)), -1, 1))
    rule = W * np.sin(turn / 2) + 0.012  # m = w sin((pi - theta)/2) + kappa with theta = pi - turn
    assert np.all(gap[:-1] == pytest.approx(rule[:-1] + lay.extra_gap_m, abs=1e-8))
    assert rule[-1] + lay.extra_gap_m - 1e-8 <= gap[-1] <= rule[-1] + lay.extra_gap_m + 2e-5

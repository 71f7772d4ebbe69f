"""Design checks: overlaps against an independent oracle, support, stability, sizes."""

import math

import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st

from workbench.design import PRESETS, Column, generate_column, preset
from workbench.design.checks import check_column, find_overlaps, rectangle_distance_m, rectangle_overlap_depth_m

L, W, H = 0.10, 0.05, 0.025


#: Measured (rigid-block equilibrium, mu 0.6; MuJoCo agrees, tests/design/test_mujoco_crosscheck.py):
#: at 17 layers these three fall dry-stacked, the other three stand.
FALL_DRY = {"parallel", "orthogonal", "polynomial"}


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_passes_the_geometric_checks_and_gets_the_true_stability_verdict(name):
    c = generate_column(preset(name))
    r = check_column(c, stability="states")
    assert r.overlaps == ()
    assert r.min_support >= 0.5
    assert r.com_screen_margin_m > 0.005  # the centre-of-mass screen passes them all: not a verdict
    assert r.summary()["com_screen_margin_mm"] == round(1e3 * r.com_screen_margin_m, 2)
    assert r.stands is (name not in FALL_DRY)
    assert r.passed is (name not in FALL_DRY)
    assert r.n_bricks == len(c) and r.n_layers == 17
    assert r.height_m == pytest.approx(17 * H)
    assert r.mass_kg == pytest.approx(len(c) * L * W * H * 1800)
    assert r.footprint_area_m2 == pytest.approx(r.bricks_per_layer[0] * L * W)  # layer 0 has no overlaps
    assert ("PASSED" if name not in FALL_DRY else "DOES NOT STAND") in str(r)


def _oracle_overlapping_pairs(column, tol_area=1e-10):
    polys = shapely.polygons(np.concatenate([column.footprints_xy(), column.footprints_xy()[:, :1]], 1))
    out = set()
    for k in range(column.n_layers):
        ids = np.flatnonzero(column.layer == k)
        for a in range(len(ids)):
            for b in range(a + 1, len(ids)):
                i, j = ids[a], ids[b]
                if shapely.area(shapely.intersection(polys[i], polys[j], grid_size=1e-9)) > tol_area:
                    out.add((int(i), int(j)))
    return out


@given(
    family=st.sampled_from(["polygon", "star"]),
    sides=st.integers(3, 9),
    b=st.integers(1, 4),
    gap=st.floats(0.0, 0.03),
    ratio=st.floats(0.15, 0.95),
    length=st.floats(0.04, 0.2),
    width=st.floats(0.02, 0.12),
)
def test_overlap_check_agrees_with_exact_polygon_intersection(family, sides, b, gap, ratio, length, width):
    name = "square" if family == "polygon" else "concave-decagon"
    extra = {"sides": sides} if family == "polygon" else {"points": sides, "radius_ratio": ratio}
    d = preset(name, layers=2, bricks_per_side=b, gap_m=gap, brick_length_m=length, brick_width_m=width, **extra)
    c = generate_column(d)
    found = {(o.brick_a, o.brick_b) for o in find_overlaps(c)}
    assert found == _oracle_overlapping_pairs(c)
    if family == "polygon":
        assert found == set()  # corner setbacks make regular polygons overlap-free for any parameters


@given(phi=st.floats(-45, 45), gap=st.floats(0, 0.02), kappa=st.floats(0, 0.04))
def test_segment_and_polynomial_designs_overlap_exactly_when_the_oracle_says(phi, gap, kappa):
    for name in ("parallel", "orthogonal", "polynomial"):
        c = generate_column(preset(name, layers=2, phi_deg=phi, gap_m=gap, kappa_m=kappa))
        assert {(o.brick_a, o.brick_b) for o in find_overlaps(c)} == _oracle_overlapping_pairs(c)


def test_overlapping_design_is_reported_by_brick_and_layer():
    # Two rows closer than a brick width must overlap brick by brick.
    d = preset("parallel", layers=2).with_overrides({"segments.1.anchor_xy_m": "[0.0, 0.0]"})
    r = check_column(generate_column(d))
    assert not r.passed
    assert len(r.overlaps) == 8  # 4 pairs per layer
    assert {o.layer for o in r.overlaps} == {0, 1}
    assert any("overlap: bricks 0 and 4 in layer 0" in f for f in r.failures)
    assert "FAILED" in str(r)


def test_rectangle_overlap_depth_known_answers():
    c0 = np.zeros((3, 2))
    c1 = np.array([[0.09, 0.0], [0.11, 0.0], [0.0, 0.05]])
    yaw = np.zeros(3)
    depth = rectangle_overlap_depth_m(c0, yaw, c1, yaw, L, W)
    assert depth == pytest.approx([0.01, -0.01, 0.0], abs=1e-15)
    # Crossed bricks on one centre: half length plus half width along either axis.
    d = rectangle_overlap_depth_m(np.zeros((1, 2)), np.zeros(1), np.zeros((1, 2)), np.array([np.pi / 2]), L, W)
    assert d[0] == pytest.approx((L + W) / 2)


def _column(xy, yaw, layer):
    n = len(yaw)
    z = (np.asarray(layer) + 0.5) * H
    return Column(
        positions_m=np.column_stack([xy, z]), yaw_rad=np.asarray(yaw, float), layer=np.asarray(layer),
        index=np.zeros(n, int), brick_dims_m=np.array([L, W, H]),
    )


def test_support_share_and_overhang_stability_known_answers():
    # A brick on top shifted along its length by s rests (l - s)/l on the one below.
    for s, stable in ((0.02, True), (0.049, True), (0.051, False), (0.07, False)):
        c = _column([[0, 0], [s, 0]], [0, 0], [0, 1])
        r = check_column(c, min_support=0.0)
        assert r.support_share[1] == pytest.approx((L - s) / L)
        assert r.brick_margin_m[1] == pytest.approx(min(L / 2 - s, W / 2), abs=1e-9)
        assert (r.brick_margin_m[1] > 0) == stable
        assert (1 in r.unstable_bricks) == (not stable)
    floating = check_column(_column([[0, 0], [1.0, 0]], [0, 0], [0, 1]))
    assert floating.support_share[1] == 0 and not floating.passed
    assert any("brick 1 (layer 1, index 0) has nothing under it" in f for f in floating.failures)


def test_interface_stability_catches_a_leaning_stack():
    # Each brick overhangs the one below by 0.03 m: each one alone is stable (margin 0.02 m),
    # but once three are up, the centre of mass above the first interface leaves its contact.
    n = 5
    c = _column(np.column_stack([0.03 * np.arange(n), np.zeros(n)]), np.zeros(n), np.arange(n))
    r = check_column(c, min_support=0.0)
    assert np.all(r.brick_margin_m > 0)
    assert r.interface_margin_m[1] < 0 and r.screen_failed
    # Three bricks above interface 1 put their centre of mass 0.06 m out, past brick 0's end.
    assert r.equilibrium.first_failing_state == 4 and not r.passed
    assert any("build state 4 (placing brick 3 (layer 3, index 0)) is not in equilibrium" in f for f in r.failures)
    # Only the screen: its failure is a proof of falling, named as the screen's.
    s = check_column(c, min_support=0.0, stability="screen")
    assert s.stands is False and any("centre-of-mass screen" in f and "layers >= 1" in f for f in s.failures)
    # With a 0.01 m lean the stack of 5 stands: COM above interface 1 moves 0.02 m of 0.05 m.
    c = _column(np.column_stack([0.01 * np.arange(n), np.zeros(n)]), np.zeros(n), np.arange(n))
    assert check_column(c, min_support=0.0).passed
    # The screen passing proves nothing: not verified, and not passed.
    s = check_column(c, min_support=0.0, stability="screen")
    assert s.stands is None and not s.passed and "NOT VERIFIED" in str(s)


def test_identical_stacked_bricks_are_fully_supported():
    # phi = 0 stacks every brick exactly on the one below: collinear edges everywhere.
    r = check_column(generate_column(preset("square", phi_deg=0.0, layers=4)))
    assert np.allclose(r.support_share, 1.0) and r.passed
    # Touching end to end (gap 0) is not an overlap.
    assert check_column(generate_column(preset("parallel", gap_m=0.0, layers=2))).overlaps == ()


def test_low_support_threshold_names_bricks():
    c = _column([[0, 0], [0.06, 0]], [0, 0], [0, 1])
    r = check_column(c, min_support=0.5)
    assert list(r.low_support_bricks) == [1]
    assert any("rests 40.0 % of its footprint on layer 0" in f for f in r.failures)


def test_check_rejects_bad_options():
    c = generate_column(preset("square", layers=1))
    with pytest.raises(ValueError, match="min_support must be in"):
        check_column(c, min_support=1.5)
    with pytest.raises(ValueError, match="density_kg_m3 must be a positive"):
        check_column(c, density_kg_m3=-1)
    with pytest.raises(ValueError, match=r"friction must be a number in \[0, 5\]"):
        check_column(c, friction=-0.1)
    with pytest.raises(ValueError, match=r"joint_tensile_mpa must be a number in \[0, 100\]"):
        check_column(c, joint_tensile_mpa=float("nan"))
    with pytest.raises(ValueError, match="stability must be one of auto, full"):
        check_column(c, stability="fast")


def test_empty_column_report_prints_and_passes():
    empty = _column(np.zeros((0, 2)), np.zeros(0), np.zeros(0, int))
    r = check_column(empty)
    assert r.passed and r.stands is True
    assert "design check: PASSED" in str(r) and "0 in 0 layers" in str(r)
    assert r.summary()["bricks"] == 0


@given(
    segs=st.lists(
        st.tuples(st.integers(1, 4), st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(-180, 180),
                  st.sampled_from([180.0, 90.0, 60.0, 135.0])),
        min_size=1, max_size=4,
    )
)
def test_general_segment_layouts_overlap_exactly_when_the_oracle_says(segs):
    from workbench.design import ColumnDesign, Segment

    d = ColumnDesign(family="segments", layers=2, segments=tuple(
        Segment(bricks=b, anchor_xy_m=(x, y), heading_deg=h, start_joint_deg=j) for b, x, y, h, j in segs))
    c = generate_column(d)
    assert len(c) == 2 * sum(s[0] for s in segs)
    found = {(o.brick_a, o.brick_b) for o in find_overlaps(c)}
    assert found == _oracle_overlapping_pairs(c)
    r = check_column(c, min_support=0.0, stability="states")
    assert r.passed == (not found and r.stands)
    if r.screen_failed:  # the screen is a necessary condition of equilibrium
        assert not r.stands


@pytest.mark.parametrize("name, per_layer", [("triangle", 3), ("square", 4), ("concave-decagon", 10),
                                             ("parallel", 0), ("polynomial", 0)])
def test_touching_neighbours_are_counted_per_preset(name, per_layer):
    """The polygon formulas put neighbouring corners at zero gap: reported, not failed."""
    r = check_column(generate_column(preset(name, layers=3)))
    assert r.passed
    assert len(r.touching_pairs) == 3 * per_layer
    assert r.summary()["touching_pairs"] == 3 * per_layer
    if per_layer:
        assert r.min_joint_gap_m == pytest.approx(0.0, abs=1e-9)
        assert "touch with no gap" in str(r)
    else:
        assert r.min_joint_gap_m > 0.004


def test_rectangle_distance_known_answers():
    ca = np.zeros((4, 2))
    yaw = np.zeros(4)
    cb = np.array([[L + 0.002, 0.0],  # end to end, 2 mm
                   [L + 0.003, W + 0.004],  # corner to corner, 3-4-5 mm
                   [0.03, 0.01],  # overlapping
                   [0.0, W]])  # sharing a long side
    d = rectangle_distance_m(ca, yaw, cb, yaw, L, W)
    np.testing.assert_allclose(d, [0.002, 0.005, 0.0, 0.0], atol=1e-12)
    # a brick turned so that its diagonal lies along x, its corner 1 mm from the first's end
    half_diag = math.hypot(L, W) / 2
    d = rectangle_distance_m(ca[:1], yaw[:1], np.array([[L / 2 + 0.001 + half_diag, 0.0]]),
                             np.array([math.atan2(W, L)]), L, W)
    assert d[0] == pytest.approx(0.001, abs=1e-12)


@given(st.floats(-0.2, 0.2), st.floats(-0.2, 0.2), st.floats(-math.pi, math.pi), st.floats(-math.pi, math.pi))
def test_rectangle_distance_matches_shapely(x, y, ya, yb):
    ca, cb = np.zeros((1, 2)), np.array([[x, y]])
    d = rectangle_distance_m(ca, np.array([ya]), cb, np.array([yb]), L, W)[0]
    boxes = [shapely.affinity.rotate(shapely.geometry.box(-L / 2, -W / 2, L / 2, W / 2), a, use_radians=True,
                                     origin=(0, 0)) for a in (ya, yb)]
    want = boxes[0].distance(shapely.affinity.translate(boxes[1], x, y))
    assert d == pytest.approx(want, abs=1e-9)


def test_joint_gap_known_answers():
    # end to end along x: 2 mm apart, then 0.05 mm (touching), then apart by 5 mm across
    for gap, touching in ((0.002, False), (0.00005, True)):
        c = _column([[0.0, 0.0], [L + gap, 0.0]], [0.0, 0.0], [0, 0])
        r = check_column(c)
        assert r.min_joint_gap_m == pytest.approx(gap)
        assert (r.touching_pairs == ((0, 1),)) is touching
        assert r.summary()["min_joint_gap_mm"] == pytest.approx(1e3 * gap, abs=1e-3)
    # corner to corner: the separating-axis depth (0.003 along x) understates the joint
    c = _column([[0.0, 0.0], [L + 0.003, W + 0.004]], [0.0, 0.0], [0, 0])
    assert check_column(c).min_joint_gap_m == pytest.approx(0.005)
    lonely = check_column(_column([[0.0, 0.0]], [0.0], [0]))
    assert lonely.min_joint_gap_m == np.inf and lonely.summary()["min_joint_gap_mm"] is None
    assert "no neighbours in a layer" in str(lonely)


def test_the_default_verifies_every_state_of_a_column_that_only_friction_holds_up():
    star = generate_column(preset("concave-decagon", layers=40))  # 400 bricks: "states" by size
    r = check_column(star)
    assert r.equilibrium.proof == "friction model" and r.stability_scope == "states"
    assert r.equilibrium.states_checked == len(star) and r.equilibrium.first_failing_state is None

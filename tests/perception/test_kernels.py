"""The compiled kernels against plain references: connected components (scipy) and the ring of
pixels around a rectangle (every pixel's ray intersected with the plane, one by one)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from workbench.perception.camera import intrinsics
from workbench.perception.edges import ring_samples
from workbench.perception.filters_kernel import largest_component, seeded_component
from workbench.perception.rectangle import _rectangle

EIGHT = np.ones((3, 3), bool)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), h=st.integers(1, 40), w=st.integers(1, 40),
       fill=st.floats(0.0, 0.8))
def test_largest_component_matches_scipy(seed, h, w, fill):
    mask = np.random.default_rng(seed).random((h, w)) < fill
    labels, n = ndimage.label(mask, structure=EIGHT)
    got = largest_component(mask)
    if n == 0:
        assert len(got) == 0
        return
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    want = np.flatnonzero(labels.ravel() == np.argmax(sizes))  # ties: the first in raster order
    np.testing.assert_array_equal(got, want)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), h=st.integers(2, 30), w=st.integers(2, 30),
       fill=st.floats(0.2, 0.8), n_seeds=st.integers(1, 12))
def test_seeded_component_takes_the_most_voted_component(seed, h, w, fill, n_seeds):
    rng = np.random.default_rng(seed)
    # depth 1 everywhere, flat ray_z 1: raised = depth > threshold; dropouts are never raised
    block = np.where(rng.random((h, w)) < fill, 2.0, 0.5)
    block[rng.random((h, w)) < 0.05] = np.nan
    mask = block > 1.0
    labels, n = ndimage.label(mask, structure=EIGHT)
    seeds = np.argwhere(mask)
    if len(seeds) == 0:
        return
    pick = seeds[rng.integers(0, len(seeds), n_seeds)]
    rows, cols, z, reach = seeded_component(block, 1.0, 0.0, 0.0, 0.0, 1.0, pick[:, 0], pick[:, 1])
    votes = np.bincount(labels[pick[:, 0], pick[:, 1]], minlength=n + 1)
    want = np.argwhere(labels == np.argmax(votes))  # row-major, ties to the lowest label
    np.testing.assert_array_equal(np.column_stack([rows, cols]), want)
    np.testing.assert_array_equal(z, block[rows, cols])
    assert reach.tolist() == [rows.min() == 0, rows.max() == h - 1, cols.min() == 0,
                              cols.max() == w - 1]


def _plane_frame(normal):
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    x = np.array([1.0, 0, 0]) - n[0] * n
    x /= np.linalg.norm(x)
    return n, np.array([x, np.cross(n, x)])


@pytest.mark.parametrize("normal, yaw_deg", [((0, 0, -1), 0.0), ((0.05, -0.08, -1), 33.0),
                                             ((0.0, 0.0, -1), 90.0), ((0.1, 0.02, -1), -61.0)])
def test_ring_samples_match_per_pixel_geometry(normal, yaw_deg):
    K = intrinsics(160, 120, 150.0)
    depth = np.full((120, 160), 0.45)
    depth[::7, ::5] = np.nan
    n, basis = _plane_frame(normal)  # camera frame: the plane faces the camera (n . ray < 0)
    c = -0.5  # n . p = c: 0.5 m away
    a = np.deg2rad(yaw_deg)
    # off the pixel grid: a pixel centre exactly on the ring's outline could fall either way
    rect = _rectangle(np.array([0.00413, -0.01071]), np.array([np.cos(a), np.sin(a)]), 0.1, 0.05)
    margin = 0.00617
    px, py, resid, rx, ry, rn = ring_samples(depth, K, rect, margin, basis, n, c)

    # reference: every pixel's ray, its hit on the plane, in the rectangle's frame
    rows, cols = np.mgrid[0:120, 0:160]
    xn = (cols + 0.5 - K[0, 2]) / K[0, 0]
    yn = (rows + 0.5 - K[1, 2]) / K[1, 1]
    rays = np.stack([xn, yn, np.ones_like(xn)], -1)
    t = c / (rays @ n)
    hit2d = (rays * t[..., None]) @ basis.T
    d = hit2d - rect.centre
    s, q = d @ rect.axis, d @ np.array([-rect.axis[1], rect.axis[0]])
    half = rect.extents / 2
    in_outer = (np.abs(s) <= half[0] + margin) & (np.abs(q) <= half[1] + margin)
    in_inner = (np.abs(s) <= half[0] - margin) & (np.abs(q) <= half[1] - margin)
    ring = in_outer & ~in_inner
    assert len(px) == ring.sum()
    np.testing.assert_allclose(np.sort(px), np.sort(hit2d[..., 0][ring]), atol=1e-12)
    np.testing.assert_allclose(np.sort(py), np.sort(hit2d[..., 1][ring]), atol=1e-12)
    # residual: depth along the ray against the plane; NaN where there is no reading
    want = np.where(depth > 0, depth * (rays @ n) - c, np.nan)[ring]
    np.testing.assert_allclose(np.sort(resid), np.sort(want), atol=1e-12)
    np.testing.assert_allclose(np.sort(rn), np.sort((rays @ n)[ring]), atol=1e-12)
    np.testing.assert_allclose(np.sort(rx), np.sort((rays @ basis[0])[ring]), atol=1e-12)
    np.testing.assert_allclose(np.sort(ry), np.sort((rays @ basis[1])[ring]), atol=1e-12)

"""The centre-of-mass screen: its near-linear interface sweep against a brute-force pass, and its
margins on known cases."""

import numpy as np
import pytest
import shapely

from workbench.design import Column, generate_column, preset
from workbench.design.stability.contacts import contact_pieces
from workbench.design.stability.screen import com_screen

L, W, H = 0.10, 0.05, 0.025


def test_a_brick_overhanging_by_s_has_its_centre_min_of_l2_minus_s_and_w2_inside(tower):
    for s in (0.01, 0.03, 0.06):
        c = tower.stack([0.0, s])
        r = com_screen(c, contact_pieces(c))
        assert r.brick_margin_m[1] == pytest.approx(min(L / 2 - s, W / 2), abs=1e-9)
        assert r.brick_margin_m[0] == pytest.approx(W / 2)  # on the ground, on its whole footprint
    floating = tower.column([[0.0, 0.0], [1.0, 0.0]], [0, 0], [0, 1])
    assert com_screen(floating, contact_pieces(floating)).brick_margin_m[1] == -np.inf


def test_interface_sweep_matches_every_state_evaluated_one_by_one():
    """The block-bounded sweep (near-linear) finds the same worst state as a brute-force pass."""
    rng = np.random.default_rng(12)
    base = generate_column(preset("square", layers=150))
    drift = np.cumsum(rng.normal(0.0, 4e-4, (len(base), 2)), axis=0)  # a wandering centre of mass
    c = Column(positions_m=base.positions_m + np.column_stack([drift, np.zeros(len(base))]), yaw_rad=base.yaw_rad,
               layer=base.layer, index=base.index, brick_dims_m=base.brick_dims_m)
    r = com_screen(c, contact_pieces(c))
    assert len(c) > 2 * 512  # more than one block of states per interface
    bounds = c.layer_bounds()
    hulls = shapely.convex_hull(shapely.multipoints(
        [np.concatenate([c.footprints_xy()[bounds[0]:bounds[1]].reshape(-1, 2)])]))
    for k in (0, 1, 40, 149):
        t = np.arange(bounds[k + 1] - 1, len(c))
        com = np.array([c.positions_m[bounds[k]:i + 1, :2].mean(axis=0) for i in t])
        if k == 0:
            hull = hulls[0]
        else:
            p = contact_pieces(c)
            up, v, cnt = p.upper, p.vertices_xy_m, p.count
            mine = c.layer[up] == k
            hull = shapely.convex_hull(shapely.multipoints(np.concatenate([v[i, :cnt[i]] for i in np.flatnonzero(mine)])))
        pts = shapely.points(com)
        d = shapely.distance(pts, shapely.boundary(hull)) * np.where(shapely.contains_properly(hull, pts), 1, -1)
        assert r.interface_margin_m[k] == pytest.approx(d.min(), abs=1e-12)
        assert r.interface_worst_brick[k] == t[np.argmin(d)]

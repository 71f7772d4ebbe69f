"""Closed polygon bases: regular convex polygons and concave star polygons.

Bricks run along every side's centerline. A side holding B bricks has length
``m = B*l + gap*(B - 1) + setback_start + setback_end`` with the corner setback
``(w/2)*|cot(theta/2)|``; for a regular polygon this is the paper's ``m = B*l + tau*w + lambda*(B-1)``.
With that setback the two bricks at a corner touch: their corners meet on the corner's bisector
(the inner corners at a convex vertex, the outer ones at a reflex vertex). A corner gap g sets
each back a further ``g / (2 sin(theta/2))``: the two touching corners move apart along their
sides, which meet at angle theta, so they end g apart, and nothing else of the bricks is closer.
"""

from __future__ import annotations

import numpy as np

from workbench.design.bond import run_offsets
from workbench.design.families import Family
from workbench.design.geometry import corner_setback_m, interior_angles_rad, wrap_half_turn_rad
from workbench.design.parameters import MAX_BRICKS_PER_SIDE, MAX_MARGIN_M, Parameter

MAX_SIDES = 10_000


def bricks_on_polygon(unit_vertices_xy, bricks_per_side, length_m, width_m, gap_m, corner_gap_m=0.0,
                      running: bool = False):
    """Lay ``bricks_per_side`` bricks on each side of a polygon whose sides are all equal.

    corner_gap_m : float >= 0, the joint between the two bricks at each corner (0: they touch).
    running : lay the odd course of the running bond instead: each side a half brick, B - 1
        whole bricks and a half brick (:mod:`~workbench.design.bond`), in the same side length.

    unit_vertices_xy : (n, 2) float, counter-clockwise, any scale: the polygon is scaled so that
    each side has exactly the length its bricks and corner setbacks need.
    Returns (centres (n*k, 2) float metres, yaw (n*k,) float radians, side_length_m float,
    lengths (n*k,) float metres), k bricks a side (B, or B + 1 with ``running``).
    """
    v = np.asarray(unit_vertices_xy, dtype=float)
    theta = interior_angles_rad(v)
    setback = corner_setback_m(theta, width_m) + corner_gap_m / (2.0 * np.sin(0.5 * theta))
    side = np.linalg.norm(np.roll(v, -1, axis=0) - v, axis=1)
    if not np.allclose(side, side[0], rtol=1e-9):
        raise ValueError("bricks_on_polygon needs a polygon with equal sides")
    setback_start, setback_end = setback, np.roll(setback, -1)
    if not np.allclose(setback_start + setback_end, setback_start[0] + setback_end[0], rtol=1e-9):
        raise ValueError("bricks_on_polygon needs the same corner setbacks on every side")
    b = int(bricks_per_side)
    side_m = b * length_m + gap_m * (b - 1) + setback_start[0] + setback_end[0]
    v = v * (side_m / side[0])
    d = np.roll(v, -1, axis=0) - v
    u = d / np.linalg.norm(d, axis=1, keepdims=True)
    offsets, lengths = run_offsets(b, length_m, gap_m, running)
    along = setback_start[:, None] + offsets[None, :]
    centres = v[:, None, :] + along[:, :, None] * u[:, None, :]
    heading = np.repeat(np.arctan2(u[:, 1], u[:, 0]), len(offsets))
    return centres.reshape(-1, 2), wrap_half_turn_rad(heading), float(side_m), np.tile(lengths, len(v))


def regular_polygon_vertices(sides):
    """Unit-circumradius regular polygon, counter-clockwise, vertex 0 on +x. (n, 2) float."""
    a = 2.0 * np.pi * np.arange(sides) / sides
    return np.stack([np.cos(a), np.sin(a)], axis=1)


def star_vertices(points, radius_ratio):
    """Star polygon with ``points`` tips: 2p vertices alternating radius 1 and ``radius_ratio``.

    Counter-clockwise, tip 0 on +x. (2p, 2) float.
    """
    a = np.pi * np.arange(2 * points) / points
    r = np.where(np.arange(2 * points) % 2 == 0, 1.0, radius_ratio)
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


def _on_polygon(design, unit_vertices_xy, running):
    c, yaw, _, lengths = bricks_on_polygon(unit_vertices_xy, design.bricks_per_side, design.brick_length_m,
                                           design.brick_width_m, design.gap_m, design.corner_gap_m, running)
    return (c, yaw, lengths) if running else (c, yaw)


def polygon_layer(design, running: bool = False):
    """Layer 0 of the ``polygon`` family: (centres (n, 2), yaw (n,)); with ``running`` the odd
    courses of the running bond, (centres, yaw, lengths (n,) metres)."""
    return _on_polygon(design, regular_polygon_vertices(design.sides), running)


def star_layer(design, running: bool = False):
    """Layer 0 of the ``star`` family, as :func:`polygon_layer`."""
    return _on_polygon(design, star_vertices(design.points, design.radius_ratio), running)


#: Shared by the polygon and the star: the same Parameter, declared once.
BRICKS_PER_SIDE = Parameter("bricks_per_side", "int", 2, (1, MAX_BRICKS_PER_SIDE), slider=(1, 8, 1),
                            help="bricks on each side", label='bricks per side')
CORNER_GAP = Parameter("corner_gap_m", "float", 0.0, (0.0, MAX_MARGIN_M), slider=(0.0, 0.02, 0.0005), unit="m",
                       help="the joint left where two sides meet (0: the two corner bricks touch)", label='corner joint')

POLYGON = Family(
    name="polygon",
    parameters=(Parameter("sides", "int", 4, (3, MAX_SIDES), slider=(3, 16, 1), help="sides of the regular polygon", label='sides'),
                BRICKS_PER_SIDE, CORNER_GAP),
    layer=polygon_layer,
    bricks_per_layer=lambda design: design.sides * (design.bricks_per_side + (design.bond == "running")),
    counted_as="sides x bricks_per_side",
    running_layer=lambda design: polygon_layer(design, running=True),
    in_every_design=True,
)
STAR = Family(
    name="star",
    parameters=(Parameter("points", "int", 5, (3, MAX_SIDES), slider=(3, 12, 1),
                          help="tips of the star (its polygon has twice as many sides)", label='star points'),
                Parameter("radius_ratio", "float", 0.5, (0.0, 1.0), open_bounds=(True, True),
                          slider=(0.10, 0.95, 0.01), help="inner radius over outer radius", label='inner / outer radius'),
                BRICKS_PER_SIDE, CORNER_GAP),
    layer=star_layer,
    bricks_per_layer=lambda design: 2 * design.points * (design.bricks_per_side + (design.bond == "running")),
    counted_as="2 x points x bricks_per_side",
    running_layer=lambda design: star_layer(design, running=True),
    in_every_design=True,
)

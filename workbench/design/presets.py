"""The six columns of the paper's Fig. 2, with the values of the authors' original code."""

from __future__ import annotations

from typing import Any

from workbench.design.segments import Segment
from workbench.design.spec import ColumnDesign, DesignError

# Rows of the original "twisted line" stand 0.19 of their 0.415 m length apart.
_PARALLEL_ROW_SPACING_M = 0.079

PRESETS: dict[str, ColumnDesign] = {
    "parallel": ColumnDesign(
        family="segments", name="parallel", gap_m=0.005,
        segments=(
            Segment(bricks=4, anchor_xy_m=(0.0, -_PARALLEL_ROW_SPACING_M / 2), align="center"),
            Segment(bricks=4, anchor_xy_m=(0.0, _PARALLEL_ROW_SPACING_M / 2), align="center"),
        ),
    ),
    "orthogonal": ColumnDesign(
        family="segments", name="orthogonal", gap_m=0.005,
        segments=(
            Segment(bricks=5, anchor_xy_m=(0.0, 0.0), heading_deg=0.0, align="center"),
            Segment(bricks=2, anchor_xy_m=(0.0, 0.0), heading_deg=90.0, start_joint_deg=90.0),
            Segment(bricks=2, anchor_xy_m=(0.0, 0.0), heading_deg=-90.0, start_joint_deg=90.0),
        ),
    ),
    "triangle": ColumnDesign(family="polygon", name="triangle", sides=3, bricks_per_side=2, gap_m=0.01),
    "square": ColumnDesign(family="polygon", name="square", sides=4, bricks_per_side=2, gap_m=0.01),
    "concave-decagon": ColumnDesign(
        family="star", name="concave-decagon", points=5, radius_ratio=0.5, bricks_per_side=1, gap_m=0.01
    ),
    "polynomial": ColumnDesign(
        family="polynomial", name="polynomial", coefficients=(-0.09, 0.0, 1.0), domain=(-0.3, 0.3),
        kappa_m=0.012,
    ),
}

PRESET_DESCRIPTIONS = {
    "parallel": "two parallel rows of 4 bricks, 0.079 m apart (theta = pi)",
    "orthogonal": "a plus sign: a bar of 5 with two arms of 2 butting on it (theta = pi/2)",
    "triangle": "regular triangle, 2 bricks per side",
    "square": "square, 2 bricks per side",
    "concave-decagon": "5-point star (10 sides), inner/outer radius 0.5, 1 brick per side",
    "polynomial": "closed curve from f(x) = x^2 - 0.09 and -f on [-0.3, 0.3]",
}


def preset(name: str, /, **overrides: Any) -> ColumnDesign:
    """A preset design, optionally changed by ``overrides`` (e.g. ``preset("square", sides=7)``).

    ``name`` is positional-only so that the design's own ``name`` field can be overridden too:
    ``preset("square", name="my square")``."""
    if name not in PRESETS:
        raise DesignError(f"preset must be one of {', '.join(PRESETS)}, got {name!r}")
    design = PRESETS[name]
    return design.with_overrides(overrides) if overrides else design

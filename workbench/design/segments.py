"""Segment bases: straight runs of bricks (parallel rows, a plus sign, any open arrangement)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from workbench.design.bond import run_offsets
from workbench.design.errors import DesignError
from workbench.design.families import Family
from workbench.design.geometry import corner_setback_m, wrap_half_turn_rad
from workbench.design.parameters import MAX_BRICKS_PER_SIDE, MAX_COORD_M, Parameter, in_range, int_in_range, pair


def _joint(name: str, value: Any) -> float:
    return in_range(name, value, 0.0, 360.0, lo_open=True, hi_open=True)


@dataclass(frozen=True)
class Segment:
    """One straight run of bricks in a segment-based layer.

    Bricks are laid end to end along ``heading_deg`` from the segment's start, separated by the
    design's ``gap_m``. At a joint of interior angle theta (degrees, 180 = free end) the first or
    last brick is set back ``(w/2)*|cot(theta/2)| + gap_m`` so that it clears the brick it butts
    against (see docs/design.md).

    Attributes
    ----------
    bricks : int, number of bricks on the segment (B_i), >= 1.
    anchor_xy_m : (2,) float, metres, layer frame: the segment's start, or its midpoint when
        ``align == "center"``.
    heading_deg : float, direction of the segment in the layer frame.
    start_joint_deg, end_joint_deg : float in (0, 360), interior angle at each end.
    align : "start" or "center".
    """

    bricks: int
    anchor_xy_m: tuple[float, float] = (0.0, 0.0)
    heading_deg: float = 0.0
    start_joint_deg: float = 180.0
    end_joint_deg: float = 180.0
    align: str = "start"

    def validated(self, prefix: str) -> "Segment":
        if self.align not in ("start", "center"):
            raise DesignError(f"{prefix}.align must be 'start' or 'center', got {self.align!r}")
        return Segment(
            bricks=int_in_range(f"{prefix}.bricks", self.bricks, 1, MAX_BRICKS_PER_SIDE),
            anchor_xy_m=pair(f"{prefix}.anchor_xy_m", self.anchor_xy_m, -MAX_COORD_M, MAX_COORD_M),
            heading_deg=in_range(f"{prefix}.heading_deg", self.heading_deg, -360.0, 360.0),
            start_joint_deg=_joint(f"{prefix}.start_joint_deg", self.start_joint_deg),
            end_joint_deg=_joint(f"{prefix}.end_joint_deg", self.end_joint_deg),
            align=self.align,
        )

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["anchor_xy_m"] = list(self.anchor_xy_m)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], prefix: str = "segment") -> "Segment":
        if not isinstance(d, Mapping):
            raise DesignError(f"{prefix} must be an object with keys bricks, anchor_xy_m, ...")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise DesignError(f"{prefix}: unknown key {unknown[0]!r}; allowed: {', '.join(sorted(known))}")
        if "bricks" not in d:
            raise DesignError(f"{prefix}.bricks is required")
        kw = dict(d)
        if isinstance(kw.get("anchor_xy_m"), list):
            kw["anchor_xy_m"] = tuple(kw["anchor_xy_m"])
        return cls(**kw).validated(prefix)


def read_segments(name: str, value: Any) -> tuple[Segment, ...]:
    """Segments, or segment objects as JSON gives them, validated; each error names its row."""
    if isinstance(value, (str, Mapping)) or not hasattr(value, "__iter__"):
        raise DesignError(f"{name} must be a list of segment objects")
    return tuple(s.validated(f"{name}[{i}]") if isinstance(s, Segment) else Segment.from_dict(s, f"{name}[{i}]")
                 for i, s in enumerate(value))


def joint_setback_m(joint_deg, width_m, gap_m):
    """Setback at a segment end: none at a free end (180 deg), else clear the corner plus the gap.

    The gap is kept at butt joints so a brick ending on another brick's side face leaves the
    same lambda clearance as between bricks of one segment (the original code's plus sign does
    the same: its arm bricks start w/2 + lambda from the bar's centerline).
    """
    if joint_deg == 180.0:
        return 0.0
    return float(corner_setback_m(math.radians(joint_deg), width_m)) + gap_m


def segment_length_m(segment, length_m, width_m, gap_m):
    """Centerline length of a segment: setbacks + B*l + gap*(B - 1)."""
    b = segment.bricks
    return (
        joint_setback_m(segment.start_joint_deg, width_m, gap_m)
        + b * length_m + gap_m * (b - 1)
        + joint_setback_m(segment.end_joint_deg, width_m, gap_m)
    )


def segments_layer(design, running: bool = False):
    """Layer 0 of the ``segments`` family: (centres (n, 2), yaw (n,)), segment by segment. With
    ``running``, the odd courses of the running bond: (centres, yaw, lengths (n,) metres), each
    segment closed by a half brick at both ends (:mod:`~workbench.design.bond`)."""
    l, w, g = design.brick_length_m, design.brick_width_m, design.gap_m
    centres, headings, lengths = [], [], []
    for seg in design.segments:
        h = math.radians(seg.heading_deg)
        u = np.array([math.cos(h), math.sin(h)])
        start = np.asarray(seg.anchor_xy_m, dtype=float)
        if seg.align == "center":
            start = start - 0.5 * segment_length_m(seg, l, w, g) * u
        offsets, own = run_offsets(seg.bricks, l, g, running)
        along = joint_setback_m(seg.start_joint_deg, w, g) + offsets
        centres.append(start[None, :] + along[:, None] * u[None, :])
        headings.append(np.full(len(own), h))
        lengths.append(own)
    out = np.concatenate(centres), wrap_half_turn_rad(np.concatenate(headings))
    return (*out, np.concatenate(lengths)) if running else out


def _check_segments(design) -> None:
    if not design.segments:
        raise DesignError("segments must hold at least one segment for the segments family")


SEGMENTS = Family(
    name="segments",
    parameters=(Parameter("segments", "segments", (), read=read_segments,
                          help="bricks, heading, joint angles (deg; 180 = free end)"),),
    layer=segments_layer,
    bricks_per_layer=lambda design: sum(s.bricks for s in design.segments) + len(design.segments) * (
        design.bond == "running"),  # the odd courses: one brick more on each segment (two halves)
    counted_as="the sum of segments[i].bricks",
    check=_check_segments,
    running_layer=lambda design: segments_layer(design, running=True),
    in_every_design=True,
)

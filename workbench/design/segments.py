"""Segment bases: straight runs of bricks (parallel rows, a plus sign, any open arrangement)."""

from __future__ import annotations

import math

import numpy as np

from workbench.design.geometry import corner_setback_m, wrap_half_turn_rad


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


def segments_layer(design):
    """Layer 0 of the ``segments`` family: (centres (n, 2), yaw (n,)), segment by segment."""
    l, w, g = design.brick_length_m, design.brick_width_m, design.gap_m
    centres, headings = [], []
    for seg in design.segments:
        h = math.radians(seg.heading_deg)
        u = np.array([math.cos(h), math.sin(h)])
        start = np.asarray(seg.anchor_xy_m, dtype=float)
        if seg.align == "center":
            start = start - 0.5 * segment_length_m(seg, l, w, g) * u
        along = joint_setback_m(seg.start_joint_deg, w, g) + 0.5 * l + np.arange(seg.bricks) * (l + g)
        centres.append(start[None, :] + along[:, None] * u[None, :])
        headings.append(np.full(seg.bricks, h))
    return np.concatenate(centres), wrap_half_turn_rad(np.concatenate(headings))

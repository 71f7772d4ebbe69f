"""The designer's values: slider tables, and plain widget values to a design and back.

Widget-free, so the panel's callbacks are testable without a browser.
"""

from __future__ import annotations

from typing import Any

from workbench.design import ColumnDesign, DesignError, Segment

#: Shared parameters and their slider ranges (min, max, step); the design validates the rest.
SLIDERS = {
    "phi_deg": (-20.0, 20.0, 0.5),
    "brick_length_m": (0.02, 0.40, 0.005),
    "brick_width_m": (0.01, 0.20, 0.005),
    "brick_height_m": (0.005, 0.10, 0.005),
    "gap_m": (0.0, 0.05, 0.001),
    "kappa_m": (0.0, 0.10, 0.001),
    "corner_gap_m": (0.0, 0.02, 0.0005),
    "radius_ratio": (0.10, 0.95, 0.01),
}
INT_SLIDERS = {"layers": (1, 60), "sides": (3, 16), "bricks_per_side": (1, 8), "points": (3, 12)}
SEGMENT_FIELDS = ("bricks", "heading_deg", "start_joint_deg", "end_joint_deg")
FAMILY_PARAMS = {
    "segments": ("segments",),
    "polygon": ("sides", "bricks_per_side", "corner_gap_m"),
    "star": ("points", "radius_ratio", "bricks_per_side", "corner_gap_m"),
    "polynomial": ("coefficients", "domain", "kappa_m"),
}
def values_from_design(design: ColumnDesign) -> dict[str, Any]:
    """Plain widget values (numbers, strings, lists of segment dicts) of a design."""
    v = design.to_dict()
    v["coefficients"] = ", ".join(f"{c:g}" for c in design.coefficients)
    return v


def _parse_numbers(name: str, text: str) -> tuple[float, ...]:
    parts = [p for p in str(text).replace(";", ",").split(",") if p.strip()]
    try:
        return tuple(float(p) for p in parts)
    except ValueError:
        raise DesignError(f"{name} must be numbers separated by commas, e.g. -0.09, 0, 1; got {text!r}") from None


def design_from_values(values: dict[str, Any]) -> ColumnDesign:
    """A validated design from plain values (the inverse of :func:`values_from_design`)."""
    v = dict(values)
    if isinstance(v.get("coefficients"), str):
        v["coefficients"] = _parse_numbers("coefficients", v["coefficients"])
    if "segments" in v:
        v["segments"] = tuple(s if isinstance(s, Segment) else Segment.from_dict(s, f"segments[{i}]")
                              for i, s in enumerate(v["segments"]))
    return ColumnDesign.from_dict(v)

"""The designer's values: plain widget values to a design and back.

Widget-free, so the panel's callbacks are testable without a browser. Which widget shows which
parameter, and its range, comes from the parameters (workbench.design.design_parameters).
"""

from __future__ import annotations

from typing import Any

from workbench.design import ColumnDesign, DesignError, design_parameters

#: The segment editor's cells, in row order (a row keeps the segment's anchor and align).
SEGMENT_FIELDS = ("bricks", "heading_deg", "start_joint_deg", "end_joint_deg")
#: What a slider of a unit shows instead: lengths in millimetres, as architects and masons
#: measure bricks and joints (the design, its JSON and the API stay in metres).
WIDGET_UNITS = {"m": ("mm", 1000.0)}


def widget_unit(param) -> tuple[str, float]:
    """The unit a slider of ``param`` shows and its scale from the design's unit (a float in
    metres shows millimetres; everything else itself)."""
    if param.kind == "float" and param.unit in WIDGET_UNITS:
        return WIDGET_UNITS[param.unit]
    return param.unit, 1.0


def to_widget(param, value):
    """A design value as its widget shows it."""
    scale = widget_unit(param)[1]
    return value if scale == 1.0 else round(value * scale, 6)  # 0.05 m shows 50 mm, not 50.00000000000001


def from_widget(param, value):
    """A widget's value as the design holds it: back in the design's unit, on a grid of 1e-9 so
    that millimetres typed return the metres they came from (0.005 m, not 0.005000000000000001)."""
    scale = widget_unit(param)[1]
    return value if scale == 1.0 else round(value / scale, 9)


def _lists_of_numbers() -> tuple[str, ...]:
    return tuple(p.name for p in design_parameters() if p.kind == "numbers")


def values_from_design(design: ColumnDesign) -> dict[str, Any]:
    """Plain widget values (numbers, strings, lists of segment dicts) of a design."""
    v = design.to_dict()
    for name in _lists_of_numbers():
        if name in v:
            v[name] = ", ".join(f"{c:g}" for c in v[name])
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
    for name in _lists_of_numbers():
        if isinstance(v.get(name), str):
            v[name] = _parse_numbers(name, v[name])
    return ColumnDesign.from_dict(v)

"""Drawings of a column to scale: plans of its courses and an elevation, with dimensions, as DXF
(for CAD) and SVG, from one geometry.

Plan of a course: each brick's footprint, a closed outline, world x to the right and y up.
Elevation: the column seen from -y (looking along +y), x to the right and z up: each brick's
outline projected, its x extent by its height band, every brick drawn (a line drawing, hidden
lines kept: a spiral column's courses overlap in elevation). Files are in millimetres, the unit
CAD uses for masonry: the DXF sets ``$INSUNITS`` = 4 (mm), the SVG's user unit is 1 mm.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from workbench.design.column import Column
from workbench.io.atomic import atomic_path, atomic_write
from workbench.io.brick_geometry import layer_colors_rgba

MM_PER_M = 1000.0
#: DXF ``$INSUNITS`` for millimetres.
INSUNITS_MM = 4


@dataclass(frozen=True)
class View:
    """One drawing: ``title``, the outlines (k, 4, 2) float, mm, in the drawing's own axes, the
    course of each outline (k,), and its axes' names ("x", "y" for a plan, "x", "z" for the
    elevation)."""

    title: str
    outlines_mm: np.ndarray
    course: np.ndarray
    axes: tuple[str, str]

    @property
    def extent_mm(self) -> tuple[np.ndarray, np.ndarray]:
        pts = self.outlines_mm.reshape(-1, 2)
        return pts.min(axis=0), pts.max(axis=0)


def plan_view(column: Column, layers, title: str) -> View:
    """The plan of ``layers`` (course numbers) of ``column``, overlaid."""
    layers = np.atleast_1d(np.asarray(layers, int))
    keep = np.isin(column.layer, layers)
    return View(title, MM_PER_M * column.footprints_xy()[keep], column.layer[keep], ("x", "y"))


def elevation_view(column: Column) -> View:
    """The elevation of ``column`` seen from -y."""
    x = column.footprints_xy()[..., 0]
    h = column.brick_dims_m[2]
    z0 = column.positions_m[:, 2] - h / 2
    lo, hi = x.min(axis=1), x.max(axis=1)
    rect = np.stack([np.c_[lo, z0], np.c_[hi, z0], np.c_[hi, z0 + h], np.c_[lo, z0 + h]], axis=1)
    return View("elevation, seen from -y", MM_PER_M * rect, column.layer.copy(), ("x", "z"))


def report_views(column: Column) -> list[View]:
    """The report's drawings: plans of the first, a middle and the top course, all courses
    overlaid, and the elevation."""
    top = column.n_layers - 1
    mid = top // 2
    return [plan_view(column, 0, "plan, first course (course 1)"),
            plan_view(column, mid, f"plan, a middle course (course {mid + 1})"),
            plan_view(column, top, f"plan, top course (course {top + 1})"),
            plan_view(column, np.arange(column.n_layers), "plan, all courses overlaid"),
            elevation_view(column)]


# ----- DXF ----------------------------------------------------------------------------------------
def write_plan_dxf(column: Column, path) -> Path:
    """The plan as DXF (R2010): a layer per course (``Course 01`` ...: the exports' course names,
    numbered from 1 here as on the drawings), a closed polyline per brick in millimetres, the
    overall dimensions on a layer ``Dimensions``; atomically."""
    import ezdxf

    doc = ezdxf.new("R2010", setup=True)
    doc.header["$INSUNITS"] = INSUNITS_MM
    doc.header["$MEASUREMENT"] = 1  # metric
    msp = doc.modelspace()
    names = [f"Course {k + 1:0{len(str(column.n_layers))}d}" for k in range(column.n_layers)]
    colours = layer_colors_rgba(np.arange(column.n_layers), column.n_layers)
    for name, rgba in zip(names, colours):
        layer = doc.layers.add(name)
        layer.rgb = tuple(int(c) for c in rgba[:3])
    corners = MM_PER_M * column.footprints_xy()
    for k, outline in zip(column.layer, corners):
        msp.add_lwpolyline([tuple(map(float, p)) for p in outline], close=True, dxfattribs={"layer": names[k]})
    doc.layers.add("Dimensions")
    lo, hi = corners.reshape(-1, 2).min(axis=0), corners.reshape(-1, 2).max(axis=0)
    offset = 0.08 * float(max(hi - lo))
    msp.add_linear_dim(base=(lo[0], lo[1] - offset), p1=(lo[0], lo[1]), p2=(hi[0], lo[1]), angle=0,
                       dxfattribs={"layer": "Dimensions"}).render()
    msp.add_linear_dim(base=(hi[0] + offset, lo[1]), p1=(hi[0], lo[1]), p2=(hi[0], hi[1]), angle=90,
                       dxfattribs={"layer": "Dimensions"}).render()
    with atomic_path(path) as tmp:
        doc.saveas(tmp)
    return Path(path)


# ----- SVG ----------------------------------------------------------------------------------------
def _rgb(course: int, n_layers: int) -> str:
    r, g, b, _ = layer_colors_rgba(np.array([course]), n_layers)[0]
    return f"rgb({r},{g},{b})"


def view_svg(view: View, n_layers: int) -> str:
    """``view`` as an SVG document, 1 user unit = 1 mm (its width and height in mm), the
    outlines in their course's colour, the overall width and depth (or height) dimensioned."""
    lo, hi = view.extent_mm
    size = hi - lo
    pad = 0.18 * float(max(size)) + 20.0
    x0, y0 = lo[0] - pad, -(hi[1] + pad)  # SVG's y runs down: draw at -y
    w, h = size[0] + 2 * pad, size[1] + 2 * pad
    font = max(4.0, 0.035 * float(max(size)))
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w:.2f}mm" height="{h:.2f}mm" '
             f'viewBox="{x0:.3f} {y0:.3f} {w:.3f} {h:.3f}" font-family="sans-serif">',
             f'<title>{view.title}</title>']
    for outline, course in zip(view.outlines_mm, view.course):
        pts = " ".join(f"{x:.3f},{-y:.3f}" for x, y in outline)
        parts.append(f'<polygon points="{pts}" fill="{_rgb(int(course), n_layers)}" fill-opacity="0.35" '
                     f'stroke="#333" stroke-width="{font / 12:.3f}"/>')

    def dimension(a, b, text_at, label, vertical=False):
        (ax, ay), (bx, by) = a, b
        parts.append(f'<line x1="{ax:.3f}" y1="{-ay:.3f}" x2="{bx:.3f}" y2="{-by:.3f}" stroke="#000" '
                     f'stroke-width="{font / 15:.3f}" marker-start="url(#tick)" marker-end="url(#tick)"/>')
        tx, ty = text_at
        rotate = f' transform="rotate(-90 {tx:.3f} {-ty:.3f})"' if vertical else ""
        parts.append(f'<text x="{tx:.3f}" y="{-ty:.3f}" font-size="{font:.2f}" text-anchor="middle"{rotate}>'
                     f'{label}</text>')

    parts.insert(2, f'<defs><marker id="tick" viewBox="-1 -1 2 2" markerWidth="{font / 3:.2f}" '
                    f'markerHeight="{font / 3:.2f}" orient="auto"><path d="M -1 1 L 1 -1" stroke="#000" '
                    'stroke-width="0.3"/></marker></defs>')
    gap = 0.08 * float(max(size)) + 5.0
    dimension((lo[0], lo[1] - gap), (hi[0], lo[1] - gap), (0.5 * (lo[0] + hi[0]), lo[1] - gap - 1.3 * font),
              f"{size[0]:.0f}")
    dimension((hi[0] + gap, lo[1]), (hi[0] + gap, hi[1]), (hi[0] + gap + 1.3 * font, 0.5 * (lo[1] + hi[1])),
              f"{size[1]:.0f}", vertical=True)
    parts.append(f'<text x="{lo[0]:.3f}" y="{-(hi[1] + 0.5 * pad):.3f}" font-size="{1.2 * font:.2f}">'
                 f'{view.title} (mm)</text>')
    parts.append("</svg>")
    return "\n".join(parts) + "\n"


def write_view_svg(view: View, n_layers: int, path) -> Path:
    return atomic_write(path, view_svg(view, n_layers))


__all__ = ["View", "elevation_view", "plan_view", "report_views", "view_svg", "write_plan_dxf",
           "write_view_svg"]

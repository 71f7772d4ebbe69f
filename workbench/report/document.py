"""The design report an architect hands on: ``report.pdf`` and ``report.html``, with the drawings
also as ``plan.dxf`` and SVG (docs/report.md).

What it holds: a rendered view of the column; plans of the first, a middle and the top course and
of all courses overlaid, and an elevation, to scale with dimensions; the bill of quantities; the
stability verdict in words with a picture of the tension map and the remedy; the robot's planned
build time and reach. Every figure is the workbench's own analysis of the design, as ``check``,
``suggest`` and ``simulate`` give it.
"""

from __future__ import annotations

import base64
import html
import io
import math
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from workbench.design.checks import CheckReport, check_column
from workbench.design.column import Column, generate_column
from workbench.design.errors import check_type
from workbench.design.spec import ColumnDesign
from workbench.io.atomic import atomic_files, atomic_path, atomic_write
from workbench.io.brick_geometry import BOX_FACES, column_box_arrays, layer_colors_rgba
from workbench.report.drawings import report_views, view_svg, write_plan_dxf, write_view_svg
from workbench.report.quantities import BillOfQuantities, UnitCosts, bill_of_quantities

#: The report's files, in the order they are written.
REPORT_FILES = ("report.pdf", "report.html", "plan.dxf", "plan.svg", "elevation.svg")
#: A4 portrait, inches (matplotlib's unit).
A4_IN = (8.27, 11.69)


@dataclass(frozen=True)
class ReportData:
    """What the report says, worked out once: the design, its column and check, the remedy when
    it falls or stands only just, the bill, the robot's plan (or why there is none)."""

    design: ColumnDesign
    column: Column
    check: CheckReport
    bill: BillOfQuantities
    remedy: object = None
    robot: object = None
    robot_problem: str = ""
    words: list = field(default_factory=list)


def report_data(design: ColumnDesign, costs: UnitCosts | None = None, *, friction: float = 0.6,
                robot: bool = True) -> ReportData:
    """Analyse ``design`` for its report. ``robot``: plan the build in the default cell (IK and
    timing of every brick, seconds; PyBullet)."""
    from workbench.design.remedy import make_it_stand

    check_type("design", design, ColumnDesign, "a ColumnDesign, e.g. preset('square')")
    column = generate_column(design)
    check = check_column(column, friction=friction)
    eq = check.equilibrium
    remedy = None
    if eq is not None and (not eq.verdict or check.only_just):
        remedy = make_it_stand(design, friction=friction)
    bill = bill_of_quantities(column, remedy.mortar if remedy is not None else None, costs)
    plan, problem = None, ""
    if robot:
        try:
            from workbench.sim.run import plan_build

            plan = plan_build(column)
        except ImportError as exc:  # the simulator's libraries are an extra
            problem = f"the robot's plan needs the simulator ({exc})"
    return ReportData(design, column, check, bill, remedy, plan, problem, _verdict_words(check, remedy))


def _verdict_words(check: CheckReport, remedy) -> list[str]:
    eq = check.equilibrium
    if eq is None:
        out = [f"The equilibrium was not analysed ({check.scope_reason})."]
    elif not eq.verdict:
        first = (f"build state {eq.first_failing_state} (course {eq.failing_layer + 1}) is the first that falls; "
                 if eq.first_failing_state is not None and eq.failing_layer is not None else "")
        out = [f"It does not stand dry: {first}the complete column needs {eq.tension_n:.0f} N of tension in "
               f"{len(eq.joints)} joints (the tension map below)."]
    elif check.only_just:
        out = [f"It stands dry, but only just: it resists a sideways load of {eq.load_factor:.3f} g, below the "
               f"{check.min_load_factor:g} g asked for."]
    else:
        lf = f", and resists a sideways load of {eq.load_factor:.3f} g" if eq.load_factor is not None else ""
        out = [f"It stands dry in every build state{lf}."]
    out += [f"Check: {line}" for line in check.failures if not line.startswith("stability")]
    if remedy is not None:
        out += remedy.sentences()[1:]
    return out


# ----- figures ------------------------------------------------------------------------------------
def _figure(size_in=A4_IN):
    """A matplotlib figure, A4 portrait by default: every page of the PDF prints at its size."""
    import matplotlib

    matplotlib.use("Agg")  # no display: the report is written headless
    import matplotlib.pyplot as plt

    return plt.figure(figsize=size_in)


def _render_view(column: Column):
    """An axonometric view of the bricks, coloured by course."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = _figure()
    ax = fig.add_subplot(projection="3d")
    v, _ = column_box_arrays(column)
    # The box's six faces as quads (its triangles come in pairs a-b-c, a-c-d), shaded by direction
    # (-x, +x, -y, +y, -z, +z) so the courses read in depth.
    quads = np.c_[BOX_FACES[0::2], BOX_FACES[1::2][:, 2]]
    faces = (quads[None, :, :] + 8 * np.arange(len(column))[:, None, None]).reshape(-1, 4)
    shade = np.tile([0.72, 0.86, 0.80, 0.66, 0.55, 1.0], len(column))[:, None]
    colours = np.repeat(layer_colors_rgba(column.layer, column.n_layers)[:, :3] / 255.0, 6, axis=0) * shade
    ax.add_collection3d(Poly3DCollection(v[faces], facecolors=colours, edgecolors=(0.15, 0.15, 0.15, 0.5),
                                         linewidths=0.15))
    lo, hi = v.min(axis=0), v.max(axis=0)
    ax.set_xlim(lo[0], hi[0]), ax.set_ylim(lo[1], hi[1]), ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(hi - lo)
    ax.view_init(elev=22, azim=-55)
    ax.set_axis_off()
    fig.subplots_adjust(0.02, 0.1, 0.98, 0.92)
    return fig


def _draw_view(ax, view, n_layers: int, colour=None, frame=None):
    """``view`` drawn to scale on ``ax``, dimensioned; ``frame``: the (lo, hi) mm extent the axes
    show (the same for drawings that share a scale; default the view's own)."""
    from matplotlib.collections import PolyCollection

    faces = layer_colors_rgba(view.course, n_layers)[:, :3] / 255.0 if colour is None else colour
    ax.add_collection(PolyCollection(view.outlines_mm, facecolors=faces, edgecolors="#333", linewidths=0.3,
                                     alpha=0.55 if colour is None else 0.9))
    lo, hi = view.extent_mm
    size = hi - lo
    f_lo, f_hi = frame if frame is not None else (lo, hi)
    span = float(max(f_hi - f_lo))
    ax.set_xlim(f_lo[0] - 0.12 * span, f_hi[0] + 0.2 * span)
    ax.set_ylim(f_lo[1] - 0.25 * span, f_hi[1] + 0.08 * span)
    ax.set_aspect("equal")
    ax.set_title(view.title, fontsize=8)
    ax.tick_params(labelsize=6)
    ax.set_xlabel(f"{view.axes[0]}, mm", fontsize=6)
    ax.set_ylabel(f"{view.axes[1]}, mm", fontsize=6)
    gap = 0.06 * span
    ax.annotate("", (lo[0], lo[1] - gap), (hi[0], lo[1] - gap), arrowprops=dict(arrowstyle="<->", lw=0.6))
    ax.text(0.5 * (lo[0] + hi[0]), lo[1] - 1.4 * gap, f"{size[0]:.0f}", ha="center", va="top", fontsize=7)
    ax.annotate("", (hi[0] + gap, lo[1]), (hi[0] + gap, hi[1]), arrowprops=dict(arrowstyle="<->", lw=0.6))
    ax.text(hi[0] + 1.4 * gap, 0.5 * (lo[1] + hi[1]), f"{size[1]:.0f}", rotation=90, ha="left", va="center",
            fontsize=7)


def _scale_note(fig, ax) -> None:
    """Say the drawing's printed scale (1:n on the A4 page) in its title."""
    fig.canvas.draw()
    width_mm = ax.get_window_extent().width / fig.dpi * 25.4
    x0, x1 = ax.get_xlim()
    ax.set_title(f"{ax.get_title()}, scale 1:{(x1 - x0) / width_mm:.1f} on A4", fontsize=8)


def _drawings(column: Column, views):
    fig = _figure()
    shared = views[3].extent_mm  # every plan at one scale: that of all courses overlaid
    axes = []
    for i, view in enumerate(views[:4]):
        axes.append(fig.add_subplot(2, 2, i + 1))
        _draw_view(axes[-1], view, column.n_layers, frame=shared)
    fig.tight_layout()
    for ax in axes:
        _scale_note(fig, ax)
    return fig


def _elevation(column: Column, view):
    fig = _figure()
    ax = fig.add_subplot(1, 1, 1)
    _draw_view(ax, view, column.n_layers)
    fig.tight_layout()
    _scale_note(fig, ax)
    return fig


def _tension_map(data: ReportData, view):
    """The elevation with each brick coloured by the tension its bed joints carry in the complete
    column's least-tension solution (N), or None when nothing pulls."""
    eq = data.check.equilibrium
    if eq is None or eq.verdict or eq.brick_tension_n is None:  # standing dry, nothing pulls
        return None
    import matplotlib.cm as cm
    import matplotlib.colors as mcolors

    tension = np.asarray(eq.brick_tension_n, float)
    norm = mcolors.Normalize(vmin=0.0, vmax=float(tension.max()))
    colours = np.where((tension > 0)[:, None], cm.magma_r(norm(tension))[:, :3], 0.9)
    fig = _figure()
    ax = fig.add_subplot(1, 1, 1)
    _draw_view(ax, view, data.column.n_layers, colour=colours)
    ax.set_title("tension in each brick's bed joints, complete column, dry (grey: none)", fontsize=8)
    bar = fig.colorbar(cm.ScalarMappable(norm=norm, cmap="magma_r"), ax=ax, shrink=0.8)
    bar.set_label("tension, N", fontsize=7)
    bar.ax.tick_params(labelsize=6)
    fig.tight_layout()
    return fig


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=130)
    return base64.b64encode(buf.getvalue()).decode("ascii")


# ----- the sections' text ----------------------------------------------------------------------------
def _facts(data: ReportData) -> list[tuple[str, str]]:
    s, d = data.check.summary(), data.design
    (x0, y0), (x1, y1) = s["bbox_m"][0][:2], s["bbox_m"][1][:2]
    return [("design", f"{d.name} ({d.family})"), ("courses", str(d.layers)),
            ("rotation per course", f"{d.phi_deg:g} deg"), ("bond", d.bond),
            ("brick", " x ".join(f"{1e3 * v:g}" for v in d.brick_dims_m) + " mm"),
            ("height", f"{1e3 * s['height_m']:.0f} mm"), ("plan outline", f"{1e3 * (x1 - x0):.0f} x {1e3 * (y1 - y0):.0f} mm"),
            ("bricks", str(s["bricks"])), ("mass", f"{data.bill.mass_kg:.1f} kg")]


def _bill_rows(bill: BillOfQuantities) -> list[tuple[str, str, str, str]]:
    c = bill.currency
    rows = [(line.item, f"{line.quantity:g} {line.unit}", f"{line.unit_cost:.2f} {c}", f"{line.cost:.2f} {c}")
            for line in bill.lines]
    rows.append(("total", "", "", f"{bill.total:.2f} {c}"))
    return rows


def _robot_words(data: ReportData) -> list[str]:
    plan = data.robot
    if plan is None:
        return [data.robot_problem or "The robot's build was not planned."]
    out = [f"Planned build time: {plan.build_time_s / 60:.1f} min for {len(plan.order) - len(plan.preflight.not_on_belt)} "
           f"bricks in the default cell ({plan.build_time_s / max(len(plan.order), 1):.1f} s a brick, every move "
           "within the arm's joint limits)."]
    margin = plan.preflight.reach_margin_m
    if math.isfinite(margin):
        out.append(f"Reach: the farthest placement is {1e3 * margin:.0f} mm inside the arm's reach.")
    lines = plan.preflight.lines()
    out += ["Pre-flight: " + line for line in lines] if lines else ["Pre-flight: every brick reachable, every "
                                                                   "approach clear."]
    return out


# ----- HTML -------------------------------------------------------------------------------------------
def report_html(data: ReportData, figures: dict) -> str:
    e = html.escape
    views = figures["views"]

    def table(rows, head=None):
        h = "" if head is None else "<tr>" + "".join(f"<th>{e(c)}</th>" for c in head) + "</tr>"
        return "<table>" + h + "".join("<tr>" + "".join(f"<td>{e(str(c))}</td>" for c in r) + "</tr>"
                                       for r in rows) + "</table>"

    note = ("<p class='note'>Unit costs are the workbench's placeholders: set your own "
            "(<code>--cost-brick</code>, <code>--cost-half-brick</code>, <code>--cost-mortar-m2</code>).</p>"
            if data.bill.default_costs else "")
    tension = (f"<img alt='tension map' src='data:image/png;base64,{figures['tension']}'>" if figures["tension"]
               else "<p>No joint carries tension: nothing to map.</p>")
    svgs = "".join(f"<figure>{view_svg(v, data.column.n_layers).split('?>')[-1]}</figure>" for v in views)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{e(data.design.name)}: design report</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:2em auto;color:#222}} table{{border-collapse:collapse}}
td,th{{border-bottom:1px solid #ddd;padding:0.2em 0.8em;text-align:left}} figure svg{{width:100%;height:auto;max-height:32em}}
img{{max-width:100%}} .note{{color:#666;font-size:90%}}</style></head><body>
<h1>{e(data.design.name)}: design report</h1>
{table(_facts(data))}
<h2>The column</h2><img alt="the column" src="data:image/png;base64,{figures['render']}">
<h2>Stability</h2>{''.join(f'<p>{e(w)}</p>' for w in data.words)}{tension}
<h2>Drawings (millimetres)</h2>{svgs}
<h2>Bill of quantities</h2>{table(_bill_rows(data.bill), ("item", "quantity", "unit cost", "cost"))}
<p>Total mass {data.bill.mass_kg:.1f} kg.</p>{note}
<h2>The robot</h2>{''.join(f'<p>{e(w)}</p>' for w in _robot_words(data))}
</body></html>
"""


# ----- PDF ----------------------------------------------------------------------------------------
def _text_page(pdf, title: str, blocks):
    """An A4 page of ``blocks``: ("h", text), ("p", text) or ("table", rows)."""
    fig = _figure(A4_IN)
    y = 0.95
    fig.text(0.07, y, title, fontsize=15, weight="bold", va="top")
    y -= 0.05
    for kind, content in blocks:
        if kind == "h":
            y -= 0.012
            fig.text(0.07, y, content, fontsize=11, weight="bold", va="top")
            y -= 0.03
        elif kind == "p":
            for line in textwrap.wrap(content, 95):
                fig.text(0.07, y, line, fontsize=8.5, va="top")
                y -= 0.018
            y -= 0.006
        else:
            for row in content:
                for x, cell in zip((0.07, 0.55, 0.70, 0.84), row):
                    fig.text(x, y, str(cell), fontsize=8.5, va="top")
                y -= 0.019
            y -= 0.01
    pdf.savefig(fig)


def write_report_pdf(data: ReportData, figures_mpl: dict, path) -> Path:
    from matplotlib.backends.backend_pdf import PdfPages

    with atomic_path(path) as tmp:
        with PdfPages(tmp, metadata={"Title": f"{data.design.name}: design report",
                                     "Creator": "spiral brick column workbench"}) as pdf:
            facts = [(k, v, "", "") for k, v in _facts(data)]
            _text_page(pdf, f"{data.design.name}: design report",
                       [("table", facts), ("h", "Stability"), *[("p", w) for w in data.words]])
            fig = figures_mpl["render"]
            fig.suptitle("the column", fontsize=10)
            pdf.savefig(fig)
            pdf.savefig(figures_mpl["drawings"])
            pdf.savefig(figures_mpl["elevation"])
            if figures_mpl["tension"] is not None:
                pdf.savefig(figures_mpl["tension"])
            bill = [("h", "Bill of quantities"), ("table", [("item", "quantity", "unit cost", "cost")]
                                                   + _bill_rows(data.bill)),
                    ("p", f"Total mass {data.bill.mass_kg:.1f} kg.")]
            if data.bill.default_costs:
                bill.append(("p", "Unit costs are the workbench's placeholders: set your own."))
            _text_page(pdf, "Quantities and the robot", bill + [("h", "The robot")]
                       + [("p", w) for w in _robot_words(data)])
    return Path(path)


def write_report(design: ColumnDesign, out_dir, costs: UnitCosts | None = None, *, friction: float = 0.6,
                 robot: bool = True, data: ReportData | None = None) -> dict[str, Path]:
    """Analyse ``design`` and write its report into ``out_dir`` (:data:`REPORT_FILES`), all files
    or none (each atomically, renamed together). Returns the paths by file name."""
    import matplotlib.pyplot as plt

    data = data or report_data(design, costs, friction=friction, robot=robot)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    views = report_views(data.column)
    figs = {"render": _render_view(data.column), "drawings": _drawings(data.column, views),
            "elevation": _elevation(data.column, views[4]), "tension": _tension_map(data, views[4])}
    try:
        paths = {name: out / name for name in REPORT_FILES}
        with atomic_files(list(paths.values())):
            write_report_pdf(data, figs, paths["report.pdf"])
            pngs = {"views": views, "render": _png(figs["render"]),
                    "tension": _png(figs["tension"]) if figs["tension"] is not None else None}
            atomic_write(paths["report.html"], report_html(data, pngs))
            write_plan_dxf(data.column, paths["plan.dxf"])
            write_view_svg(views[3], data.column.n_layers, paths["plan.svg"])
            write_view_svg(views[4], data.column.n_layers, paths["elevation.svg"])
    finally:
        for fig in figs.values():
            if fig is not None:
                plt.close(fig)
    return paths

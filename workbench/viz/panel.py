"""The designer panel: ipywidgets controls, a live meshcat preview, the design-check summary.

The widget-free parts live beside it, so the callbacks are testable without a browser:
``panel_values`` (plain values to a design and back), ``panel_summary`` (the check
summary and the stability colours) and ``panel_analysis`` (the equilibrium analysis in a worker
process). An invalid combination shows a message in the panel and keeps the last valid preview;
no traceback ever reaches the notebook.

A slider change runs the geometric checks and the centre-of-mass screen at once (milliseconds);
the rigid-block equilibrium analysis runs in the worker in two steps: the complete column's
verdict (tens of milliseconds), shown as soon as it lands, then every build state, the tension
map and optionally the load factor (tenths of a second to seconds), while the summary says
"analysing…". A newer change makes a running analysis stop at its next programme; only the
newest queued design is analysed next.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from workbench.design import PRESETS, ColumnDesign, DesignError, design_parameters, families, family, generate_column, preset
from workbench.design.checks import check_column, with_scope_reason
from workbench.design.families import family_parameters
from workbench.design.stability import JointModel
from workbench.design.stability.model import courses_text
from workbench.viz import panel_analysis
from workbench.viz.panel_analysis import PANEL_ANALYSIS_MAX_BRICKS
from workbench.viz.panel_background import BackgroundAnalysis
from workbench.viz.panel_exports import PanelExports
from workbench.viz.panel_history import PanelHistory
from workbench.viz.server import ViewerGone
from workbench.viz.panel_widgets import PanelWidgets
from workbench.viz.panel_typed import TypedSlider
from workbench.viz.panel_summary import (
    dimensions_html,
    error_html,
    legend_html,
    stability_colours,
    summary_html,
    tension_joints_xy,
    tension_rgb,
    view_error_html,
)
from workbench.viz.panel_values import (
    design_from_values, to_widget, values_from_design,
)

__all__ = ["DesignerPanel", "open_designer"]

_KEEP = object()  # set_design's default: the preset the design was made from stays as it was


class DesignerPanel(PanelWidgets, PanelExports, PanelHistory, BackgroundAnalysis):
    """The interactive designer. ``panel.widget`` is the ipywidgets box to display.

    scene : a :class:`~workbench.viz.scene.ColumnScene` (or anything with ``show_column``).
    viewer_url : the meshcat page to embed, or None to show no viewer (tests).
    """

    def __init__(self, scene, design: ColumnDesign | None = None, *, viewer_url: str | None = None,
                 out_dir="out", show_robot: bool = False, based_on: str | None = None):
        import ipywidgets as w

        from workbench.io.exports import EXPORT_FORMATS

        self._w = w
        self.scene = scene
        self.out_dir = Path(out_dir)
        self.layout = None  # the robot's planned place (workbench.planning.layout), when shown
        self.design = design or preset("square")
        self.based_on: str | None = None  # the preset the design started from, shown in the preset box
        self.column = None
        self.report = None
        self.error: str | None = None
        self.updates = 0
        self._suspend = False
        self.analysing = False
        self._generation = 0
        self._pending = None  # the newest (generation, column, screen report, ...) not yet submitted
        self._slot = next(panel_analysis.slots) % panel_analysis.SLOTS
        self.joint_model = JointModel()  # dry, until a mortar is applied
        self._running = False
        self._lock = threading.Lock()
        self._idle = threading.Event()
        self._idle.set()
        self._view_error: str | None = None  # the message of why the last refresh could not draw the view

        def lay():  # one Layout per widget: hiding one must not hide the others
            return w.Layout(width="390px")

        style = {"description_width": "170px"}  # the words: "rotation per course (deg)"
        self.controls: dict[str, Any] = {}
        self.preset = w.Dropdown(options=list(PRESETS), description="preset", layout=lay(), style=style)
        self.name = w.Text(description="name", placeholder="custom", layout=lay(), style=style, continuous_update=False,
                           tooltip="the design's name: its exports are named after it")
        self.family = w.Dropdown(options=[f.name for f in families()], description="family", layout=lay(),
                                 style=style)
        self.segment_rows = w.VBox()
        self.add_segment = w.Button(description="add segment", layout=w.Layout(width="160px"))
        self.remove_segment = w.Button(description="remove last", layout=w.Layout(width="160px"))
        self.add_segment.on_click(lambda _: self._change_segments(+1))
        self.remove_segment.on_click(lambda _: self._change_segments(-1))
        self.show_robot = w.Checkbox(description="robot site and reach", value=show_robot, indent=False)
        from workbench.sim.arms import ARM_WORDS, DEFAULT_ARM

        self.robot = w.Dropdown(options=[(words, name) for name, words in ARM_WORDS.items()], value=DEFAULT_ARM,
                                description="robot", layout=lay(), style=style, tooltip="the arm whose site and reach "
                                                                                        "the view shows")
        self.load_factor_box = w.Checkbox(description="load factor (seconds per change)", value=False, indent=False)
        self.reach = w.HTML()

        # Widgets by the parameter's kind; a parameter two families share is one widget in both boxes.
        self.typed: dict[str, TypedSlider] = {}  # a slider's number box, by parameter
        shown = {p.name: self._parameter_widgets(p, lay, style) for p in (*self._shared_shown(), *family_parameters())}
        self.family_boxes = {f.name: w.VBox([cell for p in f.parameters for cell in shown[p.name]])
                             for f in families()}
        self.family_area = w.VBox()
        self.export_csv_button = w.Button(description="Export CSV", icon="table", button_style="primary")
        self.export_design_button = w.Button(description="Export design", icon="file")
        self.export_csv_button.on_click(lambda _: self.export_csv(confirmed=False))
        self.export_design_button.on_click(lambda _: self.export_design(confirmed=False))
        self.export_report_button = w.Button(description="Report", icon="file-pdf-o", layout=w.Layout(width="auto"),
                                             tooltip="the design report: PDF and HTML, the drawings as DXF and SVG "
                                                     "(in the background, seconds)")
        self.export_report_button.on_click(lambda _: self.export_report(confirmed=False))
        # One button per registered 3D format (the suffix picks the writer); GLB is the plain "mesh" export.
        self.export_mesh_buttons = {}
        for fmt in EXPORT_FORMATS.values():
            button = w.Button(description=fmt.label, tooltip=fmt.tooltip, layout=w.Layout(width="auto"))
            button.on_click(lambda _, suffix=fmt.suffix: self.export_mesh(fmt=suffix, confirmed=False))
            self.export_mesh_buttons[fmt.suffix] = button
        self.export_mesh_button = self.export_mesh_buttons["glb"]
        self.exported = w.HTML()
        self.export_anyway = w.Button(description="export anyway", button_style="warning",
                                      layout=w.Layout(width="140px", display="none"))
        self.export_anyway.on_click(lambda _: self._export_pending())
        self._pending_export = None
        self.summary = w.HTML()
        self.message = w.HTML()
        history = self._history_widgets(w)
        self.legend = w.HTML()
        self.dimensions = w.HTML()
        self.mortar = w.HTML()
        self.dry_button = w.Button(description="back to dry joints", layout=w.Layout(width="160px", display="none"))
        self.dry_button.on_click(lambda _: self.set_mortar(0.0))
        from workbench.viz.panel_remedy import RemedyPanel

        self.remedy = RemedyPanel(self)
        shared = [cell for p in self._shared_shown() for cell in shown[p.name]]
        self.export_csv_button.layout.width = self.export_design_button.layout.width = "auto"
        left = w.VBox([history, self.preset, self.name, self.family, *shared, self.family_area, self.show_robot, self.robot, self.reach,
                       self.load_factor_box,
                       w.HBox([self.export_csv_button, self.export_design_button, self.export_report_button]),
                       w.HBox([w.HTML("<span style='line-height:28px'>3D:</span>"),
                               *self.export_mesh_buttons.values()]),
                       self.exported, self.export_anyway],
                      layout=w.Layout(width="410px"))
        viewer = [w.HTML(
            f"<iframe class='wb-viewer' src='{viewer_url}' style='width:100%;height:520px;border:0'></iframe>"
        )] if viewer_url else []
        right = w.VBox([*viewer, self.dimensions, self.legend, self.message, w.HBox([self.mortar, self.dry_button]), self.summary,
                        self.remedy.widget], layout=w.Layout(flex="1", min_width="420px"))
        self.widget = w.HBox([left, right])

        self.preset.observe(self._on_preset, names="value")
        self.name.observe(self._on_value, names="value")
        self.family.observe(self._on_family, names="value")
        for ctrl in self.controls.values():
            ctrl.observe(self._on_value, names="value")
        self.show_robot.observe(lambda _: self._draw_robot(), names="value")
        self.robot.observe(lambda _: self._draw_robot(), names="value")
        self.load_factor_box.observe(lambda _: self.refresh(), names="value")
        self.set_design(self.design, based_on=based_on)

    # ----- values <-> widgets (the widgets and their values: viz/panel_widgets.py) -------------
    def set_design(self, design: ColumnDesign, based_on: str | None = _KEEP) -> None:
        """Show ``design`` in the widgets (without a cascade of updates) and refresh once: a
        step of the history (undo goes back).

        based_on: the preset the design was made from (the preset box reads "square, edited"),
        None for none; by default the one before, or the preset the design is named after.
        """
        if based_on is not _KEEP and based_on is not None and based_on not in PRESETS:
            raise DesignError(f"based_on must be one of {', '.join(PRESETS)} or None, got {based_on!r}")
        if based_on is not _KEEP:
            self.based_on = based_on
        elif design.name in PRESETS:
            self.based_on = design.name
        before = self.design
        self._suspend = True
        try:
            v = values_from_design(design)
            self._show_preset(design)
            self.name.value = design.name
            self.family.value = design.family
            for param in design_parameters():
                if param.kind == "pair" and param.name in v:
                    v[f"{param.name}_a"], v[f"{param.name}_b"] = v[param.name]
                elif param.name in v and param.kind == "float":
                    v[param.name] = to_widget(param, v[param.name])
            for name, ctrl in self.controls.items():
                if name in v:
                    lo, hi = getattr(ctrl, "min", None), getattr(ctrl, "max", None)
                    if lo is not None and not lo <= v[name] <= hi:  # keep the slider able to show it
                        ctrl.min, ctrl.max = min(lo, v[name]), max(hi, v[name])
                    ctrl.value = v[name]
            segs = v.get("segments") or [s.to_dict() for s in PRESETS["parallel"].segments]
            self.segment_rows.children = [self._segment_row(s) for s in segs]
            self._show_family_box(design.family)
            self.design = design
        finally:
            self._suspend = False
        self.refresh()
        self._record(before, self.design)

    def _named(self, design: ColumnDesign) -> ColumnDesign:
        """After an edit the design is "custom", unless the user named it or it is still a
        preset; the preset box and the name box follow (without a cascade of updates)."""
        if design.name in PRESETS or design.name == "custom":
            match = _preset_of(design)
            design = design.replace(name=match or "custom")
        self._suspend, suspended = True, self._suspend
        try:
            self._show_preset(design)
            self.name.value = design.name
        finally:
            self._suspend = suspended
        return design

    def _show_preset(self, design: ColumnDesign) -> None:
        """The preset box: the preset ``design`` is, or else "<the preset it was made from>,
        edited" (or "custom") above the presets, so that choosing that preset brings it back."""
        match = _preset_of(design)
        if match:
            self.based_on = match
            options = list(PRESETS)
        else:
            label = f"{self.based_on}, edited" if self.based_on else "custom"
            options = [(label, EDITED), *((name, name) for name in PRESETS)]
        if list(self.preset.options) != [o if isinstance(o, str) else o[0] for o in options]:
            self.preset.options = options
        self.preset.value = match or EDITED

    def _show_family_box(self, family: str) -> None:
        self.family_area.children = [self.family_boxes[family]]

    # ----- callbacks ---------------------------------------------------------------------------
    def _on_preset(self, change) -> None:
        if not self._suspend and change["new"]:
            self.set_design(PRESETS[change["new"]])

    def _on_family(self, change) -> None:
        if self._suspend:
            return
        self._show_family_box(change["new"])
        self.refresh()

    def _on_value(self, change) -> None:
        if not self._suspend:
            self.refresh()

    def _change_segments(self, delta: int) -> None:
        rows, segs = list(self.segment_rows.children), self._segment_values()
        if delta > 0:
            last = segs[-1] if segs else {"anchor_xy_m": [0.0, 0.0], "align": "start"}
            last.update(heading_deg=(last.get("heading_deg", 0.0) + 90.0) % 360.0, bricks=last.get("bricks", 2),
                        start_joint_deg=90.0, end_joint_deg=180.0, anchor_xy_m=[0.0, 0.0], align="start")
            rows.append(self._segment_row(last))
        elif len(rows) > 1:
            rows.pop()
        self.segment_rows.children = rows
        self.refresh()

    def refresh(self) -> bool:
        """Turn the widget values into a design, update the preview and the summary.

        The geometric checks and the screen run here; the equilibrium analysis starts in the
        background (:meth:`wait_for_analysis` waits for it). Returns False (and shows why in the
        panel) when the values do not make a valid design.
        """
        t0 = time.perf_counter()
        self._view_error = None
        try:
            design = self._named(design_from_values(self.values()))
            column = generate_column(design)
        except ValueError as exc:
            self.error = str(exc)
            self.message.value = error_html(self.error)
            return False
        # Geometry first, so the view follows the slider; the check then recolours failures.
        self._draw(self.scene.show_column, column)
        report = check_column(column, stability="screen")
        self._draw(self._show_colours, column, report)
        self.remedy.stale(design)
        self.dimensions.value = dimensions_html(report)
        self._record(self.design, design)
        self.design, self.column, self.report, self.error = design, column, report, None
        self.message.value = self._view_error or ""
        self._generation = next(panel_analysis.tokens)
        analyse = 0 < len(column) <= PANEL_ANALYSIS_MAX_BRICKS
        if len(column) > PANEL_ANALYSIS_MAX_BRICKS:
            self.report = report = with_scope_reason(report, (
                f"the designer analyses up to {PANEL_ANALYSIS_MAX_BRICKS} bricks while you edit and this column has "
                f"{len(column)}; export the design and run `workbench check --design design.json --stability "
                "states` for its verdict"))
        self.analysing = analyse
        self.summary.value = summary_html(report, time.perf_counter() - t0, pending=analyse)
        self.updates += 1
        self._draw_robot()
        if analyse:
            self._start_analysis(self._generation, column, report)
        return True

    def _draw(self, draw, *args) -> None:
        """One update of the 3D view, ``draw(*args)``. Where the viewer went away (its server
        stopped, or does not answer: :class:`~workbench.viz.server.ViewerGone`), the panel says
        so and goes on: the design, its checks and its analysis do not need the view."""
        try:
            draw(*args)
        except Exception as exc:  # never a traceback in the notebook
            reason = str(exc) if isinstance(exc, ViewerGone) else f"{type(exc).__name__}: {exc}"
            self._view_error = view_error_html(reason)
            self.message.value = self._view_error

    def _show_colours(self, column, report) -> None:
        """The stability colours, the joints that carry tension and the legend of both."""
        self.legend.value = legend_html(column, report)
        rgb = stability_colours(column, report)
        if rgb is None:
            return
        joints = tension_joints_xy(column, report)
        most = float(np.max(report.equilibrium.brick_tension_n)) if joints else 0.0
        self.scene.show_colours(column, rgb, [(poly, z) for poly, z, _ in joints],
                                tension_rgb([t for *_, t in joints], most) if joints else ())

    @property
    def slot(self) -> int:
        """This panel's slot in the analysis workers' shared arrays."""
        return self._slot

    def set_mortar(self, mpa: float, layers=None) -> None:
        """Analyse with mortar of ``mpa`` MPa in the bed joints of ``layers`` (layer indices;
        None: every joint); 0 is dry-stacked again."""
        self.joint_model = JointModel(joint_tensile_mpa=mpa, mortar_layers=None if layers is None else tuple(layers))
        if self.joint_model.dry:
            self.mortar.value, self.dry_button.layout.display = "", "none"
        else:
            where = "every joint" if layers is None else f"the bed joints of {courses_text(layers)}"
            self.mortar.value = (f"<div class='wb-mortar' style='line-height:28px'>analysed with mortar of "
                                 f"<b>{mpa:.3g} MPa</b> in {where}</div>")
            self.dry_button.layout.display = None
        self.refresh()

    def _draw_robot(self) -> None:
        """Where the simulator would put the arm for this column, its reach, and the margin."""
        if not self.show_robot.value or self.column is None:
            self.layout = None
            self.reach.value = ""
            self._draw(self.scene.show_robot_site, None, 0.0, False)
            return
        from workbench.sim.robot_cell import RobotCell  # the cell's specs only: no simulator

        cell = RobotCell.for_arm(self.robot.value)
        self.layout = cell.layout(self.column.positions_m)
        self._draw(self.scene.show_robot_site, self.layout.robot_base_xy_m, max(cell.arm.reach.r_max_m))
        m = 1e3 * self.layout.reach_margin_m
        colour = "#1a7f37" if m > 0 else "#c62828"
        self.reach.value = (f"<div class='wb-reach' style='color:{colour}'>reach margin {m:.0f} mm"
                            f"{'' if m > 0 else ': some placements are out of the arm’s reach'}</div>")

    def _ipython_display_(self):  # display(panel) shows the widget
        from IPython.display import display

        display(self.widget)


#: The preset box's value when the design is no preset (its label says what it was made from).
EDITED = ""


def _preset_of(design: ColumnDesign) -> str | None:
    """The preset ``design`` is (whatever its name, and whatever it holds of other families'
    parameters: the segment editor keeps its rows for every family), or None."""
    own = [q.name for q in family(design.family).parameters]

    def key(d):
        return d.family, d.shared_values(), tuple(getattr(d, n) for n in own)

    return next((name for name, p in PRESETS.items() if p.family == design.family and key(p) == key(design)), None)


def open_designer(design: ColumnDesign | str | None = None, **kwargs) -> DesignerPanel:
    """The designer with a live meshcat view on the kernel's loopback meshcat server."""
    from workbench.viz.scene import ColumnScene
    from workbench.viz.server import shared_server

    if isinstance(design, str):
        design = preset(design)
    server = shared_server()
    scene = ColumnScene(server.visualizer()).setup()
    return DesignerPanel(scene, design, viewer_url=server.web_url, **kwargs)

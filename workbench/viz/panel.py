"""The designer panel: ipywidgets controls, a live meshcat preview, the design-check summary.

The widget-free half (:func:`design_from_values`, :func:`values_from_design`,
:func:`summary_html`, :func:`stability_colours`) turns plain values into a design and back, so
the callbacks are testable without a browser. An invalid combination shows a message in the
panel and keeps the last valid preview; no traceback ever reaches the notebook.

A slider change runs the geometric checks and the centre-of-mass screen at once (milliseconds);
the rigid-block equilibrium analysis runs in a worker process in two steps: the complete column's
verdict (tens of milliseconds), shown as soon as it lands, then every build state, the tension
map and optionally the load factor (tenths of a second to seconds), while the summary says
"analysing…". A newer change makes a running analysis stop at its next programme; only the
newest queued design is analysed next.
"""

from __future__ import annotations

import atexit
import html
import itertools
import os
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from workbench.design import FAMILIES, PRESETS, ColumnDesign, DesignError, Segment, generate_column, preset
from workbench.design.checks import check_column, with_equilibrium
from workbench.design.equilibrium import AnalysisCancelled, EquilibriumSystem, JointModel, analyse_equilibrium

#: Colours of the stability view (RGB in [0, 1]): the brick whose placement falls; the ends of
#: the ramp of bricks whose bottom joints need tension (least to most).
FAILING_RGB = (0.86, 0.08, 0.08)
TENSION_LOW_RGB = (1.0, 0.85, 0.2)
TENSION_HIGH_RGB = (0.85, 0.25, 0.05)
#: Bricks past this count get no equilibrium analysis in the designer (as checks.STABILITY_SCOPES:
#: above it the build-state sweep takes tens of seconds).
PANEL_ANALYSIS_MAX_BRICKS = 400

_worker = None  # (executor, shared array: the newest job token of each panel slot), started on first use
_tokens = itertools.count(1)  # job tokens, unique across panels
_slots = itertools.count()  # each panel's slot in the shared array
_SLOTS = 1024
_worker_lock = threading.Lock()
_job_generation = None  # in the worker process: the shared array of newest tokens
_exiting = False


def _init_worker(counter) -> None:
    global _job_generation
    _job_generation = counter


def _verdict_in_worker(column, slot: int, generation: int):
    """Runs in the worker process: (stands, what decided) for the complete column alone, or None
    when a newer request of the same panel made it stale."""
    if _job_generation[slot] != generation:
        return None
    from workbench.design.contacts import column_contacts

    r = EquilibriumSystem(column, column_contacts(column), JointModel()).solve_state(len(column))
    return r.stands, r.proof


def _analyse_in_worker(column, margins: bool, slot: int, generation: int):
    """Runs in the worker process: the equilibrium analysis, or None when a newer request of the
    same panel made it stale (checked between programmes through the shared array)."""
    try:
        return analyse_equilibrium(column, JointModel(), build_states=True, margins=margins,
                                   cancelled=lambda: _job_generation[slot] != generation)
    except AnalysisCancelled:
        return None


def _analysis_worker():
    """One worker process for every panel of this kernel. The solver holds the GIL while it
    works (measured: stalls of 0.4 to 0.5 s of the kernel's main thread per programme), so a
    thread would freeze the sliders; a process does not."""
    global _worker
    with _worker_lock:
        if _exiting:
            raise RuntimeError("the interpreter is exiting")
        if _worker is None:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            ctx = mp.get_context("spawn")  # no fork of a kernel with zmq and widget threads
            counter = ctx.Array("q", _SLOTS, lock=False)
            _worker = (ProcessPoolExecutor(1, mp_context=ctx, initializer=_init_worker, initargs=(counter,)), counter)
        return _worker


@atexit.register
def _stop_analyses() -> None:
    """Stop the worker (ours, by its process ids) rather than wait for a stale analysis."""
    global _worker, _exiting
    _exiting = True
    if _worker is None:
        return
    executor, counter = _worker
    for i in range(_SLOTS):
        counter[i] = -1
    procs = list(getattr(executor, "_processes", {}).values())
    executor.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        proc.terminate()
        proc.join(5)
    _worker = None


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
#: The 3D export buttons: format (file suffix) -> (button label, tooltip).
MESH_EXPORT_BUTTONS = {
    "glb": ("GLB", "glTF binary, Y-up: Blender, three.js, any glTF viewer; a node per brick"),
    "obj": ("OBJ", "Wavefront OBJ, z-up metres: an object per brick"),
    "stl": ("STL", "STL, z-up metres: one solid (the format has no objects)"),
    "3dm": ("3dm", "Rhino 7+ model: a layer per course, a closed box per brick with user text"),
    "ifc": ("IFC", "IFC4 for BIM (Revit, ArchiCAD, Bonsai): an assembly of brick parts"),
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


def _stability_rows(report, pending: bool, column_verdict=None) -> list[tuple[str, str]]:
    eq = report.equilibrium
    if pending:
        if column_verdict is None:
            return [("stability", "analysing…")]
        stands, proof = column_verdict
        return [("stability", f"complete column {'stands' if stands else 'DOES NOT STAND'} dry ({proof}); "
                              "build states analysing…")]
    if eq is None:
        if report.n_bricks == 0:
            return []
        return [("stability", "not analysed (too many bricks): centre-of-mass screen only, not a verdict")]
    w = eq.brick_weight_n
    rows = [("stability", ("stands" if eq.verdict else "DOES NOT STAND") + (" dry" if eq.model.dry else " with mortar"))]
    if eq.swept:
        rows.append(("stands up to", f"{eq.standing_layers} layers" + (
            "" if eq.first_failing_state is None else
            f" (falls placing brick {eq.failing_brick}, layer {eq.failing_layer})")))
    if eq.joints:
        rows.append(("tension needed" if not eq.stands else "mortar in use",
                     f"{eq.tension_n if not eq.stands else sum(j.tension_n for j in eq.joints):.0f} N in "
                     f"{len(eq.joints)} joints (brick weight {w:.2f} N)"))
    if eq.load_factor is not None:
        rows.append(("load factor", f"{eq.load_factor:.3f} g, tilt {eq.tilt_deg:.1f}°"))
    return rows


def summary_html(report, elapsed_s: float | None = None, pending: bool = False, column_verdict=None) -> str:
    """The check summary; ``pending``: the equilibrium analysis has not landed yet, though the
    complete column's ``column_verdict`` (stands, what decided) may have."""
    s = report.summary()
    # While the analysis runs, the screen's "not verified" line is not a failure yet.
    failures = [f for f in report.failures if not (pending and f.startswith("stability: not verified"))]
    if pending and column_verdict is not None and not column_verdict[0]:
        failures.append(f"stability: the complete column is not in equilibrium dry ({column_verdict[1]})")
    ok = not failures if pending else s["passed"]
    colour = "#1a7f37" if ok else "#c62828"
    rows = [
        ("bricks", f"{s['bricks']} in {s['layers']} layers"),
        ("overlaps", str(s["overlaps"])),
        ("min support", f"{100 * s['min_support']:.1f} %"),
        *_stability_rows(report, pending, column_verdict),
        ("screen margin", f"{s['stability_margin_mm']:.1f} mm (centre-of-mass rule)"),
        ("joints", f"{s['touching_pairs']} pairs touch, no gap" if s["touching_pairs"] else
         ("no neighbours" if s["min_joint_gap_mm"] is None else f"gap ≥ {s['min_joint_gap_mm']:.1f} mm")),
        ("footprint", f"{s['footprint_area_m2']:.4f} m²"),
        ("height", f"{s['height_m']:.3f} m"),
        ("mass", f"{s['mass_kg']:.1f} kg"),
    ]
    body = "".join(f"<tr><td style='padding-right:1em'>{k}</td><td><b>{val}</b></td></tr>" for k, val in rows)
    fails = "".join(f"<li>{html.escape(f)}</li>" for f in failures[:8])
    more = f"<li>… {len(failures) - 8} more</li>" if len(failures) > 8 else ""
    timing = f"<div style='color:#777;font-size:85%'>updated in {1e3 * elapsed_s:.0f} ms</div>" if elapsed_s else ""
    status = ("passed" if ok else "FAILED") + (" so far; build states analysing…" if pending and ok else "")
    return (
        f"<div class='wb-summary'><div style='color:{colour};font-weight:bold'>design check: "
        f"{status}</div><table>{body}</table>"
        + (f"<ul style='color:#c62828;margin:0.3em 0'>{fails}{more}</ul>" if fails else "")
        + timing + "</div>"
    )


def stability_colours(column, report):
    """(N, 3) float RGB per brick, or None to keep the layer ramp: bricks whose bottom joints
    need tension on a yellow-to-red ramp (by tension), the brick whose placement falls first and
    the bricks failing support or overlapping in red."""
    from workbench.io.mesh import layer_colors_rgba

    eq = report.equilibrium
    flagged = report.flagged_bricks
    if (eq is None or not len(eq.joints)) and not len(flagged):
        return None
    rgb = layer_colors_rgba(column.layer, column.n_layers)[:, :3].astype(float) / 255.0
    if eq is not None and len(eq.joints):
        t = np.asarray(eq.brick_tension_n, float)
        need = t > 0
        f = (t[need] / t.max())[:, None]
        rgb[need] = (1 - f) * np.array(TENSION_LOW_RGB) + f * np.array(TENSION_HIGH_RGB)
    rgb[flagged] = FAILING_RGB
    return rgb


def error_html(message: str) -> str:
    return (
        "<div class='wb-error' style='color:#c62828'><b>Not applied:</b> "
        f"{html.escape(message)}<br><span style='color:#777'>The preview shows the last valid design.</span></div>"
    )


class DesignerPanel:
    """The interactive designer. ``panel.widget`` is the ipywidgets box to display.

    scene : a :class:`~workbench.viz.scene.ColumnScene` (or anything with ``show_column``).
    viewer_url : the meshcat page to embed, or None to show no viewer (tests).
    """

    def __init__(self, scene, design: ColumnDesign | None = None, *, viewer_url: str | None = None,
                 out_dir="out", show_robot: bool = False):
        import ipywidgets as w

        self._w = w
        self.scene = scene
        self.out_dir = Path(out_dir)
        self.layout = None  # the robot's planned place (workbench.planning.layout), when shown
        self.design = design or preset("square")
        self.column = None
        self.report = None
        self.error: str | None = None
        self.updates = 0
        self._suspend = False
        self.analysing = False
        self._generation = 0
        self._pending = None  # the newest (generation, column, screen report, ...) not yet submitted
        self._slot = next(_slots) % _SLOTS
        self._running = False
        self._lock = threading.Lock()
        self._idle = threading.Event()
        self._idle.set()

        def lay():  # one Layout per widget: a shared one would hide them all with kappa_m
            return w.Layout(width="340px")

        style = {"description_width": "120px"}
        self.controls: dict[str, Any] = {}
        self.preset = w.Dropdown(options=list(PRESETS), description="preset", layout=lay(), style=style)
        self.family = w.Dropdown(options=list(FAMILIES), description="family", layout=lay(), style=style)
        for name, (lo, hi, step) in SLIDERS.items():
            self.controls[name] = w.FloatSlider(min=lo, max=hi, step=step, description=name, readout_format=".3f",
                                                layout=lay(), style=style, continuous_update=True)
        for name, (lo, hi) in INT_SLIDERS.items():
            self.controls[name] = w.IntSlider(min=lo, max=hi, description=name, layout=lay(), style=style)
        self.controls["coefficients"] = w.Text(description="coefficients", layout=lay(), style=style,
                                               placeholder="c0, c1, c2, ... (ascending powers)", continuous_update=False)
        self.controls["domain_a"] = w.FloatText(description="domain a", layout=lay(), style=style)
        self.controls["domain_b"] = w.FloatText(description="domain b", layout=lay(), style=style)
        self.segment_rows = w.VBox()
        self.add_segment = w.Button(description="add segment", layout=w.Layout(width="160px"))
        self.remove_segment = w.Button(description="remove last", layout=w.Layout(width="160px"))
        self.add_segment.on_click(lambda _: self._change_segments(+1))
        self.remove_segment.on_click(lambda _: self._change_segments(-1))
        self.show_robot = w.Checkbox(description="robot site and reach", value=show_robot, indent=False)
        self.load_factor_box = w.Checkbox(description="load factor (seconds per change)", value=False, indent=False)
        self.reach = w.HTML()

        c = self.controls
        self.family_boxes = {
            "segments": w.VBox([w.HTML("<b>segments</b>: bricks, heading, joint angles (deg; 180 = free end)"),
                                self.segment_rows, w.HBox([self.add_segment, self.remove_segment])]),
            "polygon": w.VBox([c["sides"], c["bricks_per_side"], c["corner_gap_m"]]),
            "star": w.VBox([c["points"], c["radius_ratio"], c["bricks_per_side"], c["corner_gap_m"]]),
            "polynomial": w.VBox([c["coefficients"], c["domain_a"], c["domain_b"], c["kappa_m"]]),
        }
        self.family_area = w.VBox()
        self.export_csv_button = w.Button(description="Export CSV", icon="table", button_style="primary")
        self.export_design_button = w.Button(description="Export design", icon="file")
        self.export_csv_button.on_click(lambda _: self.export_csv())
        self.export_design_button.on_click(lambda _: self.export_design())
        # One button per 3D format (the suffix picks the writer); GLB is the plain "mesh" export.
        self.export_mesh_buttons = {}
        for fmt, (label, tip) in MESH_EXPORT_BUTTONS.items():
            button = w.Button(description=label, tooltip=tip, layout=w.Layout(width="60px"))
            button.on_click(lambda _, fmt=fmt: self.export_mesh(fmt=fmt))
            self.export_mesh_buttons[fmt] = button
        self.export_mesh_button = self.export_mesh_buttons["glb"]
        self.exported = w.HTML()
        self.summary = w.HTML()
        self.message = w.HTML()
        shared = [c[k] for k in ("phi_deg", "layers", "brick_length_m", "brick_width_m", "brick_height_m", "gap_m")]
        self.export_csv_button.layout.width = "112px"
        self.export_design_button.layout.width = "120px"
        left = w.VBox([self.preset, self.family, *shared, self.family_area, self.show_robot, self.reach,
                       self.load_factor_box,
                       w.HBox([self.export_csv_button, self.export_design_button]),
                       w.HBox([w.HTML("<span style='line-height:28px'>3D:</span>"),
                               *self.export_mesh_buttons.values()]),
                       self.exported],
                      layout=w.Layout(width="360px"))
        viewer = [w.HTML(
            f"<iframe class='wb-viewer' src='{viewer_url}' style='width:100%;height:520px;border:0'></iframe>"
        )] if viewer_url else []
        right = w.VBox([*viewer, self.message, self.summary], layout=w.Layout(flex="1", min_width="420px"))
        self.widget = w.HBox([left, right])

        self.preset.observe(self._on_preset, names="value")
        self.family.observe(self._on_family, names="value")
        for ctrl in self.controls.values():
            ctrl.observe(self._on_value, names="value")
        self.show_robot.observe(lambda _: self._draw_robot(), names="value")
        self.load_factor_box.observe(lambda _: self.refresh(), names="value")
        self.set_design(self.design)

    # ----- values <-> widgets ----------------------------------------------------------------
    def _segment_row(self, seg: dict):
        w = self._w
        cells = [w.BoundedIntText(value=int(seg["bricks"]), min=1, max=50, description="B", layout=w.Layout(width="110px"),
                                  style={"description_width": "18px"})]
        for key, label in (("heading_deg", "dir"), ("start_joint_deg", "θ₀"), ("end_joint_deg", "θ₁")):
            cells.append(w.FloatText(value=float(seg[key]), description=label, layout=w.Layout(width="112px"),
                                     style={"description_width": "28px"}))
        for cell in cells:
            cell.observe(self._on_value, names="value")
        row = w.HBox(cells)
        row.segment = dict(seg)  # anchor and align are kept from the design
        return row

    def values(self) -> dict[str, Any]:
        """The widgets' current values as plain design parameters."""
        c = self.controls
        v = values_from_design(self.design)
        v["family"] = self.family.value
        for name in (*SLIDERS, *INT_SLIDERS):
            v[name] = c[name].value
        v["coefficients"] = c["coefficients"].value
        v["domain"] = [c["domain_a"].value, c["domain_b"].value]
        segs = []
        for row in self.segment_rows.children:
            seg = dict(row.segment)
            for key, cell in zip(SEGMENT_FIELDS, row.children):
                seg[key] = cell.value
            segs.append(seg)
        v["segments"] = segs
        return v

    def set_design(self, design: ColumnDesign) -> None:
        """Show ``design`` in the widgets (without a cascade of updates) and refresh once."""
        self._suspend = True
        try:
            v = values_from_design(design)
            if design.name in PRESETS:
                self.preset.value = design.name
            self.family.value = design.family
            for name, ctrl in self.controls.items():
                if name in v:
                    lo, hi = getattr(ctrl, "min", None), getattr(ctrl, "max", None)
                    if lo is not None and not lo <= v[name] <= hi:  # keep the slider able to show it
                        ctrl.min, ctrl.max = min(lo, v[name]), max(hi, v[name])
                    ctrl.value = v[name]
            self.controls["domain_a"].value, self.controls["domain_b"].value = design.domain
            segs = [s.to_dict() for s in design.segments] or [s.to_dict() for s in PRESETS["parallel"].segments]
            self.segment_rows.children = [self._segment_row(s) for s in segs]
            self._show_family_box(design.family)
            self.design = design
        finally:
            self._suspend = False
        self.refresh()

    def _show_family_box(self, family: str) -> None:
        self.family_area.children = [self.family_boxes[family]]
        self.controls["kappa_m"].layout.display = None if family == "polynomial" else "none"

    # ----- callbacks ---------------------------------------------------------------------------
    def _on_preset(self, change) -> None:
        if not self._suspend:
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
        rows = list(self.segment_rows.children)
        if delta > 0:
            last = dict(rows[-1].segment) if rows else {"anchor_xy_m": [0.0, 0.0], "align": "start"}
            for key, cell in zip(SEGMENT_FIELDS, rows[-1].children if rows else ()):
                last[key] = cell.value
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
        try:
            design = design_from_values(self.values())
            column = generate_column(design)
        except ValueError as exc:
            self.error = str(exc)
            self.message.value = error_html(self.error)
            return False
        # Geometry first, so the view follows the slider; the check then recolours failures.
        self.scene.show_column(column)
        report = check_column(column, stability="screen")
        self._show_colours(column, report)
        self.design, self.column, self.report, self.error = design, column, report, None
        self.message.value = ""
        self._generation = next(_tokens)
        analyse = 0 < len(column) <= PANEL_ANALYSIS_MAX_BRICKS
        self.analysing = analyse
        self.summary.value = summary_html(report, time.perf_counter() - t0, pending=analyse)
        self.updates += 1
        self._draw_robot()
        if analyse:
            self._start_analysis(self._generation, column, report)
        return True

    def _show_colours(self, column, report) -> None:
        rgb = stability_colours(column, report)
        if rgb is None:
            return
        import meshcat.geometry as mg

        from workbench.viz.scene import BRICKS, column_scene_arrays

        v, f, _ = column_scene_arrays(column)
        colours = np.repeat(np.asarray(rgb, np.float32), 8, axis=0)
        material = mg.MeshLambertMaterial(vertexColors=True, flatShading=True)
        self.scene.vis[BRICKS].set_object(mg.TriangularMeshGeometry(v, f, color=colours), material)

    def _start_analysis(self, generation: int, column, screen_report) -> None:
        """Queue the analysis of this design; only the newest request is ever run next."""
        with self._lock:
            self._pending = (generation, column, screen_report, self.load_factor_box.value, time.perf_counter())
            self._idle.clear()
            if self._running:  # the running one learns it is stale and ends at its next programme
                _analysis_worker()[1][self._slot] = generation
                return
        self._submit_pending()

    def _submit_pending(self) -> None:
        with self._lock:
            if self._pending is None:
                self._running = False
                self._idle.set()
                return
            generation, column, screen_report, margins, t0 = self._pending
            self._pending = None
            self._running = True
        try:
            executor, counter = _analysis_worker()
            counter[self._slot] = generation
            future = executor.submit(_verdict_in_worker, column, self._slot, generation)
        except RuntimeError:  # the interpreter is exiting and the worker is gone
            self._finish_running()
            return
        future.add_done_callback(lambda f: self._land_verdict(f, generation, screen_report, column, margins, t0))

    def _finish_running(self) -> None:
        with self._lock:
            self._running = False
            self._idle.set()

    def _land_verdict(self, future, generation, screen_report, column, margins, t0) -> None:
        """In the executor's thread: show the complete column's verdict, then queue the rest."""
        try:
            verdict = future.result()
        except Exception:  # the full analysis reports what went wrong
            verdict = None
        with self._lock:
            stale = generation != self._generation or self._pending is not None
        if stale:
            self._submit_pending()
            return
        if verdict is not None:
            self.summary.value = summary_html(screen_report, time.perf_counter() - t0, pending=True,
                                              column_verdict=verdict)
        try:
            executor, _ = _analysis_worker()
            future = executor.submit(_analyse_in_worker, column, margins, self._slot, generation)
        except RuntimeError:
            self._finish_running()
            return
        future.add_done_callback(lambda f: self._land(f, generation, screen_report, column, margins, t0))

    def _land(self, future, generation, screen_report, column, margins, t0) -> None:
        """In the executor's thread: show the analysis if it is still the current design's."""
        try:
            eq, error = future.result(), None
        except Exception as exc:  # never a traceback in the notebook; say what went wrong
            eq, error = None, f"{type(exc).__name__}: {exc}"
        if generation == self._generation:
            if error is not None:
                self.message.value = error_html(f"stability analysis failed: {error}")
                self.analysing = False
            elif eq is not None:  # None: a newer request of this panel stopped it
                report = with_equilibrium(screen_report, eq, "full" if margins else "states",
                                          "the designer's analysis")
                self.report = report
                self._show_colours(column, report)
                self.summary.value = summary_html(report, time.perf_counter() - t0)
                self.analysing = False
        self._submit_pending()

    def cancel_analysis(self) -> None:
        """Drop any queued or running analysis (the running one stops at its next programme)."""
        with self._lock:
            self._pending = None
            self._generation = next(_tokens)
            self.analysing = False
            if _worker is not None:
                _worker[1][self._slot] = self._generation

    def wait_for_analysis(self, timeout_s: float = 60.0) -> bool:
        """Block until no analysis is queued or running (True) or the timeout passed (False)."""
        return self._idle.wait(timeout_s)

    def _draw_robot(self) -> None:
        """Where the simulator would put the arm for this column, its reach, and the margin."""
        if not self.show_robot.value or self.column is None:
            self.layout = None
            self.reach.value = ""
            self.scene.show_robot_site(None, 0.0, visible=False)
            return
        from workbench.planning.layout import PANDA_TOP_DOWN_REACH, plan_layout

        self.layout = plan_layout(self.column.positions_m)
        self.scene.show_robot_site(self.layout.robot_base_xy_m, max(PANDA_TOP_DOWN_REACH.r_max_m))
        m = 1e3 * self.layout.reach_margin_m
        colour = "#1a7f37" if m > 0 else "#c62828"
        self.reach.value = (f"<div class='wb-reach' style='color:{colour}'>reach margin {m:.0f} mm"
                            f"{'' if m > 0 else ': some placements are out of the arm’s reach'}</div>")

    # ----- exports -------------------------------------------------------------------------------
    def _stem(self) -> str:
        return self.design.name if self.design.name != "custom" else self.design.family

    def export_csv(self, path=None) -> Path | None:
        from workbench.io import write_poses_csv

        return self._export(lambda p: write_poses_csv(p, self.column), path or self.out_dir / f"{self._stem()}_poses.csv")

    def export_mesh(self, path=None, fmt: str = "glb") -> Path | None:
        """The column as ``out/<name>.<fmt>`` (.glb .obj .stl .3dm .ifc; docs/export.md), or ``path``."""
        from workbench.io.mesh import export_mesh

        return self._export(lambda p: export_mesh(self.column, p), path or self.out_dir / f"{self._stem()}.{fmt}")

    def export_design(self, path=None) -> Path | None:
        """The design JSON; ``out/design.json`` is what the simulate notebook picks up."""
        from workbench.io import write_design_json

        return self._export(lambda p: write_design_json(p, self.design), path or self.out_dir / "design.json")

    def _export(self, write, path) -> Path | None:
        try:
            out = write(Path(path))
        except (ValueError, OSError) as exc:
            self.exported.value = error_html(f"export failed: {exc}")
            return None
        self.exported.value = f"<div class='wb-exported'>wrote <code>{html.escape(os.path.abspath(out))}</code></div>"
        return out

    def _ipython_display_(self):  # display(panel) shows the widget
        from IPython.display import display

        display(self.widget)


def open_designer(design: ColumnDesign | str | None = None, **kwargs) -> DesignerPanel:
    """The designer with a live meshcat view on the kernel's loopback meshcat server."""
    from workbench.viz.scene import ColumnScene
    from workbench.viz.server import shared_server

    if isinstance(design, str):
        design = preset(design)
    server = shared_server()
    scene = ColumnScene(server.visualizer()).setup()
    return DesignerPanel(scene, design, viewer_url=server.web_url, **kwargs)

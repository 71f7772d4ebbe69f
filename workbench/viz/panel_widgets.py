"""The designer's parameter widgets and their values: a widget (or a slider with its number box)
per parameter by its kind, the segment editor's rows, and the widgets' values read back as plain
design parameters (in the design's units)."""

from __future__ import annotations

import html
from typing import Any

from workbench.design import design_parameters, family
from workbench.design.parameters import SHARED_PARAMETERS
from workbench.viz.panel_typed import TypedSlider
from workbench.viz.panel_values import SEGMENT_FIELDS, from_widget, to_widget, values_from_design, widget_unit


class PanelWidgets:
    """Mixed into :class:`~workbench.viz.panel.DesignerPanel`: fills its ``controls`` and
    ``typed`` and reads its ``design``, ``family``, ``name``, ``segment_rows``, the segment
    buttons and ``_on_value``."""

    @staticmethod
    def _shared_shown():
        """The shared parameters the panel shows: those with a slider, and the choices."""
        return tuple(p for p in SHARED_PARAMETERS if p.slider is not None or p.kind == "choice")

    def _parameter_widgets(self, param, lay, style) -> list:
        """The widgets that show ``param``, by its kind, each in ``self.controls`` (a pair as
        ``NAME_a`` and ``NAME_b``); segment rows are the segment editor."""
        w = self._w
        unit, scale = widget_unit(param)
        tip = f"{param.name}: {param.help}" if param.help else param.name  # the design JSON's key, in metres
        label = f"{param.label} ({unit})" if unit else param.label
        common = dict(layout=lay(), style=style, tooltip=tip)
        if param.kind == "segments":
            return [w.HTML(f"<b>{html.escape(param.label)}</b>: {html.escape(param.help)}"), self.segment_rows,
                    w.HBox([self.add_segment, self.remove_segment])]
        if param.kind == "pair":
            ends = ("x", "y") if param.name.endswith("_xy_m") else ("a", "b")
            cells = {f"{param.name}_{end}": w.FloatText(description=f"{param.label} {word} ({unit})", **common)
                     for end, word in zip(("a", "b"), ends)}
        elif param.kind == "choice":
            cells = {param.name: w.Dropdown(options=list(param.choices), value=param.default, description=label,
                                            **common)}
        elif param.kind == "numbers":
            cells = {param.name: w.Text(description=label, placeholder=param.help, continuous_update=False,
                                        **common)}
        else:
            lo, hi, step = (v * scale for v in param.slider)
            slider = (w.IntSlider if param.kind == "int" else w.FloatSlider)(
                min=lo, max=hi, step=step, value=to_widget(param, param.default), description=label,
                continuous_update=True, style=style, tooltip=tip, layout=w.Layout(width="300px"))
            typed = TypedSlider(w, slider, *(v * scale for v in param.bounds), unit, param.label,
                                integer=param.kind == "int")
            self.controls[param.name], self.typed[param.name] = slider, typed
            return [typed.widget]
        self.controls.update(cells)
        return list(cells.values())

    def _segment_row(self, seg: dict):
        w = self._w
        cells = [w.BoundedIntText(value=int(seg["bricks"]), min=1, max=50, description="B", layout=w.Layout(width="100px"),
                                  style={"description_width": "18px"})]
        for key, label in (("heading_deg", "dir"), ("start_joint_deg", "θ₀"), ("end_joint_deg", "θ₁")):
            cells.append(w.FloatText(value=float(seg[key]), description=label, layout=w.Layout(width="92px"),
                                     style={"description_width": "28px"}))
        for cell in cells:
            cell.observe(self._on_value, names="value")
        row = w.HBox(cells)
        row.segment = dict(seg)  # anchor and align are kept from the design
        return row

    def _segment_values(self) -> list[dict]:
        segs = []
        for row in self.segment_rows.children:
            seg = dict(row.segment)
            for key, cell in zip(SEGMENT_FIELDS, row.children):
                seg[key] = cell.value
            segs.append(seg)
        return segs

    def values(self) -> dict[str, Any]:
        """The widgets' current values as plain design parameters: the shared ones and those of
        the chosen family; another family's stay as the design holds them (the segment editor
        keeps rows for every family, which must not leak into a polygon's JSON)."""
        c = self.controls
        v = values_from_design(self.design)
        v["family"] = self.family.value
        v["name"] = self.name.value.strip() or "custom"
        shown = {q.name for q in SHARED_PARAMETERS} | {q.name for q in family(self.family.value).parameters}
        for param in design_parameters():
            if param.name not in shown:
                continue
            if param.kind == "segments":
                v[param.name] = self._segment_values()
            elif param.kind == "pair" and f"{param.name}_a" in c:
                v[param.name] = [c[f"{param.name}_a"].value, c[f"{param.name}_b"].value]
            elif param.name in c:
                v[param.name] = from_widget(param, c[param.name].value)
        return v

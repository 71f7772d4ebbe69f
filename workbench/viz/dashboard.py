"""Plotly dashboards of simulation runs: the paper's Fig. 4 panels and more, one trace per run.

Every function takes :class:`~workbench.io.run_folder.RunData` (read with ``load_run``, or ``run_data``
from a run in memory) and returns
a plotly figure; :func:`write_dashboard_html` puts them all in one standalone HTML file with
plotly.js embedded, so it opens offline.
"""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np

from workbench.io.atomic import atomic_write
from workbench.io.run_folder import RunData

#: The paper's results figure, read per brick over its six models (docs/paper.md).
PAPER_VALUES = {
    "position_error_xy_m": ("position error xy", "mm", 1e3, "4 to 5", "about 16"),
    "yaw_error_deg": ("orientation error", "deg", 1.0, "0.6 to 2.9", "about 7.2"),
    "trajectory_time_s": ("trajectory time", "s", 1.0, "3.5 to 5.5", "2.5 to 7 (range)"),
    "pose_estimation_time_s": ("pose estimation time", "ms", 1e3, "200", "420"),
}
#: The same, as numbers for drawing: (typical low, typical high, worst) in the panels' units.
PAPER_BANDS = {
    "position_error_xy_m": (4.0, 5.0, 16.0),
    "yaw_error_deg": (0.6, 2.9, 7.2),
    "trajectory_time_s": (3.5, 5.5, 7.0),
    "pose_estimation_time_s": (150.0, 250.0, 420.0),
}
PANELS = (
    ("position_error_xy_m", "Position error (xy)", "mm", 1e3),
    ("yaw_error_deg", "Orientation difference", "deg", 1.0),
    ("trajectory_time_s", "Trajectory time", "s", 1.0),
    ("pose_estimation_time_s", "Pose estimation time", "ms", 1e3),
)
PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf", "#7f7f7f")


def _values(run: RunData, name: str, scale: float, absolute: bool = True) -> np.ndarray:
    v = np.asarray(run.column(name), dtype=float) * scale
    return np.abs(v) if absolute else v


def _ids(run: RunData) -> np.ndarray:
    return np.asarray(run.metrics.get("brick_id", np.arange(len(run.placed))), dtype=float)


def paper_panels(runs: list[RunData], paper_bands: bool = True):
    """The paper's four per-brick panels, one trace per run; failed bricks marked on the axis.

    paper_bands: shade the range the paper's Fig. 4 shows as typical and draw its worst value
    dashed, so each panel reads against the paper's.
    """
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    fig = make_subplots(rows=2, cols=2, subplot_titles=[p[1] for p in PANELS], horizontal_spacing=0.08,
                        vertical_spacing=0.14)
    for r, run in enumerate(runs):
        colour = PALETTE[r % len(PALETTE)]
        failed = ~run.placed
        for p, (name, title, unit, scale) in enumerate(PANELS):
            row, col = divmod(p, 2)
            y = _values(run, name, scale)
            fig.add_trace(go.Scatter(x=_ids(run), y=y, mode="lines+markers", name=run.name, legendgroup=run.name,
                                     showlegend=p == 0, line=dict(color=colour, width=1), marker=dict(size=4),
                                     hovertemplate=f"brick %{{x}}<br>{title}: %{{y:.3f}} {unit}<extra>{html.escape(run.name)}</extra>"),
                          row=row + 1, col=col + 1)
            if failed.any():
                fig.add_trace(go.Scatter(x=_ids(run)[failed], y=np.zeros(int(failed.sum())), mode="markers",
                                         name=f"{run.name}: failed", legendgroup=run.name, showlegend=p == 0,
                                         marker=dict(symbol="x", size=9, color=colour)), row=row + 1, col=col + 1)
            fig.update_yaxes(title_text=unit, row=row + 1, col=col + 1)
            fig.update_xaxes(title_text="brick", row=row + 1, col=col + 1)
    if paper_bands:
        for p, (name, *_rest) in enumerate(PANELS):
            lo, hi, worst = PAPER_BANDS[name]
            row, col = divmod(p, 2)
            fig.add_hrect(y0=lo, y1=hi, fillcolor="#888", opacity=0.18, line_width=0, row=row + 1, col=col + 1,
                          annotation_text="paper: typical", annotation_position="top left")
            fig.add_hline(y=worst, line_dash="dash", line_color="#888", row=row + 1, col=col + 1,
                          annotation_text="paper: worst", annotation_position="top left")
    fig.update_layout(title="Per-brick performance (the paper's Fig. 4; grey: the paper's values)", height=720,
                      template="plotly_white")
    return fig


def perception_figure(runs: list[RunData]):
    """Estimated vs true brick pose on the belt: position (mm) and yaw (deg) per brick."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    fig = make_subplots(rows=1, cols=2, subplot_titles=["Perception position error", "Perception yaw error"])
    for r, run in enumerate(runs):
        colour = PALETTE[r % len(PALETTE)]
        for c, (name, unit, scale) in enumerate((("perception_position_error_m", "mm", 1e3),
                                                 ("perception_yaw_error_deg", "deg", 1.0))):
            fig.add_trace(go.Scatter(x=_ids(run), y=_values(run, name, scale), mode="markers", name=run.name,
                                     legendgroup=run.name, showlegend=c == 0, marker=dict(size=4, color=colour)),
                          row=1, col=c + 1)
            fig.update_yaxes(title_text=unit, row=1, col=c + 1)
    fig.update_layout(height=380, template="plotly_white")
    return fig


def drift_figure(runs: list[RunData]):
    """As-built drift: every brick's pose at the end of the build vs its target (mm), by layer."""
    import plotly.graph_objects as go

    fig = go.Figure()
    for r, run in enumerate(runs):
        layer = np.asarray(run.metrics.get("layer", np.zeros(len(run.placed))), dtype=float)
        fig.add_trace(go.Box(x=layer, y=_values(run, "drift_m", 1e3), name=run.name, boxpoints="all", jitter=0.3,
                             marker=dict(size=3, color=PALETTE[r % len(PALETTE)])))
    fig.update_layout(title="As-built drift by layer", xaxis_title="layer", yaxis_title="mm", boxmode="group",
                      height=380, template="plotly_white")
    return fig


def layer_heatmap(run: RunData, metric: str = "position_error_m", scale: float = 1e3, unit: str = "mm"):
    """Per-layer error heatmap of one run: layer (rows) by brick index in the layer (columns)."""
    import plotly.graph_objects as go

    layer = np.asarray(run.column("layer"), dtype=int)
    index = np.asarray(run.column("index"), dtype=int)
    z = np.full((layer.max() + 1, index.max() + 1), np.nan)
    z[layer, index] = _values(run, metric, scale)
    fig = go.Figure(go.Heatmap(z=z, colorscale="Viridis", colorbar=dict(title=unit),
                               hovertemplate=f"layer %{{y}}, brick %{{x}}: %{{z:.3f}} {unit}<extra></extra>"))
    fig.update_layout(title=f"{run.name}: {metric} per layer", xaxis_title="brick in layer", yaxis_title="layer",
                      height=420, template="plotly_white")
    return fig


def brick_scatter3d(run: RunData, metric: str = "position_error_m", scale: float = 1e3, unit: str = "mm"):
    """The column's bricks at their target positions, coloured by error; failed bricks as crosses."""
    import plotly.graph_objects as go

    if run.targets is None:
        raise ValueError(f"run {run.name!r} has no poses.csv: the 3D view needs the target poses")
    p = run.targets.positions_m[_ids(run).astype(int)]  # a run may cover part of the design
    err = _values(run, metric, scale)
    ok = run.placed
    fig = go.Figure()
    fig.add_trace(go.Scatter3d(x=p[ok, 0], y=p[ok, 1], z=p[ok, 2], mode="markers", name="placed",
                               marker=dict(size=4, color=err[ok], colorscale="Turbo", colorbar=dict(title=unit)),
                               hovertext=[f"brick {int(i)}: {e:.3f} {unit}" for i, e in zip(_ids(run)[ok], err[ok])]))
    if (~ok).any():
        fig.add_trace(go.Scatter3d(x=p[~ok, 0], y=p[~ok, 1], z=p[~ok, 2], mode="markers", name="failed",
                                   marker=dict(size=5, symbol="x", color="red")))
    fig.update_layout(title=f"{run.name}: bricks coloured by {metric}", height=560,
                      scene=dict(aspectmode="data", xaxis_title="x (m)", yaxis_title="y (m)", zaxis_title="z (m)"))
    return fig


def _stats(v: np.ndarray) -> tuple[float, float, float]:
    v = v[np.isfinite(v)]
    if v.size == 0:
        return (np.nan, np.nan, np.nan)
    return float(np.median(v)), float(np.percentile(v, 95)), float(v.max())


def comparison_rows(runs: list[RunData]) -> list[list[str]]:
    """Rows of the paper comparison: metric, unit, paper typical, paper worst, then per run
    "median / p95 / max" of placed bricks, and the success rate."""
    rows = []
    for name, (label, unit, scale, typical, worst) in PAPER_VALUES.items():
        row = [label, unit, typical, worst]
        for run in runs:
            med, p95, mx = _stats(_values(run, name, scale)[run.placed])
            row.append(f"{med:.3g} / {p95:.3g} / {mx:.3g}")
        rows.append(row)
    rows.append(["bricks placed", "%", "100 (all shown)", "", *[f"{100 * run.placed.mean():.1f}" for run in runs]])
    return rows


def paper_table(runs: list[RunData]):
    """Our results (median / p95 / max) beside the values the paper reports."""
    from workbench.viz.tables import table_figure

    rows = comparison_rows(runs)
    header = ["metric", "unit", "paper: typical", "paper: worst", *[f"{r.name}: median / p95 / max" for r in runs]]
    return table_figure(header, [list(c) for c in zip(*rows)], "Compared with the paper")


def dashboard_figures(runs: list[RunData]) -> list:
    figs = [paper_table(runs), paper_panels(runs), perception_figure(runs), drift_figure(runs)]
    for run in runs:
        figs.append(layer_heatmap(run))
        if run.targets is not None:
            figs.append(brick_scatter3d(run))
    return figs


def physics_lines(runs: list[RunData]) -> list[str]:
    """What each run's physics stood for (summary.json's physics model), one line a run; the
    column's verdict belongs to the design's equilibrium check, which these builds do not
    replace."""
    lines = []
    for run in runs:
        model = run.summary.get("physics", {}).get("model")
        if model:
            collapse = run.summary.get("collapse")
            fell = (f"; the column collapsed in layer {collapse['layer']} at {collapse['time_s']:.1f} s"
                    if collapse else "")
            lines.append(f"{run.name}: physics {model}{fell}")
    return lines


def write_dashboard_html(runs: list[RunData], path, title: str = "Spiral column build") -> Path:
    """All dashboards in one standalone HTML file (plotly.js embedded once: opens offline)."""
    if not runs:
        raise ValueError("runs must hold at least one run")
    figs = dashboard_figures(runs)
    parts = [fig.to_html(full_html=False, include_plotlyjs=(i == 0), default_width="100%") for i, fig in enumerate(figs)]
    doc = (
        "<!DOCTYPE html><html><head><meta charset='utf-8'>"
        f"<title>{html.escape(title)}</title></head><body style='font-family:sans-serif;margin:1em 2em'>"
        f"<h1>{html.escape(title)}</h1><p>{html.escape(', '.join(r.name for r in runs))}</p>"
        + "".join(f"<p class='wb-physics'>{html.escape(line)}</p>" for line in physics_lines(runs))
        + "".join(f"<div class='wb-figure'>{p}</div>" for p in parts)
        + "</body></html>"
    )
    return atomic_write(path, doc)

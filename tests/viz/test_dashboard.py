"""Dashboards from run folders: every figure builds, traces per run, offline standalone HTML."""

import csv
import json
import re

import numpy as np
import pytest

from workbench.design import generate_column, preset
from workbench.io import write_poses_csv
from workbench.io.run_folder import load_run, read_table_csv
from workbench.viz.dashboard import (
    PANELS, brick_scatter3d, comparison_rows, layer_heatmap, paper_panels, write_dashboard_html,
)

COLUMNS = ["brick_id", "layer", "index", "status", "attempts", "reason", "position_error_m", "position_error_xy_m",
           "yaw_error_deg", "tilt_deg", "trajectory_time_s", "cycle_time_s", "pose_estimation_time_s",
           "render_time_s", "perception_position_error_m", "perception_yaw_error_deg", "drift_m"]


def _run_folder(path, name, seed, fail=()):
    """A run folder in the documented layout, with seeded per-brick figures (a test fixture)."""
    rng = np.random.default_rng(seed)
    column = generate_column(preset(name, layers=3))
    path.mkdir()
    write_poses_csv(path / "poses.csv", column)
    with open(path / "metrics.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for i in range(len(column)):
            failed = i in fail
            vals = rng.uniform(0, 1, 11) * np.array([1e-3, 1e-3, 0.1, 0.1, 3, 4, 2e-3, 0.03, 3e-4, 0.05, 1e-3])
            w.writerow([i, column.layer[i], column.index[i], "failed" if failed else "placed", 2 if failed else 1,
                        "dropped during transfer" if failed else "", *[("" if failed else repr(float(v))) for v in vals]])
    (path / "summary.json").write_text(json.dumps({"design": {"name": name}}))
    return path


def test_run_folder_reads_back(tmp_path):
    run = load_run(_run_folder(tmp_path / "sq", "square", 1, fail={3}))
    assert run.name == "square" and len(run.placed) == 24 and run.placed.sum() == 23
    assert np.isnan(run.column("position_error_m")[3])
    assert run.metrics["reason"][3] == "dropped during transfer"
    assert run.targets is not None and len(run.targets) == 24
    with pytest.raises(KeyError, match="no metric 'speed'"):
        run.column("speed")
    with pytest.raises(ValueError, match="no metrics.csv"):
        load_run(tmp_path)
    table = read_table_csv(tmp_path / "sq" / "metrics.csv")
    assert table["status"].dtype == object and table["drift_m"].dtype == float


def test_panels_have_one_trace_per_run_and_mark_failures(tmp_path):
    runs = [load_run(_run_folder(tmp_path / "a", "square", 1)), load_run(_run_folder(tmp_path / "b", "triangle", 2, fail={0, 5}))]
    fig = paper_panels(runs)
    lines = [t for t in fig.data if t.mode == "lines+markers"]
    assert len(lines) == len(PANELS) * 2
    assert {t.name for t in lines} == {"square", "triangle"}
    crosses = [t for t in fig.data if t.name == "triangle: failed"]
    assert len(crosses) == len(PANELS) and list(crosses[0].x) == [0, 5]
    # The paper's typical band and worst line on each panel.
    assert len(fig.layout.shapes) == 2 * len(PANELS)
    assert len(paper_panels(runs, paper_bands=False).layout.shapes) == 0
    # Units: position in mm.
    sq = next(t for t in lines if t.name == "square")
    assert np.nanmax(sq.y) == pytest.approx(np.nanmax(runs[0].column("position_error_xy_m")) * 1e3)


def test_heatmap_scatter_and_paper_table(tmp_path):
    run = load_run(_run_folder(tmp_path / "a", "orthogonal", 3, fail={4}))
    z = np.asarray(layer_heatmap(run).data[0].z, dtype=float)
    assert z.shape == (3, 9)
    assert z[0, 1] == pytest.approx(run.column("position_error_m")[1] * 1e3)
    fig = brick_scatter3d(run)
    assert len(fig.data[0].x) == 26 and len(fig.data[1].x) == 1
    rows = comparison_rows([run])
    assert rows[0][:4] == ["position error xy", "mm", "4 to 5", "about 16"]
    assert rows[-1][-1] == f"{100 * 26 / 27:.1f}"


def test_dashboard_html_is_standalone(tmp_path):
    runs = [load_run(_run_folder(tmp_path / "a", "square", 1))]
    out = write_dashboard_html(runs, tmp_path / "dashboard.html")
    text = out.read_text()
    assert len(text) > 3_000_000  # plotly.js is inside
    # No script is fetched from anywhere (plotly.js only names a map-data URL we never use).
    assert re.search(r"<script[^>]*\bsrc=", text) is None
    assert text.count("Plotly.newPlot") >= 5
    with pytest.raises(ValueError, match="at least one run"):
        write_dashboard_html([], tmp_path / "x.html")


def test_partial_run_maps_bricks_by_id(tmp_path):
    # A run of the first bricks only (max_bricks): metrics rows are a subset of poses.csv.
    run_dir = _run_folder(tmp_path / "a", "square", 4)
    lines = (run_dir / "metrics.csv").read_text().splitlines()
    (run_dir / "metrics.csv").write_text("\n".join([lines[0], lines[5], lines[2]]) + "\n")  # bricks 4 and 1
    run = load_run(run_dir)
    fig = brick_scatter3d(run)
    assert np.allclose(fig.data[0].x, run.targets.positions_m[[4, 1], 0])
    write_dashboard_html([run], tmp_path / "d.html")

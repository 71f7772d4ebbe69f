"""The files of a simulation run (``workbench simulate --out DIR``), read back for dashboards.

A run folder holds ``poses.csv`` (as designed), ``as_built.csv`` (settled poses, same schema),
``metrics.csv`` (one row per target brick) and ``summary.json``. Reading needs only the csv and
json modules and numpy, so dashboards and notebooks can read runs without the simulator.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from workbench.io.poses_csv import PoseTable, read_poses_csv


def read_table_csv(path) -> dict[str, np.ndarray]:
    """Columns of a CSV file: float arrays where every non-empty field is a number (empty = NaN),
    string arrays otherwise."""
    path = Path(path)
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise ValueError(f"{path.name} is empty; expected a header row")
    header, body = rows[0], rows[1:]
    out: dict[str, np.ndarray] = {}
    for j, name in enumerate(header):
        texts = [r[j] if j < len(r) else "" for r in body]
        try:
            out[name] = np.array([math.nan if t.strip() == "" else float(t) for t in texts], dtype=float)
        except ValueError:
            out[name] = np.array(texts, dtype=object)
    return out


@dataclass(frozen=True, eq=False)
class RunData:
    """One run: its name, per-brick metrics (columns), target and as-built poses, summary."""

    name: str
    metrics: dict[str, np.ndarray]
    targets: PoseTable | None = None
    as_built: PoseTable | None = None
    summary: dict = field(default_factory=dict)

    def column(self, name: str) -> np.ndarray:
        if name not in self.metrics:
            raise KeyError(f"run {self.name!r} has no metric {name!r}; it has {', '.join(self.metrics)}")
        return self.metrics[name]

    @property
    def placed(self) -> np.ndarray:
        """(N,) bool: bricks that were placed."""
        status = self.metrics.get("status")
        n = len(next(iter(self.metrics.values()))) if self.metrics else 0
        return np.ones(n, bool) if status is None else np.asarray(status == "placed", dtype=bool)


def load_run(folder, name: str | None = None) -> RunData:
    """Read a run folder; ``metrics.csv`` is required, the other files are read when present."""
    folder = Path(folder)
    metrics_path = folder / "metrics.csv"
    if not metrics_path.exists():
        raise ValueError(f"{folder} is not a run folder: it has no metrics.csv")
    summary = {}
    if (folder / "summary.json").exists():
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    targets = read_poses_csv(folder / "poses.csv") if (folder / "poses.csv").exists() else None
    as_built = read_poses_csv(folder / "as_built.csv") if (folder / "as_built.csv").exists() else None
    design = summary.get("design")
    run_name = design.get("name") if isinstance(design, dict) else design if isinstance(design, str) else None
    return RunData(
        name=name or run_name or folder.name,
        metrics=read_table_csv(metrics_path),
        targets=targets,
        as_built=as_built,
        summary=summary,
    )

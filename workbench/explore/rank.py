"""Ranking a study: the Pareto front of the objectives a user picks, and the best variants.

An objective is a column and a sense, written ``height_m:max`` or ``build_time_s:min``. A
variant is on the front when no other variant is at least as good in every objective and
better in one. Variants that failed, or miss a value of an objective (NaN), are not ranked.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.design import DesignError
from workbench.explore.store import RENAMED_COLUMNS

SENSES = ("max", "min")


@dataclass(frozen=True)
class Objective:
    column: str
    sense: str = "max"

    def __post_init__(self):
        if self.column in RENAMED_COLUMNS:
            new = RENAMED_COLUMNS[self.column]
            raise DesignError(f"objective column {self.column!r} is now called {new!r}; write {new}:{self.sense}")
        if self.sense not in SENSES:
            raise DesignError(f"objective {self.column}: sense must be max or min, got {self.sense!r}")

    def __str__(self) -> str:
        return f"{self.column}:{self.sense}"


def parse_objective(text) -> Objective:
    if isinstance(text, Objective):
        return text
    column, _, sense = str(text).partition(":")
    if not column.strip():
        raise DesignError(f"an objective is COLUMN:max or COLUMN:min, got {text!r}")
    return Objective(column.strip(), sense.strip() or "max")


def pareto_mask(values: np.ndarray) -> np.ndarray:
    """(N,) bool: rows of ``values`` (N, k), every column to be maximised, that no other row
    dominates. Rows with a NaN are never on the front."""
    values = np.asarray(values, dtype=float)
    n = len(values)
    ok = np.all(np.isfinite(values), axis=1) if values.ndim == 2 and values.shape[1] else np.zeros(n, bool)
    idx = np.flatnonzero(ok)
    pts = values[idx]
    keep = np.ones(len(idx), dtype=bool)
    # Visit the best of the first objective first: a row dominated by anything is dominated
    # by a front row, so comparing against survivors only keeps this near O(N * front).
    order = np.lexsort(pts.T[::-1] * -1)
    front: list[int] = []
    for i in order:
        p = pts[i]
        if front:
            f = pts[front]
            if np.any(np.all(f >= p, axis=1) & np.any(f > p, axis=1)):
                keep[i] = False
                continue
        front.append(i)
    mask = np.zeros(n, dtype=bool)
    mask[idx[keep]] = True
    return mask


def objective_matrix(results, objectives) -> np.ndarray:
    """(N, k) values of a ``StudyResults`` for ``objectives``, signed so that larger is better,
    NaN for failed variants."""
    objectives = [parse_objective(o) for o in objectives]
    if not objectives:
        raise DesignError("pick at least one objective, e.g. height_m:max")
    ok = results.column("status") == "ok"
    cols = []
    for o in objectives:
        if o.column not in results.table.column_names:
            raise DesignError(f"objective column must be one of the study's columns, got {o.column!r}")
        v = results.column(o.column).astype(float)
        cols.append(np.where(ok, v if o.sense == "max" else -v, np.nan))
    return np.stack(cols, axis=1)


def pareto_front(results, objectives) -> np.ndarray:
    """(N,) bool: the variants of ``results`` on the Pareto front of ``objectives``."""
    return pareto_mask(objective_matrix(results, objectives))


def best_variants(results, objectives, n: int = 10) -> list[int]:
    """Row indices of up to ``n`` best variants: the Pareto front first, ordered by the first
    objective, then the rest by the first objective (ties by the others)."""
    m = objective_matrix(results, objectives)
    front = pareto_mask(m)
    finite = np.all(np.isfinite(m), axis=1)
    # lexsort: last key is primary; front first, then each objective, larger better.
    order = np.lexsort([*(-m[:, j] for j in range(m.shape[1] - 1, -1, -1)), ~front])
    return [int(i) for i in order if finite[i]][:n]

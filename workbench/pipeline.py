"""Simulated builds written as run folders: the sequences the CLI, the notebooks and the
benchmarks share.

``simulate_to_folder`` builds a column in PyBullet (``workbench.sim.run.simulate``), writes the
run folder (``workbench.io.run_folder``) and draws ``dashboard.html`` beside it from the run in
memory, as the dashboards would read it back from the folder. ``build_columns`` runs many such
builds in parallel on the exploration's Dask engine (``workbench.explore.engine``), one task per
column; the run folders are written by the workers: on a LocalCluster that is this machine's
disk, on a remote cluster ``out_dir`` must be a path the workers share with the client. This
module joins the simulator, the engine and the viewers, so it imports them when called, never at
import.
"""

from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path

from workbench.design import ColumnDesign, generate_column
from workbench.interrupts import BEFORE_THE_FIRST_BRICK, WHILE_WRITING, signal_received, signals_deferred

__all__ = ["simulate_to_folder", "build_task", "build_columns"]


def simulate_to_folder(column, out_dir, name: str, title: str | None = None, seed: int = 0, **simulate_kwargs):
    """Simulate ``column`` into ``out_dir`` (metrics.csv, as_built.csv, poses.csv, summary.json,
    trajectories.csv, waypoints.csv, dashboard.html). name: the run's name in the dashboards;
    title: the dashboard's heading; simulate_kwargs: passed to ``simulate``. Returns
    (``SimulationResult``, ``RunData``)."""
    from workbench.io.run_folder import DASHBOARD, run_data, write_run_folder
    from workbench.sim.run import run_content, simulate
    from workbench.viz.dashboard import write_dashboard_html

    # A signal from here on stops the build (before its first brick, or after the brick being
    # placed) but never the writing: the folder is written whole, then the caller is stopped.
    with signals_deferred(BEFORE_THE_FIRST_BRICK):
        result = simulate(column, seed=seed, **simulate_kwargs)
        with signals_deferred(WHILE_WRITING):
            content = run_content(result, column)
            result.files = write_run_folder(out_dir, content)
            data = run_data(content, name)
            result.files[DASHBOARD.key] = os.path.join(out_dir, DASHBOARD.name)
            write_dashboard_html([data], result.files[DASHBOARD.key],
                                 title=title or f"{name}: simulated build (seed {seed})")
    if signal_received() and not result.summary.get("interrupted"):
        raise KeyboardInterrupt  # it came while the finished build was written: the folder is whole
    return result, data


def build_task(design_json: str, out_dir: str, seed: int, max_bricks: int | None, cell=None, on_brick=None):
    """One build: the column simulated into ``out_dir`` in ``cell`` (a ``sim.RobotCell``,
    default the default cell); ``on_brick(record)`` after each brick; returns the
    ``SimulationResult``."""
    design = ColumnDesign.from_json(design_json)
    result, _ = simulate_to_folder(generate_column(design), out_dir, design.name, seed=seed, progress=False,
                                   max_bricks=max_bricks, cell=cell, on_brick=on_brick)
    return result


#: The Dask event topic on which a worker's build says each brick is done (the client's bar).
BRICK_TOPIC = "workbench-brick"


def build_columns(designs, out_dirs, seeds=0, max_bricks: int | None = None, cell=None, *, client=None,
                  scheduler: str | None = None, workers: int | None = None, serial: bool = False,
                  progress: bool = True) -> list:
    """Simulate every design into its folder (``out_dirs``, one each; ``seeds``: one seed for
    all, or one per design) in parallel, one task per column, in ``cell`` (a ``sim.RobotCell``,
    default the default cell); returns the ``SimulationResult``s
    in the designs' order. A build that cannot run raises its error here."""
    from workbench.explore.engine import dask_client, local_cores, map_unordered

    designs = list(designs)
    out_dirs = [str(Path(p)) for p in out_dirs]
    seeds = list(seeds) if isinstance(seeds, (list, tuple)) else [seeds] * len(designs)
    if not len(designs) == len(out_dirs) == len(seeds):
        raise ValueError(f"designs, out_dirs and seeds must have one entry per column, got "
                         f"{len(designs)}, {len(out_dirs)} and {len(seeds)}")
    jobs = [d.to_json() for d in designs]
    bricks = [_bricks(d) if max_bricks is None else min(_bricks(d), max_bricks) for d in designs]
    bar = _Bar(sum(bricks), len(jobs), progress)
    results: list = [None] * len(jobs)
    try:
        if serial:
            for i, job in enumerate(jobs):
                results[i] = build_task(job, out_dirs[i], seeds[i], max_bricks, cell,
                                        on_brick=lambda _, name=designs[i].name: bar.brick(name))
                bar.column(designs[i].name)
            return results
        with contextlib.ExitStack() as stack:
            if client is None:
                n = workers or min(len(jobs), local_cores())
                client = stack.enter_context(dask_client(scheduler, n))
            if bar.enabled:  # each brick a worker places is an event the bar counts
                client.subscribe_topic(BRICK_TOPIC, lambda event: bar.brick(event[1]))
                stack.callback(client.unsubscribe_topic, BRICK_TOPIC)
            # The biggest columns first: with more columns than workers, the last one to start
            # should be a short one (the makespan is the study's wall time).
            order = sorted(range(len(jobs)), key=lambda k: -_bricks(designs[k]))
            items = [(jobs[k], out_dirs[k], seeds[k]) for k in order]
            for j, result, error in map_unordered(client, _build_item, items, max_bricks=max_bricks, cell=cell):
                i = order[j]
                if error is not None:
                    raise RuntimeError(f"{designs[i].name}: the build could not finish: {error}") from error
                results[i] = result
                bar.column(designs[i].name)
    finally:
        bar.close()
    return results


def _bricks(design: ColumnDesign) -> int:
    return len(generate_column(design.replace(layers=1))) * design.layers


def _build_item(item, max_bricks=None, cell=None):
    from distributed import get_worker

    design_json, out_dir, seed = item
    worker, name = get_worker(), ColumnDesign.from_json(design_json).name
    return build_task(design_json, out_dir, seed, max_bricks, cell,
                      on_brick=lambda _: worker.log_event(BRICK_TOPIC, name))


class _Bar:
    """Bricks placed over every column's bricks (a tqdm bar, or nothing), and the columns built
    in its words: the paper's six columns took minutes each, and a bar of columns sat at 0 of 6."""

    def __init__(self, bricks: int, columns: int, enabled: bool):
        self.columns, self.built, self.bar = columns, 0, None
        if enabled:
            try:
                from tqdm.auto import tqdm
            except ImportError:
                return
            self.bar = tqdm(total=bricks, desc="bricks", unit="brick", file=sys.stderr)
            self._words("")

    @property
    def enabled(self) -> bool:
        return self.bar is not None

    def _words(self, last: str) -> None:
        self.bar.set_postfix_str(f"{self.built} of {self.columns} columns built" + (f", last {last}" if last else ""))

    def brick(self, name: str) -> None:
        if self.bar is not None:
            self.bar.update(1)

    def column(self, name: str) -> None:
        self.built += 1
        if self.bar is not None:
            self._words(name)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()

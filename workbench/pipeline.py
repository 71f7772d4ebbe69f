"""A simulated build written as a run folder: the one sequence the CLI and the notebooks share.

``simulate_to_folder`` builds a column in PyBullet (``workbench.sim.run.simulate``), writes the
run folder (``workbench.io.run_folder``) and draws ``dashboard.html`` beside it from the run in
memory, as the dashboards would read it back from the folder. It joins the simulator and the
viewers, so it imports both when called, never at import.
"""

from __future__ import annotations

import os

__all__ = ["simulate_to_folder"]


def simulate_to_folder(column, out_dir, name: str, title: str | None = None, seed: int = 0, **simulate_kwargs):
    """Simulate ``column`` into ``out_dir`` (metrics.csv, as_built.csv, poses.csv, summary.json,
    trajectories.csv, waypoints.csv, dashboard.html). name: the run's name in the dashboards;
    title: the dashboard's heading; simulate_kwargs: passed to ``simulate``. Returns
    (``SimulationResult``, ``RunData``)."""
    from workbench.io.run_folder import DASHBOARD, run_data, write_run_folder
    from workbench.sim.run import run_content, simulate
    from workbench.viz.dashboard import write_dashboard_html

    result = simulate(column, seed=seed, **simulate_kwargs)
    content = run_content(result, column)
    result.files = write_run_folder(out_dir, content)
    data = run_data(content, name)
    result.files[DASHBOARD.key] = os.path.join(out_dir, DASHBOARD.name)
    write_dashboard_html([data], result.files[DASHBOARD.key], title=title or f"{name}: simulated build (seed {seed})")
    return result, data

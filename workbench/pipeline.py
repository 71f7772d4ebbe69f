"""A simulated build written as a run folder: the one sequence the CLI and the notebooks share.

``simulate_to_folder`` builds a column in PyBullet (``workbench.sim.run.simulate``), writes the
run's files, reads them back as the dashboards read every run (``workbench.io.run_files``) and
writes ``dashboard.html`` beside them. It joins the simulator and the viewers, so it imports
both when called, never at import.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["simulate_to_folder"]


def simulate_to_folder(column, out_dir, name: str, title: str | None = None, seed: int = 0, **simulate_kwargs):
    """Simulate ``column`` into ``out_dir`` (metrics.csv, as_built.csv, poses.csv, summary.json,
    dashboard.html). name: the run's name in the dashboards; title: the dashboard's heading;
    simulate_kwargs: passed to ``simulate``. Returns (``SimulationResult``, ``RunData``)."""
    from workbench.io.run_files import load_run
    from workbench.sim.run import simulate
    from workbench.viz.dashboard import write_dashboard_html

    result = simulate(column, seed=seed, out_dir=out_dir, **simulate_kwargs)
    data = load_run(out_dir, name=name)
    write_dashboard_html([data], Path(out_dir) / "dashboard.html", title=title or f"{name}: simulated build (seed {seed})")
    result.files["dashboard"] = str(Path(out_dir) / "dashboard.html")
    return result, data

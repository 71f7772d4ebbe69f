"""Build every preset in PyBullet and print the targets table of issue 5.

    python benchmarks/bench_simulate.py                      # six presets, 17 layers
    python benchmarks/bench_simulate.py --layers 2 --presets square orthogonal
    python benchmarks/bench_simulate.py --out /tmp/bench     # keep metrics.csv etc. per preset
    python benchmarks/bench_simulate.py --seeds 0 1 2        # every preset with three seeds
    python benchmarks/bench_simulate.py --robot ur5          # the paper's UR5 with an RG2

The builds run in parallel on Dask (``workbench.pipeline.build_columns``): a LocalCluster of one
single-threaded worker per core (``--workers N``), or the cluster at ``--scheduler`` /
``$DASK_SCHEDULER_ADDRESS``; ``--serial`` builds them one after another in this process.

Targets: 100 % placed; position error median < 1 mm, max < 3 mm; yaw error median < 0.1 deg,
max < 0.5 deg; trajectory time median < 3 s; pose estimation median < 5 ms; real-time factor
>= 5 (simulated over wall time; ``cpu_rtf``, simulated over the process's CPU time, shows what a
busy machine hides). Run it on an idle machine: a 17-layer preset takes minutes.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

PRESET_NAMES = ["parallel", "orthogonal", "triangle", "square", "concave-decagon", "polynomial"]
TARGETS = {
    "placed_pct": (">=", 100.0),
    "pos_med_mm": ("<", 1.0),
    "pos_max_mm": ("<", 3.0),
    "yaw_med_deg": ("<", 0.1),
    "yaw_max_deg": ("<", 0.5),
    "traj_med_s": ("<", 3.0),
    "est_med_ms": ("<", 5.0),
    "rtf": (">=", 5.0),
}
#: The paper's cell's targets (issue 23): tighter placement, and the trajectory within 1.25 times
#: the arm's own limits bound (``traj_vs_bound``) in place of the Panda's 3 s: the UR5's limits'
#: bound alone is 2.5 to 2.6 s a brick (median, 17 layers).
UR5_TARGETS = {**{k: v for k, v in TARGETS.items() if k != "traj_med_s"}, "pos_med_mm": ("<", 0.2),
               "pos_max_mm": ("<", 1.0), "yaw_med_deg": ("<", 0.05), "traj_vs_bound": ("<=", 1.25)}


def row_for(name: str, result) -> dict:
    s = result.summary
    m = s["metrics"]

    def get(metric, stat, scale=1.0):
        value = m[metric][stat]
        return float("nan") if value is None else value * scale

    return {
        "preset": name,
        "bricks": s["bricks"],
        "placed_pct": 100.0 * s["success_rate"],
        "pos_med_mm": get("position_error_m", "median", 1e3),
        "pos_max_mm": get("position_error_m", "max", 1e3),
        "yaw_med_deg": get("yaw_error_deg", "median"),
        "yaw_max_deg": get("yaw_error_deg", "max"),
        "traj_med_s": get("trajectory_time_s", "median"),
        "bound_med_s": get("trajectory_lower_bound_s", "median"),
        "traj_vs_bound": get("trajectory_time_s", "median") / get("trajectory_lower_bound_s", "median"),
        "est_med_ms": get("pose_estimation_time_s", "median", 1e3),
        "drift_max_mm": get("drift_m", "max", 1e3),
        # lowest brick as placed, relative to its target (the stack sinking)
        "sink_max_mm": -1e3 * min((r.position_error_z_m for r in result.records if r.status == "placed"),
                                  default=float("nan")),
        "rtf": s["real_time_factor"],
        # simulated over CPU time: what the run reaches with a core to itself (other jobs slow the wall clock)
        "cpu_rtf": s["cpu_real_time_factor"],
        "wall_s": s["wall_time_s"],
    }


def meets(row: dict) -> bool:
    for key, (op, bound) in TARGETS.items():
        value = row[key]
        if not {">=": value >= bound, "<=": value <= bound, "<": value < bound}[op]:
            return False
    return True


def print_table(rows):
    columns = list(rows[0]) + ["targets"]
    widths = {c: max(len(c), 9) for c in columns}
    print(" ".join(c.rjust(widths[c]) for c in columns))
    for row in rows:
        cells = []
        for c in columns:
            value = ("met" if meets(row) else "MISSED") if c == "targets" else row[c]
            text = f"{value:.3f}" if isinstance(value, float) else str(value)
            cells.append(text.rjust(widths[c]))
        print(" ".join(cells))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--layers", type=int, default=17)
    parser.add_argument("--presets", nargs="+", default=PRESET_NAMES, choices=PRESET_NAMES)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--seeds", type=int, nargs="+", help="several seeds per preset (overrides --seed)")
    parser.add_argument("--out", default=None, help="directory for each preset's output files")
    parser.add_argument("--pose-source", default="perception", choices=["perception", "truth"])
    parser.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: one per core)")
    parser.add_argument("--scheduler", default=None, help="an existing Dask scheduler, tcp://HOST:8786")
    parser.add_argument("--serial", action="store_true", help="one build after another, in this process")
    parser.add_argument("--robot", default="panda", choices=["panda", "ur5"], help="the arm and its hand")
    args = parser.parse_args(argv)
    if args.robot == "ur5":
        TARGETS.clear()
        TARGETS.update(UR5_TARGETS)

    sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
    import tempfile
    from dataclasses import replace

    from workbench.design import preset
    from workbench.pipeline import build_columns
    from workbench.sim.robot_cell import RobotCell

    seeds = args.seeds or [args.seed]
    jobs = [(name, seed) for name in args.presets for seed in seeds]
    out_root = args.out or tempfile.mkdtemp(prefix="bench_simulate_")
    outs = [os.path.join(out_root, name if len(seeds) == 1 else f"{name}-seed{seed}") for name, seed in jobs]
    start = time.perf_counter()
    cell = RobotCell.for_arm(args.robot)  # the arm's own cycle, the pose source as asked
    cell = replace(cell, task=replace(cell.task, pose_source=args.pose_source))
    results = build_columns([preset(name, layers=args.layers) for name, _ in jobs], outs, seeds=[s for _, s in jobs],
                            cell=cell,
                            scheduler=args.scheduler,
                            workers=args.workers, serial=args.serial, progress=sys.stderr.isatty())
    wall = time.perf_counter() - start
    rows = []
    for (name, seed), result in zip(jobs, results):
        row = row_for(name, result)
        if len(seeds) > 1:
            row = {"preset": name, "seed": seed, **{k: v for k, v in row.items() if k != "preset"}}
        rows.append(row)
        print(f"{name} (seed {seed}): {result.summary['wall_time_s']:.0f} s, {result.summary['reasons']}",
              file=sys.stderr, flush=True)
    print_table(rows)
    busy = sum(r["wall_s"] for r in rows)
    print(f"{len(rows)} builds in {wall:.0f} s of wall time ({busy:.0f} s of builds, "
          f"{'serial' if args.serial else 'on Dask'}: {busy / wall:.2f}x)", file=sys.stderr)
    return 0 if all(meets(r) for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())

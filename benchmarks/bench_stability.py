"""Stability benchmark: the rigid-block equilibrium analysis, per column, on this machine.

For each column: the programme sizes (rows x columns, vertical-force and friction programmes),
and the wall time of the contacts, the complete column's verdict (with what decided it), every
build state, the least-tension map where the verdict's programme did not give it, and the
horizontal load factor (8 directions). Targets (issue 12): a 17-layer verdict under 100 ms,
every build state of a 17-layer column under 5 s, a 1,000-brick column under 2 s. Then the
whole ``check_column`` per brick at large sizes, where only the centre-of-mass screen runs by
default (issue 13: near-linear, 2,000 versus 16,000 layers within 1.5x per brick).

    python benchmarks/bench_stability.py [--quick] [--no-margins]
    python benchmarks/bench_stability.py --building-scale [--sizes 500 1000 2000 5000 10000]

``--building-scale`` (issue 26): every build state with the complete column's verdict, per
preset family and a 6-point star at about 2,000 bricks (targets < 3 s; the tension map of one
that falls and the load factor of two that stand timed apart, target < 5 s: on one thread and on
every core, the ratio between them), then how the cost grows with the
number of bricks (`square`, `concave-decagon` and `triangle` at each of ``--sizes``; the goal
is close to linear). Each column runs in a process of its own, so its peak memory (target
< 4 GB) is its own, with its sweep's second process; ``--budget-s`` stops a column that takes
longer. Where a second process may sweep the later states
(:mod:`workbench.design.stability.parallel_sweep`), the column is analysed again on one
process, in a process of its own too, and the ratio is printed.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

from workbench.design import PRESETS, generate_column, preset
from workbench.design.checks import check_column
from workbench.design.stability import JointModel, StabilityAnalysis
from workbench.design.stability.load_factor import parallel_workers
from workbench.design.stability.parallel_sweep import SPLIT_FROM_STATES
from workbench.warmup import warm_up


def _time(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def analyse(label, column, margins=True, states=True):
    """One row: programme sizes, then the analysis' own timings (``EquilibriumReport.timings_s``);
    the verdict's is the median of three runs (it is tens of milliseconds: one run is noise)."""
    verdict_s = sorted(StabilityAnalysis(column, JointModel()).report(build_states=False, load_factor=False)
                       .timings_s["column_verdict"] for _ in range(3))[1]
    r = StabilityAnalysis(column, JointModel()).report(build_states=states, load_factor=margins)
    t = dict(r.timings_s, column_verdict=verdict_s)
    (vr, vc), (fr, fc) = r.sizes["vertical_forces"], r.sizes["friction"]
    verdict = f"{1e3 * t['column_verdict']:8.1f} ms {'stands' if r.stands else 'FALLS':>6} ({r.proof})"
    sweep = "-"
    if states:
        sweep = f"{t['build_states']:6.2f} s (" + ("all stand" if r.first_failing_state is None else
                                                 f"falls at {r.first_failing_state}") + \
                f"; {r.states_by_load_paths} by load paths)"
    tension = f"{t['tension_map']:6.2f} s" if "tension_map" in t else "-"
    lf = f"{r.load_factor:.3f} g in {t['load_factor']:5.1f} s" if "load_factor" in t else "-"
    print(f"{label:<28} {len(column):>6} {vr:>6}x{vc:<7} {fr:>6}x{fc:<7} {1e3 * t['contacts']:7.1f} ms "
          f"{verdict:<46} {sweep:<42} {tension:>9} {lf}", flush=True)


#: Columns of the building-scale run beside the presets: (the preset, its changed parameters).
#: Other stars than the preset: 6 and 7 points, whose chains of slabs give up far more often
#: than the preset's, and the preset turned 8 degrees a course (its vertical-force carrying
#: fails 10 to 25 courses down from about 17 courses on).
VARIANTS = {"6-point-star": ("concave-decagon", {"points": 6}), "7-point-star": ("concave-decagon", {"points": 7}),
            "star-turned-8deg": ("concave-decagon", {"phi_deg": 8.0})}


#: The columns whose load factor the building-scale run times: one that its quarter-turn symmetry
#: halves twice, and one that no symmetry helps (all 8 directions).
LOAD_FACTOR_COLUMNS = ("square", "concave-decagon")


def one_column(name: str, bricks: int, load_factor: bool, workers: int | None = None) -> dict:
    """The verdict and every build state of the preset (or :data:`VARIANTS`) ``name`` at about
    ``bricks`` bricks, in this process: the figures of one row of the building-scale tables.
    ``workers``: the analysis' (None: every core)."""
    base, changes = VARIANTS.get(name, (name, {}))
    per_course = len(generate_column(preset(base, layers=10, **changes))) / 10
    column = generate_column(preset(base, layers=max(1, round(bricks / per_course)), **changes))
    # solvers and kernels loaded (a tall column's chain too: otherwise its first analysis in a
    # process loads them, about 0.4 s, and the baseline after it does not)
    StabilityAnalysis(generate_column(preset("square", layers=3))).report()
    warm_up()
    t0 = time.perf_counter()
    analysis = StabilityAnalysis(column, JointModel(), workers=workers)
    verdict = analysis.column_verdict()
    sweep = analysis.build_states()
    states_s = time.perf_counter() - t0
    row = dict(name=name, courses=column.n_layers, bricks=len(column), states_s=states_s,
               verdict_s=analysis._timings_s["column_verdict"], verdict=verdict.proof, stands=verdict.stands,
               first_failing=None if sweep.failing is None else sweep.failing.n_bricks,
               by_paths=sweep.by_load_paths, by_programme=sweep.by_programme, split_at=sweep.split_at)
    t1 = time.perf_counter()
    analysis.tension_map()
    row["tension_map_s"] = time.perf_counter() - t1
    if load_factor and verdict.stands:
        # one thread, then every core (the default), on fresh analyses of the same column
        for key, workers in (("load_factor_serial_s", 1), ("load_factor_s", None)):
            again = StabilityAnalysis(column, JointModel(), workers=workers)
            again.tension_map()
            t1 = time.perf_counter()
            factor = again.load_factor()
            row[key] = time.perf_counter() - t1
        row.update(load_factor=factor.worst if factor else None, workers=parallel_workers())
    # with the sweep's second process (an upper bound: pages it shares with this one count twice)
    row["peak_memory_gb"] = sum(resource.getrusage(who).ru_maxrss for who in (resource.RUSAGE_SELF,
                                                                             resource.RUSAGE_CHILDREN)) / 1e6
    return row


def _in_process(name: str, bricks: int, load_factor: bool, budget_s: float, workers: int | None = None) -> dict:
    cmd = ([sys.executable, __file__, "--one", name, str(bricks)] + (["--load-factor"] if load_factor else [])
           + ([] if workers is None else ["--workers", str(workers)]))
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=budget_s, check=True).stdout
    except subprocess.TimeoutExpired:
        return dict(name=name, bricks=bricks, timed_out=budget_s)
    return json.loads(out.strip().splitlines()[-1])


def _row(name: str, bricks: int, load_factor: bool, budget_s: float) -> dict:
    """One row, and where a second process may sweep its later states, the baseline: the same
    column on one process, in a fresh process too (the second analysis in a process finds its
    memory already mapped: measured, a 10,002-brick `triangle` 6.0 s first, 3.5 s second)."""
    row = _in_process(name, bricks, load_factor, budget_s)
    if "timed_out" not in row and row["bricks"] >= SPLIT_FROM_STATES:
        one = _in_process(name, bricks, False, budget_s, workers=1)
        row["states_one_process_s"] = one.get("states_s", float("nan"))
    return row


def _print_row(row: dict) -> None:
    if "timed_out" in row:
        print(f"  {row['name']:<16} ~{row['bricks']:>6} bricks: not finished in {row['timed_out']:.0f} s", flush=True)
        return
    states = "all stand" if row["first_failing"] is None else f"falls at {row['first_failing']}"
    extra = (f", load factor {row['load_factor']:.3f} g in {row['load_factor_s']:.2f} s on {row['workers']} threads "
             f"({row['load_factor_serial_s']:.2f} s on one, {row['load_factor_serial_s'] / row['load_factor_s']:.2f}x)"
             if "load_factor_s" in row else "")
    if "states_one_process_s" in row:
        states += (f"; {'from state ' + str(row['split_at']) if row['split_at'] else 'no state'} on a second process;"
                   f" on one, {row['states_one_process_s']:.2f} s, {row['states_one_process_s'] / row['states_s']:.2f}x")
    print(f"  {row['name']:<16} {row['courses']:>5} courses {row['bricks']:>6} bricks: verdict and every state "
          f"{row['states_s']:6.2f} s (verdict {row['verdict_s']:.2f} s, {row['verdict']}; {states}; "
          f"{row['by_paths']} continued or by load paths, {row['by_programme']} by a programme), tension map "
          f"{row['tension_map_s']:.2f} s{extra}, peak memory {row['peak_memory_gb']:.2f} GB", flush=True)


def building_scale(sizes, budget_s: float) -> None:
    print("every build state with the complete column's verdict, about 2,000 bricks (target < 3 s):")
    for name in (*PRESETS, *VARIANTS):
        _print_row(_row(name, 2000, load_factor=name in LOAD_FACTOR_COLUMNS, budget_s=budget_s))
    print("\nhow it grows with the number of bricks:")
    for name in ("square", "concave-decagon", "triangle"):
        last = None
        for bricks in sizes:
            row = _row(name, bricks, load_factor=False, budget_s=budget_s)
            _print_row(row)
            if last is not None and "timed_out" not in row and "timed_out" not in last:
                print(f"    per brick, against {last['bricks']} bricks: "
                      f"{(row['states_s'] / row['bricks']) / (last['states_s'] / last['bricks']):.2f}x")
            last = row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="presets only, no large columns")
    ap.add_argument("--no-margins", action="store_true", help="skip the load factor")
    ap.add_argument("--building-scale", action="store_true", help="the tables of issue 26 (see the docstring)")
    ap.add_argument("--sizes", type=int, nargs="+", default=[500, 1000, 2000, 5000, 10000])
    ap.add_argument("--budget-s", type=float, default=600.0, help="stop a column after this long")
    ap.add_argument("--one", nargs=2, metavar=("PRESET", "BRICKS"), help=argparse.SUPPRESS)
    ap.add_argument("--load-factor", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--workers", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one:
        print(json.dumps(one_column(args.one[0], int(args.one[1]), args.load_factor, args.workers)))
        return
    if args.building_scale:
        building_scale(args.sizes, args.budget_s)
        return
    StabilityAnalysis(generate_column(preset("square", layers=3))).report()  # the solvers loaded before any timing
    print(f"{'column':<28} {'bricks':>6} {'vertical LP':>14} {'friction LP':>14} {'contacts':>10} "
          f"{'complete column: verdict (decided by)':<46} {'every build state':<42} {'tension map':>9} load factor")
    for name in PRESETS:
        analyse(f"{name} (17 layers)", generate_column(preset(name)), margins=not args.no_margins)
    if args.quick:
        return
    analyse("square, 125 layers", generate_column(preset("square", layers=125)), margins=False)
    analyse("triangle, 26 layers", generate_column(preset("triangle", layers=26)), margins=False)
    analyse("concave-decagon, 30 layers", generate_column(preset("concave-decagon", layers=30)), margins=False)
    analyse("parallel, 125 layers", generate_column(preset("parallel", layers=125)), margins=False)
    analyse("triangle, 167 layers", generate_column(preset("triangle", layers=167)), margins=False, states=False)
    analyse("polynomial, 100 layers", generate_column(preset("polynomial", layers=100)), margins=False, states=False)
    analyse("concave-decagon, 60 layers", generate_column(preset("concave-decagon", layers=60)), margins=False,
            states=False)

    print("\ncheck_column with the default stability scope, per brick (issue 13):")
    per_brick = {}
    for layers in (2_000, 16_000):
        column = generate_column(preset("square", layers=layers))
        report, dt = _time(lambda: check_column(column))
        per_brick[layers] = dt / len(column)
        print(f"  square, {layers:>6} layers, {len(column):>7} bricks: {dt:6.2f} s, {1e6 * per_brick[layers]:6.2f} us "
              f"per brick, scope {report.stability_scope!r}")
    print(f"  per-brick ratio 16,000 / 2,000 layers: {per_brick[16_000] / per_brick[2_000]:.2f} (target <= 1.5)")


if __name__ == "__main__":
    main()

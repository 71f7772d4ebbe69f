"""Stability benchmark: the rigid-block equilibrium analysis, per column, on this machine.

For each column: the programme sizes (rows x columns, vertical-force and friction programmes),
and the wall time of the contacts, the complete column's verdict (with what decided it), every
build state, the least-tension map where the verdict's programme did not give it, and the
horizontal load factor (8 directions). Targets (issue 12): a 17-layer verdict under 100 ms,
every build state of a 17-layer column under 5 s, a 1,000-brick column under 2 s. Then the
whole ``check_column`` per brick at large sizes, where only the centre-of-mass screen runs by
default (issue 13: near-linear, 2,000 versus 16,000 layers within 1.5x per brick).

    python benchmarks/bench_stability.py [--quick] [--no-margins]
"""

from __future__ import annotations

import argparse
import time

from workbench.design import PRESETS, generate_column, preset
from workbench.design.checks import check_column
from workbench.design.stability import JointModel, StabilityAnalysis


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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="presets only, no large columns")
    ap.add_argument("--no-margins", action="store_true", help="skip the load factor")
    args = ap.parse_args(argv)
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

"""Design benchmark: generate and check times for every preset and for 100,000-brick columns.

Prints medians over repeated runs (wall clock, this machine). Targets (issue 2): a preset in under
5 ms, 100,000 bricks generated in under 200 ms and their overlap check in under 2 s.

    python benchmarks/bench_design.py [--repeat N] [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import time

from workbench.design import PRESETS, generate_column, preset
from workbench.design.checks import check_column, find_overlaps


def _median_s(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--quick", action="store_true", help="fewer repeats and no 100k full check")
    args = ap.parse_args(argv)
    repeat = 3 if args.quick else args.repeat

    print(f"{'design':<34} {'bricks':>8} {'generate':>11} {'overlaps':>11} {'full check':>11}")
    rows = [(name, PRESETS[name]) for name in PRESETS]
    rows += [
        ("square B=25, 1000 layers", preset("square", bricks_per_side=25, layers=1000)),
        ("100-gon B=59, 17 layers", preset("square", sides=100, bricks_per_side=59, layers=17)),
    ]
    for label, design in rows:
        column = generate_column(design)
        big = len(column) > 10_000
        rep = max(1, repeat // 5) if big else repeat
        t_gen = _median_s(lambda: generate_column(design), rep)
        t_ovl = _median_s(lambda: find_overlaps(column), rep)
        if big and args.quick:
            t_chk = float("nan")
        else:
            t_chk = _median_s(lambda: check_column(column), 1 if big else rep)
        print(f"{label:<34} {len(column):>8} {1e3 * t_gen:>8.2f} ms {1e3 * t_ovl:>8.1f} ms {1e3 * t_chk:>8.1f} ms")


if __name__ == "__main__":
    main()

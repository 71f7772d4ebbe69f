"""Making it stand: what the remedy costs on this machine (issue 22's targets).

Per preset, 17 layers: the least mortar (with its confirming sweep) and the dry limits (most
layers, largest rotation), the target being under 2 s together; the standing-variant search, in
this process and on a LocalCluster of two workers; then ``workbench suggest`` as a whole (the
remedy and the search), the target being under 20 s on two cores. Each figure is one run's wall
time; the machine's load is printed first, as the figures drift with it.

    python benchmarks/bench_remedy.py [--quick] [--presets parallel,orthogonal]
"""

from __future__ import annotations

import argparse
import os
import time

from workbench.design import PRESETS, generate_column, preset
from workbench.design.dry_limits import dry_limits
from workbench.design.remedy import make_it_stand
from workbench.design.stability import StabilityAnalysis
from workbench.explore.standing import search_standing_variants


def _time(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="6 layers instead of 17, no cluster")
    ap.add_argument("--presets", default=",".join(PRESETS))
    args = ap.parse_args(argv)
    layers = 6 if args.quick else 17
    names = [n.strip() for n in args.presets.split(",") if n.strip()]
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; {layers} layers")
    print(f"{'preset':<16} {'bricks':>6} {'mortar MPa':>10} {'mortar s':>8} {'limits':>22} {'limits s':>8} "
          f"{'both s':>7} {'variants':>9} {'search s':>8} {'suggest s':>9}")
    for name in names:
        design = preset(name, layers=layers)
        column = generate_column(design)
        analysis = StabilityAnalysis(column)
        analysis.build_states()  # what check and the designer have already done
        mortar, mortar_s = _time(analysis.least_mortar)
        limits, limits_s = _time(lambda: dry_limits(design, analysis=analysis))
        search, search_s = _time(lambda: search_standing_variants(design))
        _, remedy_s = _time(lambda: make_it_stand(design))
        lim = f"{limits.standing_layers} layers, phi <= {limits.phi_max_dry_deg}"
        print(f"{name:<16} {len(column):>6} {mortar.mpa if mortar.mpa is not None else float('nan'):>10.4f} "
              f"{mortar_s:>8.2f} {lim:>22} {limits_s:>8.2f} {mortar_s + limits_s:>7.2f} "
              f"{len(search.variants):>4}/{search.analysed:<4} {search_s:>8.1f} {remedy_s + search_s:>9.1f}",
              flush=True)
    if args.quick:
        return
    from workbench.explore.engine import dask_client

    print("\nthe search on a LocalCluster of 2 workers (cluster start excluded):")
    with dask_client(workers=2, dashboard=False) as client:
        client.run(lambda: __import__("workbench.design.stability"))  # the workers' imports, once
        for name in names:
            search, s = _time(lambda: search_standing_variants(preset(name, layers=layers), client=client))
            print(f"{name:<16} {len(search.variants):>2} variants of {search.analysed:>3} analysed in {s:6.1f} s",
                  flush=True)


if __name__ == "__main__":
    main()

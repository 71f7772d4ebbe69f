"""Exploration throughput: the same study serially and on a LocalCluster, and the paper's six
builds serially and in parallel (issue 15).

    python benchmarks/bench_explore.py                           # 1,000 variants, six 17-layer builds
    python benchmarks/bench_explore.py --variants 200 --layers 2 # shorter
    python benchmarks/bench_explore.py --skip-builds             # the study only

The study: ``--variants`` designs, half around ``square`` and half around ``concave-decagon``
(a star), Sobol samples of phi_deg in [0, 12], layers in ``--variant-layers`` and gap_m in
[0.005, 0.02], through ``--stages`` (default geometry,buildable; ``--max-bricks`` limits the
buildable stage to the first bricks of each build order: its cost grows with the bricks, the
engine's overhead does not). Figures:

- variants per second serially (this process, no Dask) and on the cluster (``--workers``
  single-threaded worker processes), their ratio; the cluster's start-up (workers up and
  their imports warm) is reported apart;
- Dask's overhead per variant: worker-seconds not spent in a stage, per variant,
  ``(workers * wall - sum of stage times) / variants``, as a share of the mean stage time;
- the machine's own ceiling for the same work without Dask: ``--ceiling`` variants of the study
  evaluated in this process, then split between ``--workers`` plain processes
  (``concurrent.futures``, spawned and warmed like the workers): what two processes gain on
  these cores, whatever runs them. The cluster's ratio over this one is the engine's efficiency;
- the six presets built at ``--layers`` serially and on the cluster (``workbench.pipeline.build_columns``),
  and (with ``--ceiling``) in ``--workers`` plain processes, the biggest first as on the cluster.

Run it on an idle machine: other jobs on the cores move every figure.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
import time

#: What the stages import on first use (PyBullet, the planners): loaded before any timing.
WARM_MODULES = ("workbench.design.checks", "workbench.sim.run", "toppra")


def study_pair(n: int, layers: str, stages: str, max_bricks, stability: str = "auto"):
    from workbench.design import preset
    from workbench.explore import Space, StageSettings, Study, parse_axis

    axes = (parse_axis("phi_deg=0:12"), parse_axis(f"layers={layers}"), parse_axis("gap_m=0.005:0.02"))
    settings = StageSettings(max_bricks=max_bricks, stability=stability)
    return [Study(preset(name), Space(axes, sampling="sobol", samples=k, seed=seed), stages=stages, settings=settings)
            for name, k, seed in (("square", n - n // 2, 1), ("concave-decagon", n // 2, 2))]


def run_pair(studies, out: str, **kwargs):
    """(wall seconds, rows, stage seconds) of both studies into ``out``/0 and ``out``/1."""
    import numpy as np

    from workbench.explore import run_study

    start = time.perf_counter()
    results = [run_study(s, os.path.join(out, str(i)), progress=sys.stderr.isatty(), **kwargs)
               for i, s in enumerate(studies)]
    wall = time.perf_counter() - start
    rows = sum(len(r) for r in results)
    work = sum(float(np.nansum(r.column(f"{stage}_s"))) for r in results for stage in ("geometry", "buildable",
                                                                                       "simulate"))
    return wall, rows, work, results


def ceiling(studies, n: int, workers: int):
    """(serial s, processes s) for the first ``n`` variants of the studies, evaluated in this
    process and then by ``workers`` plain worker processes, one variant per task."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    from workbench.explore.stages import evaluate

    jobs = [(v.design_json, s.stages, s.settings) for s in studies for v in s.variants()[:n // len(studies)]]
    start = time.perf_counter()
    for job in jobs:
        evaluate(*job)
    serial = time.perf_counter() - start
    with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=_import_stages) as pool:
        list(pool.map(_import_stages_and_wait, range(workers)))  # every process up and warm
        start = time.perf_counter()
        list(pool.map(_evaluate, jobs))
        parallel = time.perf_counter() - start
    return serial, parallel


def build_ceiling(designs, out: str, workers: int):
    """(wall s, the builds' CPU s) of the builds in ``workers`` plain processes, the biggest
    first as on the cluster (process start-up included, as the cluster's is)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    from workbench.pipeline import _bricks

    order = sorted(designs, key=lambda d: -_bricks(d))
    start = time.perf_counter()
    with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
        cpus = list(pool.map(_build_cpu_s, [d.to_json() for d in order], [os.path.join(out, d.name) for d in order]))
    return time.perf_counter() - start, sum(cpus)


def _build_cpu_s(design_json: str, out_dir: str) -> float:
    from workbench.pipeline import build_task

    return build_task(design_json, out_dir, 0, None).summary.get("cpu_time_s") or 0.0


def _evaluate(job):
    from workbench.explore.stages import evaluate

    return evaluate(*job)["status"]


def _import_stages_and_wait(_):
    time.sleep(0.5)  # keep this process busy so that every process gets one
    return _import_stages()


def cpu_by_process(client) -> dict:
    """CPU seconds so far of this process (the client, and a LocalCluster's scheduler), of the
    workers and of the rest of this process' children (nannies): where the cores went."""
    import psutil

    def cpu(p):
        t = p.cpu_times()
        return t.user + t.system

    workers = set(client.run(os.getpid).values())
    out = {"client and scheduler": cpu(psutil.Process()), "workers": 0.0, "nannies and other": 0.0}
    for child in psutil.Process().children(recursive=True):
        with contextlib.suppress(psutil.Error):
            out["workers" if child.pid in workers else "nannies and other"] += cpu(child)
    return out


def warm(client):
    """Import the stages' modules on every worker (PyBullet, the planners) before timing."""
    return client.run(_import_stages)


def _import_stages() -> int:
    import importlib

    for name in WARM_MODULES:
        importlib.import_module(name)
    return os.getpid()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--variants", type=int, default=1000)
    parser.add_argument("--variant-layers", default="1:4", help="layers range of the study's variants (START:STOP)")
    parser.add_argument("--stages", default="geometry,buildable")
    parser.add_argument("--max-bricks", type=int, default=None, help="buildable: the first N bricks of each build")
    parser.add_argument("--stability", default="auto", help="geometry: the equilibrium analysis' scope "
                        "(screen: the centre-of-mass rule alone, what the checks were before the analysis)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--ceiling", type=int, default=200, help="variants of the no-Dask ceiling (0: skip)")
    parser.add_argument("--layers", type=int, default=17, help="layers of the six builds")
    parser.add_argument("--skip-builds", action="store_true")
    parser.add_argument("--skip-study", action="store_true")
    parser.add_argument("--out", default=None, help="folder for the studies' datasets and the builds")
    args = parser.parse_args(argv)

    sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
    import numpy as np

    from workbench.explore.engine import dask_client

    _import_stages()  # the serial run as warm as the workers

    out = args.out or tempfile.mkdtemp(prefix="bench_explore_")
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start; out {out}")
    if not args.skip_study:
        studies = study_pair(args.variants, args.variant_layers, args.stages, args.max_bricks, args.stability)
        s_wall, s_rows, s_work, s_results = run_pair(studies, os.path.join(out, "serial"), serial=True)
        t0 = time.perf_counter()
        with dask_client(workers=args.workers) as client:
            warm(client)
            startup = time.perf_counter() - t0
            before = cpu_by_process(client)
            c_wall, c_rows, c_work, c_results = run_pair(studies, os.path.join(out, "cluster"), client=client)
            cpu = {k: v - before.get(k, 0.0) for k, v in cpu_by_process(client).items()}
        s_rate, c_rate = s_rows / s_wall, c_rows / c_wall
        overhead = (args.workers * c_wall - c_work) / c_rows
        mean_work = c_work / c_rows
        same = all(_same(a, b) for a, b in zip(s_results, c_results))
        stage_means = {stage: sum(float(np.nansum(r.column(f"{stage}_s"))) for r in s_results) / s_rows
                       for stage in ("geometry", "buildable", "simulate")}
        print(f"study: {s_rows} variants ({args.variants // 2} concave-decagon, the rest square) through "
              f"{args.stages}" + (f", buildable on the first {args.max_bricks} bricks" if args.max_bricks else "")
              + f", layers {args.variant_layers}")
        print(f"  serial:  {s_wall:8.1f} s  {s_rate:7.2f} variants/s  (stages {s_work:.1f} s)")
        print(f"  cluster: {c_wall:8.1f} s  {c_rate:7.2f} variants/s  ({args.workers} workers; start-up and warm-up "
              f"{startup:.1f} s not included; stages {c_work:.1f} s)")
        print(f"  ratio {c_rate / s_rate:.2f}x; Dask overhead {1e3 * overhead:.1f} ms per variant = "
              f"{100 * overhead / mean_work:.1f} % of its {1e3 * mean_work:.0f} ms of work (tail idle included)")
        print("  per-variant stage cost (serial, mean): " + ", ".join(
            f"{k} {1e3 * v:.1f} ms" for k, v in stage_means.items() if v > 0))
        print("  cores used during the cluster run: " + ", ".join(f"{k} {v / c_wall:.2f}" for k, v in cpu.items()))
        print(f"  rows identical serially and on the cluster: {same}")
        if args.ceiling:
            c_serial, c_parallel = ceiling(studies, args.ceiling, args.workers)
            print(f"  the machine without Dask, {args.ceiling} of the variants: in-process {c_serial:.1f} s, "
                  f"{args.workers} plain processes {c_parallel:.1f} s: {c_serial / c_parallel:.2f}x; the cluster's "
                  f"{c_rate / s_rate:.2f}x is {100 * (c_rate / s_rate) / (c_serial / c_parallel):.0f} % of it")
    if not args.skip_builds:
        from workbench.design import PRESETS
        from workbench.pipeline import build_columns

        designs = [d.replace(layers=args.layers) for d in PRESETS.values()]
        walls, cpus = {}, {}
        for mode, kw in (("serial", {"serial": True}), ("cluster", {"workers": args.workers})):
            outs = [os.path.join(out, f"builds-{mode}", d.name) for d in designs]
            start = time.perf_counter()
            results = build_columns(designs, outs, progress=sys.stderr.isatty(), **kw)
            walls[mode] = time.perf_counter() - start
            cpus[mode] = sum(r.summary.get("cpu_time_s") or 0.0 for r in results)
        print(f"six builds at {args.layers} layers: serial {walls['serial']:.0f} s, {args.workers} workers "
              f"{walls['cluster']:.0f} s (cluster start-up included): {walls['serial'] / walls['cluster']:.2f}x")
        # CPU seconds of the builds over the wall time: the cores the machine actually gave them.
        print(f"  cores used: serial {cpus['serial'] / walls['serial']:.2f}, cluster "
              f"{cpus['cluster'] / walls['cluster']:.2f} (builds' CPU {cpus['serial']:.0f} s and {cpus['cluster']:.0f} s)")
        if args.ceiling:
            wall, cpu = build_ceiling(designs, os.path.join(out, "builds-processes"), args.workers)
            print(f"  the machine without Dask: {args.workers} plain processes {wall:.0f} s (builds' CPU {cpu:.0f} s): "
                  f"{walls['serial'] / wall:.2f}x; the cluster's {walls['serial'] / walls['cluster']:.2f}x is "
                  f"{100 * wall / walls['cluster']:.0f} % of it")
    print(f"load average {os.getloadavg()[0]:.1f} at the end")
    return 0


def _same(a, b) -> bool:
    import math

    from workbench.explore.stages import MEASUREMENTS

    def rows(r):
        return {row["key"]: {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()
                             if k not in MEASUREMENTS and k != "worker"} for row in r.rows()}

    return rows(a) == rows(b)


if __name__ == "__main__":
    raise SystemExit(main())

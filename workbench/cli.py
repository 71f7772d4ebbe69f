"""The ``workbench`` command: presets, design export, design checks, simulation, exploration.

Exit codes: 0 success; 1 the design check failed (``check``) or a brick could not be placed
(``simulate``); 2 bad input (a one-line message naming the parameter and its allowed range);
3 the simulation could not run (a one-line reason).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from workbench.design import PRESET_DESCRIPTIONS, PRESETS, ColumnDesign, generate_column, preset


class InputError(ValueError):
    """Bad command-line input."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, not usage + traceback-looking noise
        raise InputError(message)


def _parse_sets(pairs) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in pairs or ():
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise InputError(f"--set expects key=value, got {item!r}")
        out[key.strip()] = value
    return out


def _load_design(args) -> ColumnDesign:
    from workbench.io.design_json import read_design_json

    if args.design and args.preset:
        raise InputError("give a preset name or --design FILE.json, not both")
    if args.design:
        design = read_design_json(args.design)
    elif args.preset:
        if args.preset not in PRESETS:
            raise InputError(f"preset must be one of {', '.join(PRESETS)}, got {args.preset!r}")
        design = preset(args.preset)
    else:
        raise InputError(f"give a preset ({', '.join(PRESETS)}) or --design FILE.json")
    sets = _parse_sets(args.set)
    return design.with_overrides(sets) if sets else design


def _add_design_args(p):
    p.add_argument("preset", nargs="?", help=f"preset name: {', '.join(PRESETS)}")
    p.add_argument("--design", metavar="FILE.json", help="a design JSON file instead of a preset")
    p.add_argument(
        "--set", action="append", metavar="KEY=VALUE",
        help="override a parameter, e.g. --set layers=10 --set phi_deg=6 --set segments.0.bricks=3",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="workbench", description="Spiral brick column workbench.")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    sub.add_parser("presets", help="list the preset designs")

    p = sub.add_parser("design", help="generate a column and export brick poses, mesh and JSON")
    _add_design_args(p)
    p.add_argument("--out", required=True, metavar="poses.csv", help="brick-pose CSV to write")
    p.add_argument("--mesh", metavar="column.glb", help="also write the column mesh (.glb, .stl or .obj)")
    p.add_argument("--json", metavar="design.json", help="also write the design JSON")

    p = sub.add_parser("check", help="run the design checks and print the report")
    _add_design_args(p)
    p.add_argument("--density", type=float, default=1800.0, help="brick density in kg/m^3 (default 1800)")
    p.add_argument("--min-support", type=float, default=0.5, help="required support share in [0, 1]")
    p.add_argument("--json-report", action="store_true", help="print the summary as JSON")
    p = sub.add_parser("simulate", help="build the column in PyBullet and measure every brick")
    _add_design_args(p)
    p.add_argument("--seed", type=int, default=0, help="seeds the belt, the sensor noise and the estimator")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for poses.csv, as_built.csv, metrics.csv, "
                   "summary.json and dashboard.html")
    p.add_argument("--max-bricks", type=int, metavar="N", help="build only the first N bricks of the build order")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--gui", action="store_true", help="open the PyBullet GUI (needs a display)")
    _add_explore_parser(sub)
    return parser


def _add_explore_parser(sub):
    p = sub.add_parser("explore", help="evaluate a design space on Dask into a Parquet dataset")
    _add_design_args(p)
    p.add_argument("--study", metavar="FILE.toml", help="a study file (TOML or JSON) instead of BASE and --vary")
    p.add_argument("--vary", action="append", metavar="KEY=SPEC",
                   help="a varied parameter: KEY=START:STOP:COUNT (both ends included), KEY=a,b,c, or "
                        "KEY=START:STOP with --sample random|sobol")
    p.add_argument("--sample", choices=["grid", "random", "sobol"], help="how to visit the space (default grid)")
    p.add_argument("--samples", type=int, metavar="N", help="points for --sample random|sobol")
    p.add_argument("--seed", type=int, help="seed of the sampling and of the simulate stage (default 0)")
    p.add_argument("--constraint", action="append", metavar="EXPR", help="keep variants meeting it, e.g. 'height_m <= 2.5'")
    p.add_argument("--stages", help="comma-separated: geometry[,buildable][,simulate] (default geometry)")
    p.add_argument("--max-bricks", type=int, metavar="N", help="buildable and simulate: the first N bricks only")
    p.add_argument("--out", required=True, metavar="DIR", help="study folder: study.json and results/ (Parquet); "
                   "run the same command again to resume")
    p.add_argument("--scheduler", metavar="tcp://HOST:8786", help="an existing Dask scheduler "
                   "(default $DASK_SCHEDULER_ADDRESS, else a LocalCluster on this machine)")
    p.add_argument("--workers", type=int, metavar="N", help="LocalCluster worker processes (default: one per core)")
    p.add_argument("--serial", action="store_true", help="evaluate in this process, without Dask")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _cmd_simulate(args) -> int:
    design = _load_design(args)
    if args.max_bricks is not None and args.max_bricks < 1:
        raise InputError(f"--max-bricks must be an integer >= 1, got {args.max_bricks}")
    if Path(args.out).exists() and not Path(args.out).is_dir():
        raise InputError(f"--out must be a folder, {args.out!r} is a file")
    from workbench.pipeline import simulate_to_folder  # PyBullet loads only for this command

    result, _ = simulate_to_folder(generate_column(design), args.out, design.name, seed=args.seed,
                                   progress=not args.no_progress, max_bricks=args.max_bricks, gui=args.gui)
    s = result.summary
    med = {k: v.get("median") for k, v in s.get("metrics", {}).items()}

    def fmt(key, scale, unit):
        return "n/a" if med.get(key) is None else f"{scale * med[key]:.3g} {unit}"

    print(f"{design.name}: {s.get('placed', 0)}/{s.get('bricks', 0)} bricks placed, "
          f"real-time factor {s.get('real_time_factor', float('nan')):.1f}x")
    print(f"  median position error {fmt('position_error_m', 1e3, 'mm')}, yaw error {fmt('yaw_error_deg', 1, 'deg')}, "
          f"trajectory {fmt('trajectory_time_s', 1, 's')}, pose estimation {fmt('pose_estimation_time_s', 1e3, 'ms')}")
    report = result.preflight
    if report.ok:
        clearance = float(np.min(report.sweep.clearance_m, initial=np.inf))
        print(f"  pre-flight: every brick reachable, every approach clear (closest {1e3 * clearance:.1f} mm)"
              if np.isfinite(clearance) else "  pre-flight: every brick reachable, every approach clear")
    else:
        problems = report.lines()
        print(f"  pre-flight: {len(problems)} problem(s):")
        for line in problems:
            print(f"    {line}")
    for path in sorted(Path(args.out).glob("*")):
        if path.is_file() and not path.name.startswith("."):
            print(f"wrote {path}")
    if s.get("interrupted"):
        print(f"interrupted: {s.get('stopped', 0)} brick(s) not built (status 'stopped' in metrics.csv)", file=sys.stderr)
        return 130
    return 0 if s.get("failed", 0) == 0 else 1


def _cmd_presets(args) -> int:
    width = max(map(len, PRESETS))
    for name, design in PRESETS.items():
        n = len(generate_column(design.replace(layers=1)))
        print(f"{name:<{width}}  {design.family:<10}  {n:>2} bricks/layer  {PRESET_DESCRIPTIONS[name]}")
    return 0


def _cmd_design(args) -> int:
    from workbench.io.design_json import write_design_json
    from workbench.io.mesh import MESH_FORMATS, export_mesh
    from workbench.io.poses_csv import write_poses_csv

    design = _load_design(args)
    if args.mesh and Path(args.mesh).suffix.lower().lstrip(".") not in MESH_FORMATS:
        raise InputError(f"--mesh must end in one of {', '.join('.' + f for f in MESH_FORMATS)}, got {args.mesh!r}")
    column = generate_column(design)
    written = [write_poses_csv(args.out, column)]
    if args.mesh:
        written.append(export_mesh(column, args.mesh))
    if args.json:
        written.append(write_design_json(args.json, design))
    print(f"{design.name}: {len(column)} bricks in {design.layers} layers")
    for path in written:
        print(f"wrote {path}")
    return 0


def _cmd_check(args) -> int:
    from workbench.design.checks import check_column

    design = _load_design(args)
    report = check_column(generate_column(design), density_kg_m3=args.density, min_support=args.min_support)
    if args.json_report:
        print(json.dumps({"design": design.name, **report.summary(), "failures": list(report.failures)}, indent=2))
    else:
        print(f"{design.name} ({design.family})")
        print(report)
    return 0 if report.passed else 1


def _explore_study(args):
    from workbench.explore import Space, StageSettings, Study, parse_axis, parse_constraint, read_study_file

    if args.study:
        if args.preset or args.design or args.vary:
            raise InputError("give --study FILE or a base with --vary, not both")
        study = read_study_file(args.study)
        sets = _parse_sets(args.set)
        base = study.base.with_overrides(sets) if sets else study.base
        space, settings, stages = study.space, study.settings, study.stages
    else:
        base = _load_design(args)
        space, settings, stages = Space(), StageSettings(), ("geometry",)
    if args.samples is not None and args.samples < 1:
        raise InputError(f"--samples must be an integer >= 1, got {args.samples}")
    if args.max_bricks is not None and args.max_bricks < 1:
        raise InputError(f"--max-bricks must be an integer >= 1, got {args.max_bricks}")
    if args.seed is not None and args.seed < 0:
        raise InputError(f"--seed must be an integer >= 0, got {args.seed}")
    space = Space(
        axes=tuple(parse_axis(v) for v in args.vary) if args.vary else space.axes,
        sampling=args.sample or space.sampling,
        samples=args.samples if args.samples is not None else space.samples,
        seed=args.seed if args.seed is not None else space.seed,
        constraints=space.constraints + tuple(parse_constraint(c) for c in args.constraint or ()),
    )
    settings = StageSettings(density_kg_m3=settings.density_kg_m3, min_support=settings.min_support,
                             seed=args.seed if args.seed is not None else settings.seed,
                             max_bricks=args.max_bricks if args.max_bricks is not None else settings.max_bricks)
    name = study.name if args.study else ""
    return Study(base=base, space=space, stages=args.stages or stages, settings=settings, name=name)


def _cmd_explore(args) -> int:
    from collections import Counter

    from workbench.explore import load_study, run_study

    study = _explore_study(args)
    if Path(args.out).exists() and not Path(args.out).is_dir():
        raise InputError(f"--out must be a folder, {args.out!r} is a file")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be an integer >= 1, got {args.workers}")
    try:
        results = run_study(study, args.out, scheduler=args.scheduler, workers=args.workers, serial=args.serial,
                            progress=not args.no_progress)
    except KeyboardInterrupt:
        saved = len(load_study(args.out)) if Path(args.out).is_dir() else 0
        print(f"workbench: {saved} variants saved in {args.out}; run the same command to resume", file=sys.stderr)
        raise
    keys = {v.key for v in study.variants()}
    status = dict(zip(results.keys, results.column("status")))
    stages = dict(zip(results.keys, results.column("failed_stage")))
    done = sum(status.get(k) == "ok" for k in keys)
    failed = Counter(stages[k] for k in keys if status.get(k) == "failed")
    where = ", ".join(f"{stage} {n}" for stage, n in failed.most_common())
    print(f"{study.name or study.base.name}: {len(keys)} variants, {done} passed every stage "
          f"({','.join(study.stages)}), {sum(failed.values())} failed{f' ({where})' if where else ''}")
    print(f"wrote {Path(args.out) / 'results'} (Parquet, {len(results)} rows); "
          f"read it with workbench.explore.load_study({str(args.out)!r})")
    return 0


COMMANDS = {"presets": _cmd_presets, "design": _cmd_design, "check": _cmd_check, "simulate": _cmd_simulate,
            "explore": _cmd_explore}


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
        if not args.command:
            raise InputError(f"choose a command: {', '.join(COMMANDS)} (see workbench --help)")
        return COMMANDS[args.command](args)
    except (ValueError, OSError) as exc:  # DesignError, CsvFormatError, InputError are ValueErrors
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"workbench: error: {msg}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # the simulator could not set up or run the cell
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"workbench: error: simulation failed: {msg}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print("workbench: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

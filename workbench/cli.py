"""The ``workbench`` command: presets, design export, design checks, simulation, exploration.

Exit codes: 0 success; 1 the design check failed (``check``) or a brick could not be placed
(``simulate``); 2 bad input (a one-line message naming the parameter and its allowed range);
3 the simulation could not run (a one-line reason); 130 interrupted (SIGINT); 141 standard
output closed early (``| head``), quietly, as Unix tools do.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from workbench.cli_design import add_design_args, load_design
from workbench.cli_explore import add_explore_parser, cmd_explore
from workbench.cli_progress import SCOPE_WORDS, elapsed
from workbench.cli_robot import CannotRunError, InputError, add_robot_args, robot_cell
from workbench.design import PRESET_DESCRIPTIONS, PRESETS, generate_column
from workbench.io.run_folder import RUN_FILE_NAMES
from workbench.seeds import MAX_SEED
from workbench.io.atomic import (
    OutputPathError, OutputWriteError, atomic_files, file_identity, output_folder, output_target, probe_writable,
)

#: The exit codes of the module docstring.
EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_CANNOT_RUN, EXIT_INTERRUPTED, EXIT_CLOSED_PIPE = 0, 1, 2, 3, 130, 141


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, not usage + traceback-looking noise
        raise InputError(message)


def _mesh_help() -> str:
    from workbench.io.exports import EXPORT_FORMATS

    names = [f".{f.suffix} ({f.client})" if f.client else f".{f.suffix}" for f in EXPORT_FORMATS.values()]
    listed = names[0] if len(names) == 1 else f"{', '.join(names[:-1])} or {names[-1]}"
    return f"also write the column for 3D/CAD/BIM tools; the suffix picks the format: {listed}"


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="workbench", description="Spiral brick column workbench.")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    sub.add_parser("presets", help="list the preset designs")

    p = sub.add_parser("design", help="generate a column and export brick poses, mesh and JSON")
    add_design_args(p)
    p.add_argument("--out", required=True, metavar="poses.csv", help="brick-pose CSV to write")
    p.add_argument("--mesh", metavar="column.glb", help=_mesh_help())
    p.add_argument("--json", metavar="design.json", help="also write the design JSON")
    p.add_argument("--compas", metavar="assembly.json",
                   help="also write a COMPAS assembly (compas_assembly JSON: a block per brick, the contacts as "
                        "interfaces; compas_cra runs on it)")

    p = sub.add_parser("check", help="run the design checks and print the report")
    add_design_args(p)
    p.add_argument("--density", type=float, default=1800.0, help="brick density in kg/m^3 (default 1800)")
    p.add_argument("--min-support", type=float, default=0.5, help="required support share in [0, 1]")
    p.add_argument("--friction", type=float, default=0.6, metavar="MU",
                   help="Coulomb friction coefficient of the joints, in [0, 5] (default 0.6)")
    p.add_argument("--joint-tensile-mpa", type=float, default=0.0, metavar="X",
                   help="tensile strength of mortar joints in MPa, in [0, 100] (default 0: dry-stacked)")
    p.add_argument("--stability", default="auto", metavar="SCOPE",
                   help="auto (by size), full, states, column or screen (the centre-of-mass rule only, no verdict)")
    p.add_argument("--min-load-factor", type=float, default=0.1, metavar="G",
                   help="the verdict's margin: a column whose load factor is below G (a fraction of g, in [0, 10]; "
                        "default 0.1) stands, but only just, and fails the check")
    p.add_argument("--json-report", action="store_true", help="print the summary as JSON")
    p.add_argument("--no-progress", action="store_true", help="no line on the terminal while the analysis runs")

    p = sub.add_parser("suggest", help="what makes the design stand: its margin, the least mortar, its dry limits "
                                       "and the nearest standing variants")
    add_design_args(p)
    p.add_argument("--friction", type=float, default=0.6, metavar="MU",
                   help="Coulomb friction coefficient of the joints, in [0, 5] (default 0.6)")
    p.add_argument("--density", type=float, default=1800.0, help="brick density in kg/m^3 (default 1800)")
    p.add_argument("--min-load-factor", type=float, default=0.1, metavar="G",
                   help="the margin a variant must have, a fraction of g (default 0.1)")
    p.add_argument("--pin", action="append", metavar="KEY", help="a parameter the variants keep (repeatable)")
    p.add_argument("--variants", type=int, default=3, metavar="N", help="standing variants to find (default 3)")
    p.add_argument("--scheduler", metavar="tcp://HOST:8786",
                   help="search the variants on an existing Dask scheduler (default: a LocalCluster, one worker "
                        "process per core)")
    p.add_argument("--workers", type=int, metavar="N", help="LocalCluster worker processes (default: one per core)")
    p.add_argument("--no-progress", action="store_true", help="no line on the terminal while the work runs")
    p.add_argument("--serial", action="store_true", help="search in this process, without Dask")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p = sub.add_parser("simulate", help="build the column in PyBullet and measure every brick")
    add_design_args(p)
    p.add_argument("--seed", type=int, default=0,
                   help=f"seeds the belt, the sensor noise and the estimator; an integer in [0, {MAX_SEED}]")
    p.add_argument("--out", required=True, metavar="DIR", help=f"folder for the run: {', '.join(RUN_FILE_NAMES)}")
    p.add_argument("--max-bricks", type=int, metavar="N", help="build only the first N bricks of the build order")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--gui", action="store_true", help="open the PyBullet GUI (needs a display)")
    p.add_argument("--physics", choices=("mortar", "dry"), default="mortar",
                   help="mortar (default): finished layers fixed where they settled, as if their mortar had set; "
                        "dry: every brick dynamic, held by friction alone (collapses are recorded)")
    add_robot_args(p)
    add_explore_parser(sub)

    p = sub.add_parser("report", help="the design report: report.pdf and report.html, the drawings as DXF and SVG")
    add_design_args(p)
    p.add_argument("--out", required=True, metavar="DIR", help="folder for report.pdf, report.html, plan.dxf, "
                   "plan.svg and elevation.svg")
    p.add_argument("--friction", type=float, default=0.6, metavar="MU", help="Coulomb friction of the joints")
    for key, default, what in (("brick", 0.30, "a whole brick"), ("half-brick", 0.20, "a half brick"),
                               ("mortar-m2", 12.0, "a square metre of mortared bed joint")):
        p.add_argument(f"--cost-{key}", type=float, default=default, metavar="X", help=f"unit cost of {what}")
    p.add_argument("--currency", default="EUR", help="the unit costs' currency (default EUR)")
    p.add_argument("--no-robot", action="store_true", help="leave out the robot's planned build (no PyBullet)")
    return parser


def _shown(path) -> str:
    """A path as the terminal can print it: file names that are not valid UTF-8 arrive with
    surrogate escapes, which a strict UTF-8 stdout refuses."""
    return os.fspath(path).encode("utf-8", "backslashreplace").decode("utf-8")


def _check_outputs(outputs: dict[str, str | None]) -> None:
    """Every output path of a command, before any work: a regular file or nothing yet, in a
    folder that accepts new files, and no file named by two options (whatever the spelling)."""
    seen: dict = {}
    for option, path in outputs.items():
        if path is None:
            continue
        try:
            target = output_target(path)
            probe_writable(target.parent, path)
        except OutputPathError as exc:
            raise InputError(f"{option} {exc}") from None
        key = file_identity(target)
        if key in seen:
            raise InputError(f"{seen[key]} and {option} name the same file {path!r}; give each output its own file")
        seen[key] = option


def _check_run_folder(args) -> None:
    if args.max_bricks is not None and args.max_bricks < 1:
        raise InputError(f"--max-bricks must be an integer >= 1, got {args.max_bricks}")
    if not 0 <= args.seed <= MAX_SEED:
        raise InputError(f"--seed must be an integer in [0, {MAX_SEED}], got {args.seed}")
    try:
        output_folder(args.out, RUN_FILE_NAMES)
    except OutputPathError as exc:
        raise InputError(f"--out {exc}") from None
    # PyBullet's GUI needs an X display on Linux; without one it prints an X error and the run
    # dies after the set-up. macOS and Windows have no DISPLAY and need none.
    if args.gui and sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
        raise CannotRunError("--gui needs a display and DISPLAY is not set; run without --gui to build headless")


def _cmd_simulate(args) -> int:
    design = load_design(args)
    _check_run_folder(args)
    column = generate_column(design)  # a design that cannot be laid fails before PyBullet loads
    # PyBullet (and its banner) loads only now, once every argument has been checked.
    from dataclasses import replace

    from workbench.pipeline import simulate_to_folder

    cell = robot_cell(args)
    cell = replace(cell, task=replace(cell.task, freeze_below_layers=0 if args.physics == "mortar" else None))
    result, _ = simulate_to_folder(column, args.out, design.name, seed=args.seed, progress=not args.no_progress,
                                   max_bricks=args.max_bricks, gui=args.gui, cell=cell)
    s = result.summary
    med = {k: v.get("median") for k, v in s.get("metrics", {}).items()}

    def fmt(key, scale, unit):
        return "n/a" if med.get(key) is None else f"{scale * med[key]:.3g} {unit}"

    print(f"{design.name}: {s.get('placed', 0)}/{s.get('bricks', 0)} bricks placed, "
          f"real-time factor {s.get('real_time_factor', float('nan')):.1f}x")
    print(f"  median position error {fmt('position_error_m', 1e3, 'mm')}, yaw error {fmt('yaw_error_deg', 1, 'deg')}, "
          f"trajectory {fmt('trajectory_time_s', 1, 's')}, pose estimation {fmt('pose_estimation_time_s', 1e3, 'ms')}")
    print(f"  physics: {s['physics']['model']}")
    if s.get("collapse"):
        c = s["collapse"]
        print(f"  the column collapsed after brick {c['after_brick']} (layer {c['layer']}) at {c['time_s']:.1f} s")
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
            print(f"wrote {_shown(path)}")
    if s.get("interrupted"):
        print(f"interrupted: {s.get('stopped', 0)} brick(s) not built (status 'stopped' in metrics.csv)",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_OK if s.get("failed", 0) == 0 else EXIT_FAILED


def _cmd_presets(args) -> int:
    width = max(map(len, PRESETS))
    for name, design in PRESETS.items():
        n = len(generate_column(design.replace(layers=1)))
        print(f"{name:<{width}}  {design.family:<10}  {n:>2} bricks/layer  {PRESET_DESCRIPTIONS[name]}")
    return 0


def _cmd_design(args) -> int:
    from workbench.io.design_json import write_design_json
    from workbench.io.exports import EXPORT_FORMATS, ExportFormatError, export_format, export_mesh, suffix_list
    from workbench.io.poses_csv import write_poses_csv

    design = load_design(args)
    if args.mesh:
        try:
            export_format(args.mesh)
        except ExportFormatError:
            raise InputError(f"--mesh must end in one of {suffix_list()}, got {args.mesh!r}") from None
    outputs = {"--out": args.out, "--mesh": args.mesh, "--json": args.json, "--compas": args.compas}
    _check_outputs(outputs)
    column = generate_column(design)
    # All files or none: each is written to a temporary file, and all are renamed at the end.
    try:
        with atomic_files([p for p in outputs.values() if p is not None]):
            written = [write_poses_csv(args.out, column)]
            if args.mesh:
                written.append(export_mesh(column, args.mesh))
            if args.json:
                written.append(write_design_json(args.json, design))
            if args.compas:
                written.append(EXPORT_FORMATS["json"].write(column, args.compas))
    except OutputWriteError as exc:
        option = next((o for o, p in outputs.items() if p is not None and os.fspath(p) == exc.path), "output")
        raise InputError(f"{option}: {exc}") from None
    print(f"{design.name}: {len(column)} bricks in {design.layers} layers")
    for path in written:
        print(f"wrote {_shown(path)}")
    return EXIT_OK


def _cmd_check(args) -> int:
    from workbench.design.checks import check_column, stability_scope

    design = load_design(args)
    column = generate_column(design)
    scope, _ = stability_scope(args.stability, len(column))
    with elapsed(f"checking {len(column):,} bricks ({SCOPE_WORDS[scope]})", enabled=not args.no_progress):
        report = check_column(column, density_kg_m3=args.density, min_support=args.min_support, friction=args.friction,
                              joint_tensile_mpa=args.joint_tensile_mpa, stability=args.stability,
                              min_load_factor=args.min_load_factor)
    if args.json_report:
        print(json.dumps({"design": design.name, **report.summary(), "failures": list(report.failures)}, indent=2))
    else:
        print(f"{design.name} ({design.family})")
        print(report)
    return 0 if report.passed else 1


def _cmd_suggest(args) -> int:
    import contextlib

    from workbench.design.remedy import make_it_stand
    from workbench.explore import StageSettings
    from workbench.explore.standing import search_standing_variants, searchable

    design = load_design(args)
    searchable(design, args.pin or ())  # an unknown pin is refused before the analysis
    if args.variants < 1:
        raise InputError(f"--variants must be an integer >= 1, got {args.variants}")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be an integer >= 1, got {args.workers}")
    settings = StageSettings(density_kg_m3=args.density, friction=args.friction, min_load_factor=args.min_load_factor)
    remedy_args = dict(friction=args.friction, density_kg_m3=args.density, min_load_factor=args.min_load_factor)
    if not args.serial:
        from workbench.explore.engine import scheduler_address

        scheduler_address(args.scheduler)  # a malformed address is refused before the work
    with contextlib.ExitStack() as stack:
        cluster = None
        if not args.serial:
            # The cluster starts (seconds) while the remedy is worked out here; a design that
            # stands with its margin closes it unused.
            from concurrent.futures import ThreadPoolExecutor

            from workbench.explore.engine import dask_client

            starter = stack.enter_context(ThreadPoolExecutor(1))
            opened = dask_client(args.scheduler, args.workers, dashboard=False)
            cluster = starter.submit(opened.__enter__)
            stack.callback(lambda: cluster.exception() is None and opened.__exit__(None, None, None))
        with elapsed("working out what makes it stand", enabled=not args.no_progress):
            remedy = make_it_stand(design, **remedy_args)
        search = None  # a design that stands with its margin needs no variant
        if not remedy.stands or remedy.only_just:
            with elapsed("searching the designs near it", enabled=not args.no_progress):
                client = None if cluster is None else cluster.result()
                search = search_standing_variants(design, pinned=args.pin or (), want=args.variants,
                                                  settings=settings, client=client)
    stands = remedy.stands and not remedy.only_just
    if args.json:
        out = {**remedy.summary(), "stands": remedy.stands,
               "variants": [] if search is None else [v.summary() for v in search.variants],
               "variants_analysed": 0 if search is None else search.analysed,
               "searched": [] if search is None else list(search.searched)}
        print(json.dumps(out, indent=2))
    else:
        print(f"{design.name} ({design.family})")
        for line in remedy.sentences():
            print(f"  {line}")
        if search is None:
            print(f"  It stands with the margin asked for ({args.min_load_factor:g} g): no variant is needed.")
        elif search.variants:
            print(f"  Nearest designs that stand dry in every build state with a load factor of at least "
                  f"{args.min_load_factor:g} g ({search.analysed} analysed, changing {', '.join(search.searched)}):")
            for v in search.variants:
                changes = ", ".join(f"{k} {old} -> {new}" if isinstance(new, str) else f"{k} {old:g} -> {new:g}"
                                    for k, (old, new) in v.changes.items())
                print(f"    {changes}   (load factor {v.load_factor:.3f} g)")
        else:
            print(f"  No design near it stands dry with a load factor of at least {args.min_load_factor:g} g "
                  f"({search.analysed} analysed, changing {', '.join(search.searched) or 'nothing'}).")
    return 0 if stands else 1


def _cmd_report(args) -> int:
    from workbench.report import REPORT_FILES, UnitCosts, write_report

    design = load_design(args)
    costs = UnitCosts(args.cost_brick, args.cost_half_brick, args.cost_mortar_m2, args.currency)
    try:
        output_folder(args.out, REPORT_FILES)
    except OutputPathError as exc:
        raise InputError(f"--out {exc}") from None
    for path in write_report(design, args.out, costs, friction=args.friction, robot=not args.no_robot).values():
        print(f"wrote {_shown(path)}")
    return EXIT_OK


COMMANDS = {"presets": _cmd_presets, "design": _cmd_design, "check": _cmd_check, "suggest": _cmd_suggest,
            "simulate": _cmd_simulate, "explore": cmd_explore, "report": _cmd_report}


def _first_line(exc: BaseException) -> str:
    return str(exc).splitlines()[0] if str(exc).strip() else type(exc).__name__


def _quiet_stdout() -> None:
    """After a closed pipe: point stdout at /dev/null so the interpreter's final flush of what
    is still buffered does not print "Exception ignored ... BrokenPipeError" on the way out."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # a replaced sys.stdout (pytest, a notebook) has no fd
        pass


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
        if not args.command:
            raise InputError(f"choose a command: {', '.join(COMMANDS)} (see workbench --help)")
        code = COMMANDS[args.command](args)
        sys.stdout.flush()  # a closed pipe shows here, inside the try, not at exit
        return code
    except BrokenPipeError:  # `workbench check --json-report | head -2`: the reader has gone
        _quiet_stdout()
        return EXIT_CLOSED_PIPE
    except (ValueError, OSError) as exc:  # DesignError, CsvFormatError, InputError are ValueErrors
        print(f"workbench: error: {_first_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except CannotRunError as exc:
        print(f"workbench: error: simulation cannot run: {_first_line(exc)}", file=sys.stderr)
        return EXIT_CANNOT_RUN
    except MemoryError:
        print("workbench: error: not enough memory for this design; lower layers or the bricks per layer",
              file=sys.stderr)
        return EXIT_CANNOT_RUN
    except RuntimeError as exc:  # the simulator could not set up or run the cell
        print(f"workbench: error: simulation failed: {_first_line(exc)}", file=sys.stderr)
        return EXIT_CANNOT_RUN
    except KeyboardInterrupt:
        print("workbench: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())

"""``workbench explore``: a design space evaluated on Dask into a Parquet dataset."""

from __future__ import annotations

import sys
from pathlib import Path

from workbench.cli_design import add_design_args, load_design, parse_sets
from workbench.cli_robot import InputError, robot_words
from workbench.io.atomic import OutputPathError, output_folder
from workbench.seeds import MAX_SEED
from workbench.sim.arms import ARMS, DEFAULT_ARM


def add_explore_parser(sub) -> None:
    """The ``explore`` command's arguments."""
    p = sub.add_parser("explore", help="evaluate a design space on Dask into a Parquet dataset")
    add_design_args(p)
    p.add_argument("--study", metavar="FILE.toml", help="a study file (TOML or JSON) instead of BASE and --vary")
    p.add_argument("--vary", action="append", metavar="KEY=SPEC",
                   help="a varied parameter: KEY=START:STOP:COUNT (both ends included), KEY=a,b,c, or "
                        "KEY=START:STOP with --sample random|sobol")
    p.add_argument("--sample", choices=["grid", "random", "sobol"], help="how to visit the space (default grid)")
    p.add_argument("--samples", type=int, metavar="N", help="points for --sample random|sobol")
    p.add_argument("--seed", type=int, help="seed of the sampling and of the simulate stage (default 0)")
    p.add_argument("--constraint", action="append", metavar="EXPR",
                   help="keep variants meeting it, e.g. 'height_m <= 2.5'")
    p.add_argument("--stages", help="comma-separated: geometry[,buildable][,simulate] (default geometry)")
    p.add_argument("--max-bricks", type=int, metavar="N", help="buildable and simulate: the first N bricks only")
    p.add_argument("--robot", choices=sorted(ARMS), help=f"buildable and simulate: the arm and its own hand, "
                                                        f"{robot_words()} (default {DEFAULT_ARM}, or the study file's)")
    p.add_argument("--stability", metavar="SCOPE", help="geometry: the equilibrium analysis' scope (auto, full, "
                   "states, column; screen: the centre-of-mass rule alone, a fast first pass)")
    p.add_argument("--out", required=True, metavar="DIR", help="study folder: study.json and results/ (Parquet); "
                   "run the same command again to resume")
    p.add_argument("--scheduler", metavar="tcp://HOST:8786", help="an existing Dask scheduler "
                   "(default $DASK_SCHEDULER_ADDRESS, else a LocalCluster on this machine)")
    p.add_argument("--workers", type=int, metavar="N", help="LocalCluster worker processes (default: one per core)")
    p.add_argument("--serial", action="store_true", help="evaluate in this process, without Dask")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _explore_study(args):
    from workbench.explore import Space, StageSettings, Study, parse_axis, parse_constraint, read_study_file

    if args.study:
        if args.preset or args.design or args.vary:
            raise InputError("give --study FILE or a base with --vary, not both")
        study = read_study_file(args.study)
        sets = parse_sets(args.set)
        base = study.base.with_overrides(sets) if sets else study.base
        space, settings, stages = study.space, study.settings, study.stages
    else:
        base = load_design(args)
        space, settings, stages = Space(), StageSettings(), ("geometry",)
    if args.samples is not None and args.samples < 1:
        raise InputError(f"--samples must be an integer >= 1, got {args.samples}")
    if args.max_bricks is not None and args.max_bricks < 1:
        raise InputError(f"--max-bricks must be an integer >= 1, got {args.max_bricks}")
    if args.seed is not None and not 0 <= args.seed <= MAX_SEED:
        raise InputError(f"--seed must be an integer in [0, {MAX_SEED}], got {args.seed}")
    if args.stages is not None and not args.stages.strip(" ,"):
        raise InputError("--stages must name at least one stage: geometry[,buildable][,simulate]")
    space = Space(
        axes=tuple(parse_axis(v) for v in args.vary) if args.vary else space.axes,
        sampling=args.sample or space.sampling,
        samples=args.samples if args.samples is not None else space.samples,
        seed=args.seed if args.seed is not None else space.seed,
        constraints=space.constraints + tuple(parse_constraint(c) for c in args.constraint or ()),
    )
    settings = StageSettings(density_kg_m3=settings.density_kg_m3, min_support=settings.min_support,
                             seed=args.seed if args.seed is not None else settings.seed,
                             max_bricks=args.max_bricks if args.max_bricks is not None else settings.max_bricks,
                             stability=args.stability or settings.stability, friction=settings.friction,
                             min_load_factor=settings.min_load_factor, robot=args.robot or settings.robot)
    name = study.name if args.study else ""
    return Study(base=base, space=space, stages=args.stages or stages, settings=settings, name=name)


def cmd_explore(args) -> int:
    from collections import Counter

    from workbench.explore import load_study, run_study

    study = _explore_study(args)
    if not args.out.strip():  # Path("") is the current folder
        raise InputError("--out must name the study's folder, got ''")
    if Path(args.out).exists() and not Path(args.out).is_dir():
        raise InputError(f"--out must be a folder, {args.out!r} is a file")
    try:
        output_folder(args.out)  # it accepts new files (a read-only mount, /proc, no rights: refused now)
    except OutputPathError as exc:
        raise InputError(f"--out {exc}") from None
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be an integer >= 1, got {args.workers}")
    if not args.serial:
        from workbench.explore.engine import scheduler_address

        scheduler_address(args.scheduler)  # a malformed address is refused before the folder is made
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

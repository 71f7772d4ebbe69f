"""The design a command works on: a preset or a design file, with ``--set key=value`` changes."""

from __future__ import annotations

from workbench.cli_robot import InputError
from workbench.design import PRESETS, ColumnDesign, preset


def parse_sets(pairs) -> dict[str, str]:
    """``--set`` items (``key=value`` strings) as {key: value}; a bad one names itself."""
    out: dict[str, str] = {}
    for item in pairs or ():
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise InputError(f"--set expects key=value, got {item!r}")
        out[key.strip()] = value
    return out


def load_design(args) -> ColumnDesign:
    """The design of a command's ``preset`` or ``--design`` file, with its ``--set`` changes."""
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
    sets = parse_sets(args.set)
    return design.with_overrides(sets) if sets else design


def add_design_args(p) -> None:
    """A preset name or ``--design FILE.json``, and ``--set KEY=VALUE`` (repeatable)."""
    p.add_argument("preset", nargs="?", help=f"preset name: {', '.join(PRESETS)}")
    p.add_argument("--design", metavar="FILE.json", help="a design JSON file instead of a preset")
    p.add_argument(
        "--set", action="append", metavar="KEY=VALUE",
        help="override a parameter, e.g. --set layers=10 --set phi_deg=6 --set segments.0.bricks=3",
    )

"""A study: a base design, a parameter space, the stages to run; its file form (TOML or JSON)
and its results read back from the output folder.

A study file::

    name = "square, phi and layers"
    base = "square"                  # a preset; or design = "design.json" (next to this file)
    stages = ["geometry", "buildable"]
    sampling = "grid"                # or "random" / "sobol" with samples = N and seed = S
    constraints = ["height_m <= 2.5"]

    [set]                            # fixed overrides of the base, as --set
    gap_m = 0.012

    [vary]                           # as --vary: "START:STOP:COUNT", "a,b,c" or a list
    phi_deg = "0:12:25"
    layers = "10:40:7"

    [settings]                       # the stages' settings (stages.StageSettings)
    seed = 0

The output folder holds ``study.json`` (the study with its base written out in full, so it
reads back without the preset table) and ``results/`` (the Parquet dataset, ``store.py``).
"""

from __future__ import annotations

import json
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from workbench.design import PRESETS, ColumnDesign, DesignError, preset
from workbench.design.errors import check_path, check_type
from workbench.explore.space import Space
from workbench.explore.stages import StageSettings, check_stages
from workbench.explore.store import COLUMNS, ResultStore
from workbench.explore.variants import Variant, space_variants

STUDY_FILE = "study.json"
_STUDY_KEYS = {"name", "base", "design", "set", "stages", "vary", "sampling", "samples", "seed", "constraints",
               "settings"}


@dataclass(frozen=True)
class Study:
    """base: the design every variant starts from; space: what varies; stages: what each
    variant goes through (``stages.STAGES``, geometry first); settings: the stages' settings."""

    base: ColumnDesign
    space: Space = field(default_factory=Space)
    stages: tuple[str, ...] = ("geometry",)
    settings: StageSettings = field(default_factory=StageSettings)
    name: str = ""

    def __post_init__(self) -> None:
        check_type("base", self.base, ColumnDesign, "a ColumnDesign, e.g. preset('square')")
        check_type("space", self.space, Space, "a Space, e.g. Space((parse_axis('phi_deg=0:12:7'),))")
        check_type("settings", self.settings, StageSettings, "a StageSettings")
        check_type("name", self.name, str, "text")
        object.__setattr__(self, "stages", check_stages(self.stages))

    def variants(self) -> list[Variant]:
        return space_variants(self.base, self.space)

    def to_dict(self) -> dict:
        return {"name": self.name, "base": self.base.to_dict(), "stages": list(self.stages),
                **self.space.to_dict(), "settings": self.settings.to_dict()}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], root: Path | None = None) -> "Study":
        """From a study file's content; ``root``: where a ``design`` path is relative to."""
        if not isinstance(d, Mapping):
            raise DesignError("a study must be a table (TOML) or an object (JSON)")
        unknown = sorted(set(d) - _STUDY_KEYS)
        if unknown:
            raise DesignError(f"study: unknown key {unknown[0]!r}; allowed: {', '.join(sorted(_STUDY_KEYS))}")
        _check_plain(d, "study")
        for key, kinds, words in _STUDY_TYPES:
            if key in d and not isinstance(d[key], kinds):
                raise DesignError(f"study: {key} must be {words}, got {_shown(d[key])}")
        base = _base(d, root)
        sets = d.get("set", {})
        if not isinstance(sets, Mapping):
            raise DesignError("study: set must be a table of parameter = value")
        if sets:
            base = base.with_overrides(dict(sets))
        space = Space.from_dict({k: d[k] for k in ("vary", "sampling", "samples", "seed", "constraints") if k in d})
        return cls(base=base, space=space, stages=tuple(_stage_list(d.get("stages", ["geometry"]))),
                   settings=StageSettings.from_dict(d.get("settings", {})), name=str(d.get("name", "")))


#: What each key of a study file holds: (key, the types it may have, in words).
_STUDY_TYPES = (
    ("name", str, "text"),
    ("base", (str, Mapping), "a preset name or a design table"),
    ("design", str, "the path of a design file"),
    ("set", Mapping, "a table of parameter = value"),
    ("stages", (str, list), "a list of stage names or a comma-separated string"),
    ("vary", (Mapping, list), "a table of parameter = range or list (or a list of KEY=SPEC strings)"),
    ("sampling", str, "text (grid, random or sobol)"),
    ("constraints", (str, list), "a list of constraint expressions"),
    ("settings", Mapping, "a table of the stages' settings"),
)
#: Tables and lists deeper than this in a study file are refused (a study is three levels deep).
MAX_STUDY_DEPTH = 16


def _shown(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _check_plain(value, where: str, depth: int = 0) -> None:
    """DesignError, naming where, for anything in a study file that is not text, a number, a
    flag, null, a list or a table (TOML dates and times), or nesting past MAX_STUDY_DEPTH."""
    if depth > MAX_STUDY_DEPTH:
        raise DesignError(f"{where} is nested more than {MAX_STUDY_DEPTH} levels deep (a study is three levels deep)")
    if isinstance(value, Mapping):
        for key, item in value.items():
            _check_plain(item, f"{where}.{key}", depth + 1)
    elif isinstance(value, list):
        for i, item in enumerate(value):
            _check_plain(item, f"{where}[{i}]", depth + 1)
    elif not (value is None or isinstance(value, (str, int, float, bool))):  # None: JSON's null
        raise DesignError(f"{where} must be a number, text, a list or a table, got a {type(value).__name__} "
                          f"({str(value)[:60]})")


def _stage_list(value) -> list[str]:
    if isinstance(value, str):
        return [s.strip() for s in value.split(",")]
    bad = next((s for s in value if not isinstance(s, str)), None)
    if bad is not None:
        raise DesignError(f"study: stages must name stages (geometry, buildable, simulate), got {_shown(bad)}")
    return list(value)


def _base(d: Mapping, root: Path | None) -> ColumnDesign:
    from workbench.io.design_json import read_design_json

    if "base" in d and "design" in d:
        raise DesignError("study: give base (a preset or a design table) or design (a file), not both")
    if "design" in d:
        path = Path(d["design"])
        return read_design_json(path if path.is_absolute() or root is None else root / path)
    base = d.get("base")
    if isinstance(base, str):
        if base not in PRESETS:
            raise DesignError(f"study: base must be one of {', '.join(PRESETS)} (or a design table), got {base!r}")
        return preset(base)
    if isinstance(base, Mapping):
        return ColumnDesign.from_dict(base)
    raise DesignError(f"study: base is required: a preset ({', '.join(PRESETS)}) or a design table")


def read_study_file(path) -> Study:
    """A study from a ``.toml`` or ``.json`` file."""
    from workbench.io.input_file import read_input_text

    path = Path(path)
    text = read_input_text(path, "study file", "a UTF-8 TOML or JSON study")
    kind = "JSON" if path.suffix.lower() == ".json" else "TOML"
    try:
        data = json.loads(text) if kind == "JSON" else tomllib.loads(text)
    except RecursionError:
        raise DesignError(f"{path.name}: nested too deeply to read (a study is three levels deep)") from None
    except ValueError as exc:  # a decode error, or an integer past Python's digit limit
        reason = str(exc).splitlines()[0]
        if "integer string conversion" in reason:
            reason = f"it holds an integer of more than {sys.get_int_max_str_digits()} digits"
        raise DesignError(f"{path.name}: not valid {kind}: {reason}") from None
    try:
        return Study.from_dict(data, root=path.parent)
    except DesignError as exc:
        raise DesignError(f"{path.name}: {exc}") from None


# ----- results ----------------------------------------------------------------------------------
@dataclass
class StudyResults:
    """A study's rows read back (``load_study``): ``table`` is a ``pyarrow.Table`` with the
    columns of ``store.COLUMNS``, one row per variant."""

    study: Study | None
    table: Any
    out_dir: Path

    def __len__(self) -> int:
        return self.table.num_rows

    @property
    def keys(self) -> list[str]:
        return self.table.column("key").to_pylist()

    def column(self, name: str) -> np.ndarray:
        """A column as numpy: float (NaN where missing) for numbers and flags, else objects.
        ``segments.N.field`` and other parameters without a column are read from the designs."""
        if name not in self.table.column_names and name.split(".")[0] not in _design_keys():
            raise DesignError(f"results have no column {name!r}; columns: {', '.join(self.table.column_names)} "
                              "(and any design parameter, segments.N.field)")
        if name not in self.table.column_names:
            return np.array([_path_value(json.loads(t), name) for t in self.table.column("design_json").to_pylist()],
                            dtype=object)
        values = self.table.column(name).to_pylist()
        if COLUMNS.get(name) in ("f", "i", "b"):
            return np.array([np.nan if v is None else float(v) for v in values], dtype=float)
        return np.array(values, dtype=object)

    def design(self, key: str) -> ColumnDesign:
        keys = self.keys
        if key not in keys:
            raise DesignError(f"variant must be one of the study's {len(keys)} keys, got {key!r}")
        return ColumnDesign.from_json(self.table.column("design_json")[keys.index(key)].as_py())

    def counts(self) -> dict[str, int]:
        status = self.column("status")
        return {"variants": len(self), "done": int(np.sum(status == "ok")), "failed": int(np.sum(status == "failed"))}

    def rows(self) -> list[dict]:
        return self.table.to_pylist()


def _design_keys() -> set[str]:
    from workbench.design import design_parameters

    return {"family", "name", *(p.name for p in design_parameters())}


def _path_value(design: dict, key: str):
    value: Any = design
    for part in key.split("."):
        value = value[int(part)] if isinstance(value, list) else value.get(part)
    if value is None and "." not in key:  # a parameter written only when it is not its default (bond)
        from workbench.design import design_parameters

        value = next((p.default for p in design_parameters() if p.name == key and not p.written_when_default), None)
    return value


def write_study(out_dir, study: Study) -> Path:
    from workbench.io.atomic import atomic_write

    Path(out_dir).mkdir(parents=True, exist_ok=True)
    return atomic_write(Path(out_dir) / STUDY_FILE, study.to_json() + "\n")


def read_saved_study(out_dir) -> Study | None:
    path = Path(out_dir) / STUDY_FILE
    return read_study_file(path) if path.exists() else None


def load_study(out_dir) -> StudyResults:
    """A study's results from its output folder, without recomputing anything."""
    check_path("out_dir", out_dir, "the path of a study folder")
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise DesignError(f"study folder {str(out_dir)!r} does not exist")
    return StudyResults(read_saved_study(out_dir), ResultStore(out_dir).read(), out_dir)

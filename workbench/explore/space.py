"""Parameter spaces over the ``--set`` keys: grids, lists, seeded random and Sobol samples, and
constraints that keep only the variants a study wants.

An axis is written as on the command line: ``KEY=START:STOP:COUNT`` (a grid, both ends
included), ``KEY=START:STOP`` (a range to sample), ``KEY=a,b,c`` (a list). Keys are the design's
parameter names (``layers``, ``phi_deg``, ... and ``segments.N.field``); integer parameters
get integer values. Constraints are comparisons of parameters, numbers and a few derived sizes
(``height_m <= 2.5``, ``0.5 <= height_m <= 2.5``, ``bricks < 400``), parsed by a small grammar
(never ``eval``: a study file is data from anywhere).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import re
import warnings
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from workbench.design import ColumnDesign, DesignError, Segment, design_parameters
from workbench.design.column import courses
from workbench.design.errors import check_type
from workbench.seeds import MAX_SEED

SAMPLINGS = ("grid", "random", "sobol")
MAX_VARIANTS = 1_000_000

_SEGMENT_TYPES = {f.name: f.type for f in dataclasses.fields(Segment)}
#: Sizes a constraint may use besides the numeric design parameters (cheap: from layer 0 only).
DERIVED = ("height_m", "bricks", "bricks_per_layer")


class SpaceError(DesignError):
    """A parameter space or a constraint that cannot be read (a ValueError: CLI exit 2)."""


def _field_type(key: str) -> str:
    if key.startswith("segments."):
        parts = key.split(".")
        if len(parts) != 3 or not parts[1].isdigit() or parts[2] not in _SEGMENT_TYPES:
            raise SpaceError(f"{key}: segment keys are written segments.N.field with field one of "
                             f"{', '.join(_SEGMENT_TYPES)}")
        return _SEGMENT_TYPES[parts[2]]
    kinds = _design_kinds()
    if key not in kinds:
        raise SpaceError(f"--vary key must be a design parameter ({', '.join(kinds)} or "
                         f"segments.N.field), got {key!r}")
    return kinds[key]


def _number(key: str, text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise SpaceError(f"{key}: {what} must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise SpaceError(f"{key}: {what} must be a finite number, got {text!r}")
    return value


def _numbers_in(values):
    """Every float in ``values`` (and every text that reads as one), lists within them included
    (a pair, a list of numbers)."""
    for v in values:
        if isinstance(v, float):
            yield v
        elif isinstance(v, str):  # "nan" and "inf" are not JSON: they arrive as text
            try:
                yield float(v)
            except ValueError:
                pass
        elif isinstance(v, (list, tuple)):
            yield from _numbers_in(v)


def _list_value(text: str) -> Any:
    text = text.strip()
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


@dataclass(frozen=True)
class Axis:
    """One varied parameter: a grid (``start``, ``stop``, ``count``), a range to sample
    (``start``, ``stop``, count None) or a list of ``values``."""

    key: str
    start: float | None = None
    stop: float | None = None
    count: int | None = None
    values: tuple = ()

    def __post_init__(self) -> None:
        kind = _field_type(self.key)
        if self.values:
            if self.start is not None or self.stop is not None:
                raise SpaceError(f"{self.key}: give a list or a range, not both")
            bad = next((v for v in _numbers_in(self.values) if not math.isfinite(v)), None)
            if bad is not None:  # NaN, inf, or a literal past the float range (1e400)
                raise SpaceError(f"{self.key}: values must be finite numbers, got {bad!r}")
            return
        if self.start is None or self.stop is None:
            raise SpaceError(f"{self.key}: give START:STOP[:COUNT] or a list a,b,c")
        if kind not in ("int", "float"):
            raise SpaceError(f"{self.key}: a range needs a numeric parameter; give a list for a parameter of kind {kind!r}")
        if self.count is not None:
            if not 1 <= self.count <= MAX_VARIANTS:
                raise SpaceError(f"{self.key}: COUNT must be an integer in [1, {MAX_VARIANTS}], got {self.count}")
            if self.count == 1 and self.start != self.stop:
                raise SpaceError(f"{self.key}: COUNT 1 needs START == STOP (both ends are included)")
            if self.is_int:
                grid = np.linspace(self.start, self.stop, self.count)
                if not np.allclose(grid, np.round(grid), atol=1e-9):
                    raise SpaceError(f"{self.key} is an integer: {self.start:g}:{self.stop:g}:{self.count} "
                                     f"gives fractions; choose COUNT so that (STOP-START)/(COUNT-1) is whole")

    @property
    def is_int(self) -> bool:
        return _field_type(self.key) == "int"

    @property
    def is_range(self) -> bool:
        return not self.values

    def grid(self) -> list:
        """The axis's values for a grid study."""
        if self.values:
            return list(self.values)
        if self.count is None:
            raise SpaceError(f"{self.key}: a grid needs KEY=START:STOP:COUNT (or a list); "
                             f"START:STOP alone is for --sample random|sobol")
        grid = np.linspace(self.start, self.stop, self.count)
        return [int(round(v)) for v in grid] if self.is_int else [float(v) for v in grid]

    def from_unit(self, u: np.ndarray) -> list:
        """Map samples ``u`` in [0, 1) onto the axis: a range uniformly (integers each with
        the same chance), a list by index."""
        if self.values:
            idx = np.minimum((u * len(self.values)).astype(int), len(self.values) - 1)
            return [self.values[i] for i in idx]
        if self.count is not None:
            raise SpaceError(f"{self.key}: sampled axes are KEY=START:STOP (no COUNT) or lists")
        lo, hi = sorted((self.start, self.stop))
        if self.is_int:
            lo_i, hi_i = math.ceil(lo), math.floor(hi)
            return [int(v) for v in np.minimum(lo_i + np.floor(u * (hi_i - lo_i + 1)), hi_i)]
        return [float(v) for v in lo + u * (hi - lo)]

    def spec(self) -> str:
        """The axis as written on the command line (what ``parse_axis`` reads back)."""
        if self.values:
            return f"{self.key}=" + ",".join(v if isinstance(v, str) else json.dumps(v) for v in self.values)
        tail = "" if self.count is None else f":{self.count}"
        return f"{self.key}={self.start:.17g}:{self.stop:.17g}{tail}"


def parse_axis(text: str) -> Axis:
    """``KEY=START:STOP:COUNT``, ``KEY=START:STOP`` or ``KEY=a,b,c``."""
    key, sep, rest = str(text).partition("=")
    key = key.strip()
    if not sep or not key or not rest.strip():
        raise SpaceError(f"--vary expects KEY=START:STOP:COUNT or KEY=a,b,c, got {text!r}")
    return axis_from_value(key, rest.strip())


def axis_from_value(key: str, value: Any) -> Axis:
    """An axis from a study file's value: a ``"START:STOP[:COUNT]"`` or ``"a,b,c"`` string, a
    list, or a table ``{start, stop, count}``."""
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - {"start", "stop", "count", "values"})
        if unknown:
            raise SpaceError(f"{key}: unknown key {unknown[0]!r}; allowed: start, stop, count, values")
        if "values" in value:
            return axis_from_value(key, list(value["values"]))
        count = value.get("count")
        return Axis(key, _number(key, str(value.get("start")), "start"), _number(key, str(value.get("stop")), "stop"),
                    None if count is None else _count(key, str(count)))
    if isinstance(value, (list, tuple)):
        if not value:
            raise SpaceError(f"{key}: the list of values is empty")
        return Axis(key, values=tuple(value))
    if isinstance(value, bool) or isinstance(value, (int, float)):
        return Axis(key, values=(value,))
    text = str(value).strip()
    if ":" in text:
        parts = text.split(":")
        if len(parts) not in (2, 3):
            raise SpaceError(f"{key}: a range is START:STOP:COUNT (or START:STOP to sample), got {text!r}")
        start, stop = _number(key, parts[0], "START"), _number(key, parts[1], "STOP")
        return Axis(key, start, stop, _count(key, parts[2]) if len(parts) == 3 else None)
    return Axis(key, values=tuple(_list_value(p) for p in text.split(",")))


def _count(key: str, text: str) -> int:
    try:
        return int(text, 10)
    except ValueError:
        raise SpaceError(f"{key}: COUNT must be an integer in [1, {MAX_VARIANTS}], got {text!r}") from None


# ----- constraints ------------------------------------------------------------------------------
_OPS = {"<=": np.less_equal, "<": np.less, ">=": np.greater_equal, ">": np.greater, "==": np.equal, "!=": np.not_equal}
_TOKEN = re.compile(r"\s*(?:(<=|>=|==|!=|<|>)|([A-Za-z_][A-Za-z0-9_]*)|([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?))")


@dataclass(frozen=True)
class Constraint:
    """A chain of comparisons, ``a OP b [OP c ...]``, each term a name or a number."""

    text: str
    terms: tuple
    ops: tuple

    def names(self) -> tuple[str, ...]:
        return tuple(t for t in self.terms if isinstance(t, str))

    def holds(self, values: Mapping[str, float]) -> bool:
        def val(t):
            if isinstance(t, str) and t not in values:  # a parameter of another family
                raise SpaceError(f"constraint {self.text!r}: the design has no {t}")
            return float(values[t]) if isinstance(t, str) else t

        return all(bool(_OPS[op](val(a), val(b))) for a, b, op in zip(self.terms, self.terms[1:], self.ops))


def _design_kinds() -> dict[str, str]:
    """Each design parameter's kind (design/parameters.py), the registered families' included."""
    return {"family": "str", "name": "str", **{p.name: p.kind for p in design_parameters()}}


def _numeric_names() -> tuple[str, ...]:
    return tuple(k for k, t in _design_kinds().items() if t in ("int", "float")) + DERIVED


def parse_constraint(text: str) -> Constraint:
    """Read ``height_m <= 2.5`` or ``0.5 <= height_m <= 2.5``; names are numeric design
    parameters or the derived ``height_m``, ``bricks``, ``bricks_per_layer``."""
    src = str(text)
    pos, terms, ops = 0, [], []
    while pos < len(src):
        if not src[pos:].strip():
            break
        m = _TOKEN.match(src, pos)
        if not m:
            raise SpaceError(f"constraint {src!r}: cannot read {src[pos:].strip()!r}; write e.g. height_m <= 2.5")
        op, name, num = m.groups()
        expect_term = len(terms) == len(ops)
        if (op is not None) == expect_term:
            raise SpaceError(f"constraint {src!r}: write NAME OP NUMBER (OP one of {', '.join(_OPS)})")
        if op is not None:
            ops.append(op)
        elif name is not None:
            if name not in _numeric_names():
                raise SpaceError(f"constraint {src!r}: {name!r} is not one of {', '.join(_numeric_names())}")
            terms.append(name)
        else:
            terms.append(float(num))
        pos = m.end()
    if len(terms) < 2 or len(terms) != len(ops) + 1 or not any(isinstance(t, str) for t in terms):
        raise SpaceError(f"constraint {src!r}: write NAME OP NUMBER (OP one of {', '.join(_OPS)})")
    return Constraint(src.strip(), tuple(terms), tuple(ops))


def constraint_values(design: ColumnDesign) -> dict[str, float]:
    """What a constraint can name, for one design: its numeric parameters and derived sizes."""
    held = {**dict(design.shared_values()), **dict(design.family_values)}
    values = {k: float(held[k]) for k, t in _design_kinds().items() if t in ("int", "float") and k in held}
    counts = [len(yaw) for _, yaw, _ in courses(design)]  # a running bond's odd courses may hold fewer
    full, rest = divmod(design.layers, len(counts))
    bricks = full * sum(counts) + sum(counts[:rest])
    values.update(height_m=design.layers * design.brick_height_m, bricks=float(bricks),
                  bricks_per_layer=float(counts[0]))
    return values


# ----- the space --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Space:
    """Axes, how to visit them, and the constraints a variant must meet.

    sampling: "grid" (every combination, in axis order) or "random" / "sobol" (``samples``
    points, seeded by ``seed``; Sobol scrambled).
    """

    axes: tuple[Axis, ...] = ()
    sampling: str = "grid"
    samples: int = 0
    seed: int = 0
    constraints: tuple[Constraint, ...] = ()

    def __post_init__(self) -> None:
        check_type("axes", self.axes, tuple, "a tuple of Axis, e.g. (parse_axis('phi_deg=0:12:7'),)")
        for axis in self.axes:
            check_type("axes[i]", axis, Axis, "an Axis, e.g. parse_axis('phi_deg=0:12:7')")
        check_type("constraints", self.constraints, tuple, "a tuple of Constraint, e.g. (parse_constraint('height_m <= 2'),)")
        for constraint in self.constraints:
            check_type("constraints[i]", constraint, Constraint, "a Constraint, e.g. parse_constraint('height_m <= 2')")
        if isinstance(self.samples, bool) or not isinstance(self.samples, int):
            raise SpaceError(f"samples must be an integer, got {self.samples!r}")
        if self.sampling not in SAMPLINGS:
            raise SpaceError(f"sampling must be one of {', '.join(SAMPLINGS)}, got {self.sampling!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed <= MAX_SEED:
            raise SpaceError(f"seed must be an integer in [0, {MAX_SEED}], got {self.seed!r}")
        keys = [a.key for a in self.axes]
        dup = sorted({k for k in keys if keys.count(k) > 1})
        if dup:
            raise SpaceError(f"--vary {dup[0]} is given twice")
        if self.sampling != "grid" and not 1 <= self.samples <= MAX_VARIANTS:
            raise SpaceError(f"samples must be an integer in [1, {MAX_VARIANTS}] for {self.sampling} sampling, "
                             f"got {self.samples}")
        if self.sampling == "grid" and self.size() > MAX_VARIANTS:
            raise SpaceError(f"the grid has {self.size()} points; at most {MAX_VARIANTS} (sample it instead)")

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(a.key for a in self.axes)

    def size(self) -> int:
        """Points before constraints."""
        if self.sampling != "grid":
            return self.samples
        return math.prod(len(a.grid()) for a in self.axes)

    def points(self) -> list[dict[str, Any]]:
        """Every point of the space as {key: value}, in a fixed order (constraints not applied)."""
        if not self.axes:
            return [{}]
        if self.sampling == "grid":
            return [dict(zip(self.keys, combo)) for combo in itertools.product(*(a.grid() for a in self.axes))]
        d = len(self.axes)
        if self.sampling == "random":
            u = np.random.default_rng(self.seed).random((self.samples, d))
        else:
            from scipy.stats import qmc

            with warnings.catch_warnings():
                # Sobol's balance needs a power of two for integration; a study wants N points.
                warnings.simplefilter("ignore", UserWarning)
                u = qmc.Sobol(d, scramble=True, seed=self.seed).random(self.samples)
        columns = [a.from_unit(u[:, i]) for i, a in enumerate(self.axes)]
        return [dict(zip(self.keys, row)) for row in zip(*columns)]

    def admits(self, design: ColumnDesign) -> bool:
        if not self.constraints:
            return True
        values = constraint_values(design)
        return all(c.holds(values) for c in self.constraints)

    def to_dict(self) -> dict:
        return {"vary": [a.spec() for a in self.axes], "sampling": self.sampling, "samples": self.samples,
                "seed": self.seed, "constraints": [c.text for c in self.constraints]}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Space":
        unknown = sorted(set(d) - {"vary", "sampling", "samples", "seed", "constraints"})
        if unknown:
            raise SpaceError(f"space: unknown key {unknown[0]!r}; allowed: vary, sampling, samples, seed, constraints")
        vary = d.get("vary", ())
        if isinstance(vary, Mapping):
            axes = tuple(axis_from_value(k, v) for k, v in vary.items())
        else:
            axes = tuple(parse_axis(v) for v in vary)
        constraints = d.get("constraints", ())
        if isinstance(constraints, str):
            constraints = [constraints]
        return cls(axes=axes, sampling=str(d.get("sampling", "grid")), samples=_int(d, "samples", 0),
                   seed=_int(d, "seed", 0), constraints=tuple(parse_constraint(c) for c in constraints))


def _int(d: Mapping, key: str, default: int) -> int:
    value = d.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int):
        raise SpaceError(f"{key} must be an integer, got {value!r}")
    return value

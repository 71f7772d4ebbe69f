"""The column design: one frozen, validated, JSON-serialisable description of a spiral column.

A ``ColumnDesign`` holds the parameters every design has (design/parameters.py) and those of its
family (each family declares its own, design/families.py). Parameter names are the public
vocabulary of the tool (JSON keys, ``--set key=value`` on the command line, widget names), so
they are kept stable.
"""

from __future__ import annotations

import json
import unicodedata
from dataclasses import dataclass
from typing import Any, Mapping

from workbench.design.errors import DesignError
from workbench.design.families import families, family_parameters
from workbench.design.families import family as find_family
from workbench.design.parameters import SHARED_PARAMETERS, Parameter

#: Bricks in a whole column. Every preset at MAX_LAYERS fits (the concave decagon, 10 bricks a
#: layer, exactly). A column is held in memory as arrays, pose-CSV text and a triangle mesh:
#: exporting 1,000,000 bricks with a mesh peaks at about 2.2 GB and takes about 15 s on the
#: 2-core reference machine; much more would exhaust an ordinary laptop (10,000 bricks a side
#: times 100,000 layers asked for 89 GiB and died of MemoryError).
MAX_BRICKS = 1_000_000
#: Integers in a design have a handful of digits; longer ones are refused by name, before
#: Python's own 4300-digit conversion limit turns them into an error that names nothing.
MAX_INTEGER_DIGITS = 100


class _HugeInteger:
    """Stands in for an integer literal too long to convert, so that validation names the
    parameter it was given for ("layers must be an integer in [1, 100000], got an integer
    of 5000 digits")."""

    def __init__(self, digits: int):
        self.digits = digits

    def __repr__(self) -> str:
        return f"an integer of {self.digits} digits"

    __str__ = __repr__


def _parse_int(text: str):
    digits = len(text.lstrip("-"))
    return int(text) if digits <= MAX_INTEGER_DIGITS else _HugeInteger(digits)


def _json_loads(text: str, what: str):
    """``json.loads`` with its failures as DesignError: long integers stand in as _HugeInteger,
    and nesting past Python's recursion limit (a RecursionError) is reported as such."""
    try:
        return json.loads(text, parse_int=_parse_int)
    except RecursionError:
        raise DesignError(
            f"{what} is nested too deeply to read (a design is an object of values, lists and "
            "segment objects: three levels)"
        ) from None


def _name(value: Any) -> str:
    if not isinstance(value, str) or not value:
        raise DesignError(f"name must be a non-empty string, got {value!r}")
    try:
        value.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise DesignError(
            f"name must be valid Unicode text, it holds a lone surrogate {value[exc.start]!r} at "
            f"position {exc.start}"
        ) from None
    bad = next((i for i, ch in enumerate(value) if unicodedata.category(ch) == "Cc"), None)
    if bad is not None:  # a newline or tab in a name would break one-line reports and CSV cells
        raise DesignError(f"name must not hold control characters, it has {value[bad]!r} at position {bad}")
    return value


def design_parameters() -> tuple[Parameter, ...]:
    """Every parameter a design can be given (besides ``family`` and ``name``): the shared ones,
    then those of every registered family."""
    return SHARED_PARAMETERS + family_parameters()


def common_parameters() -> tuple[Parameter, ...]:
    """The parameters every design holds and writes, whatever its family: the shared ones and
    those of the families in every design (design JSON has always held them all)."""
    common = {p.name for f in families() if f.in_every_design for p in f.parameters}
    return SHARED_PARAMETERS + tuple(p for p in family_parameters() if p.name in common)


def held_parameters(family_name: str) -> tuple[Parameter, ...]:
    """The family parameters a design of ``family_name`` holds and writes: those of the families
    in every design and its own, in registry order."""
    own = find_family(family_name)
    held = {p.name for f in families() if f.in_every_design or f is own for p in f.parameters}
    return tuple(p for p in family_parameters() if p.name in held)


def _allowed() -> str:
    return ", ".join(sorted(["family", "name", *(p.name for p in design_parameters())]))


#: The order in which design files have always listed the parameters, so that a saved design
#: diffs cleanly against one written by an earlier version; the parameters of families
#: registered later follow, in their declared order.
FILE_ORDER = ("layers", "phi_deg", "brick_length_m", "brick_width_m", "brick_height_m", "gap_m", "kappa_m",
              "corner_gap_m", "bricks_per_side", "sides", "points", "radius_ratio", "coefficients", "domain",
              "segments", "base_xy_m", "base_yaw_deg", "bond")


@dataclass(frozen=True, init=False, repr=False)
class ColumnDesign:
    """A spiral brick column: a layer family, its parameters, and the spiral.

    Layer k is layer 0 rotated by ``k * phi_deg`` about the layer centroid (the mean of its brick
    centres) and raised by ``k * brick_height_m``. The column's axis stands at ``base_xy_m`` and
    layer 0 is turned by ``base_yaw_deg`` in the world frame. ``gap_m`` is the paper's lambda
    (between bricks of one side or segment).

    Built by keyword, ``ColumnDesign(family="polygon", sides=5)``: any parameter of
    :func:`design_parameters`, the rest take their defaults. Family parameters are read as
    attributes (``design.sides``) and kept in ``family_values``, (name, value) in registry
    order: the parameters of the design's family and of the families in every design (segments,
    polygon, star, polynomial). A parameter of another family is validated and dropped.

    Each family declares its parameters in its module (segments.py, polygon.py, polynomial.py;
    docs/design.md, "Families and their parameters").
    """

    family: str
    name: str
    phi_deg: float
    layers: int
    brick_length_m: float
    brick_width_m: float
    brick_height_m: float
    gap_m: float
    base_xy_m: tuple[float, float]
    base_yaw_deg: float
    bond: str
    family_values: tuple[tuple[str, Any], ...]

    def __init__(self, family: str, name: str = "custom", **parameters: Any):
        # Normalise then validate; frozen, so write through object.__setattr__.
        own = find_family(family)
        unknown = sorted(set(parameters) - {p.name for p in design_parameters()})
        if unknown:
            raise DesignError(f"unknown parameter {unknown[0]!r}; allowed: {_allowed()}")
        out: dict[str, Any] = {"family": own.name, "name": _name(name)}
        for p in SHARED_PARAMETERS:
            out[p.name] = p.validated(parameters[p.name]) if p.name in parameters else p.default
        held = {p.name for p in held_parameters(own.name)}
        values = []
        for p in family_parameters():
            value = p.validated(parameters[p.name]) if p.name in parameters else p.default
            if p.name in held:
                values.append((p.name, value))
        out.update(family_values=tuple(values), _values=dict(values))
        for key, value in out.items():
            object.__setattr__(self, key, value)
        if own.check is not None:
            own.check(self)
        if self.bond != "stack" and own.running_layer is None:
            raise DesignError(f"bond={self.bond!r} is not offered for the {own.name} family: it lays every course "
                              "alike; use bond='stack'")
        if self.bond == "running" and own.name != "polynomial" and not self.gap_m < self.brick_length_m:
            raise DesignError(f"bond='running' closes its runs with half bricks (brick_length_m - gap_m) / 2 long, "
                              f"so gap_m must be below brick_length_m = {self.brick_length_m:g} m, "
                              f"got gap_m = {self.gap_m:g} m")
        if own.bricks_per_layer is not None:
            counted_as = own.counted_as + (", one more a run in the odd courses" if self.bond == "running" else "")
            check_total_bricks(self.layers, own.bricks_per_layer(self), counted_as)

    def __getattr__(self, key: str) -> Any:
        values = self.__dict__.get("_values")  # absent while a pickle is read back
        if values is not None and key in values:
            return values[key]
        raise AttributeError(f"a {self.__dict__.get('family')} design has no parameter {key!r}")

    def __repr__(self) -> str:
        shown = [("family", self.family), ("name", self.name), *self.shared_values(), *self.family_values]
        return f"ColumnDesign({', '.join(f'{k}={v!r}' for k, v in shown)})"

    # ----------------------------------------------------------------------------------------
    def shared_values(self) -> tuple[tuple[str, Any], ...]:
        """(name, value) of the parameters every design has, besides family and name."""
        return tuple((p.name, getattr(self, p.name)) for p in SHARED_PARAMETERS)

    @property
    def brick_dims_m(self) -> tuple[float, float, float]:
        return (self.brick_length_m, self.brick_width_m, self.brick_height_m)

    def replace(self, **changes: Any) -> "ColumnDesign":
        """A copy with ``changes`` applied and validated (unknown keys raise DesignError)."""
        current = {"family": self.family, "name": self.name, **dict(self.shared_values()), **self._values}
        return ColumnDesign(**{**current, **changes})

    def with_overrides(self, overrides: Mapping[str, Any]) -> "ColumnDesign":
        """Apply ``key=value`` overrides, where values may be strings from a command line.

        Keys are parameter names, or ``segments.N.field`` for one field of segment N.
        """
        rows_of = {p.name for p in design_parameters() if p.kind == "segments"}
        changes: dict[str, Any] = {}
        row_changes: dict[str, dict[int, dict[str, Any]]] = {}
        for key, raw in overrides.items():
            head = key.split(".")[0]
            if head in rows_of and key != head:
                parts = key.split(".")
                if len(parts) != 3 or not parts[1].isdigit():
                    raise DesignError(f"{key}: segment overrides are written {head}.N.field")
                i, rows = int(parts[1]), getattr(self, head, ())
                if i >= len(rows):
                    raise DesignError(f"{key}: segment index must be in [0, {len(rows) - 1}]")
                row_changes.setdefault(head, {}).setdefault(i, {})[parts[2]] = _parse_value(key, raw)
            else:
                changes[key] = _parse_value(key, raw)
        for head, by_row in row_changes.items():
            rows = [s.to_dict() for s in getattr(self, head)]
            for i, fields_ in by_row.items():
                rows[i].update(fields_)
            changes[head] = rows
        return self.replace(**changes)

    # ----------------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON data: family, name, the shared parameters, the family parameters it holds (in
        the order design files have always had, :data:`FILE_ORDER`)."""
        values = dict((*self.shared_values(), *self.family_values))
        for p in SHARED_PARAMETERS:
            if not p.written_when_default and values[p.name] == p.default:
                del values[p.name]
        order = sorted(values, key=lambda k: FILE_ORDER.index(k) if k in FILE_ORDER else len(FILE_ORDER))
        return {"family": self.family, "name": self.name, **{k: _json_value(values[k]) for k in order}}

    def to_json(self, indent: int = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "ColumnDesign":
        if not isinstance(d, Mapping):
            raise DesignError("a design must be a JSON object")
        known = {"family", "name", *(p.name for p in design_parameters())}
        unknown = sorted(set(d) - known)
        if "family" not in d:
            raise DesignError(f"family is required: one of {', '.join(f.name for f in families())}")
        find_family(d["family"])  # a design of an unknown family says so before its parameters
        if unknown:
            raise DesignError(f"unknown parameter {unknown[0]!r}; allowed: {_allowed()}")
        return cls(**d)

    @classmethod
    def from_json(cls, text: str) -> "ColumnDesign":
        try:
            data = _json_loads(text, "design JSON")
        except json.JSONDecodeError as exc:
            raise DesignError(f"design JSON is not valid JSON: {exc}") from None
        return cls.from_dict(data)


def _json_value(value: Any) -> Any:
    """Tuples as lists, segment rows as objects: the JSON of a validated value."""
    if isinstance(value, tuple):
        return [_json_value(v) for v in value]
    return value.to_dict() if hasattr(value, "to_dict") else value


def check_total_bricks(layers: int, per_layer: int, per_layer_from: str) -> None:
    """DesignError unless ``layers * per_layer`` is within MAX_BRICKS."""
    total = layers * per_layer
    if total > MAX_BRICKS:
        raise DesignError(
            f"layers: {layers:,} layers of {per_layer:,} bricks ({per_layer_from}) make {total:,} bricks, "
            f"at most {MAX_BRICKS:,} are allowed (the column's arrays, files and mesh are held in memory); "
            "lower layers or the bricks per layer"
        )


def _parse_value(key: str, raw: Any) -> Any:
    """Command-line values arrive as strings: read them as JSON where they parse, else as text."""
    if not isinstance(raw, str):
        return raw
    text = raw.strip()
    if text.lower() in ("nan", "+nan", "-nan", "inf", "+inf", "-inf", "infinity", "-infinity"):
        return float(text)  # rejected by validation with the parameter's range
    try:
        return _json_loads(text, key)
    except json.JSONDecodeError:
        if "," in text:  # allow domain=-0.3,0.3 and coefficients=-0.09,0,1
            try:
                return [_json_loads(p, key) for p in text.split(",")]
            except json.JSONDecodeError:
                pass
        return text

"""The column design: one frozen, validated, JSON-serialisable description of a spiral column.

A ``ColumnDesign`` holds every parameter of every family; the family decides which ones are
read. Parameter names are the public vocabulary of the tool (JSON keys, ``--set key=value`` on
the command line, widget names), so they are kept stable.
"""

from __future__ import annotations

import dataclasses
import json
import math
import unicodedata
from dataclasses import dataclass
from typing import Any, Mapping

from workbench.design.errors import DesignError
from workbench.design.polynomial import loop_length_m, validate_polynomial

FAMILIES = ("segments", "polygon", "star", "polynomial")

#: Upper bounds that keep a design physically meaningful and its arrays a sane size.
MAX_LAYERS = 100_000
MAX_BRICKS_PER_SIDE = 10_000
MAX_SIDES = 10_000
MAX_BRICK_SIZE_M = 2.0
MAX_MARGIN_M = 1.0
MAX_COEFFICIENTS = 16
MAX_DOMAIN_M = 100.0
MAX_COORD_M = 1.0e4
#: Bricks in a whole column. Every preset at MAX_LAYERS fits (the concave decagon, 10 bricks a
#: layer, exactly). A column is held in memory as arrays, pose-CSV text and a triangle mesh:
#: exporting 1,000,000 bricks with a mesh peaks at about 2.2 GB and takes about 15 s on the
#: 2-core reference machine; much more would exhaust an ordinary laptop (10,000 bricks a side
#: times 100,000 layers asked for 89 GiB and died of MemoryError).
MAX_BRICKS = 1_000_000
#: Bricks in one layer of the polynomial family: its layout marches brick by brick in Python
#: (about 0.4 ms a brick), so 10,000 bricks take a few seconds; the count is bounded from the
#: loop's length before laying any.
MAX_POLYNOMIAL_BRICKS_PER_LAYER = 10_000
#: Smallest brick edge. The simulator's collision boxes are 0.5 mm shorter and narrower than the
#: brick (sim.world.BrickMaterial.joint_clearance_m, which must stay under half the width) and
#: the designer's sliders start at 5 mm; a 1 mm brick is not a brick the cell can grasp.
MIN_BRICK_SIZE_M = 0.005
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


def _finite(name: str, value: Any, allowed: str = "") -> float:
    where = f" {allowed}" if allowed else ""
    if isinstance(value, bool):
        raise DesignError(f"{name} must be a finite number{where}, got {value!r}")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise DesignError(f"{name} must be a finite number{where}, got {value!r}") from None
    if not math.isfinite(out):
        raise DesignError(f"{name} must be a finite number{where}, got {value!r}")
    return out


def _in_range(name: str, value: Any, lo: float, hi: float, *, lo_open=False, hi_open=False) -> float:
    allowed = f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    v = _finite(name, value, allowed)
    lo_ok = v > lo if lo_open else v >= lo
    hi_ok = v < hi if hi_open else v <= hi
    if not (lo_ok and hi_ok):
        raise DesignError(f"{name} must be {allowed}, got {value!r}")
    return v


def _int_in_range(name: str, value: Any, lo: int, hi: int) -> int:
    if isinstance(value, bool):
        raise DesignError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if not isinstance(value, int):
        try:
            value = int(str(value), 10)
        except ValueError:
            raise DesignError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}") from None
    if not lo <= value <= hi:
        raise DesignError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
    return value


def _is_list_like(value: Any) -> bool:
    """A list, tuple or array: not text, not a mapping (whose len() and iteration are its keys)."""
    return (not isinstance(value, (str, bytes, Mapping)) and hasattr(value, "__len__")
            and hasattr(value, "__getitem__"))


def _pair(name: str, value: Any, lo: float, hi: float) -> tuple[float, float]:
    if not _is_list_like(value) or len(value) != 2:
        raise DesignError(f"{name} must be a pair of numbers in [{lo:g}, {hi:g}], got {value!r}")
    first, second = list(value)
    return (_in_range(f"{name}[0]", first, lo, hi), _in_range(f"{name}[1]", second, lo, hi))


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


def _joint(name: str, value: Any) -> float:
    return _in_range(name, value, 0.0, 360.0, lo_open=True, hi_open=True)


@dataclass(frozen=True)
class Segment:
    """One straight run of bricks in a segment-based layer.

    Bricks are laid end to end along ``heading_deg`` from the segment's start, separated by the
    design's ``gap_m``. At a joint of interior angle theta (degrees, 180 = free end) the first or
    last brick is set back ``(w/2)*|cot(theta/2)| + gap_m`` so that it clears the brick it butts
    against (see docs/design.md).

    Attributes
    ----------
    bricks : int, number of bricks on the segment (B_i), >= 1.
    anchor_xy_m : (2,) float, metres, layer frame: the segment's start, or its midpoint when
        ``align == "center"``.
    heading_deg : float, direction of the segment in the layer frame.
    start_joint_deg, end_joint_deg : float in (0, 360), interior angle at each end.
    align : "start" or "center".
    """

    bricks: int
    anchor_xy_m: tuple[float, float] = (0.0, 0.0)
    heading_deg: float = 0.0
    start_joint_deg: float = 180.0
    end_joint_deg: float = 180.0
    align: str = "start"

    def validated(self, prefix: str) -> "Segment":
        if self.align not in ("start", "center"):
            raise DesignError(f"{prefix}.align must be 'start' or 'center', got {self.align!r}")
        return Segment(
            bricks=_int_in_range(f"{prefix}.bricks", self.bricks, 1, MAX_BRICKS_PER_SIDE),
            anchor_xy_m=_pair(f"{prefix}.anchor_xy_m", self.anchor_xy_m, -MAX_COORD_M, MAX_COORD_M),
            heading_deg=_in_range(f"{prefix}.heading_deg", self.heading_deg, -360.0, 360.0),
            start_joint_deg=_joint(f"{prefix}.start_joint_deg", self.start_joint_deg),
            end_joint_deg=_joint(f"{prefix}.end_joint_deg", self.end_joint_deg),
            align=self.align,
        )

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["anchor_xy_m"] = list(self.anchor_xy_m)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], prefix: str = "segment") -> "Segment":
        if not isinstance(d, Mapping):
            raise DesignError(f"{prefix} must be an object with keys bricks, anchor_xy_m, ...")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise DesignError(f"{prefix}: unknown key {unknown[0]!r}; allowed: {', '.join(sorted(known))}")
        if "bricks" not in d:
            raise DesignError(f"{prefix}.bricks is required")
        kw = dict(d)
        if isinstance(kw.get("anchor_xy_m"), list):
            kw["anchor_xy_m"] = tuple(kw["anchor_xy_m"])
        return cls(**kw).validated(prefix)


@dataclass(frozen=True)
class ColumnDesign:
    """A spiral brick column: a layer family, its parameters, and the spiral.

    Layer k is layer 0 rotated by ``k * phi_deg`` about the layer centroid (the mean of its brick
    centres) and raised by ``k * brick_height_m``. The column's axis stands at ``base_xy_m`` and
    layer 0 is turned by ``base_yaw_deg`` in the world frame.

    Family parameters:

    - ``segments``: ``segments`` (tuple of :class:`Segment`).
    - ``polygon``: ``sides`` (n >= 3), ``bricks_per_side``, ``corner_gap_m``.
    - ``star``: ``points`` (p >= 3, the polygon has 2p sides), ``radius_ratio`` (inner/outer
      radius, in (0, 1)), ``bricks_per_side``, ``corner_gap_m``.
    - ``polynomial``: ``coefficients`` (ascending powers, c0 + c1*x + ...), ``domain`` (a, b)
      with f(a) = f(b) = 0; f and -f close the loop; ``kappa_m`` is the margin preference.

    ``gap_m`` is the paper's lambda (between bricks of one side or segment), ``kappa_m`` its kappa.
    ``corner_gap_m`` is the joint left where two sides of a polygon meet: the paper's side
    length sets the bricks back just enough to clear the corner, so the two bricks there touch
    (0, the default, the presets and the paper); a positive value sets both back further, so
    that they are that far apart at their closest.
    """

    family: str
    name: str = "custom"
    layers: int = 17
    phi_deg: float = 4.0
    brick_length_m: float = 0.10
    brick_width_m: float = 0.05
    brick_height_m: float = 0.025
    gap_m: float = 0.01
    kappa_m: float = 0.012
    corner_gap_m: float = 0.0
    bricks_per_side: int = 2
    sides: int = 4
    points: int = 5
    radius_ratio: float = 0.5
    coefficients: tuple[float, ...] = (-0.09, 0.0, 1.0)
    domain: tuple[float, float] = (-0.3, 0.3)
    segments: tuple[Segment, ...] = ()
    base_xy_m: tuple[float, float] = (0.0, 0.0)
    base_yaw_deg: float = 0.0

    def __post_init__(self) -> None:
        # Normalise then validate; frozen, so write through object.__setattr__.
        for key, value in self._validated_fields().items():
            object.__setattr__(self, key, value)

    def _validated_fields(self) -> dict[str, Any]:
        if self.family not in FAMILIES:
            raise DesignError(f"family must be one of {', '.join(FAMILIES)}, got {self.family!r}")
        size = (MIN_BRICK_SIZE_M, MAX_BRICK_SIZE_M)
        out: dict[str, Any] = {
            "name": _name(self.name),
            "layers": _int_in_range("layers", self.layers, 1, MAX_LAYERS),
            "phi_deg": _in_range("phi_deg", self.phi_deg, -180.0, 180.0),
            "brick_length_m": _in_range("brick_length_m", self.brick_length_m, *size),
            "brick_width_m": _in_range("brick_width_m", self.brick_width_m, *size),
            "brick_height_m": _in_range("brick_height_m", self.brick_height_m, *size),
            "gap_m": _in_range("gap_m", self.gap_m, 0.0, MAX_MARGIN_M),
            "kappa_m": _in_range("kappa_m", self.kappa_m, 0.0, MAX_MARGIN_M),
            "corner_gap_m": _in_range("corner_gap_m", self.corner_gap_m, 0.0, MAX_MARGIN_M),
            "bricks_per_side": _int_in_range("bricks_per_side", self.bricks_per_side, 1, MAX_BRICKS_PER_SIDE),
            "sides": _int_in_range("sides", self.sides, 3, MAX_SIDES),
            "points": _int_in_range("points", self.points, 3, MAX_SIDES),
            "radius_ratio": _in_range("radius_ratio", self.radius_ratio, 0.0, 1.0, lo_open=True, hi_open=True),
            "domain": _pair("domain", self.domain, -MAX_DOMAIN_M, MAX_DOMAIN_M),
            "base_xy_m": _pair("base_xy_m", self.base_xy_m, -MAX_COORD_M, MAX_COORD_M),
            "base_yaw_deg": _in_range("base_yaw_deg", self.base_yaw_deg, -360.0, 360.0),
        }
        coeffs = self.coefficients
        if not _is_list_like(coeffs) or not 1 <= len(coeffs) <= MAX_COEFFICIENTS:
            raise DesignError(f"coefficients must be a list of 1 to {MAX_COEFFICIENTS} numbers, got {coeffs!r}")
        out["coefficients"] = tuple(_finite(f"coefficients[{i}]", c) for i, c in enumerate(coeffs))
        segs = self.segments
        if isinstance(segs, (str, Mapping)) or not hasattr(segs, "__iter__"):
            raise DesignError("segments must be a list of segment objects")
        segs = tuple(
            s.validated(f"segments[{i}]") if isinstance(s, Segment) else Segment.from_dict(s, f"segments[{i}]")
            for i, s in enumerate(segs)
        )
        out["segments"] = segs
        if self.family == "segments" and not segs:
            raise DesignError("segments must hold at least one segment for the segments family")
        if self.family == "polynomial":
            a, b = out["domain"]
            if not a < b:
                raise DesignError(f"domain must satisfy a < b, got {self.domain!r}")
            validate_polynomial(out["coefficients"], (a, b))
        _check_brick_count(self.family, out)
        return out

    # ----------------------------------------------------------------------------------------
    @property
    def brick_dims_m(self) -> tuple[float, float, float]:
        return (self.brick_length_m, self.brick_width_m, self.brick_height_m)

    def replace(self, **changes: Any) -> "ColumnDesign":
        """A copy with ``changes`` applied and validated (unknown keys raise DesignError)."""
        known = {f.name for f in dataclasses.fields(self)}
        for key in changes:
            if key not in known:
                raise DesignError(f"unknown parameter {key!r}; allowed: {', '.join(sorted(known))}")
        return dataclasses.replace(self, **changes)

    def with_overrides(self, overrides: Mapping[str, Any]) -> "ColumnDesign":
        """Apply ``key=value`` overrides, where values may be strings from a command line.

        Keys are field names, or ``segments.N.field`` for one field of segment N.
        """
        changes: dict[str, Any] = {}
        seg_changes: dict[int, dict[str, Any]] = {}
        for key, raw in overrides.items():
            if key.startswith("segments."):
                parts = key.split(".")
                if len(parts) != 3 or not parts[1].isdigit():
                    raise DesignError(f"{key}: segment overrides are written segments.N.field")
                i = int(parts[1])
                if i >= len(self.segments):
                    raise DesignError(f"{key}: segment index must be in [0, {len(self.segments) - 1}]")
                seg_changes.setdefault(i, {})[parts[2]] = _parse_value(key, raw)
            else:
                changes[key] = _parse_value(key, raw)
        if seg_changes:
            segs = [s.to_dict() for s in self.segments]
            for i, fields_ in seg_changes.items():
                segs[i].update(fields_)
            changes["segments"] = tuple(Segment.from_dict(s, f"segments[{i}]") for i, s in enumerate(segs))
        return self.replace(**changes)

    # ----------------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["coefficients"] = list(self.coefficients)
        d["domain"] = list(self.domain)
        d["base_xy_m"] = list(self.base_xy_m)
        d["segments"] = [s.to_dict() for s in self.segments]
        return d

    def to_json(self, indent: int = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "ColumnDesign":
        if not isinstance(d, Mapping):
            raise DesignError("a design must be a JSON object")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise DesignError(f"unknown parameter {unknown[0]!r}; allowed: {', '.join(sorted(known))}")
        if "family" not in d:
            raise DesignError(f"family is required: one of {', '.join(FAMILIES)}")
        kw = dict(d)
        for key in ("coefficients", "domain", "base_xy_m"):
            if key in kw and isinstance(kw[key], list):
                kw[key] = tuple(kw[key])
        if "segments" in kw:
            if not isinstance(kw["segments"], (list, tuple)):
                raise DesignError("segments must be a list of segment objects")
            kw["segments"] = tuple(
                s if isinstance(s, Segment) else Segment.from_dict(s, f"segments[{i}]")
                for i, s in enumerate(kw["segments"])
            )
        return cls(**kw)

    @classmethod
    def from_json(cls, text: str) -> "ColumnDesign":
        try:
            data = _json_loads(text, "design JSON")
        except json.JSONDecodeError as exc:
            raise DesignError(f"design JSON is not valid JSON: {exc}") from None
        return cls.from_dict(data)


def bricks_per_layer(family: str, fields: Mapping[str, Any]) -> int:
    """Bricks in each layer of a polygon, star or segments design (validated fields)."""
    if family == "polygon":
        return fields["sides"] * fields["bricks_per_side"]
    if family == "star":
        return 2 * fields["points"] * fields["bricks_per_side"]
    if family == "segments":
        return sum(s.bricks for s in fields["segments"])
    raise ValueError(f"the polynomial family has no brick count before its layout, asked for {family!r}")


def _check_brick_count(family: str, f: Mapping[str, Any]) -> None:
    """Refuse, before any array is allocated, a column past MAX_BRICKS (and a polynomial layer
    past MAX_POLYNOMIAL_BRICKS_PER_LAYER); the polynomial's exact count is known only once its
    layer is laid, so generate_column checks its total."""
    if family == "polynomial":
        # Each brick takes at least its length of the loop and each gap at least kappa_m.
        bound = loop_length_m(f["coefficients"], f["domain"]) / (f["brick_length_m"] + f["kappa_m"])
        if not bound <= MAX_POLYNOMIAL_BRICKS_PER_LAYER:
            raise DesignError(
                f"coefficients, domain and brick_length_m: the loop is long enough for about {bound:.3g} "
                f"bricks a layer, at most {MAX_POLYNOMIAL_BRICKS_PER_LAYER:,} are laid (shorten the loop "
                "or lengthen the bricks)"
            )
        return
    per_layer = bricks_per_layer(family, f)
    check_total_bricks(f["layers"], per_layer, {
        "polygon": "sides x bricks_per_side", "star": "2 x points x bricks_per_side",
        "segments": "the sum of segments[i].bricks",
    }[family])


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


FIELD_NAMES = tuple(f.name for f in dataclasses.fields(ColumnDesign))

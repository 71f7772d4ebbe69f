"""Design parameters: a name with its kind, default, allowed range, slider and the words a person
reads, and the readers that check a value against it (every error names the parameter and the
range). The parameters every design has, whatever its family, are here too; each family module
declares its own (design/families.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping

from workbench.design.errors import DesignError

#: What a parameter's value is, and so which widget shows it: an integer or a float (a slider),
#: a pair of numbers (two number boxes), a list of numbers (text, comma-separated), rows of
#: :class:`~workbench.design.segments.Segment` (the segment editor), one of a few words (a
#: drop-down).
KINDS = ("int", "float", "pair", "numbers", "segments", "choice")

#: Upper bounds that keep a design physically meaningful and its arrays a sane size.
MAX_LAYERS = 100_000
MAX_BRICKS_PER_SIDE = 10_000
MAX_BRICK_SIZE_M = 2.0
MAX_MARGIN_M = 1.0
MAX_COORD_M = 1.0e4
#: Smallest brick edge. The simulator's collision boxes are 0.5 mm shorter and narrower than the
#: brick (sim.physics.BrickMaterial.joint_clearance_m, which must stay under half the width) and
#: the designer's sliders start at 5 mm; a 1 mm brick is not a brick the cell can grasp.
MIN_BRICK_SIZE_M = 0.005


def finite(name: str, value: Any, allowed: str = "") -> float:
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


def in_range(name: str, value: Any, lo: float, hi: float, *, lo_open=False, hi_open=False) -> float:
    allowed = f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    v = finite(name, value, allowed)
    lo_ok = v > lo if lo_open else v >= lo
    hi_ok = v < hi if hi_open else v <= hi
    if not (lo_ok and hi_ok):
        raise DesignError(f"{name} must be {allowed}, got {value!r}")
    return v


def int_in_range(name: str, value: Any, lo: int, hi: int) -> int:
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


def is_list_like(value: Any) -> bool:
    """A list, tuple or array: not text, not a mapping (whose len() and iteration are its keys)."""
    return (not isinstance(value, (str, bytes, Mapping)) and hasattr(value, "__len__")
            and hasattr(value, "__getitem__"))


def pair(name: str, value: Any, lo: float, hi: float) -> tuple[float, float]:
    if not is_list_like(value) or len(value) != 2:
        raise DesignError(f"{name} must be a pair of numbers in [{lo:g}, {hi:g}], got {value!r}")
    first, second = list(value)
    return (in_range(f"{name}[0]", first, lo, hi), in_range(f"{name}[1]", second, lo, hi))


@dataclass(frozen=True)
class Parameter:
    """One design parameter. Its name is public vocabulary: a JSON key, a ``--set key=value``
    key, a widget's and a study axis's name.

    kind : one of :data:`KINDS`.
    default : the value a design takes when it is not given.
    bounds : (lo, hi), the allowed range of an int, a float or each number of a pair;
        ``open_bounds`` says which ends are excluded. A list of numbers takes any finite ones.
    slider : (min, max, step) of the designer's slider and the explore form's range (int and
        float only; None: not offered). Narrower than ``bounds``: what a person tries by hand.
    max_items : the longest list of numbers.
    label : the words on the widget (the name when empty); for a pair, each box adds " a", " b".
    unit : what the number is measured in ("m", "deg"; "" for counts and ratios).
    help : a sentence for a person: the widget's tooltip, the text box's placeholder, the
        segment editor's heading.
    read : for a kind without a reader here (segment rows): ``read(name, value)`` returns the
        validated value or raises DesignError naming ``name``.
    choices : the words a choice takes.
    written_when_default : False for a parameter added after design files and study keys
        existed: a design writes it only when it is not the default, so every design that does
        not use it keeps the JSON (and the study key) it always had.
    """

    name: str
    kind: str
    default: Any
    bounds: tuple[float, float] = (-math.inf, math.inf)
    open_bounds: tuple[bool, bool] = (False, False)
    slider: tuple[float, float, float] | None = None
    max_items: int = 0
    label: str = ""
    unit: str = ""
    help: str = ""
    read: Callable[[str, Any], Any] | None = None
    choices: tuple[str, ...] = ()
    written_when_default: bool = True

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"parameter {self.name}: kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if self.kind == "segments" and self.read is None:
            raise ValueError(f"parameter {self.name}: segment rows need a reader")
        if self.kind == "choice" and self.default not in self.choices:
            raise ValueError(f"parameter {self.name}: a choice needs choices holding its default")
        if not self.label:
            object.__setattr__(self, "label", self.name)

    def validated(self, value: Any) -> Any:
        """``value`` checked and normalised (ints, floats, tuples), or DesignError naming it."""
        if self.read is not None:
            return self.read(self.name, value)
        lo, hi = self.bounds
        if self.kind == "int":
            return int_in_range(self.name, value, int(lo), int(hi))
        if self.kind == "float":
            return in_range(self.name, value, lo, hi, lo_open=self.open_bounds[0], hi_open=self.open_bounds[1])
        if self.kind == "pair":
            return pair(self.name, value, lo, hi)
        if self.kind == "choice":
            if not isinstance(value, str) or value not in self.choices:
                raise DesignError(f"{self.name} must be one of {', '.join(self.choices)}, got {value!r}")
            return value
        if not is_list_like(value) or not 1 <= len(value) <= self.max_items:
            raise DesignError(f"{self.name} must be a list of 1 to {self.max_items} numbers, got {value!r}")
        return tuple(finite(f"{self.name}[{i}]", c) for i, c in enumerate(value))


_SIZE_M = (MIN_BRICK_SIZE_M, MAX_BRICK_SIZE_M)

#: The parameters of every design, whatever its family (besides ``family`` and ``name``), in
#: the order the designer shows them.
SHARED_PARAMETERS = (
    Parameter("phi_deg", "float", 4.0, (-180.0, 180.0), slider=(-20.0, 20.0, 0.5), unit="deg",
              help="the turn of each layer over the one below", label='rotation per course'),
    Parameter("layers", "int", 17, (1, MAX_LAYERS), slider=(1, 60, 1), help="layers in the column", label='courses'),
    Parameter("brick_length_m", "float", 0.10, _SIZE_M, slider=(0.02, 0.40, 0.005), unit="m", label='brick length'),
    Parameter("brick_width_m", "float", 0.05, _SIZE_M, slider=(0.01, 0.20, 0.005), unit="m", label='brick width'),
    Parameter("brick_height_m", "float", 0.025, _SIZE_M, slider=(0.005, 0.10, 0.005), unit="m", label='brick height'),
    Parameter("gap_m", "float", 0.01, (0.0, MAX_MARGIN_M), slider=(0.0, 0.05, 0.001), unit="m",
              help="the paper's lambda: the gap between bricks of one side or segment", label='joint gap'),
    Parameter("base_xy_m", "pair", (0.0, 0.0), (-MAX_COORD_M, MAX_COORD_M), unit="m",
              help="where the column's axis stands", label='column axis at'),
    Parameter("base_yaw_deg", "float", 0.0, (-360.0, 360.0), unit="deg", help="the turn of layer 0", label='first course turned'),
    Parameter("bond", "choice", "stack", choices=("stack", "running"), written_when_default=False,
              help="stack: every course alike; running: every other course shifted half a brick along its runs, "
                   "a run with ends closed by a half brick at each end, so that each brick rests on two"),
)

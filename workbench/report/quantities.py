"""The bill of quantities of a column: its bricks by size, their mass, the bed joints that need
mortar and their area, each priced at unit costs the user sets.

Pure arithmetic over a :class:`~workbench.design.column.Column` and, where the column needs
mortar, the remedy's :class:`~workbench.design.stability.least_mortar.LeastMortar`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from workbench.design.errors import DesignError


@dataclass(frozen=True)
class UnitCosts:
    """Unit costs, in ``currency``: a whole brick, a half brick (cut from a whole one), a square
    metre of mortared bed joint. The defaults are placeholders of the right order for clay bricks
    of the paper's size (0.1 x 0.05 x 0.025 m, a few tens of cents) and are said to be so in the
    report: set your own."""

    brick: float = 0.30
    half_brick: float = 0.20
    mortar_m2: float = 12.0
    currency: str = "EUR"

    def __post_init__(self):
        for name in ("brick", "half_brick", "mortar_m2"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and 0.0 <= value <= 1e6):
                raise DesignError(f"{name} cost must be a number in [0, 1e6] {self.currency}, got {value!r}")
        if not isinstance(self.currency, str) or not self.currency.strip():
            raise DesignError(f"currency must be a short name such as 'EUR', got {self.currency!r}")


@dataclass(frozen=True)
class Line:
    """One line of the bill: what, how many, in which unit, the unit cost and the cost."""

    item: str
    quantity: float
    unit: str
    unit_cost: float
    cost: float


@dataclass(frozen=True)
class BillOfQuantities:
    lines: tuple[Line, ...]
    mass_kg: float
    currency: str
    default_costs: bool

    @property
    def total(self) -> float:
        return float(sum(line.cost for line in self.lines))


def bill_of_quantities(column, mortar=None, costs: UnitCosts | None = None,
                       density_kg_m3: float = 1800.0) -> BillOfQuantities:
    """The bill of ``column``: a line per brick size (the whole brick first, then the half bricks of
    a running bond), and with ``mortar`` (a ``LeastMortar`` whose strength is > 0) a line for the
    bed joints it mortars, by area."""
    costs = costs or UnitCosts()
    lines = []
    sizes = column.sizes()
    for i, ((l, w, h), count) in enumerate(sizes):
        whole = i == 0
        what = ("brick" if whole else "half brick") + f" {1e3 * l:g} x {1e3 * w:g} x {1e3 * h:g} mm"
        unit_cost = costs.brick if whole else costs.half_brick
        lines.append(Line(what, count, "pcs", unit_cost, count * unit_cost))
    if mortar is not None and mortar.mpa:
        area = float(mortar.area_m2)
        lines.append(Line(f"mortared bed joints, {mortar.mpa:.3g} MPa or stronger", round(area, 4), "m2",
                          costs.mortar_m2, area * costs.mortar_m2))
    mass = float(np.sum(column.lengths_m) * column.brick_dims_m[1] * column.brick_dims_m[2] * density_kg_m3)
    return BillOfQuantities(tuple(lines), mass, costs.currency, costs == UnitCosts(currency=costs.currency))

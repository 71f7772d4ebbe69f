"""The joint model of the equilibrium analysis, the tolerances every programme shares, and the
exception a stopped analysis raises."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np

from workbench.design.errors import DesignError

#: Faces of the friction pyramid (generators on the cone's surface).
FRICTION_FACES = 8
#: A state stands when the least tension it needs is below this many brick weights per brick of
#: the state: the solver's feasibility tolerance (1e-7), not a physical allowance.
STANDS_TOLERANCE_W = 1e-6
#: Weight of mortar tension in the objective: it is free up to its capacity, but among equal
#: answers the least mortar use is reported.
MORTAR_COST = 1e-6
GRAVITY_M_S2 = 9.81


class AnalysisCancelled(Exception):
    """An analysis stopped early because its caller no longer wants it."""


@dataclass(frozen=True)
class JointModel:
    """How joints behave.

    friction : Coulomb coefficient mu in [0, 5] (0.6 for brick on brick).
    joint_tensile_mpa : tensile strength of the joints in MPa, in [0, 100]; 0 is dry-stacked.
    density_kg_m3 : brick density, kg/m^3, in (0, 30000] (clay brick about 1800).
    mortar_layers : the layers whose bed joints (their contacts with the layer below, layer 0's
        with the ground) are mortared, as sorted layer indices; None: every joint. A mason
        mortars whole courses, so a mortar plan is a set of layers.
    """

    friction: float = 0.6
    joint_tensile_mpa: float = 0.0
    density_kg_m3: float = 1800.0
    mortar_layers: tuple[int, ...] | None = None

    def __post_init__(self):
        for name, lo, hi, open_lo in (("friction", 0.0, 5.0, False), ("joint_tensile_mpa", 0.0, 100.0, False),
                                      ("density_kg_m3", 0.0, 30000.0, True)):
            v = getattr(self, name)
            ok = isinstance(v, (int, float, np.floating)) and np.isfinite(v) and (lo < v if open_lo else lo <= v) \
                and v <= hi
            if not ok:
                bracket = "(" if open_lo else "["
                raise DesignError(f"{name} must be a number in {bracket}{lo:g}, {hi:g}], got {v!r}")
            object.__setattr__(self, name, float(v))
        if self.mortar_layers is not None:
            object.__setattr__(self, "mortar_layers", _layer_indices(self.mortar_layers))

    @property
    def dry(self) -> bool:
        return self.joint_tensile_mpa == 0.0 or self.mortar_layers == ()

    def describe(self) -> str:
        where = "" if self.mortar_layers is None else f" in the bed joints of {courses_text(self.mortar_layers)}"
        joints = ("dry joints (no tension)" if self.dry
                  else f"mortar joints (tension up to {self.joint_tensile_mpa:g} MPa x contact area{where})")
        return (f"rigid blocks, {joints}, Coulomb friction mu = {self.friction:g} "
                f"({FRICTION_FACES}-face inscribed pyramid)")



def _layer_indices(layers) -> tuple[int, ...]:
    if isinstance(layers, (str, bytes)) or not isinstance(layers, Iterable):
        raise DesignError(f"mortar_layers must be a list of layer indices (integers >= 0) or None, got {layers!r}")
    out = []
    for v in layers:
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise DesignError(f"mortar_layers must hold layer indices (integers >= 0), got {v!r}")
        out.append(int(v))
    return tuple(sorted(set(out)))


def courses_text(layers) -> str:
    """Layer indices (0: on the ground) as courses counted from 1, in runs: "courses 1-6 and 9"."""
    layers = sorted(set(int(v) for v in layers))
    if not layers:
        return "no course"
    runs, start = [], layers[0]
    for a, b in zip(layers, layers[1:] + [None]):
        if b != a + 1:
            runs.append(f"{start + 1}" if a == start else f"{start + 1}-{a + 1}")
            start = b
    words = runs[0] if len(runs) == 1 else ", ".join(runs[:-1]) + " and " + runs[-1]
    return ("course " if len(layers) == 1 else "courses ") + words

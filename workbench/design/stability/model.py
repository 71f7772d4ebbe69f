"""The joint model of the equilibrium analysis, the tolerances every programme shares, and the
exception a stopped analysis raises."""

from __future__ import annotations

from dataclasses import dataclass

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
    """

    friction: float = 0.6
    joint_tensile_mpa: float = 0.0
    density_kg_m3: float = 1800.0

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

    @property
    def dry(self) -> bool:
        return self.joint_tensile_mpa == 0.0

    def describe(self) -> str:
        joints = ("dry joints (no tension)" if self.dry
                  else f"mortar joints (tension up to {self.joint_tensile_mpa:g} MPa x contact area)")
        return (f"rigid blocks, {joints}, Coulomb friction mu = {self.friction:g} "
                f"({FRICTION_FACES}-face inscribed pyramid)")


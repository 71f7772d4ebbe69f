"""What the equilibrium analysis found, as one record: the verdict, the joints that need tension,
the first failing build state, the load factor (:class:`EquilibriumReport`, assembled by
:meth:`~workbench.design.stability.analysis.StabilityAnalysis.report`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from workbench.design.stability.contacts import Contacts
from workbench.design.stability.model import STANDS_TOLERANCE_W, JointModel


@dataclass(frozen=True)
class Joint:
    """A joint that carries tension: ``upper`` resting on ``lower`` (-1: the ground)."""

    upper: int
    lower: int
    tension_n: float
    area_m2: float


@dataclass(frozen=True)
class EquilibriumReport:
    """What the equilibrium analysis found. Brick ids are build-order indices.

    stands : the complete column is in equilibrium under ``model``; ``proof`` says what decided.
    tension_n : least total tension beyond any mortar that the complete column needs, N.
    joints : joints carrying tension in that least-tension solution, largest first: where mortar
        or adhesive must go (with mortar: where it works).
    brick_tension_n : (N,) float, tension in each brick's bottom joints in that solution, N.
    states_checked : build states analysed, in build order (0: the sweep did not run);
        ``states_by_load_paths`` of them proven to stand by their load paths, the rest decided
        by a programme.
    first_failing_state : bricks in the first build state that is not in equilibrium (None:
        every state checked stands); its last brick ``failing_brick`` in ``failing_layer``, the
        tension that state needs ``failing_tension_n`` and where ``failing_joints``.
    load_factor : worst horizontal load factor of the complete column over ``LOAD_DIRECTIONS``
        directions, a fraction of g (None: not computed, or the column does not stand);
        ``load_direction_deg`` the worst direction, world frame.
    timings_s, sizes : wall times (s) of the stages run (``contacts``, ``column_verdict``: from
        the start, contacts included, ``build_states``, ``tension_map``, ``load_factor``) and
        programme sizes (rows, columns), by name.
    """

    model: JointModel
    n_bricks: int
    n_layers: int
    brick_weight_n: float
    stands: bool
    tension_n: float
    proof: str
    joints: tuple[Joint, ...]
    brick_tension_n: np.ndarray
    states_checked: int = 0
    states_by_load_paths: int = 0
    first_failing_state: int | None = None
    failing_brick: int | None = None
    failing_layer: int | None = None
    failing_tension_n: float | None = None
    failing_joints: tuple[Joint, ...] = ()
    load_factor: float | None = None
    load_direction_deg: float | None = None
    timings_s: dict = field(default_factory=dict)
    sizes: dict = field(default_factory=dict)

    @property
    def swept(self) -> bool:
        return self.states_checked > 0

    @property
    def buildable(self) -> bool | None:
        """Every build state stands (None: the sweep did not run)."""
        return (self.first_failing_state is None) if self.swept else None

    @property
    def verdict(self) -> bool:
        """Stands: every build state when they were checked, else the complete column."""
        return bool(self.buildable) if self.swept else self.stands

    @property
    def tilt_deg(self) -> float | None:
        """Tilt of the whole column at which it fails: atan(load factor)."""
        return None if self.load_factor is None else float(np.degrees(np.arctan(self.load_factor)))

    @property
    def tension_brick_weights(self) -> float:
        return self.tension_n / self.brick_weight_n

    @property
    def standing_layers(self) -> int | None:
        """Complete layers that stand before the first failing state (None: not checked)."""
        if not self.swept:
            return None
        return self.n_layers if self.first_failing_state is None else self.failing_layer

    def summary(self) -> dict:
        """JSON-ready figures."""
        def num(v, nd=4):
            return None if v is None or not np.isfinite(v) else round(float(v), nd)

        def joints(js):
            return [{"upper": j.upper, "lower": j.lower, "tension_n": round(j.tension_n, 3),
                     "area_m2": round(j.area_m2, 6)} for j in js[:50]]
        return {
            "model": self.model.describe(),
            "friction": self.model.friction,
            "joint_tensile_mpa": self.model.joint_tensile_mpa,
            "stands": self.verdict,
            "complete_column_stands": self.stands,
            "decided_by": self.proof,
            "tension_n": num(self.tension_n, 2),
            "tension_brick_weights": num(self.tension_brick_weights, 2),
            "joints_in_tension": len(self.joints),
            "joints": joints(self.joints),
            "states_checked": self.states_checked,
            "states_by_load_paths": self.states_by_load_paths,
            "every_state_stands": self.buildable,
            "first_failing_state_bricks": self.first_failing_state,
            "failing_brick": self.failing_brick,
            "failing_layer": self.failing_layer,
            "failing_state_tension_n": num(self.failing_tension_n, 2),
            "failing_state_joints": joints(self.failing_joints),
            "standing_layers": self.standing_layers,
            "load_factor": num(self.load_factor),
            "load_direction_deg": num(self.load_direction_deg, 1),
            "tilt_deg": num(self.tilt_deg, 2),
            "brick_weight_n": round(self.brick_weight_n, 4),
            "timings_s": {k: round(v, 4) for k, v in self.timings_s.items()},
            "sizes": {k: list(v) for k, v in self.sizes.items()},
        }


def tension_joints(contacts: Contacts, contact_tension_w, weight_n: float) -> tuple[Joint, ...]:
    """The contacts of ``contact_tension_w`` (C_state,) brick weights that carry tension, as
    joints in N, largest first."""
    idx = np.flatnonzero(contact_tension_w > STANDS_TOLERANCE_W)
    idx = idx[np.argsort(-contact_tension_w[idx], kind="stable")]
    return tuple(Joint(int(contacts.upper[c]), int(contacts.lower[c]), float(contact_tension_w[c] * weight_n),
                       float(contacts.area_m2[c])) for c in idx)

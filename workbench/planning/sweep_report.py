"""What the pre-flight sweep (``planning.sweep``) reports: the smallest clearance of every
brick's moves by phase, and the moves that come too close to something."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .cycle import CycleKeyframes

__all__ = ["PHASES", "BELT_ID", "GROUND_ID", "Blocked", "SweepReport"]

#: The sweep's phases of a brick's cycle (``planning.sweep``'s docstring says which moves).
PHASES = ("pick", "carry", "descend", "retreat")
#: Blocker ids that are not bricks.
BELT_ID = -1
GROUND_ID = -2


@dataclass(frozen=True)
class Blocked:
    """A move of brick_id's cycle closer than the required clearance to blocker_id (a brick
    id, itself: on the belt when picked or once released; ``BELT_ID``; ``GROUND_ID``)."""

    brick_id: int
    blocker_id: int
    phase: str
    clearance_m: float


@dataclass(frozen=True)
class SweepReport:
    """phase_clearance_m: (N, 4) smallest clearance of each brick's moves (rows by brick id,
    columns ``PHASES``), metres, negative = penetration depth; ``inf`` where nothing lies within
    horizon_m. blocked: every (brick, blocker, phase) closer than required_clearance_m, with its
    smallest clearance, in build order, then phase, then blocker. keyframes: the cycles checked
    (``planning.cycle.CycleKeyframes``, (N, 3) arrays by brick id)."""

    phase_clearance_m: np.ndarray
    blocked: tuple
    required_clearance_m: float
    horizon_m: float
    keyframes: CycleKeyframes | None = None

    @property
    def clearance_m(self) -> np.ndarray:
        """(N,) smallest clearance over a brick's whole cycle, by brick id."""
        return np.min(self.phase_clearance_m, axis=1, initial=np.inf)

    @property
    def ok(self) -> bool:
        return not self.blocked

    @property
    def blocked_bricks(self) -> tuple:
        """Ids of the bricks with a blocked move, in build order."""
        return tuple(dict.fromkeys(b.brick_id for b in self.blocked))

    def as_dict(self) -> dict:
        """JSON-ready; clearances beyond the horizon are null."""

        def metres(value):
            return float(value) if np.isfinite(value) else None

        return {
            "ok": self.ok,
            "required_clearance_m": float(self.required_clearance_m),
            "horizon_m": float(self.horizon_m),
            "min_clearance_m": metres(np.min(self.clearance_m, initial=np.inf)),
            "phase_min_clearance_m": {
                phase: metres(np.min(self.phase_clearance_m[:, k], initial=np.inf)) for k, phase in enumerate(PHASES)
            },
            "blocked_bricks": [int(i) for i in self.blocked_bricks],
            "blocked": [
                {"brick_id": int(b.brick_id), "blocker_id": int(b.blocker_id), "phase": b.phase,
                 "clearance_m": float(b.clearance_m)}
                for b in self.blocked
            ],
            "clearance_m": [metres(c) for c in self.clearance_m],
        }

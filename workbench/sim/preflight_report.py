"""What the pre-flight finds before a build (``sim.run.preflight``): bricks out of reach, pairs
that crowd each other's fingers, moves the approach sweep finds blocked, and the bricks the belt
does not bring; in figures and, one line a problem, in words."""

from __future__ import annotations

import math
from dataclasses import dataclass

from workbench.planning.sweep_report import BELT_ID, GROUND_ID, SweepReport

from .records import FailureReason

__all__ = ["PreflightReport"]


def _mm(dims_m) -> str:
    return " x ".join(f"{1e3 * v:g}" for v in dims_m) + " mm"


def _ids(ids, shown: int = 8) -> str:
    listed = ", ".join(str(int(i)) for i in ids[:shown])
    return listed + (f", ... ({len(ids) - shown} more)" if len(ids) > shown else "")



@dataclass(frozen=True)
class PreflightReport:
    """Problems found before simulating: bricks whose placement (or the approach point above
    it) the arm cannot reach with a top-down grasp; pairs (i, j) of bricks of one layer that
    crowd each other's fingers whatever the order; and the approach sweep
    (``planning.sweep.SweepReport``: every move of every cycle against the bricks already
    placed and the belt), whose ``blocked`` entries name the brick, what it hits and in which
    move; the bricks the belt does not deliver (``not_on_belt``: shorter ones, a running
    bond's half bricks; the belt brings one size, ``belt_brick_m``); and the bricks placing
    which the arm's links come closer to its pedestal than the task's clearance
    (``near_pedestal``: (brick id, clearance m), negative where they would overlap; the sweep
    checks only the hand)."""

    unreachable: tuple = ()
    blocked_pairs: tuple = ()
    reach_margin_m: float = math.nan
    sweep: SweepReport | None = None
    not_on_belt: tuple = ()
    not_on_belt_m: tuple = ()
    belt_brick_m: tuple = ()
    near_pedestal: tuple = ()

    @property
    def blocked(self) -> tuple:
        return () if self.sweep is None else self.sweep.blocked

    @property
    def ok(self) -> bool:
        return (not self.unreachable and not self.blocked_pairs and not self.blocked and not self.not_on_belt
                and not self.near_pedestal)

    def as_dict(self) -> dict:
        return {
            "ok": self.ok,
            "unreachable": [int(i) for i in self.unreachable],
            "blocked_pairs": [[int(i), int(j)] for i, j in self.blocked_pairs],
            "reach_margin_m": float(self.reach_margin_m),
            "not_on_belt": [int(i) for i in self.not_on_belt],
            "near_pedestal": [[int(i), float(gap)] for i, gap in self.near_pedestal],
            "sweep": None if self.sweep is None else self.sweep.as_dict(),
        }

    def lines(self) -> list[str]:
        """One line per problem, for people: empty when the pre-flight passed."""
        out = [f"brick {i}: placement or the point above it out of reach" for i in self.unreachable]
        out += [f"brick {i}: the arm comes within {gap * 1e3:.1f} mm of its pedestal placing it"
                if gap >= 0 else f"brick {i}: the arm meets its pedestal placing it ({-gap * 1e3:.1f} mm into it)"
                for i, gap in self.near_pedestal]
        if self.not_on_belt:
            sizes = " and ".join(_mm(d) for d in self.not_on_belt_m)
            out.append(f"{len(self.not_on_belt)} bricks are {sizes} (bricks {_ids(self.not_on_belt)}): the belt "
                       f"brings only {_mm(self.belt_brick_m)} bricks, so they are recorded as not tried "
                       f"({FailureReason.NOT_ON_BELT}); cut them from whole bricks and lay them by hand, or "
                       "use bond=stack")
        out += [f"bricks {i} and {j}: each crowds the other's fingers, no build order keeps both clear"
                for i, j in self.blocked_pairs]
        for b in self.blocked:
            what = {BELT_ID: "the belt", GROUND_ID: "the ground", b.brick_id: "itself"}.get(b.blocker_id,
                                                                                       f"brick {b.blocker_id}")
            out.append(f"brick {b.brick_id}: {b.phase} comes within {b.clearance_m * 1e3:.1f} mm of {what}")
        return out

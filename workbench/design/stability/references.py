"""The complete column's interior solutions of its two programmes, and the load paths'
references taken from them (a mixin of
:class:`~workbench.design.stability.programmes.EquilibriumSystem`, whose programmes it solves).

An interior solution spreads the load over every support it can, where the simplex stops at a
vertex with most forces zero: the vertical-force one is a large column's verdict, the friction
one a column's verdict where friction decides, and each is the shape the continued load paths
(:mod:`~workbench.design.stability.continuation`) weight their splits towards.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from workbench.design.stability.load_paths import RESIDUAL_TOLERANCE_W
from workbench.design.stability.lp import interior_point
from workbench.design.stability.model import STANDS_TOLERANCE_W

#: An interior point iterate is a dry state's answer once its compressions alone balance its
#: equations to this share of what a continuation restarts from.
ACCEPT_RESIDUAL_SHARE = 0.1


def certificate_test(block, kind, rhs, k: int):
    """The test of an interior point iterate x of the friction (or vertical-force) programme of
    the first ``k`` bricks (``block``, ``kind``, ``rhs``; dry joints) that stops the method there
    (:func:`~workbench.design.stability.banded_interior_point.banded_interior_point`'s
    ``accept``): they stand by it, its tension within the verdict's tolerance and its
    compressions alone a certificate (equations within :data:`ACCEPT_RESIDUAL_SHARE` of what a
    continuation restarts from, :data:`~workbench.design.stability.load_paths.
    RESIDUAL_TOLERANCE_W` a brick)."""
    compression = kind == 0

    def accept(x) -> bool:
        if float(np.sum(x[kind == 2])) > STANDS_TOLERANCE_W * k:
            return False
        residual = block @ np.where(compression, x, 0.0) - rhs
        return float(np.abs(residual).max(initial=0.0)) <= ACCEPT_RESIDUAL_SHARE * RESIDUAL_TOLERANCE_W * k

    return accept


class InteriorSolutions:
    """The interior solutions and references of an
    :class:`~workbench.design.stability.programmes.EquilibriumSystem` (its ``contacts``,
    ``model``, ``vertical``, ``friction``, ``programme``, ``row_order`` and ``_clearly_falls``)."""

    @cached_property
    def column_vertical_forces(self) -> np.ndarray:
        """The complete column's vertical-force programme solved by the interior point method:
        (2V or 3V,) float, brick weights. An interior solution spreads the load over every
        support it can, where the simplex stops at a vertex with most forces zero: it is the
        load paths' reference, and a large column's verdict."""
        n = self.contacts.n_bricks
        block, cost, ub, _, rhs, _, _ = self.programme(n, friction=False)
        return interior_point(block, cost, ub, rhs, "vertical-force programme of the column",
                              order=self.row_order(n, friction=False))

    @property
    def _reference_bricks(self) -> int:
        """The bricks the load paths' references hold: all, or those before the first brick with
        nothing under it."""
        return int(self.contacts.floating[0]) if len(self.contacts.floating) else self.contacts.n_bricks

    def _friction_solution_of(self, n: int) -> np.ndarray:
        """The friction programme of the first ``n`` bricks solved by the interior point method:
        every column, brick weights."""
        block, cost, ub, kind, rhs, _, _ = self.programme(n, friction=True)
        # dry, an iterate that proves they stand is their answer: a load paths' reference as
        # spread (measured: a 200-course `concave-decagon`'s 11 -> 7 iterations, 0.77 -> 0.55 s)
        accept, keep = (certificate_test(block, kind, rhs, n), kind == 0) if self.model.dry else (None, None)
        return interior_point(block, cost, ub, rhs, f"equilibrium programme of {n} bricks",
                              almost=lambda x: self._clearly_falls(x, kind, n), order=self.row_order(n, friction=True),
                              accept=accept, keep=keep)

    @cached_property
    def friction_solution(self) -> np.ndarray:
        """The friction programme of the bricks the references hold (:attr:`friction_reference`),
        solved by the interior point method: every column, brick weights."""
        return self._friction_solution_of(self._reference_bricks)

    def friction_reference_of(self, n_bricks: int) -> tuple[np.ndarray, int]:
        """The friction load paths' reference for the states up to ``n_bricks`` bricks, and the
        bricks it holds: (V x edges,) float, the interior least-tension solution of the friction
        programme of those bricks (later bricks 0), or of the complete column's where that is
        known or asked for (:attr:`friction_reference`). A tall column that falls early asks
        only of the states it reaches (measured: a 1,000-course `triangle`, which falls at state
        163, asked its 10,000 bricks' programme, 3 s, at state 100)."""
        n_ref = self._reference_bricks
        if n_bricks >= n_ref or "friction_solution" in self.__dict__:
            return self.friction_reference, n_ref
        return self._reference_from(self._friction_solution_of(n_bricks)), n_bricks

    def _reference_from(self, x) -> np.ndarray:
        kind = self.friction[3]
        out = np.zeros(int(np.sum(kind == 0)))
        size = x[kind[:len(x)] == 0]
        out[:len(size)] = size
        return out

    @cached_property
    def friction_reference(self) -> np.ndarray:
        """(V x edges,) float: the friction load paths' reference, the interior least-tension
        solution of the complete column's friction programme (of the bricks before the first
        with nothing under it; later bricks 0), along every edge of every vertex's friction
        pyramid, brick weights. Dry joints."""
        return self._reference_from(self.friction_solution)

    @cached_property
    def reference_forces(self) -> np.ndarray:
        """(V,) float: the load paths' reference, the interior vertical forces of the complete
        column, or of the bricks before the first with nothing under it (later bricks 0): the
        compression at each vertex, or with mortar its size, compression or the mortar's pull."""
        n = self._reference_bricks
        if n == self.contacts.n_bricks:
            x = self.column_vertical_forces
        else:
            block, cost, ub, _, rhs, _, _ = self.programme(n, friction=False)
            x = interior_point(block, cost, ub, rhs, f"vertical-force programme of {n} bricks",
                               order=self.row_order(n, friction=False))
        kind = self.vertical[3][:len(x)]  # per column: 0 contact force, 1 mortar, 2 beyond
        out = np.zeros(self.contacts.n_vertices)
        size = x[kind == 0] + (x[kind == 1] if not self.model.dry else 0.0)  # one of the two is ~0 at a vertex
        out[:len(size)] = size
        return out

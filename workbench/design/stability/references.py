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

from workbench.design.stability.lp import interior_point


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
        return interior_point(block, cost, ub, rhs, f"equilibrium programme of {n} bricks",
                              almost=lambda x: self._clearly_falls(x, kind, n), order=self.row_order(n, friction=True))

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

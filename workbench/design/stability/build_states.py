"""Every build state of a column in build order, up to the first that does not stand.

Most states are proven to stand by their load paths (:mod:`~workbench.design.stability.load_paths`):
one linear rule per brick passes its load down, every state's forces follow from one triangular
solve, and a state whose forces are all compressions stands. The rules are tried in the order of
:data:`LOAD_PATH_SHARES`, each made the first time a state fails every rule before it. A state no
rule proves is decided by the vertical-force programme of the complete column, kept in HiGHS and
grown state by state, restarting from the previous basis (a few pivots per placement instead of
a fresh solve); only where it needs tension does the friction programme decide, grown and
warm-started the same way.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from workbench.design.stability.load_paths import LoadPaths, weights_from
from workbench.design.stability.lp import GrowingProgramme
from workbench.design.stability.model import STANDS_TOLERANCE_W, AnalysisCancelled
from workbench.design.stability.programmes import EquilibriumSystem, StateResult

#: The load-path rules of the build-state sweep, tried in this order: each weights a brick's
#: supports by the complete column's interior vertical forces plus this share of their mean.
#: Measured: 1e-3 proves every state of `square` and `triangle` up to 1,000 bricks; the wider
#: shares prove most of `concave-decagon`'s, whose partial layers load their bricks off-centre.
LOAD_PATH_SHARES = (1e-3, 0.1, 1.0)


@dataclass(frozen=True)
class Sweep:
    """Every build state in build order: the first that does not stand (None: none), how many
    states their load paths proved and how many a programme decided, and the wall time in s."""

    failing: StateResult | None
    by_load_paths: int
    by_programme: int
    time_s: float


def load_path_rule(system: EquilibriumSystem, share: float) -> LoadPaths:
    """The load-path rule weighted by the reference forces
    (:attr:`~workbench.design.stability.programmes.EquilibriumSystem.reference_forces`) plus
    ``share`` of each brick's mean."""
    a, _, _, kind, rhs, _, _ = system.vertical
    vertex_upper = system.contacts.upper[system.contacts.vertex_contact]
    weights = weights_from(system.reference_forces, vertex_upper, share)
    capacity = None if system.model.dry else system.vertex_capacity_w
    return LoadPaths(a[:, kind == 0], vertex_upper, rhs, weights, tension_tolerance_w=STANDS_TOLERANCE_W,
                     capacity_w=capacity)


class DryProofs:
    """The quick proofs that a build state of ``system`` stands: its load paths, then the
    vertical-force programme grown state by state. ``stands(k)`` is False where neither proves
    it (the friction programme must decide); states must be asked in build order."""

    def __init__(self, system: EquilibriumSystem):
        self.system = system
        contacts = system.contacts
        self.first_vertex = contacts.first_vertex[np.searchsorted(contacts.upper, np.arange(contacts.n_bricks + 1))]
        self._rules: list[LoadPaths] = []
        self._vertical: GrowingProgramme | None = None
        self.by_load_paths = 0

    def by_paths(self, k: int) -> bool:
        for i, share in enumerate(LOAD_PATH_SHARES):
            if i == len(self._rules):
                self._rules.append(load_path_rule(self.system, share))
            if self._rules[i].stands(k):
                self.by_load_paths += 1
                return True
        return False

    def stands(self, k: int) -> bool:
        if self.by_paths(k):
            return True
        self._vertical = self._vertical or GrowingProgramme(self.system.vertical, self.first_vertex)
        # The objective bounds the tension beyond the mortar from above (mortar costs a little).
        return self._vertical.solve(k) <= STANDS_TOLERANCE_W * k


def sweep_build_states(system: EquilibriumSystem, cancelled=None, start: int = 1) -> Sweep:
    """Every build state of ``system``'s column in build order from the first ``start`` bricks,
    up to the first that does not stand (see the module docstring). ``cancelled``: a callable
    checked between states; when it returns True,
    :class:`~workbench.design.stability.model.AnalysisCancelled` is raised."""
    t0 = time.perf_counter()
    n = system.contacts.n_bricks
    proofs = DryProofs(system)
    friction = None
    floating = set(int(b) for b in system.contacts.floating)
    checked = 0

    def sweep(failing=None):
        return Sweep(failing, proofs.by_load_paths, checked - proofs.by_load_paths, time.perf_counter() - t0)

    for k in range(start, n + 1):
        if cancelled is not None and cancelled():
            raise AnalysisCancelled()
        if k - 1 in floating:
            return sweep(system.solve_state(k))
        checked += 1
        if proofs.stands(k):
            continue
        friction = friction or GrowingProgramme(system.friction, proofs.first_vertex)
        t1 = time.perf_counter()
        friction.solve(k)
        kind, n_dir = friction.kind, friction.n_dir
        n_v = int(proofs.first_vertex[k])
        r = system.state_result(k, friction.solution(k), kind[:n_dir * n_v], n_dir, n_v, "friction model",
                                (friction.n_rows * k, n_dir * n_v), time.perf_counter() - t1, least_tension=True)
        if not r.stands:
            return sweep(r)
    return sweep()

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
    return LoadPaths(a[:, kind == 0], vertex_upper, rhs, weights, tension_tolerance_w=STANDS_TOLERANCE_W)


def sweep_build_states(system: EquilibriumSystem, cancelled=None) -> Sweep:
    """Every build state of ``system``'s column in build order, up to the first that does not
    stand (see the module docstring). ``cancelled``: a callable checked between states; when it
    returns True, :class:`~workbench.design.stability.model.AnalysisCancelled` is raised."""
    t0, by_paths, by_programme = time.perf_counter(), 0, 0
    contacts = system.contacts
    n = contacts.n_bricks
    first_vertex = contacts.first_vertex[np.searchsorted(contacts.upper, np.arange(n + 1))]
    vertical = friction = None
    floating = set(int(b) for b in contacts.floating)
    rules: list[LoadPaths] = []

    def proven(k):
        for i, share in enumerate(LOAD_PATH_SHARES):
            if i == len(rules):
                rules.append(load_path_rule(system, share))
            if rules[i].stands(k):
                return True
        return False

    def sweep(failing=None):
        return Sweep(failing, by_paths, by_programme, time.perf_counter() - t0)

    for k in range(1, n + 1):
        if cancelled is not None and cancelled():
            raise AnalysisCancelled()
        if k - 1 in floating:
            return sweep(system.solve_state(k))
        if proven(k):
            by_paths += 1
            continue
        by_programme += 1
        vertical = vertical or GrowingProgramme(system.vertical, first_vertex)
        # The objective bounds the tension beyond the mortar from above (mortar costs a little).
        if vertical.solve(k) <= STANDS_TOLERANCE_W * k:
            continue
        friction = friction or GrowingProgramme(system.friction, first_vertex)
        t1 = time.perf_counter()
        friction.solve(k)
        kind, n_dir = friction.kind, friction.n_dir
        n_v = int(first_vertex[k])
        r = system.state_result(k, friction.solution(k), kind[:n_dir * n_v], n_dir, n_v, "friction model",
                                (friction.n_rows * k, n_dir * n_v), time.perf_counter() - t1, least_tension=True)
        if not r.stands:
            return sweep(r)
    return sweep()

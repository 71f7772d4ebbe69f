"""The least mortar a column needs: the least joint tensile strength at which every build state
stands, the state that needs it, and the courses whose bed joints must be mortared.

For one build state the least strength is a linear programme: the friction programme of
:mod:`~workbench.design.stability.programmes` with the tension at each joint vertex bounded by
the strength times the vertex's share of the joint's area (the mortar model of
``joint_tensile_mpa``), no tension beyond it, and the strength itself the objective (in kPa, so
that a small cost on the tension, which keeps each solution's mortared joints few, cannot move
it). It is kept in HiGHS and solved only for the build states the ordinary sweep finds failing.

Nothing it finds is shown unchecked: the courses that carry tension in those states' solutions
make a mortar plan, and the ordinary build-state sweep (another formulation: a fixed strength,
the least tension beyond it) confirms that every state stands with mortar of ``(1 + BRACKET)``
times the least strength in those courses alone, while the binding state's own friction
programme confirms that it needs more than ``1 / (1 + BRACKET)`` times it. The answer is within ``(1 + BRACKET)^2`` of the
least strength: 1 %.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp

from workbench.design.stability.build_states import sweep_build_states
from workbench.design.stability.lp import GrowingProgramme, simplex
from workbench.design.stability.model import MORTAR_COST, STANDS_TOLERANCE_W
from workbench.design.stability.programmes import EquilibriumSystem

#: The least strength is bracketed between its value / (1 + BRACKET) (a state fails) and
#: (1 + BRACKET) x its value (every state stands): the answer is within 1 %.
BRACKET = 0.005
#: The strongest joint the model takes (JointModel's bound): no mortar comes near it.
MAX_MPA = 100.0
_KPA_PER_MPA = 1e3


@dataclass(frozen=True)
class LeastMortar:
    """The least mortar a column needs to stand in every build state.

    mpa : a joint tensile strength, MPa, at which every build state stands with ``layers``
        mortared, confirmed by the build-state sweep; within 1 % of the least (0.0: the column
        stands dry; None: no mortar helps, see ``reason``).
    binding_state : bricks in the build state that needs it (None when dry or none helps).
    layers : the layers whose bed joints are mortared (layer indices, 0 on the ground).
    area_m2 : total contact area of those bed joints, m^2.
    residual_w : the largest equilibrium residual of the certificates, brick weights.
    reason : why no mortar helps ("" when one does).
    time_s : wall time.
    """

    mpa: float | None
    binding_state: int | None
    layers: tuple[int, ...]
    area_m2: float
    residual_w: float
    reason: str
    time_s: float

    @property
    def dry(self) -> bool:
        return self.mpa == 0.0


class _LeastStrength(GrowingProgramme):
    """The least-strength programme of every build state, grown state by state: the friction
    columns (tension beyond the mortar closed), one row per vertex (tension <= strength x
    capacity) and the strength as the last column, in kPa."""

    def __init__(self, unit: EquilibriumSystem, first_vertex):
        a, cost, ub, kind, rhs, n_rows, n_dir = unit.friction
        cap_w = unit.vertex_capacity_w / _KPA_PER_MPA  # per kPa
        v = len(cap_w)
        mortar_cols = np.flatnonzero(kind == 1)  # one per vertex, in vertex order
        self.n_cols = a.shape[1]
        rows = sp.csc_matrix((np.ones(v), (np.arange(v), mortar_cols)), shape=(v, self.n_cols))
        strength = sp.csc_matrix(np.r_[np.zeros(a.shape[0]), -cap_w][:, None])
        a_all = sp.hstack([sp.vstack([a, rows]), strength], format="csc")
        cost_all = np.r_[np.where(kind == 1, MORTAR_COST, 0.0), 1.0]
        ub_all = np.r_[np.where(kind == 2, 0.0, np.inf), np.inf]
        super().__init__((a_all, cost_all, ub_all, np.r_[kind, 3], rhs, n_rows, n_dir), first_vertex,
                         leading_block=False)
        h = self.h
        extra = np.arange(a.shape[0], a.shape[0] + v, dtype=np.int32)
        h.changeRowsBounds(v, extra, np.full(v, -self._highspy.kHighsInf), np.zeros(v))
        h.changeColsBounds(1, np.array([self.n_cols], dtype=np.int32), np.zeros(1), np.full(1, self._highspy.kHighsInf))
        self._a, self._rhs_rows = a, rhs

    def strength_mpa(self) -> float:
        return float(np.asarray(self.h.getSolution().col_value)[self.n_cols]) / _KPA_PER_MPA

    def residual_w(self, k: int) -> float:
        """The largest equilibrium residual of state k's last solution, brick weights."""
        x = self.solution(k)
        m = len(x)
        a = self._a
        block = sp.csc_matrix((a.data[:a.indptr[m]], a.indices[:a.indptr[m]], a.indptr[:m + 1]),
                              shape=(self.n_rows * k, m))
        return float(np.max(np.abs(block @ x - self._rhs_rows[:self.n_rows * k]), initial=0.0))


def least_mortar(dry: EquilibriumSystem, cancelled=None, dry_failing: int | None | bool = False) -> LeastMortar:
    """The least mortar that makes every build state of ``dry``'s column stand (see the module
    docstring). ``dry`` is the column's system under its dry joint model (its friction and
    density are kept). ``cancelled``: a callable checked between states; when it returns True,
    :class:`~workbench.design.stability.model.AnalysisCancelled` is raised. ``dry_failing``: the
    first dry state that falls when the caller's sweep knows it (None: every state stands dry).

    The sweep runs with a strength and a plan and stops at the first state they do not hold;
    that state's least-strength programme raises the strength to its need (when it needs more)
    and adds the courses its solution mortars, and the sweep goes on from that state: the states
    before it stood with less and stand with more. Few states are solved for their strength.
    """
    t0 = time.perf_counter()
    column, contacts = dry.column, dry.contacts
    n = contacts.n_bricks

    def result(mpa, binding=None, layers=(), residual=0.0, reason=""):
        area = float(contacts.area_m2[np.isin(column.layer[contacts.upper], layers)].sum()) if layers else 0.0
        return LeastMortar(mpa, binding, tuple(layers), area, residual, reason, time.perf_counter() - t0)

    if len(contacts.floating):
        return result(None, reason=f"brick {int(contacts.floating[0])} has nothing under it: no mortar holds it")
    first_vertex = contacts.first_vertex[np.searchsorted(contacts.upper, np.arange(n + 1))]
    unit = EquilibriumSystem(column, contacts, replace(dry.model, joint_tensile_mpa=1.0, mortar_layers=None))
    if dry_failing is False:
        failing = sweep_build_states(dry, cancelled).failing
        dry_failing = None if failing is None else failing.n_bricks
    if dry_failing is None:
        return result(0.0)
    least, binding, residual, plan, k = 0.0, None, 0.0, (), dry_failing
    system = dry
    # The complete column usually needs the most: its need first saves most restarts.
    programme = _LeastStrength(unit, first_vertex)
    state = n
    while True:
        programme.solve(state)
        residual = max(residual, programme.residual_w(state))
        need = programme.strength_mpa()
        if need > least:
            least, binding = need, state
        x = programme.solution(state)
        mortar = x[programme.kind[:len(x)] == 1]
        carrying = contacts.upper[contacts.vertex_contact[:len(mortar)][mortar > STANDS_TOLERANCE_W]]
        grown = tuple(sorted(set(plan) | set(int(v) for v in column.layer[carrying])))
        mpa = least * (1 + BRACKET)
        if mpa > MAX_MPA:
            return result(None, binding, reason=f"it needs joints of {least:.3g} MPa, beyond any mortar "
                                                f"(the model takes up to {MAX_MPA:g} MPa)")
        if grown == plan and system.model.joint_tensile_mpa == mpa:
            raise RuntimeError(f"least mortar: state {k} fails with mortar of {mpa:.4g} MPa in "
                               f"{len(plan)} courses, and its own solution needs no more")
        plan = grown
        system = EquilibriumSystem(column, contacts, replace(dry.model, joint_tensile_mpa=mpa, mortar_layers=plan))
        failing = sweep_build_states(system, cancelled, start=k).failing
        if failing is None:
            break
        k = state = failing.n_bricks
        if state < programme.k:
            programme = _LeastStrength(unit, first_vertex)
    below = EquilibriumSystem(column, contacts, replace(dry.model, joint_tensile_mpa=least / (1 + BRACKET)))
    # Its friction programme, by the dual simplex: measured faster here than the interior point
    # method (0.18 against 0.29 s on `polynomial`'s 170 bricks), and exact at a vertex.
    block, cost, ub, kind, rhs, _, _ = below.programme(binding, friction=True)
    beyond = float(np.sum(simplex(block, cost, ub, rhs, f"friction programme of {binding} bricks",
                                  presolve=False)[kind == 2]))
    if beyond <= STANDS_TOLERANCE_W * binding:
        raise RuntimeError(f"least mortar: state {binding} stands below its least strength {least:.4g} MPa")
    return result(system.model.joint_tensile_mpa, binding, plan, residual)

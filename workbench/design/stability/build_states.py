"""Every build state of a column in build order, up to the first that does not stand.

Most states are proven to stand by their load paths (:mod:`~workbench.design.stability.load_paths`):
one linear rule per brick passes its load down, every state's forces follow from one triangular
solve, and a state whose forces are all compressions stands. The rules are tried in the order of
:data:`LOAD_PATH_SHARES`, each made the first time a state fails every rule before it. A state no
rule proves is decided by the vertical-force programme of the complete column, kept in HiGHS and
grown state by state, restarting from the previous basis (a few pivots per placement instead of
a fresh solve); only where it needs tension does the friction programme decide, grown and
warm-started the same way.

With dry joints the sweep carries each state's certificate to the next instead
(:mod:`~workbench.design.stability.continuation`): one brick's weight passed down in proportion
to the forces already there, without friction first and with it from the first state that needs
it. Only where that would pull somewhere is the state decided by its own programme, solved by the
interior point method, whose spread solution the continuation restarts from. A fixed rule's
errors grow as they go down a tall column (measured: about 2 % a course on `square`), so from
about 130 courses it proves no state, where the continuation goes on: every state of a
250-course `square` (2,000 bricks) from one restart. In taller columns a base under a floor near
the top answers for the bricks deep down, and a pull near the ground is repaired there: every
state of a 1,250-course `square` (10,000 bricks), and of a 200-course `concave-decagon` with
friction, without a programme.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from workbench.design.stability.continuation import Continuation
from workbench.design.stability.load_paths import RESIDUAL_TOLERANCE_W, LoadPaths, weights_from
from workbench.design.stability.lp import GrowingProgramme, WarmStart, interior_point
from workbench.design.stability.model import STANDS_TOLERANCE_W, AnalysisCancelled
from workbench.design.stability.normal_equations import Band, band_of, leading_band, one_blas_thread
from workbench.design.stability.parallel_sweep import split_state, sweep_in_two
from workbench.design.stability.programmes import EquilibriumSystem, StateResult
from workbench.design.stability.references import certificate_test

#: The load-path rules of the build-state sweep, tried in this order: each weights a brick's
#: supports by the complete column's interior vertical forces plus this share of their mean.
#: Measured: 1e-3 proves every state of `square` and `triangle` up to 1,000 bricks; the wider
#: shares prove most of `concave-decagon`'s, whose partial layers load their bricks off-centre.
LOAD_PATH_SHARES = (1e-3, 0.1, 1.0)


@dataclass(frozen=True)
class Sweep:
    """Every build state in build order: the first that does not stand (None: none), how many
    states their load paths proved (a fixed rule's, or the certificate of the state before
    carried one brick further) and how many a programme decided, the wall time in s, and the
    first state a second process swept (None: this one swept them all;
    :mod:`~workbench.design.stability.parallel_sweep`)."""

    failing: StateResult | None
    by_load_paths: int
    by_programme: int
    time_s: float
    split_at: int | None = None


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
    """The quick proofs that a build state of ``system`` stands: its load paths
    (:meth:`by_paths`), then the vertical-force programme grown state by state
    (:meth:`by_vertical_forces`); where neither proves it, the friction programme must decide.
    States must be asked in build order."""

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
                self._proven_by = i
                return True
        return False

    def proven_forces(self, k: int) -> np.ndarray:
        """The vertical forces (V,) of the rule that proved state ``k`` last (:meth:`by_paths`)."""
        return self._rules[self._proven_by].state_forces(k)

    def by_vertical_forces(self, k: int) -> bool:
        """State ``k`` decided by the vertical-force programme grown state by state."""
        self._vertical = self._vertical or GrowingProgramme(self.system.vertical, self.first_vertex)
        # The objective bounds the tension beyond the mortar from above (mortar costs a little).
        return self._vertical.solve(k) <= STANDS_TOLERANCE_W * k


#: From this many bricks on, a state of a dry column that its certificate carried from the state
#: before does not prove is decided by its programme solved by the interior point method, whose
#: spread solution the continuation restarts from; in smaller states the fixed rules and the
#: programmes grown state by state (a few simplex pivots each) are cheaper.
INTERIOR_FROM_BRICKS = 300
#: A vertical-force certificate restarted from a state's programme that could not be carried this
#: many states further is not restarted so again: the state is decided by its friction
#: programme, and the friction continuation carries on from there (friction gives the carrying
#: room that vertical forces alone do not; the verdict is the friction model's either way).
#: Measured on a 5-point star turned 8 degrees a course: its vertical-force carrying failed 10
#: to 25 courses down from about 17 courses on, one or two states after every restart, and 416
#: of a 60-course column's 600 states went to their programmes (10 s), 1,816 of a 200-course
#: one's 2,000 (161 s); so, 137 (4 s) and 174 (30 s), and with the handover under 300 bricks
#: (below) 11 (2.6 s) and 51 (22 s).
VERTICAL_RESTART_STATES = 16
#: Under :data:`INTERIOR_FROM_BRICKS` bricks, from this many on, a state whose vertical-force
#: carrying failed at least this many courses under its top (a change grown on its way down, not
#: a brick that cannot stand), or whose friction carrying failed, and that no load-path rule
#: proves is decided by its friction programme, whose solution the friction continuation carries
#: on from; the grown programmes would decide every state after it one by one (the 8-degree
#: star above: 108 states, 172 to 299).
HANDOVER_FROM_BRICKS = 100
HANDOVER_DEPTH_COURSES = 4


def sweep_build_states(system: EquilibriumSystem, cancelled=None, start: int = 1,
                       friction_column: bool | None = None, workers: int = 1) -> Sweep:
    """Every build state of ``system``'s column in build order from the first ``start`` bricks,
    up to the first that does not stand (see the module docstring). ``cancelled``: a callable
    checked between states; when it returns True,
    :class:`~workbench.design.stability.model.AnalysisCancelled` is raised. ``friction_column``:
    whether the complete column stands with friction only, where the caller knows it from its
    verdict (None: asked here of columns from :data:`INTERIOR_FROM_BRICKS` bricks). ``workers``:
    the processes the states may be swept by (two split a tall dry column's,
    :mod:`~workbench.design.stability.parallel_sweep`; the answer is the same)."""
    n = system.contacts.n_bricks
    # One BLAS thread: the sweep's factorisations and solves are small (a slab's: 480 rows, 60
    # right-hand sides, about 1 ms), and threads that wait for a busy core made them 10 to 50
    # times slower (measured, 2 cores, another process running).
    with one_blas_thread():
        if system.model.dry and start == 1 and friction_column is None:
            # A column that only friction holds up has most states that only friction does
            # either: carried with friction from the start, its states decided by the interior
            # point method at every size (the grown programmes' answers, at a vertex, give the
            # continuation nothing to restart from). Measured: the 60-course `concave-decagon`'s
            # 600 states 7.2 -> 3.6 s, the 100-course one's 1,000 15.3 -> 4.6 s. Small columns
            # skip the question: it costs a friction programme of the whole column.
            friction_column = n >= INTERIOR_FROM_BRICKS and _stands_only_with_friction(system)
        friction_column = bool(friction_column) and system.model.dry
        split = split_state(start, n, workers, system.model.dry)
        if split is None:
            return _sweep(system, cancelled, start, n, friction_column)
        return sweep_in_two(_sweep, system, cancelled, start, split, n, friction_column)


def _sweep(system: EquilibriumSystem, cancelled, start: int, last: int, friction_column: bool, stop=None) -> Sweep:
    """The states ``start`` to ``last`` (see :func:`sweep_build_states`); ``stop(k)``: True where
    the range ends before state k (another process takes the rest,
    :func:`~workbench.design.stability.parallel_sweep.sweep_in_two`)."""
    t0 = time.perf_counter()
    proofs = DryProofs(system)
    friction = None
    floating = set(int(b) for b in system.contacts.floating)
    continued = system.model.dry
    modes: dict[bool, Continuation] = {}
    with_friction = friction_column  # dry: from the first state that needs friction, the friction continuation
    checked = by_continuation = 0
    restarted_at: dict[bool, int] = {}  # the state each continuation last restarted from
    warm = {True: WarmStart(), False: WarmStart()}  # the last state's programme solved, by friction
    bands = StateBands(system)
    layer = system.column.layer

    def sweep(failing=None):
        proven = proofs.by_load_paths + by_continuation
        return Sweep(failing, proven, checked - proven, time.perf_counter() - t0)

    def restart(k: int, friction_mode: bool, x, kind, block, rhs):
        # A certificate's tension (within the tolerance) is dropped: its residual is stated with
        # it, and too large a one does not restart the continuation.
        comp = np.flatnonzero(kind == 0)
        residual = float(np.abs(block[:, comp] @ x[comp] - rhs).max(initial=0.0))
        if residual <= RESIDUAL_TOLERANCE_W * k:
            restarted_at[friction_mode] = k
            cont = modes.get(friction_mode) or modes.setdefault(friction_mode,
                                                                continued_load_paths(system, friction_mode, k))
            certificate = np.zeros(len(cont.x))
            certificate[:len(comp)] = x[comp]
            cont.restart(k, certificate, residual)

    if continued and start == 1:
        modes[with_friction] = continued_load_paths(system, with_friction)
    for k in range(start, last + 1):
        if stop is not None and stop(k):
            break
        if cancelled is not None and cancelled():
            raise AnalysisCancelled()
        if k - 1 in floating:
            return sweep(system.solve_state(k))
        checked += 1
        cont = modes.get(with_friction)
        if cont is not None and cont.k == k - 1 and cont.k >= cont.reference_bricks:
            cont.reference[:], cont.reference_bricks = system.friction_reference_of(
                REFERENCE_GROWTH * cont.reference_bricks)
        if cont is not None and cont.k == k - 1 and cont.add() and cont.residual_w <= RESIDUAL_TOLERANCE_W * k:
            by_continuation += 1
            continue
        if continued and (k >= INTERIOR_FROM_BRICKS or friction_column):
            if not with_friction and k - restarted_at.get(False, -VERTICAL_RESTART_STATES) <= VERTICAL_RESTART_STATES:
                with_friction = True
            r, x, kind, block, rhs = _by_interior_point(system, k, with_friction, warm, bands)
            if not r.stands:
                return sweep(r)
            with_friction = r.proof == "friction model"
            restart(k, with_friction, x, kind, block, rhs)
            continue
        if proofs.by_paths(k):
            if continued and not with_friction:
                block, _, _, kind, rhs, _, _ = system.programme(k, friction=False)
                restart(k, False, proofs.proven_forces(k), kind[kind == 0], block[:, kind == 0], rhs)
            continue
        if (continued and k >= HANDOVER_FROM_BRICKS and cont is not None and cont.k == k - 1
                and (with_friction or layer[k - 1] - layer[max(cont.failed_brick, 0)] >= HANDOVER_DEPTH_COURSES)):
            # the carrying failed (the vertical forces' deep down), where the grown programmes
            # would decide every state from here on: friction carries on from this one's own
            r, x, kind, block, rhs = _by_interior_point(system, k, True, warm, bands)
            if not r.stands:
                return sweep(r)
            with_friction = True
            restart(k, True, x, kind, block, rhs)
            continue
        if proofs.by_vertical_forces(k):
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
        with_friction = continued
    return sweep()


def _stands_only_with_friction(system: EquilibriumSystem) -> bool:
    """The complete column needs tension without friction and none with it (its interior
    solutions, the continuations' references)."""
    n = system.contacts.n_bricks
    if len(system.contacts.floating) or not n:
        return False

    def tension(x, kind):
        return float(np.sum(x[kind[:len(x)] == 2]))

    if tension(system.column_vertical_forces, system.vertical[3]) <= STANDS_TOLERANCE_W * n:
        return False
    return tension(system.friction_solution, system.friction[3]) <= STANDS_TOLERANCE_W * n


#: A state decided by its programme within this many states of the last one so decided starts
#: from that one's solution (:func:`_by_interior_point`).
WARM_START_STATES = 8
#: :class:`StateBands` makes a band for at least this many bricks more than the state that asks,
#: and answers states from this many bricks on.
BAND_AHEAD_BRICKS = 500
LEADING_BAND_FROM_BRICKS = 300


class StateBands:
    """The bands of the states' programmes for the banded interior point method, each the
    leading block of one made for a taller state (:func:`~workbench.design.stability.
    normal_equations.leading_band`): a state's programme is a leading block of every later
    state's. That one is made for twice the bricks of the state that asks, or
    :data:`BAND_AHEAD_BRICKS` more, when a state beyond it asks: for every state of the column, at
    most twice the cost of one band of the complete column, where each state's own cost as much
    as a third of its solve (measured on a 200-course star turned 8 degrees a course: a
    1,900-brick friction programme's band 0.15 s, its leading block's 7 ms).

    Only from :data:`LEADING_BAND_FROM_BRICKS` bricks on, and only where the taller state's rows
    are in build order or in the stacked courses' order: then the leading block's order is the
    state's own (a reverse Cuthill-McKee order of a taller state does not keep its band narrow in
    a shorter one). A short state's own reverse Cuthill-McKee order, across its few courses, can
    be narrower than its stacked courses (measured on friction programmes: a 7-point star's up
    to 100 bricks, 23 to 83 rows against 101; a 6-point star's up to 60, a star turned 8 degrees
    a course up to 30), so short states make their own."""

    def __init__(self, system: EquilibriumSystem):
        self.system = system
        self._made: dict[bool, tuple[int, Band | None]] = {}

    def __call__(self, k: int, friction: bool) -> Band | None:
        """The band of state ``k``'s friction (or vertical-force) programme; None where the
        state makes its own."""
        system = self.system
        if k < LEADING_BAND_FROM_BRICKS:
            return None
        bricks, band = self._made.get(friction, (0, None))
        if bricks < k:
            bricks = min(system.contacts.n_bricks, max(2 * k, k + BAND_AHEAD_BRICKS))
            block, _, ub, _, _, n_dir, n_v = system.programme(bricks, friction=friction)
            upper = system.contacts.upper[system.contacts.vertex_contact[:n_v]]
            hint = system.row_order(bricks, friction)
            band = band_of(block, ub, hint, groups=np.repeat(upper, n_dir))
            if band is not None and band.order is not None and not np.array_equal(band.order, hint):
                band = None
            self._made[friction] = (bricks, band)
        return None if band is None else leading_band(band, *system.state_size(k, friction))


def _by_interior_point(system: EquilibriumSystem, k: int, with_friction: bool, warm: dict[bool, WarmStart],
                       bands: StateBands):
    """State ``k`` decided by its vertical-force programme (unless ``with_friction``), else its
    friction programme, both by the interior point method, started from the last state's
    solution of the same programme decided so (``warm``, by friction): (the StateResult, the
    solution, its columns' kinds, the programme's matrix and right-hand side).

    A state's programme is a leading block of every later one's, and where states go to their
    programmes one after another, the one before's solution is a good start (measured on a
    7-point star of 143 courses, whose states from about 370 on go to them every second to fourth
    state: iterations 29 -> 14 two states on; its states 1,000 to 1,148 72 to 80 -> 47 to 53 s).
    Only within :data:`WARM_START_STATES` states: a solution so started is not the optimal face's
    centre that a cold start tends to, and the carrying that restarts from it fails sooner
    (measured on a 6-point star of 167 courses, whose 12 to 14 programmes lie far apart: 15.6 ->
    19.6 s with every one started so)."""
    for friction in ((True,) if with_friction else (False, True)):
        t1 = time.perf_counter()
        block, cost, ub, kind, rhs, n_dir, n_v = system.programme(k, friction=friction)
        start = warm[friction]
        if k - start.at > WARM_START_STATES:
            start.forget()
        x = interior_point(block, cost, ub, rhs, f"equilibrium programme of {k} bricks",
                           order=system.row_order(k, friction), warm=start, band=bands(k, friction),
                           accept=certificate_test(block, kind, rhs, k), keep=kind == 0)
        start.at = k
        r = system.state_result(k, x, kind, n_dir, n_v, "friction model" if friction else "vertical forces",
                                block.shape, time.perf_counter() - t1, least_tension=friction)
        if r.stands:
            break
    return r, x, kind, block, rhs


#: From this many bricks on, the vertical forces' continuation carries each state down to a floor
#: a few courses under the top, the base under it answering as one body
#: (:mod:`~workbench.design.stability.base_response`). Not with friction: measured on a
#: 100-course `concave-decagon`, a base answered 20 to 35 states before a friction force of it
#: would have pulled, which its factorisation (0.1 to 0.7 s) does not repay.
BASE_FROM_BRICKS = 600
#: From this many bricks on, the friction continuation carries each state down to a floor a few
#: courses under the top, a chain of slabs under it answering
#: (:mod:`~workbench.design.stability.slab_chain`; measured on a 200-course `concave-decagon`,
#: 2,000 states in 2.7 s either way; carried brick by brick alone, a 300-course one went to a
#: programme at nearly every state past 230 courses).
SLABS_FROM_BRICKS = 600


#: A friction continuation started at state k of a column whose complete friction programme is
#: not solved takes its reference from the programme of the first ``max(REFERENCE_FROM_BRICKS,
#: REFERENCE_GROWTH k)`` bricks, solved again for this many times as many when the states reach
#: them (:meth:`~workbench.design.stability.programmes.EquilibriumSystem.friction_reference_of`).
REFERENCE_FROM_BRICKS = 1000
REFERENCE_GROWTH = 4


def continued_load_paths(system: EquilibriumSystem, friction: bool, start: int | None = None) -> Continuation:
    """The continuation of the dry vertical-force (or friction) programme's compression columns,
    weighted towards the complete column's interior solution (with friction and a ``start``
    state, that of the states up to :data:`REFERENCE_GROWTH` times as far, at least
    :data:`REFERENCE_FROM_BRICKS`, where the complete column's is not known)."""
    a, _, _, kind, rhs, _, _ = system.friction if friction else system.vertical
    held = None
    if not friction:
        reference = system.reference_forces
    elif start is None:
        reference = system.friction_reference
    else:
        reference, held = system.friction_reference_of(max(REFERENCE_FROM_BRICKS, REFERENCE_GROWTH * start))
    return Continuation(a[:, kind == 0], system.vertex_columns(friction), rhs, reference, layer=system.column.layer,
                        base_from_bricks=None if friction else BASE_FROM_BRICKS,
                        slabs_from_bricks=SLABS_FROM_BRICKS if friction else None, reference_bricks=held,
                        brick_order=system.stacked_bricks)

"""A tall column's base as a chain of slabs (friction): a slab takes exactly the increments handed
to it and hands the rest on, a hold keeps the slab's equations, the anchor's bound covers every
force it does not evaluate, and certificates carried over a chain balance every brick within
their stated residual and agree with fresh solves."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.design import generate_column, preset
from workbench.design.stability import JointModel
from workbench.design.stability.base_response import base_response, recentred
from workbench.design.stability.build_states import (
    continued_load_paths,
    sweep_build_states,
)
from workbench.design.stability.contacts import column_contacts
from workbench.design.stability.normal_equations import band_of
from workbench.design.stability.programmes import EquilibriumSystem
from workbench.design.stability.slab import HUGE_PAGES_FROM_BYTES, SlabBuffers, _zeros
from workbench.design.stability.slab_chain import (
    RECENTRED_SHARE,
    RECENTRED_STEP,
    SLAB_BLEND,
    SlabChain,
)
from workbench.design.stability.slab_kernels import TAU_FLOOR


def _system(column):
    return EquilibriumSystem(column, column_contacts(column), JointModel())


@pytest.fixture(scope="module")
def carried():
    """A 12-course star column carried with friction to its last state, and its programme."""
    c = generate_column(preset("concave-decagon", layers=12))
    s = _system(c)
    cont = continued_load_paths(s, friction=True)
    while cont.k < len(c) and cont.add():
        pass
    assert cont.k == len(c)
    a, _, _, kind, rhs, r, _ = s.friction
    return c, cont, a[:, kind == 0], rhs, r


def _chain(c, cont, courses=3):
    chain = SlabChain(cont._a, cont.r, cont.first_column, cont.low_brick, c.layer, cont.x.copy())
    assert chain.lay(int(np.searchsorted(c.layer, 10)), courses)
    return chain


@pytest.mark.parametrize("blend", [0.0, SLAB_BLEND, 3.0])
def test_a_slab_takes_its_increments_exactly_and_hands_the_rest_on(carried, blend):
    c, cont, a, _, r = carried
    lowest, floor = int(np.searchsorted(c.layer, 4)), int(np.searchsorted(c.layer, 8))
    bricks = np.unique(cont.low_brick[cont.first_column[floor]:cont.first_column[floor + 10]])
    dofs = (r * bricks[:, None] + np.arange(r)).ravel()
    slab = base_response(cont._a, r, cont.first_column, cont.x, floor, dofs, lowest, share=0.0, light=0.5,
                         reference=cont.reference, blend=blend)
    # weights: each force, and the reference's shape at the size of what its brick carries
    c0, c1 = cont.first_column[lowest], cont.first_column[floor]
    brick = cont.column_upper[c0:c1]
    x, ref = cont.x[c0:c1], cont.reference[c0:c1]
    size = np.bincount(brick - lowest, weights=x) / np.bincount(brick - lowest, weights=ref)
    heavy = slab.weights > 0
    assert np.allclose(slab.weights[heavy], (x + blend * size[brick - lowest] * ref)[heavy], rtol=1e-12, atol=0)
    d_f = np.random.default_rng(1).normal(size=len(dofs))
    dx = np.zeros(a.shape[1])
    dx[cont.first_column[lowest]:cont.first_column[floor]] = slab.forces(d_f) - slab.x0
    change = a @ dx
    # its own bricks take exactly the increments at their dofs, and nothing elsewhere
    wanted = np.zeros(a.shape[0])
    wanted[dofs] = d_f
    own = slice(r * lowest, r * floor)
    assert np.abs(change[own] - wanted[own]).max() <= slab.residual_per_dof_w * np.abs(d_f).max() + 1e-14
    # the bricks under it carry what it hands on, and none above it changes
    below = np.zeros(a.shape[0])
    below[slab.out_dofs] = slab.out @ d_f
    assert np.allclose(-change[:r * lowest], below[:r * lowest], atol=1e-12)
    assert np.abs(change[r * floor:]).max() == 0
    # forces under half their brick's mean do not move
    light = slab.weights == 0
    assert light.any() and np.all(slab.e[light] == 0)
    # its rows taken in the stacked courses' order, the same map (the least-norm solution is
    # unique), to round-off
    stacked = base_response(cont._a, r, cont.first_column, cont.x, floor, dofs, lowest, share=0.0, light=0.5,
                            reference=cont.reference, blend=blend, brick_order=_system(c).stacked_bricks)
    assert np.allclose(stacked.e, slab.e, rtol=0, atol=1e-10 * np.abs(slab.e).max())
    assert np.allclose(stacked.out, slab.out, rtol=0, atol=1e-10 * np.abs(slab.out).max())
    assert np.array_equal(stacked.out_dofs, slab.out_dofs) and stacked.residual_per_dof_w <= 1e-9


@pytest.mark.parametrize("stacked", [False, True])
def test_a_slab_moved_towards_the_reference_keeps_every_equation_it_touches(carried, stacked):
    c, cont, a, _, r = carried
    lowest, floor = int(np.searchsorted(c.layer, 4)), int(np.searchsorted(c.layer, 8))
    c0, c1 = cont.first_column[lowest], cont.first_column[floor]
    order = _system(c).stacked_bricks if stacked else None
    x = cont.x.copy()
    # drifted: a third of its forces at zero, as a map that brought them there leaves them
    x[c0:c1][np.random.default_rng(3).random(c1 - c0) < 0.3] = 0.0
    x[c0:c1] = np.maximum(x[c0:c1], 0.0)
    moved, change = recentred(cont._a, r, cont.first_column, x, floor, lowest, cont.reference, RECENTRED_SHARE,
                              RECENTRED_STEP, order)
    dx = np.zeros(a.shape[1])
    dx[c0:c1] = moved - x[c0:c1]
    # every equation, its bricks' and those under and above them, as it was, to round-off
    assert change <= 1e-13 and np.abs(a @ dx).max() <= 1e-13 and np.abs(dx).max() > 1e-3
    assert np.all(moved >= 0.0)
    # nearer the reference's shape (each brick's at the size of what it carries), and a force
    # its map had left at zero given some of its brick's load where the shape has it
    brick = cont.column_upper[c0:c1] - lowest
    ref = cont.reference[c0:c1]
    target = ref * (np.bincount(brick, weights=x[c0:c1]) / np.bincount(brick, weights=ref))[brick]
    assert np.linalg.norm(moved - target) < np.linalg.norm(x[c0:c1] - target)
    lifted = (x[c0:c1] == 0.0) & (target > 0.0)
    assert lifted.any() and np.all(moved[lifted] > 0.0)
    # already in that shape, nothing moves
    x[c0:c1] = target
    same, change = recentred(cont._a, r, cont.first_column, x, floor, lowest, cont.reference, RECENTRED_SHARE,
                             RECENTRED_STEP, order)
    assert np.allclose(same, target, rtol=0, atol=1e-12) and change <= 1e-13


@pytest.mark.parametrize("few_weighted", [False, True])
def test_a_held_column_stays_where_it_is_and_the_slab_keeps_its_equations(carried, few_weighted):
    c, cont, a, _, r = carried
    chain = _chain(c, cont)
    slab = chain.slabs[1]
    base = slab.response
    cols = slice(cont.first_column[base.lowest], cont.first_column[base.floor])
    rng = np.random.default_rng(2)
    slab.inp[:] = 0.01 * rng.normal(size=len(base.dofs))
    before = slab.x0 + slab.e @ slab.inp
    loaded = np.flatnonzero(base.weights > 0)
    chosen = rng.choice(loaded, 5, replace=False)
    if few_weighted:
        # each contact's other columns weighted but three: they span less than a held column
        # needs, so its contact's lightest columns take a share too
        for column in chosen:
            label = slab.contact[column]
            group = slab.members[slab.starts[label]:slab.starts[label + 1]]
            others = group[group != column]
            base.weights[others[3:]] = 0.0
    held = []
    for column in chosen:
        if slab.hold(int(column)):
            held.append(int(column))
    assert len(held) >= 3 and slab.holds == len(held)
    # the forces now are unchanged; from now on the held ones do not move
    assert np.allclose(slab.x0 + slab.e @ slab.inp, before, atol=1e-12)
    later = slab.inp + rng.normal(size=len(base.dofs))
    after = slab.x0 + slab.e @ later
    assert np.allclose(after[held], before[held], atol=1e-12)
    # and the slab's equations take the increments as before, within the stated residual
    dx = np.zeros(a.shape[1])
    dx[cols] = after - base.x0
    wanted = np.zeros(a.shape[0])
    wanted[base.dofs] = later
    own = slice(r * base.lowest, r * base.floor)
    error = np.abs((a @ dx)[own] - wanted[own]).max()
    assert error <= slab.residual_w + slab.residual_per_dof_w * np.abs(later).max() + 1e-12 < 1e-8


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), size=st.floats(1e-3, 0.5), stray=st.floats(0.0, 1.0))
def test_the_forces_an_anchor_leaves_unevaluated_cannot_pull(carried, seed, size, stray):
    """Along the anchor's direction (the change from the anchor before) and off it, by as much
    as ``stray`` of the change: whatever the bound leaves unevaluated stays >= 0."""
    c, cont, *_ = carried
    chain = _chain(c, cont)
    rng = np.random.default_rng(seed)
    for slab in chain.slabs:
        d = len(slab.response.dofs)
        first, step = size * rng.normal(size=d), size * rng.normal(size=d)
        slab._anchor_at(first)
        slab._anchor_at(first + step)
        assert np.allclose(slab.direction, step, rtol=0, atol=1e-12) and TAU_FLOOR <= slab.tau <= 1.0
        for _ in range(5):
            inp = first + step + rng.uniform(-3.0, 3.0) * step + stray * size * rng.normal(size=d)
            clipped, column = slab.check(inp)
            forces = slab.x0 + slab.e @ inp
            if clipped is not None:  # nothing evaluated pulls, and so nothing at all
                assert forces.min() >= -1e-12
                assert clipped == pytest.approx(-forces[forces < 0].sum(), abs=1e-12)
            else:
                assert forces[column] == forces.min() < -1e-12


def test_a_chains_buffers_start_at_zero_and_place_slabs_one_after_the_other():
    big = _zeros((3, HUGE_PAGES_FROM_BYTES // 8), np.int64)  # in huge pages where the system has them
    assert big.shape == (3, HUGE_PAGES_FROM_BYTES // 8) and big.dtype == np.int64 and not big.any()
    big[2, -1] = 7
    assert big.sum() == 7
    buffers = SlabBuffers(n_columns=10, n_rows=6, cap=4)
    assert buffers.place(12, 8) == (0, 0) and buffers.place(20, 4) == (12, 8)
    with pytest.raises(ValueError, match="full"):
        buffers.place(9, 0)


@pytest.fixture
def small_slabs(monkeypatch):
    """Chains from 60 bricks on, slabs of 3 courses: a 30-course star column lays a chain, cuts
    new slabs from the top as it grows and holds forces, as a column of thousands does."""
    import workbench.design.stability.build_states as build_states
    import workbench.design.stability.continuation as continuation
    import workbench.design.stability.slab_chain as slab_chain

    monkeypatch.setattr(build_states, "SLABS_FROM_BRICKS", 60)
    monkeypatch.setattr(continuation, "BASE_PAUSE_STATES", 16)
    monkeypatch.setattr(slab_chain, "SLAB_COURSES", 3)


def _carried_with_friction(each_state):
    """A 30-course `concave-decagon` carried state by state with friction, ``each_state(system,
    continuation)`` called after each state carried; returns the column and the continuation."""
    c = generate_column(preset("concave-decagon", layers=30))
    s = _system(c)
    cont = continued_load_paths(s, friction=True)
    while cont.k < len(c) and cont.add():
        each_state(s, cont)
    return c, cont


@pytest.mark.parametrize("mode", ["holds", "laid anew", "own programme", "with the slab above"])
def test_certificates_over_a_chain_balance_every_brick_within_their_stated_residual(small_slabs, monkeypatch, mode,
                                                                                  friction_error):
    # A slab whose force would pull holds it; without holds it is laid anew; without that, its
    # forces are made anew by its own programme.
    import workbench.design.stability.slab_chain as slab_chain

    if mode != "holds":
        monkeypatch.setattr(slab_chain, "HOLDS_PER_STATE", 0)
    if mode in ("own programme", "with the slab above"):
        monkeypatch.setattr(slab_chain.SlabChain, "_relay", lambda self, j: False)
    windows = []
    if mode == "with the slab above":
        # a slab's own programme refused: the slab above it shares what it is handed
        solve_slabs = slab_chain.SlabChain._solve_slabs

        def two_or_more(self, first, j, d_f, restores):
            windows.append(j - first)
            return None if first == j else solve_slabs(self, first, j, d_f, restores)

        monkeypatch.setattr(slab_chain.SlabChain, "_solve_slabs", two_or_more)
    over = []

    def each_state(s, cont):
        chain = cont._chain
        if chain is not None:
            over.append(cont.k)
            # what the compiled step and the anchors did not evaluate does not pull either
            raw = min(float((slab.x0 + slab.e @ slab.inp).min()) for slab in chain.slabs)
            assert raw >= -1e-12
        if chain is not None and cont.k % 7 == 0:
            assert friction_error(s, cont) <= cont.residual_w + 1e-12 and cont.residual_w < 1e-8

    c, cont = _carried_with_friction(each_state)
    assert cont.k == len(c) and len(over) >= 200
    chain = cont._chain
    assert (sum(slab.holds for slab in chain.slabs) > 0) == (mode == "holds")
    assert (chain.relaid > 0) == (mode == "laid anew")
    assert (chain.resolved > 0) == (mode in ("own programme", "with the slab above"))
    assert (mode == "with the slab above") == (max(windows, default=0) > 0)
    # slabs were cut from the top as the column grew: the chain's floor follows it up
    assert c.layer[cont._chain.floor] >= c.layer[-1] - 6
    assert all(c.layer[slab.response.floor] - c.layer[slab.response.lowest] == 3 for slab in cont._chain.slabs[:-1])


def test_the_top_slab_evaluates_every_force_and_decides_as_an_anchored_one_would(small_slabs, monkeypatch):
    from workbench.design.stability.slab import Slab

    def carry(anchored_top: bool):
        c = generate_column(preset("concave-decagon", layers=30))
        cont = continued_load_paths(_system(c), friction=True)
        tops, first_anchors = set(), []
        while cont.k < len(c) and cont.add():
            chain = cont._chain
            if chain is not None:
                assert [slab.explicit for slab in chain.slabs] == [not anchored_top] + [False] * (len(chain.slabs) - 1)
                assert (chain._meta["n_extra"][0] == -2) != anchored_top
                if id(chain.slabs[0]) not in tops and len(chain.slabs) > 1 and id(chain.slabs[1]) in tops:
                    # the top slab before a push: anchored from its last state's increments, its
                    # scales followed them while it had no anchor
                    below = chain.slabs[1]
                    first_anchors.append(below.anchored and not np.allclose(below.scale, 1.0))
                tops.add(id(chain.slabs[0]))
        assert cont.k == len(c)
        chain = cont._chain
        return cont.x, sum(s.holds for s in chain.slabs), chain.relaid, chain.resolved, first_anchors

    explicit = carry(False)
    monkeypatch.setattr(Slab, "set_explicit", lambda self, explicit: None)
    anchored = carry(True)
    # every force evaluated decides as the anchor's bounds and its nearest forces do: the same
    # holds, slabs laid anew and certificate
    assert explicit[1:4] == anchored[1:4] and explicit[1] > 0
    np.testing.assert_allclose(explicit[0], anchored[0], rtol=0, atol=1e-12)
    assert explicit[4] and all(explicit[4])


def test_a_state_decided_by_its_programme_lays_a_chain_again_at_once(small_slabs):
    # a chain given up soon pauses chains while carrying brick by brick goes on; a restart from a
    # state's own programme ends the pause (unless the chain was given up sooner still, below)
    c = generate_column(preset("concave-decagon", layers=30))
    s = _system(c)
    cont = continued_load_paths(s, friction=True)
    while cont.k < 100:
        assert cont.add()
    assert cont._chain is not None
    cont._base_started = cont.k - 8  # as if it had answered eight states
    cont._lift_chain()
    assert cont._chain is None and cont._no_base_until > cont.k + 1
    cont.add()
    assert cont._chain is None  # paused
    cont.restart(cont.k, cont.x.copy(), cont.residual_w)
    assert cont.add() and cont._chain is not None


def test_a_sweep_over_a_chain_agrees_with_fresh_solves_of_sampled_states(small_slabs):
    c = generate_column(preset("concave-decagon", layers=30))
    sweep = sweep_build_states(_system(c), friction_column=True)
    assert sweep.failing is None and sweep.by_load_paths == len(c)
    fresh = _system(c)
    for k in (75, 150, 233, 299):
        assert fresh.solve_state(k).stands


@pytest.mark.slow
def test_every_state_of_a_300_course_star_column_stands_over_a_chain():
    # Carried brick by brick alone, nearly every state past 230 courses went to its programme.
    c = generate_column(preset("concave-decagon", layers=300))
    sweep = sweep_build_states(_system(c), friction_column=True)
    assert sweep.failing is None and sweep.by_programme <= 3
    fresh = _system(c)
    for k in (2400, 2750, 2999):
        assert fresh.solve_state(k).stands


def test_the_warm_up_compiles_every_kernel_of_a_chain():
    # their first use compiled them for 15 s: the set-up's warm-up does it once
    from workbench import warmup
    from workbench.design.stability import slab_kernels

    warmup._warm_slab_chain()
    for kernel in (slab_kernels.chain_step, slab_kernels.every_force, slab_kernels.near_forces,
                   slab_kernels.anchor_bounds, slab_kernels.adapt_scales, slab_kernels.hold_column,
                   slab_kernels.weighted_normal_band, slab_kernels.weighted_response, slab_kernels.commit_staged):
        assert kernel.signatures, kernel.__name__


def test_a_chain_given_up_soon_after_a_programme_is_not_laid_again_by_the_next_one_close_by(small_slabs):
    # Near a fall, states go to their programmes every few states and a chain laid after each
    # fails within one or two: a programme's state then does not end the pause of chains,
    # unless it comes more than CHAIN_AFTER_PROGRAMME_STATES after.
    import workbench.design.stability.continuation as continuation

    c = generate_column(preset("concave-decagon", layers=30))
    cont = continued_load_paths(_system(c), friction=True)
    while cont.k < 120 and cont.add():
        pass
    assert cont.k == 120 and cont._chain is not None
    k, x, residual = cont.k, cont.x.copy(), cont.residual_w
    cont._base_started = k - 1  # given up one state after it was laid
    cont._lift_chain()
    for since, due in ((0, False), (continuation.CHAIN_AFTER_PROGRAMME_STATES, False),
                       (continuation.CHAIN_AFTER_PROGRAMME_STATES + 1, True)):
        cont._lifted_at = k - since
        cont._no_base_until = k + continuation.BASE_PAUSE_STATES
        cont.restart(k, x, residual)
        assert cont._chain_due() == due


@pytest.mark.parametrize("failed_slab, drifted", [(0, False), (1, False), (2, False), (0, True)])
def test_a_pull_in_the_top_slab_is_answered_by_the_programme_of_the_top_courses(small_slabs, monkeypatch,
                                                                                failed_slab, drifted, friction_error):
    # Every ninth state's carrying is made to fail in slab ``failed_slab``: in the top two, the
    # courses above the floor and the top slab (or two) get new forces at once and the state is
    # proven by them, its certificate balancing every brick within its stated residual; deeper,
    # or where the chain's slabs were laid anew too often (drifted), the chain is given up, as
    # before.
    import workbench.design.stability.continuation as continuation
    import workbench.design.stability.slab_chain as slab_chain

    if drifted:
        monkeypatch.setattr(continuation, "TOP_WINDOW_RELAYS_PER_STATE", -1.0)

    carry = slab_chain.SlabChain.carry
    failed = []

    def failing(self, d_f):
        if len(self.slabs) > 2 and self.carried % 9 == 8 and self.carried not in failed:
            failed.append(self.carried)
            self.failed_slab = failed_slab
            return False
        return carry(self, d_f)

    monkeypatch.setattr(slab_chain.SlabChain, "carry", failing)
    windows = [0]

    def each_state(s, cont):
        chain = cont._chain
        if chain is not None and chain.top_windows > windows[-1]:
            windows.append(chain.top_windows)
            assert friction_error(s, cont) <= cont.residual_w + 1e-12 and cont.residual_w < 1e-8

    c, cont = _carried_with_friction(each_state)
    assert cont.k == len(c) and len(failed) >= 5
    if failed_slab < slab_chain.TOP_WINDOW_SLABS and not drifted:
        assert cont.bases == 1 and cont._chain.top_windows == len(failed)
    else:
        assert cont.bases >= 2 and windows == [0]  # given up, and laid anew


@pytest.mark.parametrize("recentred_top", [True, False])
def test_a_star_turned_8_degrees_a_course_is_carried_over_its_top_courses_programmes(monkeypatch, small_slabs,
                                                                                    recentred_top):
    # its top slab, laid anew from its forces as they drifted, cannot take the pattern of load
    # that the courses carried brick by brick hand it, every few courses: the top courses'
    # programmes answer it, not the states'; moved towards the reference's shape as it is laid
    # anew, it takes it
    import workbench.design.stability.slab_chain as slab_chain
    import workbench.design.stability.window_programme as window_programme

    monkeypatch.setattr(slab_chain, "SLAB_COURSES", 4)
    if not recentred_top:
        def as_they_are(a_force, r, first_column, x, floor, lowest, *args):
            return np.array(x[first_column[lowest]:first_column[floor]], float), 0.0

        monkeypatch.setattr(slab_chain, "recentred", as_they_are)
    windows = []
    carry_top = slab_chain.SlabChain.carry_top

    def counted(self, top, rhs):
        windows.append(carry_top(self, top, rhs))
        return windows[-1]

    monkeypatch.setattr(slab_chain.SlabChain, "carry_top", counted)
    widths = []  # each window programme's half-width, and without the slabs' order of the bricks
    window_band = window_programme.window_band

    def banded(programme, upper, *args):
        widths.append((window_band(programme, upper, *args).kd, band_of(programme, upper).kd))
        return window_band(programme, upper, *args)

    monkeypatch.setattr(window_programme, "window_band", banded)
    c = generate_column(preset("concave-decagon", layers=60, phi_deg=8.0))
    s = _system(c)
    sweep = sweep_build_states(s, friction_column=False)
    assert sweep.failing is None and sweep.by_programme <= 2 and all(windows)
    if not recentred_top:
        assert len(windows) >= 3
        # never wider for the slabs' order tried, and narrower in some
        assert all(ours <= other for ours, other in widths) and any(ours < other for ours, other in widths)
    fresh = _system(c)
    for k in (395, 426, 466, 599):
        assert fresh.solve_state(k).stands

"""Continued load paths: each certificate carried to the next state balances every brick with
compressions only (checked from the geometry), and what they prove their programmes confirm."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.design import generate_column, preset
from workbench.design.stability import JointModel
from workbench.design.stability.build_states import (
    INTERIOR_FROM_BRICKS,
    continued_load_paths,
    sweep_build_states,
)
from workbench.design.stability.contacts import GROUND, column_contacts
from workbench.design.stability.programmes import EquilibriumSystem


def _system(column, model=None):
    return EquilibriumSystem(column, column_contacts(column), model or JointModel())


def _balance(column, contacts, f, k):
    """Per brick of the state of ``k`` bricks: net vertical push and the two tipping moments of
    the vertical forces ``f`` (V,), from the contact polygons directly."""
    n = len(column)
    upper, lower = contacts.upper[contacts.vertex_contact], contacts.lower[contacts.vertex_contact]
    on = lower != GROUND
    push = np.bincount(upper, weights=f, minlength=n) - np.bincount(lower[on], weights=f[on], minlength=n)
    moments = []
    for axis in range(2):
        arm_up = contacts.vertex_xy_m[:, axis] - column.positions_m[upper, axis]
        arm_low = contacts.vertex_xy_m[on, axis] - column.positions_m[lower[on], axis]
        moments.append(np.bincount(upper, weights=f * arm_up, minlength=n)
                       - np.bincount(lower[on], weights=f[on] * arm_low, minlength=n))
    return push[:k], moments[0][:k], moments[1][:k]


def _certificate_error(column, system, cont):
    """The largest imbalance of any brick under the continuation's current certificate, from the
    geometry (brick weights; moments in brick weights x brick lengths), after checking that
    every force is a compression and the bricks not yet placed carry none."""
    k, f = cont.k, cont.x
    assert f.min() >= 0 and np.all(f[cont.column_upper >= k] == 0)
    push, mx, my = _balance(column, system.contacts, f, k)
    scale = column.brick_dims_m[0]
    return max(np.abs(push - 1).max(), np.abs(mx).max() / scale, np.abs(my).max() / scale)


@pytest.mark.parametrize("name, layers", [("square", 12), ("triangle", 20), ("concave-decagon", 6)])
def test_every_continued_certificate_balances_every_brick_with_compressions(name, layers):
    c = generate_column(preset(name, layers=layers))
    s = _system(c)
    cont = continued_load_paths(s, friction=False)
    proven = 0
    while cont.k < len(c) and cont.add():
        assert _certificate_error(c, s, cont) < 1e-8 and cont.residual_w < 1e-9
        proven += 1
    assert proven >= len(c) // 2


def test_a_failed_step_leaves_the_certificate_of_the_state_before(tower):
    # Two bricks, the top one's centre 1 cm beyond the edge below: it cannot stand dry.
    c = tower.stack([0.0, 0.06])
    s = _system(c)
    cont = continued_load_paths(s, friction=False)
    assert cont.add() and cont.k == 1
    before = cont.x.copy()
    assert not cont.add() and cont.k == 1 and cont.failed_brick == 1
    assert np.array_equal(cont.x, before)
    with pytest.raises(ValueError, match="forces >= 0"):
        cont.restart(1, -np.ones(len(cont.x)), 0.0)


@settings(max_examples=25, deadline=None)
@given(
    steps=st.lists(st.tuples(st.floats(-0.04, 0.04), st.floats(-0.02, 0.02), st.floats(-0.6, 0.6)),
                   min_size=1, max_size=6),
    friction=st.sampled_from([False, True]),
)
def test_a_state_the_continuation_proves_stands_by_its_programme(tower, steps, friction):
    xy = np.concatenate([[[0.0, 0.0]], np.cumsum([s[:2] for s in steps], axis=0)])
    yaw = np.concatenate([[0.0], np.cumsum([s[2] for s in steps])])
    c = tower.column(xy, yaw, np.arange(len(yaw)))
    s = _system(c)
    if len(s.contacts.floating):
        return
    cont = continued_load_paths(s, friction=friction)
    while cont.k < len(c) and cont.add():
        assert s.solve_state(cont.k).stands


@pytest.mark.parametrize("name, layers, falls", [("square", 45, False), ("concave-decagon", 40, False),
                                                 ("triangle", 30, True)])
def test_a_tall_sweep_agrees_with_fresh_solves_of_sampled_states(name, layers, falls):
    # Past INTERIOR_FROM_BRICKS the states the continuation leaves are decided by the interior
    # point method and it restarts from there: the sweep's answers hold in fresh solves.
    c = generate_column(preset(name, layers=layers))
    assert len(c) > INTERIOR_FROM_BRICKS or falls
    s = _system(c)
    sweep = sweep_build_states(s)
    last = sweep.failing.n_bricks if sweep.failing else len(c)
    assert (sweep.failing is not None) == falls
    assert sweep.by_load_paths + sweep.by_programme == last
    fresh = _system(c)
    for k in np.unique(np.linspace(1, last - 1, 12).astype(int)):
        assert fresh.solve_state(int(k)).stands
    if falls:
        assert not fresh.solve_state(last).stands
    else:
        assert sweep.by_load_paths > sweep.by_programme


@pytest.fixture
def small_bases(monkeypatch):
    """Bases from 60 bricks on, a new floor every 48 states: a 30-course column lays several and
    lifts them, as a column of thousands of bricks does."""
    import workbench.design.stability.build_states as build_states
    import workbench.design.stability.continuation as continuation

    monkeypatch.setattr(build_states, "BASE_FROM_BRICKS", 60)
    monkeypatch.setattr(continuation, "BASE_STATES", 48)
    monkeypatch.setattr(continuation, "BASE_MIN_STATES", 4)
    monkeypatch.setattr(continuation, "BASE_PAUSE_STATES", 16)


@pytest.mark.parametrize("name, layers", [("square", 30), ("concave-decagon", 12)])
def test_certificates_over_a_base_balance_every_brick_within_their_stated_residual(small_bases, name, layers):
    c = generate_column(preset(name, layers=layers))
    s = _system(c)
    cont = continued_load_paths(s, friction=False)
    over = 0
    while cont.k < len(c) and cont.add():
        over += cont._base is not None
        assert _certificate_error(c, s, cont) <= cont.residual_w + 1e-12 < 1e-9  # the stated bound holds
    assert cont.bases >= 2 and over >= 40 and cont.k == len(c)


@pytest.mark.parametrize("name, layers", [("square", 40), ("triangle", 30)])
def test_a_sweep_over_bases_agrees_with_fresh_solves_of_sampled_states(small_bases, name, layers):
    c = generate_column(preset(name, layers=layers))
    sweep = sweep_build_states(_system(c))
    last = sweep.failing.n_bricks if sweep.failing else len(c)
    assert sweep.by_load_paths + sweep.by_programme == last
    fresh = _system(c)
    for k in np.unique(np.linspace(1, last - 1, 10).astype(int)):
        assert fresh.solve_state(int(k)).stands
    if sweep.failing is not None:
        assert not fresh.solve_state(last).stands


def test_a_base_answers_its_floor_exactly_and_its_tight_forces_are_the_only_ones_that_can_pull():
    from workbench.design.stability.base_response import base_response

    c = generate_column(preset("square", layers=12))
    s = _system(c)
    cont = continued_load_paths(s, friction=False)
    while cont.k < len(c) and cont.add():
        pass
    assert cont.k == len(c)
    floor = int(np.searchsorted(c.layer, 9))
    bricks = np.arange(int(np.searchsorted(c.layer, 8)), floor)
    dofs = (3 * bricks[:, None] + np.arange(3)).ravel()
    base = base_response(cont._a, 3, cont.first_column, cont.x, floor, dofs)
    a = cont._a[:3 * floor, :base.n_columns]
    rng = np.random.default_rng(0)
    d_f = rng.normal(size=len(dofs))
    load = np.zeros(3 * floor)
    load[dofs] = d_f
    # the base's equations take exactly the increments, and nothing at its other rows
    assert np.abs(a @ (base.forces(d_f) - base.x0) - load).max() <= base.residual_per_dof_w * np.abs(d_f).max() + 1e-15
    low, high = -np.abs(d_f), np.abs(d_f)
    tight = set(base.tight(low, high).tolist())
    for _ in range(50):
        inside = rng.uniform(low, high)
        pulls = np.flatnonzero(base.forces(inside) < 0)
        assert set(pulls.tolist()) <= tight


@pytest.mark.parametrize("friction", [False, True])
def test_a_repair_near_the_ground_gives_the_next_state_a_certificate(friction):
    # Whatever made the carrying fail in the bottom courses, the repair carries the new brick to
    # a floor above them and solves the bricks under it at once: the next state's equations hold.
    c = generate_column(preset("square", layers=12))
    s = _system(c)
    cont = continued_load_paths(s, friction=friction)
    while cont.k < 60 and cont.add():
        pass
    assert cont.k == 60
    for k in (61, 62):  # the second under the same floor, whose band the first made
        cont.failed_brick = 3  # in the first course
        assert cont._repair_near_ground() and cont.k == k and cont.ground_repairs == k - 60
        block, _, _, kind, rhs, _, _ = s.programme(k, friction=friction)
        x = cont.x
        assert x.min() >= 0 and np.all(x[cont.column_upper >= k] == 0)
        comp = block[:, kind == 0]
        assert np.abs(comp @ x[:comp.shape[1]] - rhs).max() <= cont.residual_w + 1e-12 < 1e-7
    # a failure higher up is not repaired here (the caller decides that state)
    cont.failed_brick = int(np.searchsorted(c.layer, 8))
    assert not cont._repair_near_ground() and cont.k == 62


@pytest.mark.slow
def test_a_100_course_star_column_needs_no_programme_for_any_state():
    c = generate_column(preset("concave-decagon", layers=100))
    sweep = sweep_build_states(_system(c), friction_column=True)
    assert sweep.failing is None and sweep.by_programme == 0
    fresh = _system(c)
    for k in (250, 500, 776, 907):  # where carrying brick by brick alone failed, at its second course
        assert fresh.solve_state(k).stands


@pytest.mark.parametrize("friction", [False, True])
def test_vertex_columns_are_the_programme_columns(friction):
    # The carrying works from each vertex's offsets and the pyramid's directions, not from the
    # programme's matrix: the columns they make are the matrix's, upper brick and lower.
    c = generate_column(preset("concave-decagon", layers=4))
    s = _system(c)
    a, _, _, kind, _, r, _ = s.friction if friction else s.vertical
    a = a[:, kind == 0].toarray()
    g = s.vertex_columns(friction)
    n_e = len(g.directions)
    made = np.zeros_like(a)
    upper = np.repeat(np.arange(len(c)), np.diff(g.first_vertex))
    for v in range(len(g.lower)):
        for e, d in enumerate(g.directions):
            col = n_e * v + e
            made[r * upper[v] + np.arange(r), col] += np.r_[d, np.cross(g.offset_upper[v], d)][g.rows]
            if g.lower[v] != GROUND:
                made[r * g.lower[v] + np.arange(r), col] -= np.r_[d, np.cross(g.offset_lower[v], d)][g.rows]
    assert np.allclose(made, a, atol=1e-12)


def test_friction_certificates_balance_the_friction_programme_within_their_residual(friction_error):
    # Checked against the assembled programme, which the kernel does not read.
    c = generate_column(preset("concave-decagon", layers=8))
    s = _system(c)
    cont = continued_load_paths(s, friction=True)
    proven = 0
    while cont.k < len(c) and cont.add():
        assert friction_error(s, cont) <= cont.residual_w + 1e-12 and cont.residual_w < 1e-9
        proven += 1
    assert proven >= len(c) // 2

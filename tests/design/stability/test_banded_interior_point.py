"""The banded interior point method against an independent solver (HiGHS's dual simplex) and
its normal equations (normal_equations.py) against scipy's sparse products."""

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.design.stability import column_runs as cr
from workbench.design.stability import normal_equations as ne
from workbench.design.stability.banded_interior_point import STALL_ITERATIONS, banded_interior_point, not_converging
from workbench.design.stability.column_runs import column_runs
from workbench.design.stability.lp import simplex
from workbench.design.stability.normal_equations import banded_order


def _banded_programme(seed: int, blocks: int, rows: int, dense: int = 0):
    """A feasible, bounded programme shaped like a column's: ``blocks`` blocks of ``rows`` rows,
    each column on one block and the one before (a contact's upper and lower brick), some with
    upper bounds (some of them 0), and ``dense`` columns on every block's first row."""
    rng = np.random.default_rng(seed)
    cols = []
    for k in range(blocks):
        for _ in range(rng.integers(rows + 1, 3 * rows + 2)):
            col = np.zeros(blocks * rows)
            col[k * rows:(k + 1) * rows] = rng.normal(size=rows) * (rng.random(rows) < 0.8)
            if k:
                col[(k - 1) * rows:k * rows] = -rng.normal(size=rows) * (rng.random(rows) < 0.8)
            cols.append(col)
    for _ in range(dense):
        cols.append(rng.normal(size=blocks * rows))
    a = sp.csc_matrix(np.column_stack(cols))
    n = a.shape[1]
    x0 = rng.random(n) * (rng.random(n) < 0.7)
    ub = np.full(n, np.inf)
    bounded = rng.random(n) < 0.2
    ub[bounded] = x0[bounded] + rng.random(bounded.sum())
    ub[bounded & (x0 == 0) & (rng.random(n) < 0.5)] = 0.0
    cost = rng.random(n) * (rng.random(n) < 0.6)
    return a, cost, ub, a @ x0


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), blocks=st.integers(1, 12), rows=st.integers(1, 6), dense=st.integers(0, 2))
def test_the_least_cost_is_the_simplex_one_and_the_solution_is_feasible(seed, blocks, rows, dense):
    a, cost, ub, b = _banded_programme(seed, blocks, rows, dense)
    r = banded_interior_point(a, cost, ub, b)
    assert r is not None
    exact = cost @ simplex(a, cost, ub, b, "test")
    assert cost @ r.x == pytest.approx(exact, rel=1e-6, abs=1e-6)
    assert np.all(r.x >= 0) and np.all(r.x <= ub)
    assert np.abs(a @ r.x - b).max() <= 1e-6 * (1 + np.abs(b).max())


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31), blocks=st.integers(2, 12), rows=st.integers(1, 6), cut=st.floats(0.2, 0.9))
def test_a_programme_started_from_a_leading_block_s_solution_has_the_simplex_least(seed, blocks, rows, cut):
    # As a sweep's states are: the state before's rows and columns come first in the next's. A
    # start may converge slower than Mehrotra's point (or not at all: then from that point), but
    # the answer is the least either way.
    from workbench.design.stability.lp import WarmStart, interior_point

    a, cost, ub, b = _banded_programme(seed, blocks, rows)
    lead_rows = max(1, int(cut * blocks)) * rows
    lead_cols = int(np.searchsorted(np.asarray([a.indices[a.indptr[j]:a.indptr[j + 1]].max(initial=-1)
                                                for j in range(a.shape[1])]) >= lead_rows, True))
    lead = a[:lead_rows, :lead_cols].tocsc()
    # a right-hand side the leading block can balance: what the whole one's solution puts there
    exact = simplex(a, cost, ub, b, "test")
    warm = WarmStart()
    interior_point(lead, cost[:lead_cols], ub[:lead_cols], lead @ exact[:lead_cols], "test", warm=warm)
    assert len(warm.x) == lead_cols and len(warm.y) == lead_rows
    x = interior_point(a, cost, ub, b, "test", warm=warm)
    assert cost @ x == pytest.approx(cost @ exact, rel=1e-6, abs=1e-6)
    assert np.all(x >= 0) and np.all(x <= ub)
    assert np.abs(a @ x - b).max() <= 1e-6 * (1 + np.abs(b).max())


def test_a_sweep_s_interior_point_programmes_start_from_the_state_before_s(monkeypatch):
    # The friction programmes of a column's states: each the one before's start, and the same
    # answer as from Mehrotra's point (where the start does not converge, from there).
    from workbench.design import generate_column, preset
    from workbench.design.stability import JointModel, StabilityAnalysis
    from workbench.design.stability import lp

    system = StabilityAnalysis(generate_column(preset("concave-decagon", layers=12)), JointModel())._system
    starts = []
    banded = lp.banded_interior_point

    def recorded(*args, start=None, **kwargs):
        starts.append(start is not None)
        return banded(*args, start=start, **kwargs)

    monkeypatch.setattr(lp, "banded_interior_point", recorded)
    warm = lp.WarmStart()
    for k in (40, 80, 120):
        block, cost, ub, kind, rhs, _, _ = system.programme(k, friction=True)
        x = lp.interior_point(block, cost, ub, rhs, "test", warm=warm)
        cold = lp.interior_point(block, cost, ub, rhs, "test")
        assert np.abs(block @ x - rhs).max() <= 1e-7 and x.min() >= 0.0
        assert cost @ x == pytest.approx(cost @ cold, abs=1e-6)
        assert len(warm.x) == block.shape[1] and len(warm.y) == block.shape[0]
    assert starts == [False, False, True, False, True, False]


def _runs_products(a, rng):
    """a x, a^T y and the normal band a D a^T through :func:`column_runs`, and scipy's."""
    a = sp.csc_matrix(a)
    a.sort_indices()
    runs = column_runs(a)
    args = (runs.starts, runs.pivot_rows, runs.other_rows, runs.coefficients, runs.values)
    x, y, d = rng.normal(size=a.shape[1]), rng.normal(size=a.shape[0]), rng.random(a.shape[1])
    ax = cr.times(*args, x, np.empty(a.shape[0]))
    aty = cr.transpose_times(*args, y, np.empty(a.shape[1]))
    spans = [a.indices[p:q].max() - a.indices[p:q].min() for p, q in zip(a.indptr[:-1], a.indptr[1:]) if q > p]
    kd = int(max(spans, default=0))  # in the rows' own order
    band_t = np.zeros((a.shape[0], kd + 1))
    scale = ne._normal_band(*args, d, band_t)
    g = (a @ sp.diags(d) @ a.T).toarray()
    big = np.abs(a.data).max(initial=1.0)
    assert np.allclose(ax, a @ x, rtol=1e-12, atol=1e-12 * big * np.abs(x).sum())
    assert np.allclose(aty, a.T @ y, rtol=1e-12, atol=1e-12 * big * np.abs(y).sum())
    for k in range(kd + 1):  # band_t[j, k] = scaled G[j + k, j]
        j = np.arange(a.shape[0] - k)
        assert np.allclose(band_t[j, k] / (scale[j + k] * scale[j]), g[j + k, j], rtol=1e-11,
                           atol=1e-11 * np.abs(g).max(initial=1.0))
    assert np.all(np.abs(np.tril(g, -(kd + 1))) == 0)  # nothing outside the band
    return runs


def _contact_columns(rng, bricks: int, vertices: int, friction: bool = True):
    """Columns shaped like a column's contacts: bricks on top of one another, each on the one under
    it (the first on the ground) at ``vertices`` points, a force along each of 8 pyramid edges (or
    only vertical) at each: its wrench on the upper brick about its centre, minus it on the lower
    brick about its own."""
    centres = np.c_[rng.normal(size=(bricks, 2)) * 0.3, np.arange(bricks) + 0.5]
    ang = 2 * np.pi * np.arange(8) / 8
    edges = np.c_[0.6 * np.cos(ang), 0.6 * np.sin(ang), np.ones(8)] if friction else np.array([[0.0, 0.0, 1.0]])
    cols = []
    for b in range(bricks):
        points = np.c_[centres[b, :2] + rng.normal(size=(vertices, 2)) * 0.5, np.full(vertices, float(b))]
        for p in points:
            for f in edges:
                col = np.zeros(6 * bricks)
                col[6 * b:6 * b + 6] = np.r_[f, np.cross(p - centres[b], f)]
                if b:
                    col[6 * (b - 1):6 * b] = -np.r_[f, np.cross(p - centres[b - 1], f)]
                cols.append(col)
    return np.column_stack(cols)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), blocks=st.integers(1, 10), rows=st.integers(1, 6))
def test_the_runs_multiply_as_the_matrix_does(seed, blocks, rows):
    a, _, _, _ = _banded_programme(seed, blocks, rows)
    runs = _runs_products(a, np.random.default_rng(seed))
    # random columns: no run needs more pivots than the constant, and every column is in one run
    assert np.all((runs.pivot_rows >= 0).sum(axis=1) <= cr.PIVOT_ROWS)
    assert runs.starts[0] == 0 and runs.starts[-1] == a.shape[1] and np.all(np.diff(runs.starts) > 0)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), bricks=st.integers(1, 6), vertices=st.integers(1, 6), friction=st.booleans())
def test_a_contact_s_columns_are_held_by_six_numbers_each(seed, bricks, vertices, friction):
    rng = np.random.default_rng(seed)
    a = _contact_columns(rng, bricks, vertices, friction)
    runs = _runs_products(a, rng)
    pivots = (runs.pivot_rows >= 0).sum(axis=1)
    # a run's pivots are as many as its columns' rank: the wrenches of a contact's forces on its
    # upper brick hold them on both, so 6 (a contact on a line has no moment about it: 5;
    # vertical forces: 3, and runs of contacts whose rank stays within 6 are not split)
    for r, q in enumerate(pivots):
        assert q == np.linalg.matrix_rank(a[:, runs.starts[r]:runs.starts[r + 1]]) <= cr.PIVOT_ROWS
    assert len(pivots) <= bricks
    if friction and vertices >= 3:
        assert np.all(pivots == 6) and len(pivots) == bricks  # one run a contact


def test_a_run_that_needs_more_pivots_is_split():
    # two bricks on the ground side by side: one greedy run of 12 rows, 12 pivots: split in two
    rng = np.random.default_rng(4)
    ground = [_contact_columns(rng, 1, 4) for _ in range(2)]
    a = np.zeros((12, 64))
    a[:6, :32], a[6:, 32:] = ground
    runs = _runs_products(a, rng)
    assert np.array_equal(runs.starts, [0, 32, 64])
    assert np.array_equal(np.sort(runs.pivot_rows, axis=1), [[0, 1, 2, 3, 4, 5], [6, 7, 8, 9, 10, 11]])


def test_a_preset_s_programmes_multiply_through_their_runs():
    from workbench.design import generate_column, preset
    from workbench.design.stability import JointModel
    from workbench.design.stability.contacts import column_contacts
    from workbench.design.stability.programmes import EquilibriumSystem

    c = generate_column(preset("concave-decagon", layers=6))
    s = EquilibriumSystem(c, column_contacts(c), JointModel(joint_tensile_mpa=0.05))
    for friction in (True, False):
        a = s.programme(len(c), friction)[0]
        runs = _runs_products(a, np.random.default_rng(0))
        pivots = (runs.pivot_rows >= 0).sum(axis=1)
        dense = a.toarray()
        for r, q in enumerate(pivots):
            assert q == np.linalg.matrix_rank(dense[:, runs.starts[r]:runs.starts[r + 1]]) <= cr.PIVOT_ROWS
        if friction:  # a run a contact, mostly: its wrenches on its upper brick
            assert np.mean(pivots == 6) > 0.8


def test_rows_out_of_build_order_are_put_back_in_a_narrow_band():
    a, cost, ub, b = _banded_programme(3, 40, 4)
    perm = np.random.default_rng(0).permutation(a.shape[0])
    scrambled, b_scrambled = a[perm].tocsc(), b[perm]
    scrambled.sort_indices()

    def half_width(m):
        return max(np.ptp(m.indices[m.indptr[j]:m.indptr[j + 1]]) for j in range(m.shape[1]) if m.indptr[j + 1] > m.indptr[j])

    order, kd = banded_order(scrambled)
    assert half_width(scrambled) > 100 and order is not None and kd <= 2 * half_width(a)
    r = banded_interior_point(scrambled, cost, ub, b_scrambled)
    assert r is not None and cost @ r.x == pytest.approx(cost @ simplex(a, cost, ub, b, "test"), rel=1e-6, abs=1e-6)
    assert np.abs(scrambled @ r.x - b_scrambled).max() < 1e-6
    # the multipliers come back in the caller's row order: they price the caller's equations
    reduced = cost - scrambled.T @ r.y
    assert np.all(reduced[np.isinf(ub)] > -1e-5)


def test_an_infeasible_programme_has_no_answer():
    # x >= 0 with x1 + x2 = -1
    a = sp.csc_matrix(np.array([[1.0, 1.0]]))
    assert banded_interior_point(a, np.zeros(2), np.full(2, np.inf), np.array([-1.0])) is None


def test_steady_progress_of_the_gap_itself_is_not_given_up():
    # A tension programme's least is 0, its two costs closing in from either side: the relative
    # gap stays near 2 while the gap itself halves every 10 iterations (as measured on a
    # 7-point star's state near its fall). Nothing that moves is given up; what does not is.
    relative = [2.0 + 0.5 * np.sin(it) for it in range(80)]
    closing = [1e4 * 0.5 ** (it / 10) for it in range(80)]
    assert not any(not_converging(relative[:it], closing[:it]) for it in range(1, 81))
    flat = [3.0] * 80
    given_up = [it for it in range(1, 81) if not_converging(relative[:it], flat[:it])]
    assert given_up[0] == 2 * STALL_ITERATIONS + 1
    # and the relative measure halving alone keeps it going, as before
    halving = [0.5 ** (it / 4) for it in range(80)]
    assert not any(not_converging(halving[:it], flat[:it]) for it in range(1, 81))


def test_a_tight_state_of_a_tall_star_column_is_solved_by_the_banded_method():
    # State 1,077 of a 7-point star (it falls at 1,148 of a taller one): the relative gap stayed
    # above 2 for 16 iterations and the method gave it up to Clarabel (2.5 s); it converges in
    # 23. Its answer is its own certificate: every force >= 0, its equations balanced, no tension.
    from workbench.design import generate_column, preset
    from workbench.design.stability import JointModel, StabilityAnalysis

    system = StabilityAnalysis(generate_column(preset("concave-decagon", layers=77, points=7)), JointModel())._system
    block, cost, ub, kind, rhs, _, _ = system.programme(1077, friction=True)
    result = banded_interior_point(block, cost, ub, rhs, order=system.row_order(1077, True))
    assert result is not None and result.solved
    x = result.x
    assert x.min() >= 0.0 and np.abs(block @ x - rhs).max() <= 1e-7
    assert float(x[kind == 2].sum()) <= 1e-6


def test_too_many_dense_columns_or_too_wide_a_band_are_left_to_another_solver(monkeypatch):
    a, cost, ub, b = _banded_programme(5, 6, 3, dense=2)  # 18 entries each: dense
    monkeypatch.setattr(ne, "MAX_DENSE_COLUMNS", 1)
    assert banded_interior_point(a, cost, ub, b) is None
    monkeypatch.setattr(ne, "MAX_DENSE_COLUMNS", 16)
    monkeypatch.setattr(ne, "MAX_HALF_WIDTH", 2)
    assert banded_interior_point(a, cost, ub, b) is None


@pytest.mark.parametrize("name, layers", [("triangle", 17), ("square", 17), ("concave-decagon", 12)])
def test_a_preset_s_friction_programme_and_its_load_factor_match_the_simplex(name, layers):
    from workbench.design import generate_column, preset
    from workbench.design.stability import JointModel
    from workbench.design.stability.contacts import column_contacts
    from workbench.design.stability.programmes import EquilibriumSystem

    c = generate_column(preset(name, layers=layers))
    s = EquilibriumSystem(c, column_contacts(c), JointModel())
    a, cost, ub, kind, rhs, _, _ = s.programme(len(c), friction=True)
    r = banded_interior_point(a, cost, ub, rhs)
    assert r is not None and cost @ r.x == pytest.approx(cost @ simplex(a, cost, ub, rhs, name), rel=1e-7, abs=1e-7)
    # a sideways load on every brick: one dense column, maximised
    used = np.flatnonzero(kind < 2)
    n = len(c)
    load = sp.csc_matrix((np.r_[c.relative_mass(), 0.0 * c.relative_mass()],
                          (np.r_[6 * np.arange(n), 6 * np.arange(n) + 1], np.zeros(2 * n, int))), shape=(6 * n, 1))
    a_load = sp.hstack([a[:, used], load], format="csc")
    c_load, u_load = np.r_[np.zeros(len(used)), -1.0], np.r_[ub[used], 10.0]
    r = banded_interior_point(a_load, c_load, u_load, rhs)
    exact = c_load @ simplex(a_load, c_load, u_load, rhs, name)
    assert r is not None and c_load @ r.x == pytest.approx(exact, abs=1e-7)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), m=st.integers(1, 60), kd=st.integers(0, 8), k=st.integers(1, 3))
def test_the_band_factor_and_its_solves_are_lapacks_own(seed, m, kd, k):
    import scipy.linalg as la

    rng = np.random.default_rng(seed)
    kd = min(kd, m - 1)
    g = np.zeros((m, m))
    for i in range(1, kd + 1):  # a symmetric band, diagonally dominant: positive definite
        off = rng.normal(size=m - i)
        g += np.diag(off, -i) + np.diag(off, i)
    g += np.diag(np.abs(g).sum(axis=1) + 1.0)
    ab = np.asfortranarray(np.array([np.r_[np.diag(g, -i), np.zeros(i)] for i in range(kd + 1)]))
    factor = ab.copy(order="F")
    assert ne.band_cholesky(factor)
    assert np.allclose(factor, la.cholesky_banded(ab, lower=True), rtol=1e-13, atol=1e-13)
    b = rng.normal(size=(m, k))
    assert np.allclose(ne.band_solve(factor, b), np.linalg.solve(g, b), rtol=1e-9, atol=1e-9)
    assert np.allclose(ne.band_solve(factor, b[:, 0]), np.linalg.solve(g, b[:, 0]), rtol=1e-9, atol=1e-9)
    # right-hand sides zero above a row: the forward substitution starts there, the answer the same
    first = int(rng.integers(0, m + 1))
    b[:first] = 0.0
    assert np.allclose(ne.band_solve(factor, b, first=first), np.linalg.solve(g, b), rtol=1e-9, atol=1e-9)
    not_definite = ab.copy(order="F")
    not_definite[0, m // 2] = -1.0
    assert not ne.band_cholesky(not_definite)


def test_a_row_order_the_caller_knows_is_taken_only_where_it_is_narrower():
    a, cost, ub, b = _banded_programme(3, 40, 4)
    perm = np.random.default_rng(1).permutation(a.shape[0])
    scrambled = a[perm].tocsc()
    scrambled.sort_indices()
    back = np.argsort(perm)  # the build order of the scrambled rows: a band of two blocks
    order, kd = banded_order(scrambled, back)
    assert kd <= 7 and np.array_equal(order, back)
    # a worse hint for rows already in build order is not taken
    a.sort_indices()
    _, natural = banded_order(a)
    order, kd = banded_order(a, perm)
    assert kd <= natural and (order is None or not np.array_equal(order, perm))


@pytest.mark.parametrize("points", [5, 6])
def test_courses_folded_flat_and_stacked_give_a_star_column_a_narrower_band(points):
    from workbench.design import generate_column, preset
    from workbench.design.stability import JointModel
    from workbench.design.stability.contacts import GROUND, column_contacts
    from workbench.design.stability.course_order import folded_courses, stacked_courses
    from workbench.design.stability.programmes import EquilibriumSystem

    c = generate_column(preset("concave-decagon", layers=20, points=points))
    order = folded_courses(c.positions_m[:, :2], c.layer)
    assert np.array_equal(np.sort(order), np.arange(len(c)))
    assert np.all(np.diff(c.layer[order]) >= 0)  # course by course
    centre = c.positions_m[:, :2].mean(axis=0)
    angle = np.arctan2(*(c.positions_m[order, :2] - centre).T[::-1])
    for k in range(c.n_layers):  # in a course, by the size of the angle from +x
        assert np.all(np.diff(np.abs(angle[c.layer[order] == k])) >= 0)
    contacts = column_contacts(c)
    stacked = stacked_courses(c.positions_m[:, :2], c.layer, contacts.upper, contacts.lower)
    assert np.array_equal(np.sort(stacked), np.arange(len(c))) and np.all(np.diff(c.layer[stacked]) >= 0)
    assert np.array_equal(stacked[c.layer[stacked] == 0], order[c.layer[order] == 0])  # the first course folded
    place = np.empty(len(c), int)  # each brick's place in its course
    for k in range(c.n_layers):
        place[stacked[c.layer[stacked] == k]] = np.arange(np.sum(c.layer == k))
    on = contacts.lower != GROUND
    spread = np.abs(place[contacts.upper[on]] - place[contacts.lower[on]]).max()
    folded_place = np.empty(len(c), int)
    for k in range(c.n_layers):
        folded_place[order[c.layer[order] == k]] = np.arange(np.sum(c.layer == k))
    folded_spread = np.abs(folded_place[contacts.upper[on]] - folded_place[contacts.lower[on]]).max()
    # stacked, a brick is at most one place from those it rests on, folded two or three
    assert spread == 1 < folded_spread
    s = EquilibriumSystem(c, contacts, JointModel())
    for friction in (True, False):
        a = s.programme(len(c), friction)[0].tocsc()
        a.sort_indices()
        _, natural = banded_order(a)
        rows = len(s.row_order(1, friction))
        hint = (rows * order[:, None] + np.arange(rows)).ravel()
        _, folded = banded_order(a, hint)
        order_used, width = banded_order(a, s.row_order(len(c), friction))
        assert order_used is not None and width < folded < 0.8 * natural
        # a build state's rows, its top course partial, folded the same way
        k = len(c) - 4
        rows = s.row_order(k, friction)
        assert np.array_equal(np.sort(rows), np.arange(s.state_size(k, friction)[0]))


def _same_band(lead, own):
    """Two bands of one programme are the same: columns, order, half-width, matrix and runs."""
    assert np.array_equal(lead.columns, own.columns) and lead.n_sparse == own.n_sparse and lead.kd == own.kd
    assert (lead.order is None) == (own.order is None)
    if own.order is not None:
        assert np.array_equal(lead.order, own.order)
    assert (lead.a_sparse != own.a_sparse).nnz == 0
    for name in ("starts", "pivot_rows", "other_rows", "coefficients", "values"):
        assert np.array_equal(getattr(lead.runs, name), getattr(own.runs, name)), name


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), blocks=st.integers(2, 10), rows=st.integers(1, 6), cut=st.integers(1, 9))
def test_a_leading_block_s_band_is_the_one_made_for_it(seed, blocks, rows, cut):
    a, cost, ub, _ = _banded_programme(seed, blocks, rows)
    lead_blocks = min(cut, blocks - 1)
    # the columns' upper block (each touches its own block and the one before), in order
    upper = np.maximum.accumulate([a.indices[a.indptr[j]:a.indptr[j + 1]].max(initial=0) // rows
                                   for j in range(a.shape[1])])
    whole = ne.band_of(a, ub, groups=upper)
    n_rows, n_cols = lead_blocks * rows, int(np.searchsorted(upper, lead_blocks))
    lead = ne.leading_band(whole, n_rows, n_cols)
    _same_band(lead, ne.band_of(a[:n_rows, :n_cols], ub[:n_cols], groups=upper[:n_cols]))


@pytest.mark.parametrize("friction", [True, False])
def test_a_build_state_s_band_is_the_leading_block_of_a_taller_state_s(friction):
    # a star's courses folded and stacked: the rows are not in build order, and the leading
    # block's order is the taller one's restricted to its rows
    from workbench.design import generate_column, preset
    from workbench.design.stability import JointModel
    from workbench.design.stability.build_states import LEADING_BAND_FROM_BRICKS, StateBands
    from workbench.design.stability.contacts import column_contacts
    from workbench.design.stability.programmes import EquilibriumSystem

    c = generate_column(preset("concave-decagon", layers=50, points=7))
    s = EquilibriumSystem(c, column_contacts(c), JointModel())
    upper = s.contacts.upper[s.contacts.vertex_contact]
    bands = StateBands(s)
    assert bands(LEADING_BAND_FROM_BRICKS - 1, friction) is None  # a short state makes its own
    for k in (LEADING_BAND_FROM_BRICKS, 301, 333, len(c)):
        block, cost, ub, _, rhs, n_dir, n_v = s.programme(k, friction=friction)
        own = ne.band_of(block, ub, s.row_order(k, friction), groups=np.repeat(upper[:n_v], n_dir))
        lead = bands(k, friction)
        assert own.order is not None
        _same_band(lead, own)
        x = banded_interior_point(block, cost, ub, rhs, band=lead).x
        assert np.abs(block @ x - rhs).max() <= 1e-7 and x.min() >= 0.0
    # one band made, for the column's every brick (500 more than the first state that asked)
    assert list(bands._made) == [friction] and bands._made[friction][0] == len(c)


def test_a_leading_block_must_end_where_a_run_does_and_touch_only_its_rows():
    from workbench.design import generate_column, preset
    from workbench.design.stability import JointModel
    from workbench.design.stability.contacts import column_contacts
    from workbench.design.stability.programmes import EquilibriumSystem

    c = generate_column(preset("concave-decagon", layers=8))
    s = EquilibriumSystem(c, column_contacts(c), JointModel())
    block, _, ub, _, _, n_dir, _ = s.programme(len(c), friction=False)
    # vertical forces (3 rows a brick): runs hold contacts of two upper bricks unless told not to
    whole = ne.band_of(block, ub)
    cuts = [s.state_size(k, friction=False) for k in range(2, len(c))]
    assert any(ne.leading_band(whole, *cut) is None for cut in cuts)
    with pytest.raises(ValueError, match="n_rows"):
        rows, cols = s.state_size(40, friction=False)
        ne.leading_band(ne.band_of(block, ub, groups=np.repeat(s.contacts.upper[s.contacts.vertex_contact], n_dir)),
                        rows - 3, cols)


def _state_programme(name: str, layers: int, k: int, **kw):
    from workbench.design import generate_column, preset
    from workbench.design.stability import JointModel
    from workbench.design.stability.contacts import column_contacts
    from workbench.design.stability.programmes import EquilibriumSystem

    c = generate_column(preset(name, layers=layers, **kw))
    s = EquilibriumSystem(c, column_contacts(c), JointModel())
    return s, s.programme(k, friction=True), s.row_order(k, True)


def test_an_iterate_of_compressions_alone_that_balances_the_state_is_its_answer():
    from workbench.design.stability.references import certificate_test
    from workbench.design.stability.load_paths import RESIDUAL_TOLERANCE_W

    k = 300
    s, (block, cost, ub, kind, rhs, _, _), order = _state_programme("concave-decagon", 40, k, phi_deg=8.0)
    test = certificate_test(block, kind, rhs, k)
    full = banded_interior_point(block, cost, ub, rhs, order=order)
    early = banded_interior_point(block, cost, ub, rhs, order=order, accept=test, keep=kind == 0)
    assert full.solved and not full.accepted
    assert early.accepted and not early.solved and early.iterations < full.iterations
    # the answer is a certificate: compressions alone, >= 0, the equations within the tolerance
    assert np.all(early.x[kind != 0] == 0.0) and early.x.min() >= 0.0
    assert np.abs(block @ early.x - rhs).max() <= 0.1 * RESIDUAL_TOLERANCE_W * k
    assert s.state_result(k, early.x, kind, 8, len(early.x) // 8, "friction model", block.shape, 0.0, True).stands
    # and the test refuses what is not one
    assert not test(np.where(kind == 0, full.x, 0.0) * 1.01)  # unbalanced by 1 %
    assert not test(full.x + (kind == 2))  # tension


def test_a_state_that_falls_is_not_accepted_before_its_programme_is_solved():
    # even a caller that takes any iterate rid of its tension gets none: each would be a
    # compression-only equilibrium, which a state that falls does not have
    k = 170  # the triangle falls at state 163
    s, (block, cost, ub, kind, rhs, n_dir, n_v), order = _state_programme("triangle", 30, k)
    r = banded_interior_point(block, cost, ub, rhs, order=order, accept=lambda x: True, keep=kind == 0)
    assert r.solved and not r.accepted
    assert not s.state_result(k, r.x, kind, n_dir, n_v, "friction model", block.shape, 0.0, True).stands


def test_a_dry_column_s_friction_solution_is_its_first_certificate():
    # the verdict's and the references' interior solution of a dry column that stands: the first
    # iterate whose compressions alone balance it (its tension columns exactly zero)
    from workbench.design.stability.load_paths import RESIDUAL_TOLERANCE_W

    s, (block, cost, ub, kind, rhs, n_dir, n_v), order = _state_programme("concave-decagon", 40, 400)
    x = s.friction_solution
    assert np.all(x[kind != 0] == 0.0) and x.min() >= 0.0
    assert np.abs(block @ x - rhs).max() <= 0.1 * RESIDUAL_TOLERANCE_W * 400
    verdict = s.solve_state(400)
    assert verdict.stands and verdict.proof == "friction model"
    full = banded_interior_point(block, cost, ub, rhs, order=order)
    assert full.solved and cost @ full.x <= 1e-6  # the least tension, solved to the end: none either

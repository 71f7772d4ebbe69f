"""Rigid-block equilibrium: known answers of statics, properties, and the programme's bookkeeping."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.design import Column, DesignError, generate_column, preset
from workbench.design.checks import check_column
from workbench.design.contacts import GROUND, column_contacts
from workbench.design.equilibrium import (
    FRICTION_FACES,
    EquilibriumSystem,
    JointModel,
    analyse_equilibrium,
)
from workbench.design.load_paths import LoadPaths

L, W, H = 0.10, 0.05, 0.025


def _column(xy, yaw, layer):
    xy = np.asarray(xy, float).reshape(-1, 2)
    layer = np.asarray(layer, int)
    index = np.zeros(len(layer), int)
    for k in np.unique(layer):
        index[layer == k] = np.arange(np.sum(layer == k))
    return Column(positions_m=np.column_stack([xy, (layer + 0.5) * H]), yaw_rad=np.asarray(yaw, float),
                  layer=layer, index=index, brick_dims_m=np.array([L, W, H]))


def _stack(offsets_x):
    """A tower of one brick per layer; brick k at x = offsets_x[k]."""
    n = len(offsets_x)
    return _column(np.column_stack([offsets_x, np.zeros(n)]), np.zeros(n), np.arange(n))


@pytest.mark.parametrize("s, stands", [(0.02, True), (0.049, True), (0.051, False), (0.07, False)])
def test_one_brick_overhanging_by_less_or_more_than_half_its_length(s, stands):
    r = analyse_equilibrium(_stack([0.0, s]))
    assert r.stands is stands and r.buildable is stands
    if not stands:
        # Moment about the supporting edge: T (l - s) = W (s - l/2), tension at the far edge.
        assert r.tension_brick_weights == pytest.approx((s - L / 2) / (L - s), rel=1e-6)
        assert r.first_failing_state == 2 and r.failing_brick == 1 and r.failing_layer == 1
        assert [(j.upper, j.lower) for j in r.joints] == [(1, 0)]
        assert r.tension_n == pytest.approx(r.tension_brick_weights * L * W * H * 1800 * 9.81)


@pytest.mark.parametrize("n", [3, 5])
@pytest.mark.parametrize("scale, stands", [(0.98, True), (1.02, False)])
def test_harmonic_stack_overhang_limit(n, scale, stands):
    # n bricks on a table brick, brick k from the top overhanging the one below by l/(2k):
    # the top's overhang beyond the table is the limit sum 1/(2k) (in brick lengths).
    step = [scale * L / (2 * k) for k in range(n, 0, -1)]  # from the bottom up
    x = np.concatenate([[0.0], np.cumsum(step)])
    assert x[-1] / scale == pytest.approx(L * sum(1 / (2 * k) for k in range(1, n + 1)))
    r = analyse_equilibrium(_stack(x), margins=False)
    assert r.stands is stands and r.buildable is stands
    if not stands:
        assert r.first_failing_state == n + 1  # the top brick's own centre is past its support


def test_brick_bridging_two_supports():
    # Two bricks on the ground 0.06 m apart (a 0.01 m gap between their ends), a third across.
    for bridge_x, stands in ((0.0, True), (0.03, True), (0.049, True)):
        c = _column([[-0.055, 0.0], [0.055, 0.0], [bridge_x, 0.0]], [0, 0, 0], [0, 0, 1])
        r = analyse_equilibrium(c)
        assert r.stands is stands and r.buildable is stands
        assert r.tension_n == 0
    k = column_contacts(_column([[-0.055, 0.0], [0.055, 0.0], [0.0, 0.0]], [0, 0, 0], [0, 0, 1]))
    assert list(k.upper) == [0, 1, 2, 2] and list(k.lower) == [GROUND, GROUND, 0, 1]
    # Over the gap on one support only, its centre over nothing: it falls.
    c = _column([[-0.055, 0.0], [-0.055 + 0.0501 + L / 2, 0.0]], [0, 0], [0, 1])
    assert not analyse_equilibrium(c).stands


def test_sliding_versus_tipping_under_a_horizontal_load():
    one = _column([[0.0, 0.0]], [0.0], [0])
    # mu 0.6: it slides first; the loads of the 8 directions lie along the pyramid's edges, so
    # the inscribed pyramid allows all of mu.
    r = analyse_equilibrium(one, JointModel(friction=0.6))
    assert r.load_factor == pytest.approx(0.6, abs=1e-6)
    assert r.tilt_deg == pytest.approx(math.degrees(math.atan(0.6)), abs=1e-4)
    # mu 3: it tips first, about a long edge (lever w/2 against height h/2): w/h = 2, sideways.
    r = analyse_equilibrium(one, JointModel(friction=3.0))
    assert r.load_factor == pytest.approx(W / H, abs=1e-6)
    assert r.load_direction_deg in (90.0, 270.0)
    # A brick on a brick turned 45 degrees: same sliding limit at mu 0.6 (friction at the joint).
    two = _column([[0.0, 0.0], [0.0, 0.0]], [0.0, np.pi / 4], [0, 1])
    assert analyse_equilibrium(two, JointModel(friction=0.6)).load_factor == pytest.approx(0.6, abs=1e-6)


def test_friction_free_stack_stands_and_friction_is_what_resists_sideways():
    r = analyse_equilibrium(_stack([0.0, 0.01, 0.02]), JointModel(friction=0.0), build_states=False)
    assert r.stands and r.proof == "vertical forces"
    assert r.load_factor == pytest.approx(0.0, abs=1e-7)


def test_mortar_carries_what_the_dry_joint_cannot():
    c = _stack([0.0, 0.06])
    weight = L * W * H * 1800 * 9.81
    # 0.25 brick weights at the far edge, on its two vertices, each with a quarter of the area.
    area = (L - 0.06) * W
    needed_mpa = 0.25 * weight / (area / 2) / 1e6
    weak = analyse_equilibrium(c, JointModel(joint_tensile_mpa=0.9 * needed_mpa))
    strong = analyse_equilibrium(c, JointModel(joint_tensile_mpa=1.1 * needed_mpa))
    assert not weak.stands and strong.stands and strong.buildable
    assert strong.joints and strong.joints[0].tension_n == pytest.approx(0.25 * weight, rel=1e-4)
    assert "mortar joints" in strong.model.describe() and "dry joints" in JointModel().describe()


def test_joint_model_rejects_bad_values():
    for kwargs, fragment in (({"friction": -0.1}, "friction must be a number in [0, 5]"),
                             ({"friction": float("inf")}, "friction must be a number in [0, 5]"),
                             ({"joint_tensile_mpa": 101}, "joint_tensile_mpa must be a number in [0, 100]"),
                             ({"density_kg_m3": 0}, "density_kg_m3 must be a number in (0, 30000]")):
        with pytest.raises(DesignError) as e:
            JointModel(**kwargs)
        assert fragment in str(e.value)
    system = EquilibriumSystem(_stack([0.0]), column_contacts(_stack([0.0])), JointModel())
    with pytest.raises(DesignError, match=r"n_bricks must be an integer in \[0, 1\]"):
        system.solve_state(2)


def test_nothing_under_a_brick_is_named():
    c = _column([[0.0, 0.0], [1.0, 0.0]], [0, 0], [0, 1])
    r = analyse_equilibrium(c)
    assert not r.stands and r.proof == "nothing under brick 1" and r.first_failing_state == 2
    report = check_column(c)
    assert any("brick 1 (layer 1, index 0) has nothing under it" in f for f in report.failures)


def test_programme_sizes_follow_the_contacts():
    c = generate_column(preset("square", layers=3))
    k = column_contacts(c)
    s = EquilibriumSystem(c, k, JointModel())
    assert s.state_size(len(c)) == (6 * len(c), (FRICTION_FACES + 1) * k.n_vertices)
    assert s.state_size(len(c), friction=False) == (3 * len(c), 2 * k.n_vertices)
    # A state's contacts are a prefix: its bricks and those under them only.
    n_c, n_v = k.n_in_state(8)
    assert np.all(k.upper[:n_c] < 8) and np.all(k.upper[n_c:] >= 8) and n_v == k.first_vertex[n_c]


@pytest.mark.parametrize("name, layers", [("parallel", 6), ("polynomial", 8), ("square", 6), ("concave-decagon", 5),
                                          ("triangle", 28)])
def test_sweep_agrees_with_solving_every_state_afresh(name, layers):
    c = generate_column(preset(name, layers=layers))
    s = EquilibriumSystem(c, column_contacts(c), JointModel())
    sweep = s.first_failing_state()
    failing = sweep.failing
    # Every state up to the first failing one is proven, by its load paths or a programme.
    assert sweep.by_load_paths + sweep.by_programme == (failing.n_bricks if failing else len(c))
    fresh = next((k for k in range(1, len(c) + 1) if not s.solve_state(k).stands), None)
    assert (failing.n_bricks if failing else None) == fresh
    if failing is not None:  # the warm-started programme reaches the same optimum as a fresh one
        exact = s.solve_state(fresh, least_tension=True)
        assert failing.least_tension and failing.tension_w == pytest.approx(exact.tension_w, rel=1e-6)


def test_top_layers_alone_prove_a_fall_and_bound_the_tension():
    # Six bricks, one per layer; the top one overhangs the one under it by 0.06 > l/2.
    c = _stack([0.0, 0.0, 0.0, 0.0, 0.01, 0.07])
    s = EquilibriumSystem(c, column_contacts(c), JointModel())
    top = s.top_layers_fail(len(c))
    assert top is not None and not top.stands and top.proof == "the top 3 layers alone" and not top.least_tension
    full = s.solve_state(len(c), least_tension=True)
    assert full.proof == "friction model" and not full.stands and full.least_tension
    # The window's tension is a lower bound of the whole column's (here the same joint decides).
    assert 0 < top.tension_w <= full.tension_w * (1 + 1e-6)
    assert top.tension_w == pytest.approx((0.06 - L / 2) / (L - 0.06), rel=1e-6)
    # The report: the verdict by the window, the map from the full programme.
    r = analyse_equilibrium(c, margins=False)
    assert r.proof == "the top 3 layers alone" and r.tension_brick_weights == pytest.approx(full.tension_w)
    assert {"column_verdict", "build_states", "tension_map"} <= set(r.timings_s)
    # A column that stands is never "proved" to fall.
    ok = _stack([0.0, 0.0, 0.0, 0.0, 0.01, 0.03])
    assert EquilibriumSystem(ok, column_contacts(ok), JointModel()).top_layers_fail(len(ok)) is None


@pytest.mark.parametrize("name, layers", [("parallel", 17), ("orthogonal", 9), ("polynomial", 17), ("triangle", 12)])
def test_quick_verdict_equals_the_full_friction_programme(name, layers):
    c = generate_column(preset(name, layers=layers))
    s = EquilibriumSystem(c, column_contacts(c), JointModel())
    quick = s.solve_state(len(c))
    full = s._solve(len(c), friction=True)  # no shortcut: the whole friction programme
    assert quick.stands == full.stands
    if quick.proof.startswith("the top"):
        assert quick.tension_w <= full.tension_w * (1 + 1e-6)


@settings(max_examples=25, deadline=None)
@given(
    steps=st.lists(st.tuples(st.floats(-0.04, 0.04), st.floats(-0.02, 0.02), st.floats(-0.6, 0.6)),
                   min_size=1, max_size=6),
    turn=st.floats(-math.pi, math.pi),
    shift=st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
)
def test_verdict_properties_on_random_towers(steps, turn, shift):
    xy = np.concatenate([[[0.0, 0.0]], np.cumsum([s[:2] for s in steps], axis=0)])
    yaw = np.concatenate([[0.0], np.cumsum([s[2] for s in steps])])
    layer = np.arange(len(yaw))
    c = _column(xy, yaw, layer)
    r = analyse_equilibrium(c, margins=False)
    # The centre-of-mass screen is a necessary condition: where it fails, nothing stands.
    screen = check_column(c, min_support=0.0, stability="screen")
    if screen.screen_failed:
        assert not r.buildable
    # The verdict does not depend on where the column stands or which way it faces.
    rot = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
    moved = _column(xy @ rot.T + np.asarray(shift), yaw + turn, layer)
    m = analyse_equilibrium(moved, margins=False)
    assert (m.stands, m.first_failing_state) == (r.stands, r.first_failing_state)
    # Every shortcut to the verdict (vertical forces, the top layers alone) agrees with the
    # full friction programme.
    s = EquilibriumSystem(c, column_contacts(c), JointModel())
    assert s.solve_state(len(c)).stands == s._solve(len(c), friction=True).stands == r.stands
    assert m.tension_n == pytest.approx(r.tension_n, rel=1e-5, abs=1e-6)
    # More friction or some mortar never brings a standing column down.
    if r.stands:
        assert analyse_equilibrium(c, JointModel(friction=1.2), build_states=False, margins=False).stands
        assert analyse_equilibrium(c, JointModel(joint_tensile_mpa=0.01), build_states=False, margins=False).stands


@pytest.mark.parametrize("name, layers", [("parallel", 17), ("polynomial", 9), ("concave-decagon", 6)])
def test_two_solvers_reach_the_same_least_tension(name, layers):
    # Clarabel's interior point method (what the friction programmes use) against HiGHS's dual
    # simplex (an independent solver and algorithm) on the same programme.
    from workbench.design.lp import interior_point, simplex

    c = generate_column(preset(name, layers=layers))
    s = EquilibriumSystem(c, column_contacts(c), JointModel())
    block, cost, ub, kind, rhs, _, _ = s._programme(len(c), friction=True)
    interior = interior_point(block, cost, ub, rhs, name)
    vertex = simplex(block, cost, ub, rhs, name)
    assert cost @ interior == pytest.approx(cost @ vertex, rel=1e-6, abs=1e-7)
    for x in (interior, vertex):  # both are solutions: every brick balances
        assert np.abs(block @ x - rhs).max() < 1e-6


def _load_paths(system, weights=None):
    a, _, _, kind, rhs, _, _ = system.vertical
    force = np.flatnonzero(kind == 0)
    return LoadPaths(a[:, force], system.contacts.upper[system.contacts.vertex_contact], rhs, weights)


def test_load_paths_of_one_brick_on_the_ground_share_its_weight():
    c = _stack([0.0])
    s = EquilibriumSystem(c, column_contacts(c), JointModel())
    paths = _load_paths(s)
    assert paths.stands(1) and paths.state_forces(1) == pytest.approx(np.full(4, 0.25))
    # Weights that leave only two corners (one edge) cannot balance the brick: no rule, no proof.
    assert not _load_paths(s, np.array([1.0, 1.0, 1e-14, 1e-14])).stands(1)
    with pytest.raises(ValueError, match="weights"):
        _load_paths(s, np.array([1.0, 1.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match=r"k must be an integer in \[1, 1\]"):
        paths.stands(2)


@pytest.mark.parametrize("name, layers", [("square", 6), ("concave-decagon", 4), ("polynomial", 6)])
def test_load_path_proofs_balance_every_brick(name, layers):
    # Checked from the geometry itself, not from the programme's matrix: in every state a load
    # path proves, each brick's support forces are compressions that carry its weight and what
    # rests on it, with no moment about its centre.
    c = generate_column(preset(name, layers=layers))
    k_ = column_contacts(c)
    s = EquilibriumSystem(c, k_, JointModel())
    paths = s._load_paths(0.1)
    upper, lower = k_.upper[k_.vertex_contact], k_.lower[k_.vertex_contact]
    proven = [k for k in range(1, len(c) + 1) if paths.stands(k)]
    assert len(proven) > len(c) // 2
    for k in proven:
        f = paths.state_forces(k)
        assert f.min() >= -1e-9 and np.all(f[upper >= k] == 0)
        on_brick = lower != GROUND
        push = np.bincount(upper, weights=f, minlength=len(c)) - np.bincount(lower[on_brick], weights=f[on_brick],
                                                                             minlength=len(c))
        assert push[:k] == pytest.approx(np.ones(k), abs=1e-9)
        for axis in range(2):
            arm_up = k_.vertex_xy_m[:, axis] - c.positions_m[upper, axis]
            arm_low = k_.vertex_xy_m[on_brick, axis] - c.positions_m[lower[on_brick], axis]
            moment = (np.bincount(upper, weights=f * arm_up, minlength=len(c))
                      - np.bincount(lower[on_brick], weights=f[on_brick] * arm_low, minlength=len(c)))
            assert np.abs(moment[:k]).max() < 1e-9


@settings(max_examples=25, deadline=None)
@given(
    steps=st.lists(st.tuples(st.floats(-0.04, 0.04), st.floats(-0.02, 0.02), st.floats(-0.6, 0.6)),
                   min_size=1, max_size=6),
    share=st.sampled_from([1e-3, 0.1, 1.0]),
)
def test_a_state_its_load_paths_prove_stands(steps, share):
    xy = np.concatenate([[[0.0, 0.0]], np.cumsum([s[:2] for s in steps], axis=0)])
    yaw = np.concatenate([[0.0], np.cumsum([s[2] for s in steps])])
    c = _column(xy, yaw, np.arange(len(yaw)))
    s = EquilibriumSystem(c, column_contacts(c), JointModel(friction=0.0))
    if len(s.contacts.floating):
        return
    paths = s._load_paths(share)
    for k in range(1, len(c) + 1):
        if paths.stands(k):
            assert s.solve_state(k).stands


def test_sweep_of_a_standing_column_is_proven_by_its_load_paths():
    r = analyse_equilibrium(generate_column(preset("square", layers=17)), margins=False)
    assert r.buildable and r.states_checked == r.states_by_load_paths == 136
    assert r.summary()["states_by_load_paths"] == 136

"""Load-path proofs: what they prove holds in the geometry itself and in the programmes."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.design import generate_column, preset
from workbench.design.stability import JointModel
from workbench.design.stability.build_states import load_path_rule
from workbench.design.stability.contacts import GROUND, column_contacts
from workbench.design.stability.load_paths import LoadPaths
from workbench.design.stability.programmes import EquilibriumSystem


def _system(column, model=None):
    return EquilibriumSystem(column, column_contacts(column), model or JointModel())


def _load_paths(system, weights=None):
    a, _, _, kind, rhs, _, _ = system.vertical
    force = np.flatnonzero(kind == 0)
    return LoadPaths(a[:, force], system.contacts.upper[system.contacts.vertex_contact], rhs, weights)


def test_load_paths_of_one_brick_on_the_ground_share_its_weight(tower):
    s = _system(tower.stack([0.0]))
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
    s = _system(c)
    k_ = s.contacts
    paths = load_path_rule(s, 0.1)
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
def test_a_state_its_load_paths_prove_stands(tower, steps, share):
    xy = np.concatenate([[[0.0, 0.0]], np.cumsum([s[:2] for s in steps], axis=0)])
    yaw = np.concatenate([[0.0], np.cumsum([s[2] for s in steps])])
    c = tower.column(xy, yaw, np.arange(len(yaw)))
    s = _system(c, JointModel(friction=0.0))
    if len(s.contacts.floating):
        return
    paths = load_path_rule(s, share)
    for k in range(1, len(c) + 1):
        if paths.stands(k):
            assert s.solve_state(k).stands


def test_with_mortar_a_pull_within_the_joints_strength_is_a_proof(tower):
    c = tower.stack([0.0, 0.06])  # the top brick's centre 1 cm beyond the edge below
    dry = _system(c)
    assert not load_path_rule(dry, 0.1).stands(2) and not dry.solve_state(2).stands
    mortar = _system(c, JointModel(joint_tensile_mpa=0.01))
    paths = load_path_rule(mortar, 0.1)
    assert paths.stands(2) and mortar.solve_state(2).stands
    f = paths.state_forces(2)
    assert f.min() < 0 and np.all(-f <= mortar.vertex_capacity_w + 1e-12)  # the mortar carries every pull
    with pytest.raises(ValueError, match="capacity_w"):
        a, _, _, kind, rhs, _, _ = mortar.vertical
        LoadPaths(a[:, kind == 0], mortar.contacts.upper[mortar.contacts.vertex_contact], rhs,
                  capacity_w=-np.ones(mortar.contacts.n_vertices))


@settings(max_examples=25, deadline=None)
@given(
    steps=st.lists(st.tuples(st.floats(-0.08, 0.08), st.floats(-0.03, 0.03), st.floats(-0.6, 0.6)),
                   min_size=1, max_size=5),
    mpa=st.sampled_from([1e-4, 1e-3, 1e-2]),
)
def test_a_state_its_load_paths_prove_with_mortar_stands_by_its_programme(tower, steps, mpa):
    xy = np.concatenate([[[0.0, 0.0]], np.cumsum([s[:2] for s in steps], axis=0)])
    yaw = np.concatenate([[0.0], np.cumsum([s[2] for s in steps])])
    c = tower.column(xy, yaw, np.arange(len(yaw)))
    s = _system(c, JointModel(joint_tensile_mpa=mpa))
    if len(s.contacts.floating):
        return
    paths = load_path_rule(s, 0.1)
    for k in range(1, len(c) + 1):
        if paths.stands(k):
            assert s.solve_state(k).stands


@pytest.mark.parametrize("name, layers, changes", [("concave-decagon", 14, {"phi_deg": 8.0}), ("triangle", 30, {})])
def test_each_block_of_states_is_what_the_whole_column_gives_for_each_state(name, layers, changes):
    # a block is solved over the bricks its states hold only: each state's pull is the one its
    # forces from the whole column's rule have (states that stand and states that do not)
    c = generate_column(preset(name, layers=layers, **changes))
    paths = load_path_rule(_system(c), 1e-3)
    stands = [paths.stands(k) for k in range(1, len(c) + 1)]
    assert any(stands) and not all(stands)
    for k in range(1, len(c) + 1):
        f = paths.state_forces(k)
        assert paths.tension_w[k - 1] == pytest.approx(np.maximum(-f, 0.0).sum(), rel=1e-9, abs=1e-12)

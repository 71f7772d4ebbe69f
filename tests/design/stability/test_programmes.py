"""The equilibrium programmes: their bookkeeping, and every shortcut to a state's verdict
against the full friction programme."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.design import DesignError, generate_column, preset
from workbench.design.stability import JointModel
from workbench.design.stability.contacts import column_contacts
from workbench.design.stability.model import FRICTION_FACES
from workbench.design.stability.programmes import EquilibriumSystem

L, W, H = 0.10, 0.05, 0.025


def _system(column, model=None):
    return EquilibriumSystem(column, column_contacts(column), model or JointModel())


def test_joint_model_rejects_bad_values(tower):
    for kwargs, fragment in (({"friction": -0.1}, "friction must be a number in [0, 5]"),
                             ({"friction": float("inf")}, "friction must be a number in [0, 5]"),
                             ({"joint_tensile_mpa": 101}, "joint_tensile_mpa must be a number in [0, 100]"),
                             ({"density_kg_m3": 0}, "density_kg_m3 must be a number in (0, 30000]")):
        with pytest.raises(DesignError) as e:
            JointModel(**kwargs)
        assert fragment in str(e.value)
    with pytest.raises(DesignError, match=r"n_bricks must be an integer in \[0, 1\]"):
        _system(tower.stack([0.0])).solve_state(2)


def test_programme_sizes_follow_the_contacts():
    c = generate_column(preset("square", layers=3))
    s = _system(c)
    k = s.contacts
    assert s.state_size(len(c)) == (6 * len(c), (FRICTION_FACES + 1) * k.n_vertices)
    assert s.state_size(len(c), friction=False) == (3 * len(c), 2 * k.n_vertices)


def test_top_layers_alone_prove_a_fall_and_bound_the_tension(tower):
    # Six bricks, one per layer; the top one overhangs the one under it by 0.06 > l/2.
    c = tower.stack([0.0, 0.0, 0.0, 0.0, 0.01, 0.07])
    s = _system(c)
    top = s.top_layers_fail(len(c))
    assert top is not None and not top.stands and top.proof == "the top 3 layers alone" and not top.least_tension
    full = s.solve_state(len(c), least_tension=True)
    assert full.proof == "friction model" and not full.stands and full.least_tension
    # The window's tension is a lower bound of the whole column's (here the same joint decides).
    assert 0 < top.tension_w <= full.tension_w * (1 + 1e-6)
    assert top.tension_w == pytest.approx((0.06 - L / 2) / (L - 0.06), rel=1e-6)
    # A column that stands is never "proved" to fall.
    assert _system(tower.stack([0.0, 0.0, 0.0, 0.0, 0.01, 0.03])).top_layers_fail(6) is None


def test_windows_go_as_deep_as_the_vertical_forces_need_tension():
    # A 200-course triangle falls in its top 48 layers; its vertical forces need tension in every
    # layer, so the verdict still tries that window. Limited to twice 12 layers, it is not tried.
    c = generate_column(preset("triangle", layers=200))
    s = _system(c)
    assert s.top_layers_fail(len(c)).proof == "the top 48 layers alone"
    assert s.top_layers_fail(len(c), deepest=12) is None
    assert s.solve_state(len(c)).proof == "the top 48 layers alone"


def test_the_report_takes_the_verdict_from_the_window_and_the_map_from_the_full_programme(tower):
    from workbench.design.stability import StabilityAnalysis

    c = tower.stack([0.0, 0.0, 0.0, 0.0, 0.01, 0.07])
    r = StabilityAnalysis(c).report(load_factor=False)
    full = _system(c).solve_state(len(c), least_tension=True)
    assert r.proof == "the top 3 layers alone" and r.tension_brick_weights == pytest.approx(full.tension_w)
    assert {"column_verdict", "build_states", "tension_map"} <= set(r.timings_s)


@pytest.mark.parametrize("name, layers", [("parallel", 17), ("orthogonal", 9), ("polynomial", 17), ("triangle", 12)])
def test_quick_verdict_equals_the_full_friction_programme(name, layers):
    s = _system(generate_column(preset(name, layers=layers)))
    n = s.contacts.n_bricks
    quick = s.solve_state(n)
    full = s.solve_programme(n, friction=True)  # no shortcut: the whole friction programme
    assert quick.stands == full.stands
    if quick.proof.startswith("the top"):
        assert quick.tension_w <= full.tension_w * (1 + 1e-6)


@settings(max_examples=25, deadline=None)
@given(
    steps=st.lists(st.tuples(st.floats(-0.04, 0.04), st.floats(-0.02, 0.02), st.floats(-0.6, 0.6)),
                   min_size=1, max_size=6),
)
def test_every_shortcut_agrees_with_the_full_friction_programme_on_random_towers(tower, steps):
    xy = np.concatenate([[[0.0, 0.0]], np.cumsum([s[:2] for s in steps], axis=0)])
    yaw = np.concatenate([[0.0], np.cumsum([s[2] for s in steps])])
    s = _system(tower.column(xy, yaw, np.arange(len(yaw))))
    n = s.contacts.n_bricks
    assert s.solve_state(n).stands == s.solve_programme(n, friction=True).stands


@pytest.mark.parametrize("name, joint_mpa", [("concave-decagon", 0.0), ("orthogonal", 0.1)])
def test_the_assembled_matrix_is_every_vertex_force_s_push_on_its_two_bricks(name, joint_mpa):
    """A x against the forces summed vertex by vertex: each column a unit force along its
    direction at its vertex, pushing its upper brick (force, and moment about the brick's
    centre) and its lower brick the other way, the ground taking what is under the first
    course."""
    from workbench.design.stability.contacts import GROUND

    c = generate_column(preset(name, layers=4))
    s = _system(c, JointModel(joint_tensile_mpa=joint_mpa))
    upper, lower, r_up, r_low, _ = s._geometry
    rng = np.random.default_rng(0)
    for friction in (True, False):
        a, _, _, _, _, n_rows, n_dir = s.friction if friction else s.vertical
        assert a.has_sorted_indices and all(np.all(np.diff(a.indices[a.indptr[j]:a.indptr[j + 1]]) > 0)
                                            for j in range(a.shape[1]))
        dirs = s._directions(friction)[1]
        x = rng.random(a.shape[1])
        expected = np.zeros((len(c), 6))
        for vtx in range(len(upper)):
            f = x[vtx * n_dir:(vtx + 1) * n_dir] @ dirs
            expected[upper[vtx]] += np.r_[f, np.cross(r_up[vtx], f)]
            if lower[vtx] != GROUND:
                expected[lower[vtx]] -= np.r_[f, np.cross(r_low[vtx], f)]
        rows = np.arange(6) if friction else np.array([2, 3, 4])
        assert np.allclose(a @ x, expected[:, rows].ravel(), rtol=1e-12, atol=1e-12)
        assert a.shape == (n_rows * len(c), n_dir * len(upper))

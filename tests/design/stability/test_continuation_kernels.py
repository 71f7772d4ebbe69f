"""One brick's step of the compiled carrying (:func:`_brick_step`): a new brick's weight shared
among the vertices it rests on, with compressions only, exactly, wherever its centre of pressure
lies inside them, whatever the reference's shape; and refused where it lies outside."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.design.stability.continuation import CONTINUATION_BLEND, CONTINUATION_DRIFT, CONTINUATION_SHARE
from workbench.design.stability.continuation_kernels import _add_wrench, _brick_step
from workbench.design.stability.model import FRICTION_FACES, JointModel

# A brick resting on the four corners of a rectangle under it, brick lengths from its centre.
CORNERS = np.array([[0.5, 0.25, -0.15], [0.5, -0.25, -0.15], [-0.5, 0.25, -0.15], [-0.5, -0.25, -0.15]])


def _columns(friction: bool):
    if friction:
        a = 2 * np.pi * np.arange(FRICTION_FACES) / FRICTION_FACES
        mu = JointModel().friction
        return np.column_stack([mu * np.cos(a), mu * np.sin(a), np.ones(FRICTION_FACES)]), np.arange(6)
    return np.array([[0.0, 0.0, 1.0]]), np.array([2, 3, 4])


def _new_brick_step(friction: bool, ref_per_vertex, centre_xy):
    """A new brick (no forces yet) whose own weight acts at ``centre_xy`` (brick lengths from its
    centre) stepped once; the reference loads each vertex's columns by ``ref_per_vertex`` (4,).
    Returns (carried?, forces (4 E,), what they do to the brick (r,), its increment (r,))."""
    directions, rows = _columns(friction)
    n_e, r = len(directions), len(rows)
    wrench = np.zeros(6)
    _add_wrench(0.0, 0.0, 1.0, centre_xy[0], centre_xy[1], 0.0, np.arange(6), wrench)
    inc = wrench[rows]
    ref = np.repeat(np.asarray(ref_per_vertex, float), n_e)
    x, new = np.zeros(4 * n_e), np.zeros(4 * n_e)
    carried = np.empty(r)
    ok = _brick_step(0, inc, x, new, np.array([0, 4]), CORNERS, directions, rows, CONTINUATION_SHARE, ref,
                     CONTINUATION_BLEND, CONTINUATION_DRIFT, np.zeros((1, r, r)), np.zeros(1), np.zeros(4 * n_e),
                     np.zeros(4 * n_e, bool), np.zeros((r, r)), np.empty(r), np.empty(r), carried, np.zeros((4, 3)),
                     np.empty(r))
    return ok, new, carried, inc


@pytest.mark.parametrize("friction", [False, True])
def test_a_new_brick_on_supports_the_reference_leaves_unloaded_carries_its_weight(friction):
    # The reference loads only the two corners at +x (as a complete column's solution does where
    # the course above presses on one side): the other two still take their share, so a brick
    # centred over its supports stands on all four equally (by the rectangle's symmetry).
    ok, new, carried, inc = _new_brick_step(friction, [1.0, 1.0, 0.0, 0.0], (0.0, 0.0))
    assert ok
    vertical = new.reshape(4, -1).sum(axis=1)
    np.testing.assert_allclose(vertical, 0.25, atol=1e-9)
    np.testing.assert_allclose(carried, inc, atol=1e-12)


@pytest.mark.parametrize("friction", [False, True])
def test_a_weight_towards_the_unloaded_side_is_carried_mostly_there(friction):
    # Centre of pressure 0.2 brick lengths towards -x, over the corners the reference leaves
    # unloaded: moment balance about y puts 0.35 on each of them and 0.15 on the others.
    ok, new, carried, inc = _new_brick_step(friction, [1.0, 1.0, 0.0, 0.0], (-0.2, 0.0))
    assert ok
    np.testing.assert_allclose(new.reshape(4, -1).sum(axis=1), [0.15, 0.15, 0.35, 0.35], atol=1e-9)
    np.testing.assert_allclose(carried, inc, atol=1e-12)


@pytest.mark.parametrize("friction", [False, True])
def test_a_weight_outside_the_supports_is_refused(friction):
    ok, _, _, _ = _new_brick_step(friction, [1.0, 1.0, 0.0, 0.0], (0.0, 0.3))
    assert not ok


@settings(max_examples=150, deadline=None)
@given(friction=st.booleans(),
       ref=st.lists(st.sampled_from([0.0, 1e-6, 0.3, 1.0, 5.0]), min_size=4, max_size=4),
       cx=st.floats(-0.49, 0.49), cy=st.floats(-0.24, 0.24))
def test_a_new_brick_inside_its_supports_is_carried_with_compressions_only(friction, ref, cx, cy):
    ok, new, carried, inc = _new_brick_step(friction, ref, (cx, cy))
    assert ok
    assert new.min() >= 0.0
    np.testing.assert_allclose(carried, inc, atol=1e-10)

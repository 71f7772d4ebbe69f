"""Contact polygons: the clipped pieces and the programmes' flattened form made from them."""

import numpy as np

from workbench.design import generate_column, preset
from workbench.design.stability.contacts import GROUND, column_contacts, contact_pieces

L, W, H = 0.10, 0.05, 0.025


def test_a_brick_bridging_two_supports_rests_on_both(tower):
    c = tower.column([[-0.055, 0.0], [0.055, 0.0], [0.0, 0.0]], [0, 0, 0], [0, 0, 1])
    k = column_contacts(c)
    assert list(k.upper) == [0, 1, 2, 2] and list(k.lower) == [GROUND, GROUND, 0, 1]
    pieces = contact_pieces(c)
    assert list(pieces.upper) == [2, 2] and list(pieces.lower) == [0, 1]
    assert np.allclose(pieces.area_m2, [0.045 * W, 0.045 * W])
    assert np.allclose(k.area_m2, [L * W, L * W, 0.045 * W, 0.045 * W])


def test_contacts_made_from_given_pieces_equal_contacts_clipped_afresh():
    c = generate_column(preset("concave-decagon", layers=4))
    pieces = contact_pieces(c)
    assert not pieces.area_m2.flags.writeable  # shared between the screen and the programmes
    a, b = column_contacts(c), column_contacts(c, pieces)
    for name in ("upper", "lower", "area_m2", "z_m", "first_vertex", "vertex_xy_m", "vertex_contact", "floating"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    # A state's contacts are a prefix: its bricks and those under them only.
    n_c, n_v = a.n_in_state(8)
    assert np.all(a.upper[:n_c] < 8) and np.all(a.upper[n_c:] >= 8) and n_v == a.first_vertex[n_c]


def test_a_brick_with_nothing_under_it_floats(tower):
    c = tower.column([[0.0, 0.0], [1.0, 0.0]], [0, 0], [0, 1])
    assert list(column_contacts(c).floating) == [1] and len(contact_pieces(c).upper) == 0

"""Parameter spaces: grids with both ends, lists, seeded samples, constraints without eval."""

import numpy as np
import pytest

from workbench.design import preset
from workbench.explore import Space, SpaceError, parse_axis, parse_constraint
from workbench.explore.space import constraint_values
from workbench.explore.variants import design_key, space_variants


def test_grid_includes_both_ends_and_integer_parameters_get_integers():
    phi = parse_axis("phi_deg=0:12:25")
    assert phi.grid()[0] == 0.0 and phi.grid()[-1] == 12.0 and len(phi.grid()) == 25
    layers = parse_axis("layers=10:40:7").grid()
    assert layers == [10, 15, 20, 25, 30, 35, 40] and all(type(v) is int for v in layers)
    assert Space((parse_axis("phi_deg=0:12:25"), parse_axis("layers=10:40:7"))).size() == 175


def test_lists_read_numbers_and_words():
    assert parse_axis("sides=3,4,6").grid() == [3, 4, 6]
    assert parse_axis("family=polygon,star").grid() == ["polygon", "star"]


@pytest.mark.parametrize("text, words", [
    ("layers=1:10:3", "layers is an integer"),
    ("phi_deg=0:x:3", "phi_deg: STOP must be a number"),
    ("phi_deg=0:1:0", "COUNT must be an integer in [1,"),
    ("height=0:1:3", "--vary key must be a design parameter"),
    ("phi_deg", "--vary expects KEY=START:STOP:COUNT"),
    ("family=0:1:2", "a range needs a numeric parameter"),
    ("segments.x.bricks=1,2", "segments.N.field"),
])
def test_bad_axes_name_the_parameter(text, words):
    with pytest.raises(SpaceError, match=None) as err:
        parse_axis(text)
    assert words in str(err.value)


def test_a_grid_needs_a_count_and_samples_need_none():
    with pytest.raises(SpaceError, match="a grid needs"):
        Space((parse_axis("phi_deg=0:12"),)).points()
    with pytest.raises(SpaceError, match="sampled axes"):
        Space((parse_axis("phi_deg=0:12:3"),), sampling="sobol", samples=4).points()


@pytest.mark.parametrize("sampling", ["random", "sobol"])
def test_samples_are_seeded_and_stay_in_their_ranges(sampling):
    axes = (parse_axis("phi_deg=-5:12"), parse_axis("layers=3:9"), parse_axis("sides=3,5,7"))
    a = Space(axes, sampling=sampling, samples=200, seed=4).points()
    b = Space(axes, sampling=sampling, samples=200, seed=4).points()
    c = Space(axes, sampling=sampling, samples=200, seed=5).points()
    assert a == b and a != c and len(a) == 200
    phi = np.array([p["phi_deg"] for p in a])
    layers = np.array([p["layers"] for p in a])
    assert phi.min() >= -5 and phi.max() <= 12 and phi.max() - phi.min() > 15
    assert set(layers) == set(range(3, 10)) and all(type(p["layers"]) is int for p in a)
    assert {p["sides"] for p in a} == {3, 5, 7}


def test_constraints_compare_parameters_and_derived_sizes():
    c = parse_constraint("height_m <= 0.25")
    values = constraint_values(preset("square", layers=10))
    assert values["height_m"] == pytest.approx(0.25) and values["bricks"] == 80
    assert c.holds(values)
    assert not parse_constraint("height_m < 0.25").holds(values)
    assert parse_constraint("0.1 <= height_m <= 0.3").holds(values)
    assert not parse_constraint("100 < bricks").holds(values)


@pytest.mark.parametrize("text", ["height_m <= __import__('os')", "height_m", "1 < 2", "height_m <= 2 <=",
                                  "height_m + 1 < 2", "open('x') < 1"])
def test_constraints_are_a_grammar_not_eval(text):
    with pytest.raises(SpaceError, match="constraint"):
        parse_constraint(text)


def test_variants_obey_constraints_and_count_each_design_once():
    space = Space((parse_axis("layers=2:10:5"), parse_axis("sides=4,4.0")), constraints=(parse_constraint("height_m <= 0.16"),))
    variants = space_variants(preset("square"), space)  # sides 4 and 4.0: one design
    assert [dict(v.params)["layers"] for v in variants] == [2, 4, 6]
    assert len({v.key for v in variants}) == 3
    assert variants[0].key == design_key(preset("square", layers=2, points=5))


def test_invalid_parameter_sets_are_kept_with_their_reason():
    variants = space_variants(preset("square"), Space((parse_axis("sides=2,3"),)))
    assert variants[0].error and "sides" in variants[0].error and variants[1].error is None


def test_space_round_trips_through_its_dict():
    space = Space((parse_axis("phi_deg=0:12:25"), parse_axis("family=polygon,star")), sampling="grid",
                  constraints=(parse_constraint("height_m <= 2.5"),))
    again = Space.from_dict(space.to_dict())
    assert again.points() == space.points() and again.constraints == space.constraints

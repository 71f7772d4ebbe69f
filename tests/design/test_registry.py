"""The family registry: what a family declares, what it may not, and what stays as it was for
saved designs and study folders."""

import json

import numpy as np
import pytest

from workbench.design import (
    PRESETS, ColumnDesign, DesignError, Family, Parameter, families, family, preset, register_family, unregister_family,
)
from workbench.design.parameters import SHARED_PARAMETERS
from workbench.design.polygon import BRICKS_PER_SIDE
from workbench.design.spec import common_parameters, held_parameters
from workbench.explore.variants import design_key, make_variant


def _layer(design):
    return np.zeros((3, 2)), np.zeros(3)


def _family(name="toy", *parameters, **kw):
    return Family(name=name, parameters=parameters, layer=_layer, bricks_per_layer=lambda d: 3, counted_as="3", **kw)


@pytest.fixture
def registered():
    names = []

    def register(f):
        register_family(f)
        names.append(f.name)
        return f

    yield register
    for name in names:
        unregister_family(name)


def test_the_shipped_families_and_their_parameters():
    assert [f.name for f in families()] == ["segments", "polygon", "star", "polynomial"]
    assert [p.name for p in family("polygon").parameters] == ["sides", "bricks_per_side", "corner_gap_m"]
    assert [p.name for p in family("star").parameters] == ["points", "radius_ratio", "bricks_per_side", "corner_gap_m"]
    assert [p.name for p in family("polynomial").parameters] == ["coefficients", "domain", "kappa_m"]
    assert family("star").parameters[2] is family("polygon").parameters[1]  # one parameter, two families
    assert family("polynomial").bricks_per_layer is None
    with pytest.raises(DesignError, match=r"^family must be one of segments, polygon, star, polynomial, got 'x'$"):
        family("x")


def test_a_family_may_not_clash_with_the_shared_parameters_or_another_family(registered):
    with pytest.raises(ValueError, match="layers is a parameter of every design"):
        register_family(_family("toy", Parameter("layers", "int", 1, (1, 9), slider=(1, 9, 1))))
    with pytest.raises(ValueError, match="bricks_per_side is declared differently"):
        register_family(_family("toy", Parameter("bricks_per_side", "int", 1, (1, 9), slider=(1, 9, 1))))
    with pytest.raises(ValueError, match="needs a slider"):
        register_family(_family("toy", Parameter("knots", "int", 1, (1, 9))))
    with pytest.raises(ValueError, match=r"the default must be a valid value: knots must be an integer in \[1, 9\], got 0"):
        register_family(_family("toy", Parameter("knots", "int", 0, (1, 9), slider=(1, 9, 1))))
    with pytest.raises(ValueError, match="new non-empty string"):
        register_family(_family("polygon"))
    with pytest.raises(ValueError, match="kind must be one of"):
        Parameter("knots", "complex", 0)
    registered(_family("toy", BRICKS_PER_SIDE))  # the same Parameter is shared, not a clash
    assert [f.name for f in families()][-1] == "toy"


def test_a_later_family_is_held_by_its_own_designs_only(registered):
    registered(_family("toy", Parameter("knots", "float", 0.5, (0.0, 1.0), slider=(0.0, 1.0, 0.1))))
    toy = ColumnDesign(family="toy", knots=0.25)
    assert toy.knots == 0.25 and toy.to_dict()["knots"] == 0.25 and toy.sides == 4  # the shipped ones: every design
    assert list(toy.to_dict())[-1] == "knots"  # after the parameters design files have always had
    square = preset("square")
    assert square.replace(knots=0.75) == square and "knots" not in square.to_dict()  # validated, then dropped
    with pytest.raises(DesignError, match=r"^knots must be in \[0, 1\], got 2$"):
        square.replace(knots=2)
    with pytest.raises(AttributeError, match="a polygon design has no parameter 'knots'"):
        square.knots  # noqa: B018
    assert [p.name for p in held_parameters("toy")][-1] == "knots"
    assert "knots" not in [p.name for p in common_parameters()]
    assert [p.name for p in common_parameters()][:len(SHARED_PARAMETERS)] == [p.name for p in SHARED_PARAMETERS]


# Computed by commit 064caf3, before the registry: a study folder resumes by these.
BASELINE_KEYS = {
    "parallel": "0d395960f3121102", "orthogonal": "fee2123d58f3f31d", "triangle": "8e3f9ea943b5d258",
    "square": "28bae09ddbb04c19", "concave-decagon": "94e24be9f44a3dc2", "polynomial": "4f17a221dccc6454",
}


def test_variant_keys_are_those_of_the_designs_before_the_registry(registered):
    for name, key in BASELINE_KEYS.items():
        assert design_key(PRESETS[name]) == key
    assert design_key(preset("square", sides=7, layers=3)) == "04477dac52548662"
    assert design_key(preset("concave-decagon", points=7, radius_ratio=0.4, corner_gap_m=0.002)) == "9e6a1b5e3d4bea9e"
    assert design_key(preset("polynomial", coefficients=(-0.04, 0.0, 1.0), domain=(-0.2, 0.2),
                             kappa_m=0.01)) == "b230277a6454b6fd"
    assert design_key(preset("orthogonal").with_overrides({"segments.0.bricks": "7"})) == "41cffdc3c5f22081"
    assert design_key(preset("square").replace(segments=PRESETS["parallel"].segments,
                                               coefficients=(1.0,))) == "cbf592f8416649df"
    assert make_variant(preset("square"), {"sides": 2})[0].key == "93c0294d6049c179"  # an invalid one
    assert make_variant(preset("square"), {"phi_deg": 6.0, "bricks_per_side": 3})[0].key == "2c33088c3b35ab7c"
    # A family registered later changes none of them.
    registered(_family("toy", Parameter("knots", "float", 0.5, (0.0, 1.0), slider=(0.0, 1.0, 0.1))))
    assert all(design_key(PRESETS[name]) == key for name, key in BASELINE_KEYS.items())


# The square as the checkout before the registry wrote it, every family's parameters in it.
OLD_SQUARE_JSON = """{"family": "polygon", "name": "square", "layers": 17, "phi_deg": 4.0, "brick_length_m": 0.1,
 "brick_width_m": 0.05, "brick_height_m": 0.025, "gap_m": 0.01, "kappa_m": 0.012, "corner_gap_m": 0.0,
 "bricks_per_side": 2, "sides": 4, "points": 5, "radius_ratio": 0.5, "coefficients": [-0.09, 0.0, 1.0],
 "domain": [-0.3, 0.3], "segments": [], "base_xy_m": [0.0, 0.0], "base_yaw_deg": 0.0}"""


def test_old_design_json_reads_unchanged_and_writes_the_same_keys():
    square = ColumnDesign.from_json(OLD_SQUARE_JSON)
    assert square == PRESETS["square"]
    assert square.to_dict() == json.loads(OLD_SQUARE_JSON)
    assert list(square.to_dict()) == list(json.loads(OLD_SQUARE_JSON))  # in the same order: saved files diff cleanly
    for name, design in PRESETS.items():
        assert ColumnDesign.from_json(design.to_json()) == design

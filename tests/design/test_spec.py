"""The design record: validation names the parameter and range, JSON and overrides round trip."""

import json
import math
import subprocess
import sys

import pytest
from hypothesis import given
from hypothesis import strategies as st

from workbench.design import PRESETS, ColumnDesign, DesignError, Segment, generate_column, preset


@pytest.mark.parametrize(
    "key, value, fragment",
    [
        ("layers", -1, "layers must be an integer in [1, 100000]"),
        ("layers", 0, "layers must be an integer in [1, 100000]"),
        ("layers", 2.5, "layers"),
        ("phi_deg", math.nan, "phi_deg must be a finite number in [-180, 180]"),
        ("phi_deg", 181, "phi_deg must be in [-180, 180]"),
        ("bricks_per_side", 0, "bricks_per_side must be an integer in [1, 10000]"),
        ("brick_length_m", -0.1, "brick_length_m must be in [0.005, 2]"),
        ("brick_width_m", 0.0, "brick_width_m must be in [0.005, 2]"),
        ("brick_height_m", math.inf, "brick_height_m must be a finite number"),
        ("gap_m", -0.001, "gap_m must be in [0, 1]"),
        ("kappa_m", "abc", "kappa_m must be a finite number"),
        ("sides", 2, "sides must be an integer in [3, 10000]"),
        ("points", 2, "points must be an integer in [3, 10000]"),
        ("radius_ratio", 1.0, "radius_ratio must be in (0, 1)"),
        ("radius_ratio", 0.0, "radius_ratio must be in (0, 1)"),
        ("domain", (0.3,), "domain must be a pair of numbers"),
        ("base_xy_m", (0.0, math.nan), "base_xy_m[1] must be a finite number"),
        ("coefficients", (), "coefficients must be a list of 1 to 16 numbers"),
    ],
)
def test_bad_values_raise_naming_parameter_and_range(key, value, fragment):
    with pytest.raises(ValueError) as err:
        preset("square").replace(**{key: value})
    assert fragment in str(err.value)


def test_unknown_key_lists_the_allowed_ones():
    with pytest.raises(DesignError, match="unknown parameter 'colour'.*layers"):
        preset("square").replace(colour="red")
    with pytest.raises(DesignError, match="unknown parameter 'colour'"):
        ColumnDesign.from_dict({"family": "polygon", "colour": 1})


def test_unknown_family_and_preset():
    with pytest.raises(DesignError, match="family must be one of segments, polygon, star, polynomial"):
        ColumnDesign(family="hexagon")
    with pytest.raises(DesignError, match="preset must be one of parallel"):
        preset("hexagon")


@pytest.mark.parametrize(
    "coeffs, domain, fragment",
    [
        ((-0.09, 0.0, 1.0), (-0.3, 0.4), "f(b) = f(0.4)"),
        ((-0.08, 0.0, 1.0), (-0.3, 0.3), "f(a) = f(-0.3)"),
        ((0.0, 0.0, 0.0), (-0.3, 0.3), "f is zero"),
        ((0.0, -0.09, 0.0, 1.0), (-0.3, 0.3), "changes sign"),  # x^3 - 0.09x: roots -0.3, 0, 0.3
        ((-0.09, 0.0, 1.0), (0.3, -0.3), "a < b"),
    ],
)
def test_polynomial_must_close_a_simple_loop(coeffs, domain, fragment):
    with pytest.raises(DesignError) as err:
        preset("polynomial", coefficients=coeffs, domain=domain)
    assert fragment in str(err.value)


def test_segments_family_needs_segments_and_valid_ones():
    with pytest.raises(DesignError, match="at least one segment"):
        ColumnDesign(family="segments")
    with pytest.raises(DesignError, match=r"segments\[0\].bricks must be an integer in \[1, 10000\]"):
        ColumnDesign(family="segments", segments=(Segment(bricks=0),))
    with pytest.raises(DesignError, match=r"segments\[0\].start_joint_deg must be in \(0, 360\)"):
        ColumnDesign(family="segments", segments=(Segment(bricks=2, start_joint_deg=0),))
    with pytest.raises(DesignError, match=r"segments\[0\].align must be 'start' or 'center'"):
        ColumnDesign(family="segments", segments=(Segment(bricks=2, align="end"),))


def test_overrides_parse_command_line_strings():
    d = preset("square").with_overrides({"sides": "7", "phi_deg": "6.5", "layers": "3"})
    assert (d.sides, d.phi_deg, d.layers) == (7, 6.5, 3)
    p = preset("polynomial").with_overrides({"coefficients": "-0.04,0,1", "domain": "[-0.2, 0.2]"})
    assert p.coefficients == (-0.04, 0.0, 1.0) and p.domain == (-0.2, 0.2)
    o = preset("orthogonal").with_overrides({"segments.0.bricks": "7"})
    assert o.segments[0].bricks == 7 and o.segments[1].bricks == 2
    assert len(generate_column(o.replace(layers=1))) == 11
    with pytest.raises(DesignError, match=r"segment index must be in \[0, 2\]"):
        preset("orthogonal").with_overrides({"segments.5.bricks": "1"})
    with pytest.raises(DesignError, match="layers must be an integer"):
        preset("square").with_overrides({"layers": "many"})


_design_strategy = st.builds(
    lambda name, layers, phi, l, w, gap, b, sides, ratio: preset(
        name, layers=layers, phi_deg=phi, brick_length_m=l, brick_width_m=w, gap_m=gap,
        **({"bricks_per_side": b, "sides": sides} if PRESETS[name].family == "polygon" else {}),
        **({"bricks_per_side": b, "radius_ratio": ratio} if PRESETS[name].family == "star" else {}),
    ),
    st.sampled_from(sorted(PRESETS)), st.integers(1, 60), st.floats(-180, 180), st.floats(0.05, 0.3),
    st.floats(0.02, 0.1), st.floats(0, 0.05), st.integers(1, 6), st.integers(3, 12), st.floats(0.2, 0.9),
)


@given(_design_strategy)
def test_json_round_trip_is_exact(design):
    text = design.to_json()
    back = ColumnDesign.from_json(text)
    assert back == design
    assert back.to_json() == text
    assert json.loads(text)["family"] == design.family


def test_bad_json_is_a_design_error():
    with pytest.raises(DesignError, match="not valid JSON"):
        ColumnDesign.from_json("{family: polygon")
    with pytest.raises(DesignError, match="family is required"):
        ColumnDesign.from_json("{}")


def test_design_is_frozen():
    d = preset("square")
    with pytest.raises(Exception):
        d.layers = 3  # type: ignore[misc]


def test_core_imports_no_heavy_library():
    code = (
        "import sys, workbench, workbench.design, workbench.design.checks, workbench.io, workbench.cli;"
        "heavy = [m for m in ('pybullet', 'meshcat', 'plotly', 'open3d', 'ipywidgets') if m in sys.modules];"
        "print(','.join(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


# -- issue 13: every bad input named ----------------------------------------------------------
@pytest.mark.parametrize("key", ["domain", "base_xy_m"])
def test_a_mapping_for_a_pair_is_named_not_a_key_error(key):
    with pytest.raises(DesignError, match=rf"^{key} must be a pair of numbers in \[.*\], got \{{'a': 1, 'b': 2\}}$"):
        preset("polynomial", **{key: {"a": 1, "b": 2}})
    with pytest.raises(DesignError, match=rf"^{key} must be a pair of numbers"):
        preset("square").with_overrides({key: '{"a": 1, "b": 2}'})
    with pytest.raises(DesignError, match="coefficients must be a list"):
        preset("polynomial", coefficients={"a": 1})
    with pytest.raises(DesignError, match=r"segments\[0\].anchor_xy_m must be a pair of numbers"):
        ColumnDesign.from_dict({"family": "segments", "segments": [{"bricks": 1, "anchor_xy_m": {"a": 1, "b": 2}}]})


def test_preset_takes_the_design_name_as_an_override():
    assert preset("square", name="my square", sides=5).name == "my square"
    with pytest.raises(DesignError, match="preset must be one of"):
        preset("my square")


def test_the_total_brick_count_is_limited_before_any_array_is_made():
    from workbench.design.parameters import MAX_LAYERS
    from workbench.design.spec import MAX_BRICKS

    with pytest.raises(DesignError, match=r"^layers: 100,000 layers of 40,000 bricks \(sides x bricks_per_side\) "
                                          r"make 4,000,000,000 bricks, at most 1,000,000 are allowed"):
        preset("square", bricks_per_side=10000, layers=100000)
    with pytest.raises(DesignError, match=r"2 x points x bricks_per_side"):
        preset("concave-decagon", bricks_per_side=2, layers=MAX_LAYERS)
    with pytest.raises(DesignError, match=r"the sum of segments\[i\].bricks"):
        preset("orthogonal", **{"segments": ({"bricks": 10000},) * 2}, layers=51)
    # Every preset at the layer limit still fits (the concave decagon exactly).
    for name in PRESETS:
        preset(name, layers=MAX_LAYERS)
    assert MAX_BRICKS == 10 * MAX_LAYERS


def test_the_polynomial_count_is_bounded_from_its_loop_and_checked_when_laid():
    from workbench.design.spec import MAX_BRICKS

    with pytest.raises(DesignError, match=r"^coefficients, domain and brick_length_m: the loop is long enough for about"):
        preset("polynomial", coefficients=(-10000.0, 0.0, 1.0), domain=(-100, 100), brick_length_m=0.005)
    design = preset("polynomial", layers=100000)  # 10 bricks a layer: 1,000,000 exactly
    assert len(generate_column(design)) == MAX_BRICKS
    wide = preset("polynomial", layers=90000, coefficients=(-0.16, 0.0, 1.0), domain=(-0.4, 0.4))
    with pytest.raises(DesignError, match=r"^layers: 90,000 layers of \d+ bricks \(the polynomial loop's layout\)"):
        generate_column(wide)


@pytest.mark.parametrize("key", ["brick_length_m", "brick_width_m", "brick_height_m"])
def test_bricks_too_small_for_the_cell_are_refused_by_their_own_name(key):
    with pytest.raises(DesignError, match=rf"^{key} must be in \[0.005, 2\], got 0.001$"):
        preset("square", **{key: 0.001})
    assert getattr(preset("square", **{key: 0.005}), key) == 0.005


def test_polynomial_messages_name_the_parameter_at_fault():
    with pytest.raises(DesignError, match=r"^kappa_m: the gap between two bricks \(1 m"):
        generate_column(preset("polynomial", kappa_m=1.0))
    with pytest.raises(DesignError, match=r"^coefficients: f overflows on the domain"):
        preset("polynomial", coefficients=(1e308, 0.0, 1e308))
    with pytest.raises(DesignError, match=r"^brick_length_m: no chord of 1.5 m"):
        generate_column(preset("polynomial", brick_length_m=1.5))


def test_json_that_python_cannot_convert_is_named():
    deep = "[" * 100_000 + "]" * 100_000
    with pytest.raises(DesignError, match="^design JSON is nested too deeply to read"):
        ColumnDesign.from_json(deep)
    with pytest.raises(DesignError, match=r"^layers must be an integer in \[1, 100000\], got an integer of 5000 digits$"):
        ColumnDesign.from_json('{"family": "polygon", "layers": ' + "9" * 5000 + "}")
    with pytest.raises(DesignError, match=r"^phi_deg must be a finite number in \[-180, 180\], got an integer of 5000 digits$"):
        ColumnDesign.from_json('{"family": "polygon", "phi_deg": -' + "9" * 5000 + "}")
    with pytest.raises(DesignError, match=r"^layers must be an integer .* got an integer of 5000 digits$"):
        preset("square").with_overrides({"layers": "9" * 5000})
    with pytest.raises(DesignError, match="^layers is nested too deeply"):
        preset("square").with_overrides({"layers": "[" * 100_000})
    with pytest.raises(DesignError, match=r"^name must be valid Unicode text, it holds a lone surrogate '\\ud800' at position 2$"):
        ColumnDesign.from_json('{"family": "polygon", "name": "ab\\ud800"}')
    with pytest.raises(DesignError, match=r"^name must not hold control characters"):
        preset("square", name="two\nlines")

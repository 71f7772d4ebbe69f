"""A new layer family is one module and one registration line: here a toy ring of N bricks with
one new parameter reaches the design record, the command line, the designer and a study,
without any other file knowing it. (Beside the designer's tests for their browser-free scene.)
"""

import contextlib
import io
import math

import numpy as np
import pytest

from workbench.cli import main
from workbench.design import ColumnDesign, DesignError, Family, Parameter, register_family, unregister_family
from workbench.design.geometry import wrap_half_turn_rad
from workbench.io import read_poses_csv
from workbench.viz.panel import DesignerPanel
from workbench.viz.scene import ColumnScene


# ----- the toy family's module -----------------------------------------------------------------
def ring_layer(design):
    """Layer 0: ``ring_bricks`` bricks tangent to a circle, their inner corners ``gap_m`` apart."""
    n, l, w, g = design.ring_bricks, design.brick_length_m, design.brick_width_m, design.gap_m
    radius = 0.5 * w + 0.5 * (l + g) / math.tan(math.pi / n)
    a = 2 * np.pi * np.arange(n) / n
    return radius * np.stack([np.cos(a), np.sin(a)], axis=1), wrap_half_turn_rad(a + np.pi / 2)


RING = Family(
    name="toy-ring",
    parameters=(Parameter("ring_bricks", "int", 12, (3, 1000), slider=(3, 24, 1), help="bricks in the ring"),),
    layer=ring_layer,
    bricks_per_layer=lambda design: design.ring_bricks,
    counted_as="ring_bricks",
)
# ------------------------------------------------------------------------------------------------


@pytest.fixture
def ring():
    register_family(RING)
    yield RING
    unregister_family(RING.name)


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


def test_the_ring_is_a_design_with_its_parameter_in_json_and_errors(ring):
    d = ColumnDesign(family="toy-ring", ring_bricks=9, layers=2)
    assert d.ring_bricks == 9 and ColumnDesign.from_json(d.to_json()) == d
    assert d.to_dict()["ring_bricks"] == 9 and "ring_bricks" not in ColumnDesign(family="polygon").to_dict()
    assert d.replace(family="polygon").sides == 4 and d.replace(family="polygon").replace(family="toy-ring").ring_bricks == 12
    with pytest.raises(DesignError, match=r"^ring_bricks must be an integer in \[3, 1000\], got 2$"):
        d.replace(ring_bricks=2)
    with pytest.raises(DesignError, match=r"^layers: 100,000 layers of 1,000 bricks \(ring_bricks\) make"):
        d.replace(ring_bricks=1000, layers=100_000)


def test_the_ring_in_the_command_line(ring, tmp_path):
    path = tmp_path / "toy.json"
    path.write_text(ColumnDesign(family="toy-ring", name="ring", ring_bricks=10, layers=3).to_json())
    rc, out, _ = _run(["design", "--design", path, "--set", "ring_bricks=7", "--out", tmp_path / "p.csv"])
    assert rc == 0 and "21 bricks in 3 layers" in out
    assert len(read_poses_csv(tmp_path / "p.csv")) == 21
    rc, out, _ = _run(["check", "--design", path])
    assert rc in (0, 1) and "ring (toy-ring)" in out
    rc, _, err = _run(["check", "--design", path, "--set", "ring_bricks=2"])
    assert rc == 2 and "ring_bricks must be an integer in [3, 1000]" in err


def test_the_ring_in_the_designer(ring, fake_vis):
    p = DesignerPanel(ColumnScene(fake_vis).setup(), ColumnDesign(family="toy-ring", ring_bricks=8, layers=2))
    slider = p.controls["ring_bricks"]
    assert "toy-ring" in p.family.options
    assert list(p.family_area.children[0].children) == [p.typed["ring_bricks"].widget]
    assert p.typed["ring_bricks"].slider is slider
    assert (slider.min, slider.max, slider.value) == (3, 24, 8) and len(p.column) == 16
    slider.value = 11
    assert p.design.ring_bricks == 11 and len(p.column) == 22
    p.family.value = "polygon"  # the ring's slider stays out of a polygon's design
    assert p.design.family == "polygon" and "ring_bricks" not in p.design.to_dict()
    p.family.value = "toy-ring"
    assert p.design.ring_bricks == 11


def test_the_ring_in_a_study(ring, tmp_path):
    from workbench.explore import Space, Study, parse_axis, run_study
    from workbench.viz.explore_view import StudyForm

    base = ColumnDesign(family="toy-ring", ring_bricks=6, layers=2)
    results = run_study(Study(base, Space((parse_axis("ring_bricks=6:12:3"),))), tmp_path / "s", serial=True,
                        progress=False)
    assert sorted(results.column("ring_bricks")) == [6, 9, 12]
    assert sorted(results.column("bricks")) == [12, 18, 24]
    form = StudyForm(base, fast=True)
    assert form.family.value == "toy-ring" and "toy-ring" in form.family.options
    vary, slider, count = form.rows["ring_bricks"]
    assert [row.children[1] for row in form.family_box.children] == [slider]
    vary.value, slider.value, count.value = True, (4, 8), 3
    assert "ring_bricks" in form.study().space.keys


def test_unregistering_forgets_the_family():
    register_family(RING)
    with pytest.raises(ValueError, match="new non-empty string"):
        register_family(RING)
    unregister_family(RING.name)
    with pytest.raises(DesignError, match=r"^family must be one of segments, polygon, star, polynomial, got 'toy-ring'$"):
        ColumnDesign(family="toy-ring")
    with pytest.raises(DesignError, match="unknown parameter 'ring_bricks'"):
        ColumnDesign(family="polygon", ring_bricks=5)

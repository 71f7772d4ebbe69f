"""The bond: stack (every course alike, the default, unchanged) and running (odd courses half a
brick pitch along their runs, runs with ends closed by half bricks), everywhere a design is read."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.design import ColumnDesign, DesignError, generate_column, preset
from workbench.design.bond import half_brick_length_m, run_offsets
from workbench.design.checks import check_column
from workbench.design.stability import StabilityAnalysis
from workbench.design.stability.contacts import column_contacts


def test_stack_is_the_default_and_is_not_written():
    for name in ("square", "polynomial", "parallel"):
        d = preset(name)
        assert d.bond == "stack" and "bond" not in d.to_dict()  # the JSON (and every study key) as before
        assert ColumnDesign.from_dict({**d.to_dict(), "bond": "stack"}) == d


def test_running_round_trips_through_json_and_the_command_line_form():
    d = preset("polynomial").with_overrides({"bond": "running"})
    assert d.bond == "running" and d.to_dict()["bond"] == "running"
    assert ColumnDesign.from_json(d.to_json()) == d
    assert json.loads(d.to_json())["bond"] == "running"


def test_odd_courses_are_shifted_half_a_pitch_along_the_loop():
    stack = generate_column(preset("polynomial", layers=4, phi_deg=0.0))
    running = generate_column(preset("polynomial", layers=4, phi_deg=0.0, bond="running"))
    even = running.layer == 2
    assert np.allclose(running.positions_m[even, :2], stack.positions_m[stack.layer == 2, :2])  # even: as before
    odd, below = running.positions_m[running.layer == 1, :2], running.positions_m[running.layer == 0, :2]
    # Each odd brick sits between two bricks below: its nearest two neighbours below are about
    # equally far, half a pitch each side.
    d = np.sort(np.linalg.norm(odd[:, None, :] - below[None, :, :], axis=2), axis=1)[:, :2]
    assert np.allclose(d[:, 0], d[:, 1], rtol=0.25)
    pitch = np.median(np.linalg.norm(np.diff(below, axis=0), axis=1))
    assert np.allclose(d.mean(axis=1), pitch / 2, rtol=0.25)


def test_a_running_bond_rests_each_brick_on_two_and_the_loop_stands():
    stack = generate_column(preset("polynomial"))
    running = generate_column(preset("polynomial", bond="running"))
    contacts = column_contacts(running)
    above = contacts.lower >= 0
    per_brick = np.bincount(contacts.upper[above], minlength=len(running))[running.layer > 0]
    assert np.median(per_brick) == 2  # interlocking: most bricks rest on two
    assert StabilityAnalysis(stack).build_states().failing is not None  # stack bond: falls at 6 courses
    assert StabilityAnalysis(running).build_states().failing is None  # running bond: every state stands


def test_an_unknown_bond_is_refused_with_the_allowed_values():
    with pytest.raises(DesignError, match="bond must be one of stack, running, got 'flemish'"):
        preset("polynomial", bond="flemish")


@settings(max_examples=60, deadline=None)
@given(bricks=st.integers(1, 12), length_m=st.floats(0.02, 0.4), gap_frac=st.floats(0.0, 0.9))
def test_a_running_course_closes_the_run_with_two_half_bricks_in_the_same_length(bricks, length_m, gap_frac):
    gap_m = gap_frac * length_m
    stack, stack_len = run_offsets(bricks, length_m, gap_m)
    odd, odd_len = run_offsets(bricks, length_m, gap_m, running=True)
    half = half_brick_length_m(length_m, gap_m)
    assert len(odd) == bricks + 1 and np.allclose(odd_len[[0, -1]], half) and np.allclose(odd_len[1:-1], length_m)
    ends = lambda c, ln: (c - ln / 2, c + ln / 2)  # noqa: E731
    (s0, s1), (o0, o1) = ends(stack, stack_len), ends(odd, odd_len)
    assert np.isclose(o0[0], 0.0, atol=1e-12) and np.isclose(o1[-1], s1[-1])  # the same run, end to end
    assert np.allclose(o0[1:] - o1[:-1], gap_m) and np.allclose(s0[1:] - s1[:-1], gap_m)  # every head joint the gap
    if bricks > 1:  # each joint of one course lies half a pitch from the other's: the bricks interlock
        assert np.allclose(odd[1:-1] - stack[:-1], 0.5 * (length_m + gap_m))


@pytest.mark.parametrize("name", ["parallel", "orthogonal", "triangle", "square", "concave-decagon"])
def test_runs_with_ends_take_the_running_bond_with_half_bricks_and_pass_the_geometric_checks(name):
    d = preset(name, bond="running", layers=6, phi_deg=0.0)
    c = generate_column(d)
    stack = generate_column(preset(name, layers=6, phi_deg=0.0))
    half = round(half_brick_length_m(d.brick_length_m, d.gap_m), 9)  # as Column.sizes rounds
    sizes = dict((dims[0], n) for dims, n in c.sizes())
    per_run = len(d.segments) if name in ("parallel", "orthogonal") else len(stack) // stack.n_layers // d.bricks_per_side
    assert set(sizes) == {d.brick_length_m, half}
    assert sizes[half] == 2 * per_run * 3  # two a run in each of the 3 odd courses
    assert np.array_equal(c.positions_m[c.layer % 2 == 0], stack.positions_m[stack.layer % 2 == 0])  # even: as before
    report = check_column(c, stability="screen")
    assert not report.overlaps and not len(report.floating_bricks)
    assert report.min_joint_gap_m >= min(d.gap_m, getattr(d, "corner_gap_m", d.gap_m)) - 1e-9
    assert report.mass_kg == pytest.approx(c.lengths_m.sum() * d.brick_width_m * d.brick_height_m * 1800.0)
    counted = {round(size["dims_m"][0], 9): size["count"] for size in report.summary()["brick_sizes"]}
    assert counted == sizes and f"{sizes[half]} of {1e3 * half:g} x" in str(report)
    if name == "parallel":  # straight rows: every whole brick above the first course rests on two
        contacts = column_contacts(c)
        on = np.bincount(contacts.upper[contacts.lower >= 0], minlength=len(c))
        assert np.all(on[(c.layer > 0) & (c.lengths_m == d.brick_length_m)] == 2)


def test_the_running_bond_is_written_and_read_back_by_every_export(tmp_path):
    from workbench.io.ifc import column_ifc
    from workbench.io.mesh import gltf_scene
    from workbench.io.poses_csv import read_poses_csv, write_poses_csv
    from workbench.io.rhino import column_3dm

    c = generate_column(preset("parallel", bond="running", layers=2, phi_deg=0.0))
    back = read_poses_csv(write_poses_csv(tmp_path / "p.csv", c)).to_column()
    assert np.array_equal(back.lengths_m, c.lengths_m) and np.array_equal(back.brick_dims_m, c.brick_dims_m)
    scene = gltf_scene(c)
    half = [name for name in scene.geometry if name.endswith("mm")]
    assert half == ["brick_L01_47.5mm"]
    extents = scene.geometry[half[0]].extents
    assert np.allclose(sorted(extents), sorted((0.0475, 0.05, 0.025)))
    model = column_3dm(c)
    boxes = [o.Geometry.GetBoundingBox() for o in model.Objects]
    volumes = [(b.Max.X - b.Min.X) * (b.Max.Y - b.Min.Y) * (b.Max.Z - b.Min.Z) for b in boxes]
    assert sum(volumes) == pytest.approx(float(np.prod(c.dims_m(), axis=1).sum()), rel=1e-6)  # yaw 0: boxes exact
    f = column_ifc(c)
    types = {t.Name: len(t.Types[0].RelatedObjects) for t in f.by_type("IfcBuildingElementPartType")}
    assert types == {"brick 0.1 x 0.05 x 0.025 m": 8 + 6, "brick 0.0475 x 0.05 x 0.025 m": 4}
    assert len(f.by_type("IfcMaterial")) == 1


def test_a_half_brick_weighs_half_a_brick():
    """A known answer: a brick overhangs its support by 2 cm; a counterweight on its inner end
    holds it when it is a whole brick and not when it is a half brick at the same place (the
    combined centre of mass 2.5 mm inside the support edge, or 6.0 mm outside it)."""
    from workbench.design import Column
    from workbench.design.stability import JointModel
    from workbench.design.stability.programmes import EquilibriumSystem

    def stands(counterweight_m):
        c = Column(positions_m=[[0.0, 0, 0.0125], [0.07, 0, 0.0375], [0.025, 0, 0.0625]], yaw_rad=np.zeros(3),
                   layer=[0, 1, 2], index=[0, 0, 0], brick_dims_m=[0.1, 0.05, 0.025],
                   lengths_m=[0.1, 0.1, counterweight_m])
        return EquilibriumSystem(c, column_contacts(c), JointModel(friction=0.6)).solve_state(3).stands

    assert stands(0.1) and not stands(0.045)
def test_the_study_and_the_search_vary_the_bond(tmp_path):
    from workbench.explore import Space, Study, parse_axis, run_study
    from workbench.explore.standing import ladder, searchable

    results = run_study(Study(preset("polynomial", layers=3), Space((parse_axis("bond=stack,running"),))),
                        tmp_path, serial=True, progress=False)
    assert sorted(results.column("bond")) == ["running", "stack"] and len(set(results.keys)) == 2
    bond = {p.name: p for p in searchable(preset("polynomial"))}["bond"]
    assert ladder(preset("polynomial"), bond) == ["running"]


def test_a_study_constraint_counts_the_bricks_of_each_course():
    from workbench.explore.space import constraint_values

    for layers in (1, 4, 5):
        d = preset("polynomial", bond="running", kappa_m=0.02, layers=layers)  # odd courses hold one fewer
        assert constraint_values(d)["bricks"] == len(generate_column(d))

"""The bond: stack (every course alike, the default, unchanged) and running (odd courses half a
brick pitch along the loop), everywhere a design is read."""

import json

import numpy as np
import pytest

from workbench.design import ColumnDesign, DesignError, generate_column, preset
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


def test_families_with_open_runs_refuse_it_and_say_why():
    for name in ("parallel", "orthogonal", "square", "concave-decagon"):
        with pytest.raises(DesignError, match="half bricks"):
            preset(name, bond="running")
    with pytest.raises(DesignError, match="bond must be one of stack, running, got 'flemish'"):
        preset("polynomial", bond="flemish")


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

"""The least mortar: a known answer, a brute-force scan with the ordinary sweep, the mortar plan."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from workbench.design import DesignError, generate_column, preset
from workbench.design.stability import AnalysisCancelled, JointModel, StabilityAnalysis
from workbench.design.stability.least_mortar import BRACKET
from workbench.design.stability.model import courses_text

from .conftest import H, L, W


def _every_state_stands(column, mpa, layers=None):
    model = JointModel(joint_tensile_mpa=mpa, mortar_layers=layers)
    return StabilityAnalysis(column, model).build_states().failing is None


def test_known_answer_of_one_overhanging_brick(tower):
    # The top brick's centre lies 10 mm past the edge: its two far joint vertices must hold a
    # quarter of its weight, each with a quarter of the joint's area (the analytic case of
    # test_analysis.test_mortar_carries_what_the_dry_joint_cannot).
    c = tower.stack([0.0, 0.06])
    weight = L * W * H * 1800 * 9.81
    needed_mpa = 0.25 * weight / ((L - 0.06) * W / 2) / 1e6
    m = StabilityAnalysis(c).least_mortar()
    assert needed_mpa <= m.mpa <= needed_mpa * (1 + BRACKET) * (1 + 1e-6)
    assert m.binding_state == 2 and m.layers == (1,)
    assert m.area_m2 == pytest.approx((L - 0.06) * W)
    assert m.residual_w < 1e-7


def test_against_a_brute_force_scan_of_the_ordinary_sweep():
    """A geometric scan of strengths (1 % apart) with the ordinary build-state sweep brackets the
    least strength; the answer lies within it, and stands where it says."""
    column = generate_column(preset("parallel", layers=6))
    m = StabilityAnalysis(column).least_mortar()
    assert m.mpa is not None and m.mpa > 0
    coarse = np.geomspace(1e-4, 1.0, 47)  # 22 % apart
    stands = [_every_state_stands(column, s) for s in coarse]
    first = stands.index(True)
    assert not any(stands[:first]) and all(stands[first:])  # one transition: more mortar never hurts
    fine = np.geomspace(coarse[first - 1], coarse[first], 21)  # 1 % apart
    fine_stands = [_every_state_stands(column, s) for s in fine]
    least_scanned = fine[fine_stands.index(True)]
    assert fine[fine_stands.index(True) - 1] * (1 - 1e-9) <= m.mpa <= least_scanned * 1.0101
    assert _every_state_stands(column, m.mpa) and not _every_state_stands(column, m.mpa / 1.0101)


def test_the_plan_mortars_only_the_courses_it_names_and_they_suffice():
    column = generate_column(preset("parallel", layers=6))
    m = StabilityAnalysis(column).least_mortar()
    assert m.layers and set(m.layers) <= set(range(6))
    assert _every_state_stands(column, m.mpa, m.layers)
    contacts = StabilityAnalysis(column).contacts
    in_plan = np.isin(column.layer[contacts.upper], m.layers)
    assert m.area_m2 == pytest.approx(float(contacts.area_m2[in_plan].sum()))
    assert not _every_state_stands(column, m.mpa, ())  # the plan's mortar is what holds it


def test_a_column_that_stands_dry_needs_none():
    m = StabilityAnalysis(generate_column(preset("square", layers=5))).least_mortar()
    assert m.mpa == 0.0 and m.dry and m.binding_state is None and m.layers == () and m.area_m2 == 0.0


def test_a_brick_on_nothing_is_not_held_by_mortar(tower):
    m = StabilityAnalysis(tower.column([[0.0, 0.0], [1.0, 0.0]], [0, 0], [0, 1])).least_mortar()
    assert m.mpa is None and "nothing under it" in m.reason


def test_the_analysis_friction_is_kept_and_its_mortar_ignored():
    column = generate_column(preset("parallel", layers=6))
    dry = StabilityAnalysis(column).least_mortar()
    with_mortar = StabilityAnalysis(column, JointModel(joint_tensile_mpa=0.5)).least_mortar()
    assert with_mortar.mpa == pytest.approx(dry.mpa, rel=1e-6)
    rough = StabilityAnalysis(column, JointModel(friction=5.0)).least_mortar()
    assert rough.mpa <= dry.mpa * (1 + 1e-6)  # more friction never needs more mortar


def test_it_is_cancellable():
    a = StabilityAnalysis(generate_column(preset("parallel", layers=6)))
    with pytest.raises(AnalysisCancelled):
        a.least_mortar(cancelled=lambda: True)
    assert a.least_mortar(cancelled=lambda: False).mpa > 0


def test_mortar_layers_are_validated():
    assert JointModel(joint_tensile_mpa=1.0, mortar_layers=[3, 1, 1]).mortar_layers == (1, 3)
    assert JointModel(joint_tensile_mpa=1.0, mortar_layers=()).dry
    for bad in ("1,2", [-1], [1.5], 3):
        with pytest.raises(DesignError, match="mortar_layers"):
            JointModel(mortar_layers=bad)
    assert "courses 2 and 4" in JointModel(joint_tensile_mpa=1.0, mortar_layers=(1, 3)).describe()


def _parse_courses(text):
    body = text.split(" ", 1)[1].replace(" and ", ", ")
    out = set()
    for part in body.split(", "):
        lo, _, hi = part.partition("-")
        out.update(range(int(lo) - 1, int(hi or lo)))
    return out


@given(st.sets(st.integers(0, 60), min_size=1, max_size=20))
def test_courses_text_names_exactly_the_layers(layers):
    text = courses_text(layers)
    assert text.startswith("course " if len(layers) == 1 else "courses ")
    assert _parse_courses(text) == layers

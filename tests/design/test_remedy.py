"""Making it stand: the dry limits against brute-force scans, the verdict's margin, the words."""

import json

import numpy as np
import pytest

from workbench.design import DesignError, generate_column, preset
from workbench.design.checks import check_column
from workbench.design.dry_limits import PHI_SEARCH_MAX_DEG, PHI_TOLERANCE_DEG, dry_limits, every_state_stands
from workbench.design.remedy import MORTAR_BOND_STRENGTHS_MPA, make_it_stand
from workbench.design.stability import MIN_LOAD_FACTOR, JointModel, StabilityAnalysis


def test_the_rotation_limit_against_a_brute_force_scan():
    """Every rotation 0 to 4 deg in steps of 0.05 deg, swept: the standing ones form one interval
    from 0, and the limit found is its end, within the tolerance, and itself stands."""
    design = preset("parallel", layers=6)
    dry = JointModel()
    scan = np.round(np.arange(0.0, 4.0001, 0.05), 2)
    stands = [every_state_stands(design.replace(phi_deg=float(p)), dry) for p in scan]
    first_fall = stands.index(False)
    assert all(stands[:first_fall]) and not any(stands[first_fall:])
    limits = dry_limits(design)
    assert limits.phi_limit_found
    assert scan[first_fall - 1] - 1e-9 <= limits.phi_max_dry_deg < scan[first_fall]
    assert every_state_stands(design.replace(phi_deg=limits.phi_max_dry_deg), dry)
    assert not every_state_stands(design.replace(phi_deg=limits.phi_max_dry_deg + PHI_TOLERANCE_DEG), dry)
    assert limits.designs_analysed < 15  # halving, not scanning


def test_the_rotation_limit_keeps_the_sign_of_the_turn():
    plus, minus = dry_limits(preset("parallel", layers=6)), dry_limits(preset("parallel", layers=6, phi_deg=-4.0))
    assert minus.phi_limit_found and abs(minus.phi_max_dry_deg - plus.phi_max_dry_deg) <= PHI_TOLERANCE_DEG


def test_the_most_layers_that_stand():
    design = preset("parallel")
    n = dry_limits(design).standing_layers
    assert 1 <= n < design.layers
    assert every_state_stands(design.replace(layers=n), JointModel())
    assert not every_state_stands(design.replace(layers=n + 1), JointModel())


def test_a_standing_design_searches_upward_and_may_find_no_limit():
    limits = dry_limits(preset("square", layers=4))
    assert limits.standing_layers == 4
    assert limits.phi_max_dry_deg == PHI_SEARCH_MAX_DEG and not limits.phi_limit_found


def test_no_rotation_when_not_even_a_straight_column_stands(monkeypatch):
    # With phi = 0 every layer rests exactly on the one below, so every family's straight
    # column stands: the answer "no rotation works" needs a sweep that says otherwise.
    import workbench.design.dry_limits as module

    probed = []
    monkeypatch.setattr(module, "every_state_stands", lambda design, model, cancelled=None: probed.append(
        design.phi_deg) or False)
    limits = module.dry_limits(preset("parallel", layers=6))
    assert limits.phi_max_dry_deg is None and not limits.phi_limit_found
    # Every rotation probed fell, down to 0.05 deg; only then is the straight column analysed.
    assert probed[-1] == 0.0 and 0 < min(probed[:-1]) <= 0.05 and limits.designs_analysed == len(probed)


def test_standing_only_just_fails_the_check_and_says_so():
    column = generate_column(preset("square", gap_m=0.05))
    report = check_column(column, stability="full")
    assert report.stands and report.only_just and not report.passed
    assert report.equilibrium.load_factor < MIN_LOAD_FACTOR
    text = str(report)
    assert "STANDS, BUT ONLY JUST" in text and "below the 0.1 g asked for" in text
    assert any(f.startswith("stability: stands, but only just") for f in report.failures)
    relaxed = check_column(column, stability="full", min_load_factor=0.0)
    assert relaxed.passed and relaxed.only_just is False
    assert json.loads(json.dumps(report.summary()))["only_just"] is True


def test_a_margin_out_of_range_is_named():
    column = generate_column(preset("square", layers=2))
    for bad in (-0.1, 11.0, float("nan"), "0.1", True):
        with pytest.raises(DesignError, match="min_load_factor"):
            check_column(column, min_load_factor=bad)


def test_the_remedy_of_a_column_that_falls():
    r = make_it_stand(preset("parallel", layers=6))
    s = r.summary()
    assert not r.stands and s["stands"] is False and s["mortar_mpa"] > 0 and s["mortar_binding_state"] >= 1
    assert s["standing_layers"] < 6 and 0 < s["phi_max_dry_deg"] < 4
    text = " ".join(r.sentences())
    assert "does not stand dry" in text and "MPa" in text and f"{s['phi_max_dry_deg']:g} deg" in text
    # Every number in the words is an analysed design: the mortar holds, the limit stands.
    column = generate_column(r.design)
    assert check_column(column, stability="states", joint_tensile_mpa=r.mortar.mpa).stands
    assert every_state_stands(r.design.replace(phi_deg=s["phi_max_dry_deg"]), JointModel())
    # The running bond: 12 half bricks, every state stands; its narrowest side's load factor
    # bounds the complete column's worst from above.
    bond = s["running_bond"]
    assert bond["stands"] and bond["half_bricks"] == 12 and r.running.design.bond == "running"
    full = check_column(generate_column(r.running.design), stability="full").equilibrium
    assert full.buildable and full.load_factor <= r.running.load_factor + 1e-9
    assert "With a running bond" in text and "12 half bricks" in text


def test_the_remedy_says_when_a_running_bond_does_not_help():
    r = make_it_stand(preset("orthogonal", layers=6))
    assert not r.running.stands and r.summary()["running_bond"]["first_failing_state"] == 59
    assert StabilityAnalysis(generate_column(r.running.design)).build_states().failing.n_bricks == 59
    assert "it still falls: build state 59 of 63" in " ".join(r.sentences())


def test_the_remedy_of_a_column_that_stands():
    r = make_it_stand(preset("triangle", layers=5))
    assert r.stands and r.mortar is None and r.load_factor > 0 and r.summary()["mortar_mpa"] is None
    assert "stands dry in every build state" in r.sentences()[0]
    assert r.running is None and r.summary()["running_bond"] is None  # no remedy needed


def test_the_running_bond_answer_names_a_support_below_the_check():
    r = make_it_stand(preset("polynomial", layers=8))
    bond = r.summary()["running_bond"]
    assert bond["stands"] and bond["half_bricks"] == 0 and bond["min_support"] < 0.5
    report = check_column(generate_column(r.running.design), stability="states")
    assert report.stands and report.min_support == pytest.approx(bond["min_support"], abs=1e-4)
    assert f"only {100 * bond['min_support']:.0f} % of its footprint" in r.sentences()[-1]


def test_mortar_figures_name_their_sources():
    for mortar, what, mpa, source in MORTAR_BOND_STRENGTHS_MPA:
        assert mpa > 0 and mortar and what and source

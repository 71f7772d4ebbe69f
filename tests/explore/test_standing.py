"""Standing variants near a design: each one passes the full design check, the nearest come
first, pins hold, and a cluster finds what one process finds."""

import pytest

from workbench.design import DesignError, generate_column, preset
from workbench.design.checks import check_column
from workbench.explore import StageSettings
from workbench.explore.standing import ladder, search_standing_variants, searchable, standing_outcome

pytestmark = pytest.mark.filterwarnings("ignore::ResourceWarning")


@pytest.fixture(scope="module")
def orthogonal_search():
    return search_standing_variants(preset("orthogonal", layers=6), want=2)


def test_every_variant_passes_the_full_check_with_the_margin(orthogonal_search):
    base = preset("orthogonal", layers=6)
    assert orthogonal_search.variants, "orthogonal at 6 layers has standing neighbours (gap 0.001 m)"
    for v in orthogonal_search.variants:
        report = check_column(generate_column(v.design), stability="full")
        assert report.passed and report.stands and report.equilibrium.load_factor >= 0.1
        assert v.load_factor == pytest.approx(report.equilibrium.load_factor, rel=1e-6)
        # The changes are exactly what differs from the base.
        differs = {k for k, value in v.design.to_dict().items() if k != "name" and base.to_dict()[k] != value}
        assert differs == set(v.changes) and all(getattr(base, k) == old for k, (old, _) in v.changes.items())
        assert v.summary()["stands"] is True and v.summary()["design"]["family"] == "segments"


def test_the_nearest_come_first(orthogonal_search):
    d = [v.distance for v in orthogonal_search.variants]
    assert d == sorted(d) and all(x > 0 for x in d)


def test_a_pinned_parameter_is_kept():
    search = search_standing_variants(preset("orthogonal", layers=6), want=1, pinned=["gap_m"])
    assert "gap_m" not in search.searched
    assert all("gap_m" not in v.changes for v in search.variants)


def test_ladders_stay_in_the_slider_and_skip_a_straight_column():
    design = preset("square")
    by_name = {p.name: p for p in searchable(design)}
    assert "layers" not in by_name and "base_yaw_deg" not in by_name and "bricks_per_side" in by_name
    phis = ladder(design, by_name["phi_deg"])
    assert 0.0 not in phis and 4.0 not in phis and phis[:2] == [3.0, 5.0]
    assert ladder(design, by_name["bricks_per_side"]) == [1, 3, 4, 6]  # 2 -1 +1 +2 +4 (0 is out of range)
    lo, hi, step = by_name["gap_m"].slider
    assert all(lo <= v <= hi and abs(round(v / step) * step - v) < 1e-12 for v in ladder(design, by_name["gap_m"]))


def test_bad_search_input_is_named():
    with pytest.raises(DesignError, match="pin: 'sides' is not a parameter of a segments design"):
        searchable(preset("parallel"), ["sides"])
    with pytest.raises(DesignError, match="want"):
        search_standing_variants(preset("parallel"), want=0)


def test_a_candidate_that_overlaps_or_falls_is_not_standing():
    settings = StageSettings()
    falls = standing_outcome(preset("parallel").to_json(), settings)
    assert falls["passed"] is False and falls["standing_layers"] == 4 and falls["load_factor"] is None
    overlapping = standing_outcome(preset("polynomial", kappa_m=0.0, layers=3).to_json(), settings)
    assert overlapping["passed"] is False and overlapping["overlaps"] > 0


def test_the_cluster_finds_what_one_process_finds(dask_cluster):
    design = preset("orthogonal", layers=4)
    serial = search_standing_variants(design, want=1)
    clustered = search_standing_variants(design, want=1, client=dask_cluster.client)
    assert [v.changes for v in clustered.variants] == [v.changes for v in serial.variants]


def test_the_screen_and_the_check_together_cover_every_load_direction():
    from workbench.design.stability import LOAD_DIRECTIONS
    from workbench.design.stability.load_factor import narrowest_first
    from workbench.explore.standing import OTHER_DIRECTIONS, SCREEN_DIRECTIONS

    assert sorted(SCREEN_DIRECTIONS + OTHER_DIRECTIONS) == list(range(LOAD_DIRECTIONS))
    # Two rows along x are narrowest across them: the direction along y (index 2) comes first.
    order = narrowest_first(generate_column(preset("parallel", layers=2, phi_deg=0.0)), SCREEN_DIRECTIONS)
    assert sorted(order) == sorted(SCREEN_DIRECTIONS) and order[0] in (2, 6)

"""Studies in one process: study files, rows, the dataset, resume, ranking."""

import json

import numpy as np
import pytest

from workbench.design import DesignError, preset
from workbench.explore import (
    Space, StageSettings, Study, best_variants, load_study, parse_axis, pareto_front, read_study_file, run_study,
)
from workbench.explore.rank import pareto_mask
from workbench.explore.store import ResultStore
from workbench.explore.variants import design_key

TOML = '''
name = "square sweep"
base = "square"
stages = ["geometry"]
constraints = ["height_m <= 0.1"]

[set]
gap_m = 0.012

[vary]
phi_deg = "0:12:3"
layers = [2, 4, 6]
'''


def small_study(**kw) -> Study:
    space = Space((parse_axis("phi_deg=0:40:3"), parse_axis("layers=2:4:2"), parse_axis("sides=2,4")))
    return Study(preset("square", gap_m=0.05), space, stages=kw.pop("stages", ("geometry",)), **kw)


def test_a_toml_and_a_json_study_file_read_the_same(tmp_path):
    (tmp_path / "s.toml").write_text(TOML)
    study = read_study_file(tmp_path / "s.toml")
    assert study.base.gap_m == 0.012 and study.name == "square sweep"
    assert [dict(v.params) for v in study.variants()] == [
        {"phi_deg": p, "layers": n} for p in (0.0, 6.0, 12.0) for n in (2, 4)]
    (tmp_path / "s.json").write_text(study.to_json())
    again = read_study_file(tmp_path / "s.json")
    assert [v.key for v in again.variants()] == [v.key for v in study.variants()]


@pytest.mark.parametrize("text, words", [
    ('base = "hexagon"', "base must be one of"),
    ('base = "square"\nstages = ["simulate"]', "stages must start with geometry"),
    ('base = "square"\nlayrs = 3', "unknown key 'layrs'"),
    ('base = "square"\n[settings]\nseed = -1', "seed must be an integer in [0, 4294967295]"),
    ('base = "square"\n[vary]\nphi_deg = "0:1:x"', "COUNT must be an integer"),
    ("base = ", "not valid TOML"),
])
def test_bad_study_files_say_what_is_wrong(tmp_path, text, words):
    (tmp_path / "bad.toml").write_text(text)
    with pytest.raises(DesignError) as err:
        read_study_file(tmp_path / "bad.toml")
    assert words in str(err.value) and "\n" not in str(err.value)


def test_every_variant_is_a_row_and_failures_say_stage_and_reason(tmp_path):
    study = small_study()
    results = run_study(study, tmp_path / "out", serial=True, progress=False)
    assert len(results) == 12 and sorted(results.keys) == sorted(v.key for v in study.variants())
    status, stage, reason = results.column("status"), results.column("failed_stage"), results.column("reason")
    sides = results.column("sides")
    assert set(stage[sides == 2]) == {"geometry"} and all("sides" in r for r in reason[sides == 2])
    # phi 20 deg per layer turns bricks 5 cm apart off their supports: a failed check, with its line
    phi = results.column("phi_deg")
    assert all(status[(sides == 4) & (phi == 0)] == "ok")
    failed_checks = (sides == 4) & (status == "failed")
    assert failed_checks.any() and all(r.startswith(("support", "stability", "overlap")) for r in reason[failed_checks])
    ok = status == "ok"
    assert np.all(results.column("bricks")[ok] == 8 * results.column("layers")[ok])
    assert np.allclose(results.column("height_m")[ok], 0.025 * results.column("layers")[ok])
    assert np.all(results.column("geometry_s")[sides == 4] > 0)
    row = results.rows()[0]
    assert design_key(json.loads(row["design_json"])) == row["key"]


def test_an_interrupted_study_resumes_and_writes_each_variant_once(tmp_path):
    study = small_study()
    seen = []

    def interrupt(row):
        seen.append(row["key"])
        if len(seen) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_study(study, tmp_path, serial=True, progress=False, on_row=interrupt)
    first = load_study(tmp_path)
    assert set(seen) <= set(first.keys) and len(first) >= 3 + 2  # the invalid ones are written at once
    evaluated = []
    results = run_study(study, tmp_path, serial=True, progress=False, on_row=lambda r: evaluated.append(r["key"]))
    assert not set(evaluated) & set(first.keys)
    assert sorted(results.keys) == sorted(v.key for v in study.variants())  # each exactly once
    assert len(ResultStore(tmp_path).part_files()) >= 2


def test_a_folder_with_other_stages_is_not_resumed(tmp_path):
    run_study(small_study(), tmp_path, serial=True, progress=False)
    with pytest.raises(DesignError, match="holds a study with stages geometry"):
        run_study(small_study(stages=("geometry", "buildable")), tmp_path, serial=True, progress=False)
    with pytest.raises(DesignError, match="settings"):
        run_study(small_study(settings=StageSettings(min_support=0.9)), tmp_path, serial=True, progress=False)


def test_load_study_reads_the_study_and_its_designs_back(tmp_path):
    study = small_study()
    run_study(study, tmp_path, serial=True, progress=False)
    results = load_study(tmp_path)
    assert results.study == study
    ok = [k for k, s in zip(results.keys, results.column("status")) if s == "ok"]
    assert design_key(results.design(ok[0])) == ok[0]
    with pytest.raises(DesignError, match="variant must be one of"):
        results.design("nope")


def test_pareto_mask_keeps_exactly_the_undominated_rows():
    values = np.array([[1, 5], [2, 4], [2, 2], [0, 6], [3, 1], [1, 1], [np.nan, 9], [3, 1]], dtype=float)
    assert pareto_mask(values).tolist() == [True, True, False, True, True, False, False, True]
    rng = np.random.default_rng(0)
    pts = rng.random((300, 3))
    mask = pareto_mask(pts)
    brute = [not any(np.all(q >= p) and np.any(q > p) for q in pts) for p in pts]
    assert mask.tolist() == brute


def test_front_and_best_follow_the_objectives(tmp_path):
    results = run_study(small_study(), tmp_path, serial=True, progress=False)
    front = pareto_front(results, ["height_m:max", "com_screen_margin_m:max"])
    status = results.column("status")
    assert front.any() and not front[status != "ok"].any()
    best = best_variants(results, ["height_m:max", "com_screen_margin_m:max"], n=3)
    assert all(front[best[: int(front.sum())]]) and len(best) == min(3, int((status == "ok").sum()))
    with pytest.raises(DesignError, match="objective column"):
        pareto_front(results, ["speed:max"])


def test_a_screen_only_study_passes_geometry_without_a_verdict(tmp_path):
    space = Space((parse_axis("layers=2:3:2"),))
    screened = run_study(Study(preset("square"), space, settings=StageSettings(stability="screen")), tmp_path / "s",
                         serial=True, progress=False)
    full = run_study(Study(preset("square"), space), tmp_path / "f", serial=True, progress=False)
    assert list(screened.column("status")) == ["ok", "ok"] and list(full.column("status")) == ["ok", "ok"]
    assert np.all(np.isnan(screened.column("stands"))) and np.all(full.column("stands") == 1)
    assert set(screened.column("stability_scope")) == {"screen"} and np.all(full.column("load_factor") > 0)
    with pytest.raises(DesignError, match="stability must be one of"):
        StageSettings(stability="quick")


def test_a_dataset_written_before_the_rename_reads_under_the_new_column_name(tmp_path):
    import pyarrow.parquet as pq

    study = Study(preset("square"), Space((parse_axis("layers=2:4:3"),)), settings=StageSettings(stability="screen"))
    new = run_study(study, tmp_path, serial=True, progress=False)
    margins = dict(zip(new.keys, new.column("com_screen_margin_m")))
    assert all(m > 0 for m in margins.values())
    # As the code before issue 21 wrote it: the same schema, the screen's margin as stability_margin_m.
    for part in ResultStore(tmp_path).part_files():
        table = pq.read_table(part)
        pq.write_table(table.rename_columns([{"com_screen_margin_m": "stability_margin_m"}.get(c, c)
                                             for c in table.column_names]), part)
    assert "stability_margin_m" in pq.read_schema(ResultStore(tmp_path).part_files()[0]).names
    old = load_study(tmp_path)
    assert dict(zip(old.keys, old.column("com_screen_margin_m"))) == margins
    assert "stability_margin_m" not in old.table.column_names and old.table.schema == new.table.schema
    assert ResultStore(tmp_path).read(["key", "com_screen_margin_m"]).column_names == ["key", "com_screen_margin_m"]
    # Resumed with more variants, old and new part files read as one table.
    more = Study(study.base, Space((parse_axis("layers=2:5:4"),)), settings=study.settings)
    evaluated = []
    both = run_study(more, tmp_path, serial=True, progress=False, on_row=lambda r: evaluated.append(r["key"]))
    assert len(evaluated) == 1 and len(both) == 4 and np.all(both.column("com_screen_margin_m") > 0)


def test_an_objective_or_constraint_naming_the_old_margin_says_what_to_write(tmp_path):
    from workbench.explore import parse_constraint, parse_objective
    from workbench.explore.space import SpaceError

    with pytest.raises(DesignError, match="'stability_margin_m' is now called 'com_screen_margin_m'; "
                                          "write com_screen_margin_m:max"):
        parse_objective("stability_margin_m:max")
    # Constraints name design parameters only (they are checked before a variant runs).
    with pytest.raises(SpaceError, match="'stability_margin_m' is not one of .*height_m"):
        parse_constraint("stability_margin_m >= 0.01")


def test_the_verdict_margin_and_the_mortar_are_outcomes(tmp_path):
    from workbench.design.checks import MIN_SUPPORT
    from workbench.design.stability import MIN_LOAD_FACTOR

    assert StageSettings().min_load_factor == MIN_LOAD_FACTOR  # stages.py holds a copy, to load light
    assert StageSettings().min_support == MIN_SUPPORT
    space = Space((parse_axis("phi_deg=1,4"),))
    results = run_study(Study(preset("parallel", layers=6), space), tmp_path / "m", serial=True, progress=False)
    by_phi = {row["phi_deg"]: row for row in results.rows()}
    falls, stands = by_phi[4.0], by_phi[1.0]
    assert falls["stands"] is False and falls["mortar_mpa"] > 0 and falls["standing_layers"] < 6
    assert np.isnan(falls["tilt_deg"]) and falls["only_just"] is None
    assert stands["stands"] is True and stands["standing_layers"] == 6 and np.isnan(stands["mortar_mpa"])
    assert stands["tilt_deg"] == pytest.approx(np.degrees(np.arctan(stands["load_factor"])))
    assert stands["only_just"] is (stands["load_factor"] < MIN_LOAD_FACTOR)


def test_a_study_sets_the_margin_and_the_friction(tmp_path):
    settings = StageSettings(min_load_factor=0.0, friction=0.8)
    study = Study(preset("square", gap_m=0.05, layers=17), Space((parse_axis("phi_deg=4"),)), settings=settings)
    row = run_study(study, tmp_path / "s", serial=True, progress=False).rows()[0]
    assert row["status"] == "ok" and row["only_just"] is False
    for bad in ({"min_load_factor": -1}, {"friction": 7.0}):
        with pytest.raises(DesignError, match=next(iter(bad))):
            StageSettings(**bad)

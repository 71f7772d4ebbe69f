"""The staged stability analysis: known answers of statics, properties of the verdict, and the
stages themselves (computed once, cancellable, sharing one set of contacts)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.design import generate_column, preset
from workbench.design.checks import check_column
from workbench.design.stability import AnalysisCancelled, JointModel, StabilityAnalysis
from workbench.design.stability import analysis as analysis_module

L, W, H = 0.10, 0.05, 0.025


def _report(column, model=None, **stages):
    return StabilityAnalysis(column, model).report(**stages)


@pytest.mark.parametrize("s, stands", [(0.02, True), (0.049, True), (0.051, False), (0.07, False)])
def test_one_brick_overhanging_by_less_or_more_than_half_its_length(tower, s, stands):
    r = _report(tower.stack([0.0, s]))
    assert r.stands is stands and r.buildable is stands
    if not stands:
        # Moment about the supporting edge: T (l - s) = W (s - l/2), tension at the far edge.
        assert r.tension_brick_weights == pytest.approx((s - L / 2) / (L - s), rel=1e-6)
        assert r.first_failing_state == 2 and r.failing_brick == 1 and r.failing_layer == 1
        assert [(j.upper, j.lower) for j in r.joints] == [(1, 0)]
        assert r.tension_n == pytest.approx(r.tension_brick_weights * L * W * H * 1800 * 9.81)


@pytest.mark.parametrize("n", [3, 5])
@pytest.mark.parametrize("scale, stands", [(0.98, True), (1.02, False)])
def test_harmonic_stack_overhang_limit(tower, n, scale, stands):
    # n bricks on a table brick, brick k from the top overhanging the one below by l/(2k):
    # the top's overhang beyond the table is the limit sum 1/(2k) (in brick lengths).
    step = [scale * L / (2 * k) for k in range(n, 0, -1)]  # from the bottom up
    x = np.concatenate([[0.0], np.cumsum(step)])
    assert x[-1] / scale == pytest.approx(L * sum(1 / (2 * k) for k in range(1, n + 1)))
    r = _report(tower.stack(x), load_factor=False)
    assert r.stands is stands and r.buildable is stands
    if not stands:
        assert r.first_failing_state == n + 1  # the top brick's own centre is past its support


def test_brick_bridging_two_supports(tower):
    # Two bricks on the ground 0.06 m apart (a 0.01 m gap between their ends), a third across.
    for bridge_x in (0.0, 0.03, 0.049):
        r = _report(tower.column([[-0.055, 0.0], [0.055, 0.0], [bridge_x, 0.0]], [0, 0, 0], [0, 0, 1]))
        assert r.stands and r.buildable and r.tension_n == 0
    # Over the gap on one support only, its centre over nothing: it falls.
    c = tower.column([[-0.055, 0.0], [-0.055 + 0.0501 + L / 2, 0.0]], [0, 0], [0, 1])
    assert not _report(c).stands


def test_mortar_carries_what_the_dry_joint_cannot(tower):
    c = tower.stack([0.0, 0.06])
    weight = L * W * H * 1800 * 9.81
    # 0.25 brick weights at the far edge, on its two vertices, each with a quarter of the area.
    area = (L - 0.06) * W
    needed_mpa = 0.25 * weight / (area / 2) / 1e6
    weak = _report(c, JointModel(joint_tensile_mpa=0.9 * needed_mpa))
    strong = _report(c, JointModel(joint_tensile_mpa=1.1 * needed_mpa))
    assert not weak.stands and strong.stands and strong.buildable
    assert strong.joints and strong.joints[0].tension_n == pytest.approx(0.25 * weight, rel=1e-4)
    assert "mortar joints" in strong.model.describe() and "dry joints" in JointModel().describe()
    assert "tension_map" in strong.timings_s  # mortar: the verdict's programme gave no map


def test_nothing_under_a_brick_is_named(tower):
    c = tower.column([[0.0, 0.0], [1.0, 0.0]], [0, 0], [0, 1])
    r = _report(c)
    assert not r.stands and r.proof == "nothing under brick 1" and r.first_failing_state == 2
    report = check_column(c)
    assert any("brick 1 (layer 1, index 0) has nothing under it" in f for f in report.failures)


@settings(max_examples=25, deadline=None)
@given(
    steps=st.lists(st.tuples(st.floats(-0.04, 0.04), st.floats(-0.02, 0.02), st.floats(-0.6, 0.6)),
                   min_size=1, max_size=6),
    turn=st.floats(-math.pi, math.pi),
    shift=st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
)
def test_verdict_properties_on_random_towers(tower, steps, turn, shift):
    xy = np.concatenate([[[0.0, 0.0]], np.cumsum([s[:2] for s in steps], axis=0)])
    yaw = np.concatenate([[0.0], np.cumsum([s[2] for s in steps])])
    layer = np.arange(len(yaw))
    c = tower.column(xy, yaw, layer)
    analysis = StabilityAnalysis(c)
    r = analysis.report(load_factor=False)
    # The centre-of-mass screen is a necessary condition: where it fails, nothing stands.
    screen = analysis.screen()
    if np.any(screen.brick_margin_m <= 0) or np.any(screen.interface_margin_m <= 0):
        assert not r.buildable
    # The verdict does not depend on where the column stands or which way it faces.
    rot = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
    m = _report(tower.column(xy @ rot.T + np.asarray(shift), yaw + turn, layer), load_factor=False)
    assert (m.stands, m.first_failing_state) == (r.stands, r.first_failing_state)
    assert m.tension_n == pytest.approx(r.tension_n, rel=1e-5, abs=1e-6)
    # More friction or some mortar never brings a standing column down.
    if r.stands:
        assert StabilityAnalysis(c, JointModel(friction=1.2)).column_verdict().stands
        assert StabilityAnalysis(c, JointModel(joint_tensile_mpa=0.01)).column_verdict().stands


# ----- the stages --------------------------------------------------------------------------------
def test_each_stage_runs_once_and_the_report_gathers_them(monkeypatch):
    calls = {"pieces": 0, "sweep": 0}
    pieces, sweep = analysis_module.contact_pieces, analysis_module.sweep_build_states

    def counted(name, fn):
        def wrapper(*args, **kwargs):
            calls[name] += 1
            return fn(*args, **kwargs)
        return wrapper

    monkeypatch.setattr(analysis_module, "contact_pieces", counted("pieces", pieces))
    monkeypatch.setattr(analysis_module, "sweep_build_states", counted("sweep", sweep))
    a = StabilityAnalysis(generate_column(preset("square", layers=3)))
    screen = a.screen()
    verdict = a.column_verdict()
    assert a.column_verdict() is verdict and a.screen() is screen
    assert verdict.stands and verdict.proof == "vertical forces"
    sweep_result = a.build_states()
    assert a.build_states() is sweep_result and sweep_result.failing is None
    factor = a.load_factor()
    assert a.load_factor() is factor and factor.factors.shape == (8,)
    r = a.report()
    assert calls == {"pieces": 1, "sweep": 1}  # the contacts: one clipping for the screen and the programmes
    assert r.load_factor == factor.worst and r.load_direction_deg == factor.worst_direction_deg
    assert list(r.timings_s) == ["contacts", "column_verdict", "build_states", "load_factor"]
    assert r.timings_s["column_verdict"] >= r.timings_s["contacts"]  # from the start, contacts included
    short = a.report(build_states=False, load_factor=False)
    assert not short.swept and short.load_factor is None and list(short.timings_s) == ["contacts", "column_verdict"]


def test_check_column_clips_the_contacts_once(monkeypatch):
    calls = []
    pieces = analysis_module.contact_pieces
    monkeypatch.setattr(analysis_module, "contact_pieces", lambda column: calls.append(1) or pieces(column))
    r = check_column(generate_column(preset("parallel", layers=4)), stability="full")
    assert len(calls) == 1 and r.equilibrium is not None and r.equilibrium.load_factor is not None


@pytest.mark.parametrize("stage", ["column_verdict", "build_states", "load_factor", "report"])
def test_every_stage_is_cancellable_and_keeps_nothing(stage):
    a = StabilityAnalysis(generate_column(preset("square", layers=4)))
    if stage != "column_verdict":
        a.column_verdict()  # a later stage is stopped in its own programmes
    with pytest.raises(AnalysisCancelled):
        getattr(a, stage)(cancelled=lambda: True)
    assert getattr(a, stage)(cancelled=lambda: False) is not None  # asked again, it runs


def test_a_falling_column_has_no_load_factor():
    a = StabilityAnalysis(generate_column(preset("parallel", layers=6)))
    assert not a.column_verdict().stands and a.load_factor() is None
    r = a.report()
    assert r.load_factor is None and "load_factor" not in r.timings_s and r.first_failing_state == 33

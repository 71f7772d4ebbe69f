"""The designer's stability view: analysis in the background, verdict, layer count, colours."""

import numpy as np

from workbench.design import preset
from workbench.viz.panel import DesignerPanel
from workbench.viz.panel_summary import FAILING_RGB
from workbench.viz.scene import BRICKS, ColumnScene


def _panel(fake_vis, name, **overrides):
    return DesignerPanel(ColumnScene(fake_vis).setup(), preset(name, **overrides))


def test_falling_design_lands_with_the_failing_state_and_coloured_bricks(fake_vis):
    p = _panel(fake_vis, "parallel", layers=6)
    assert p.wait_for_analysis(60)
    s = p.summary.value
    assert "DOES NOT STAND dry" in s and "stands up to</td><td><b>4 layers" in s
    assert "falls placing brick 32, layer 4" in s and "tension needed" in s
    assert not p.report.passed and p.report.equilibrium.first_failing_state == 33
    colours = fake_vis.objects(BRICKS)[-1].color.reshape(-1, 8, 3)[:, 0]
    assert np.allclose(colours[32], FAILING_RGB, atol=1e-6)  # the brick whose placement falls
    t = p.report.equilibrium.brick_tension_n
    most, none = int(np.argmax(t)), int(np.flatnonzero(t == 0)[0])
    assert t[most] > 0 and not np.allclose(colours[most], colours[none])  # the tension ramp


def test_standing_design_says_so_and_a_slider_change_reanalyses(fake_vis):
    p = _panel(fake_vis, "square", layers=4)
    assert "analysing" in p.summary.value or p.report.equilibrium is not None
    assert p.wait_for_analysis(60)
    assert "stands dry" in p.summary.value and "stands up to</td><td><b>4 layers" in p.summary.value
    assert p.report.passed
    p.controls["layers"].value = 5
    assert p.wait_for_analysis(60)
    assert p.report.n_bricks == 40 and p.report.equilibrium.n_bricks == 40


def test_the_complete_columns_verdict_shows_before_the_build_states(monkeypatch):
    from workbench.design import generate_column
    from workbench.design.checks import check_column
    from workbench.viz import panel_analysis, panel_summary

    column = generate_column(preset("parallel"))
    monkeypatch.setattr(panel_analysis, "_job_generation", [7])
    stands, proof = panel_analysis.verdict_in_worker(column, 0, 7)  # what the worker sends first
    assert not stands and proof.startswith("the top")
    assert panel_analysis.verdict_in_worker(column, 0, 6) is None  # a stale request does no work
    screen = check_column(column, stability="screen")
    falls = panel_summary.summary_html(screen, pending=True, column_verdict=(stands, proof))
    assert "design check: FAILED" in falls and f"complete column DOES NOT STAND dry ({proof})" in falls
    assert "build states analysing" in falls
    ok = panel_summary.summary_html(check_column(generate_column(preset("square")), stability="screen"), pending=True,
                            column_verdict=(True, "vertical forces"))
    assert "passed so far; build states analysing" in ok and "complete column stands dry (vertical forces)" in ok

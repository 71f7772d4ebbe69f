"""The designer's stability view: analysis in the background, verdict, layer count, colours."""

import subprocess
import sys
import textwrap
import time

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


def test_the_view_draws_the_tension_joints_with_a_legend_in_units(fake_vis):
    from workbench.viz.panel_summary import tension_joints_xy
    from workbench.viz.scene import JOINTS

    p = _panel(fake_vis, "parallel", layers=6)
    assert p.wait_for_analysis(60)
    eq = p.report.equilibrium
    legend = p.legend.value
    assert "the brick whose placement falls first" in legend and f"brick {eq.failing_brick}" in legend
    assert "tension needed in the bed joint" in legend and " N " in legend and "every other brick" in legend
    joints = fake_vis.objects(JOINTS)
    assert joints, "the joints that need tension are drawn"
    drawn = tension_joints_xy(p.column, p.report)
    assert len(drawn) == len(eq.joints)  # every joint in tension is somewhere in the view
    for poly, z, _ in drawn:  # at the bottom of the brick resting on it
        assert 0 <= z <= p.column.positions_m[:, 2].max() and len(poly) >= 3
    # A design that stands shows the course ramp, with its legend, and no joints.
    p.set_design(preset("square", layers=4))
    assert p.wait_for_analysis(60)
    assert "the bricks by course: course 1 (bottom)" in p.legend.value and "course 4 (top)" in p.legend.value
    assert "tension" not in p.legend.value
    assert [k for k, path, _ in fake_vis.log if path == JOINTS][-1] == "delete"


def test_the_verdict_in_words_and_its_remedies_one_click_away(fake_vis):
    p = _panel(fake_vis, "parallel", layers=6)
    assert p.wait_for_analysis(60)
    assert p.remedy.wait(120)  # a falling design asks for its remedies by itself
    words = p.remedy.words.value
    assert "does not stand dry" in words and "MPa" in words and "deg per course" in words
    buttons = {b.description: b for b in p.remedy.actions.children}
    turn = next(b for d, b in buttons.items() if d.startswith("turn "))
    phi_max = p.remedy.remedy.limits.phi_max_dry_deg
    turn.click()
    assert p.design.phi_deg == phi_max and p.wait_for_analysis(60)
    assert p.report.stands  # the rotation the answer gave stands, as it said
    assert p.remedy.remedy is None  # the answers were for the design before


def test_the_running_bond_is_one_click_away_and_stands_as_it_said(fake_vis):
    p = _panel(fake_vis, "parallel", layers=6)
    assert p.wait_for_analysis(60) and p.remedy.wait(120)
    assert "With a running bond" in p.remedy.words.value
    next(b for b in p.remedy.actions.children if b.description.startswith("use a running bond")).click()
    assert p.design.bond == "running" and p.wait_for_analysis(60)
    assert p.report.stands and "half bricks" in p.dimensions.value


def test_the_least_mortar_applied_makes_the_analysis_stand(fake_vis):
    p = _panel(fake_vis, "parallel", layers=6)
    assert p.wait_for_analysis(60) and p.remedy.wait(120)
    m = p.remedy.remedy.mortar
    next(b for b in p.remedy.actions.children if b.description.startswith("mortar ")).click()
    assert p.wait_for_analysis(60)
    assert p.joint_model.joint_tensile_mpa == m.mpa and p.joint_model.mortar_layers == m.layers
    assert p.report.stands and "with mortar" in p.summary.value and "MPa" in p.mortar.value
    p.dry_button.click()
    assert p.wait_for_analysis(60) and p.joint_model.dry and not p.report.stands


def test_standing_variants_are_searched_on_the_button_and_applied_on_a_click(fake_vis):
    p = _panel(fake_vis, "orthogonal", layers=4)
    assert p.wait_for_analysis(60) and p.remedy.wait(120)
    p.remedy.button.click()
    assert p.remedy.wait(180)
    rows = p.remedy.variants.children[1:]
    assert rows and p.remedy.search.variants
    chosen = p.remedy.search.variants[0]
    rows[0].children[0].click()
    assert p.design == chosen.design and p.wait_for_analysis(60)
    assert p.report.passed


def test_the_bond_is_a_drop_down_and_a_design_that_cannot_take_it_says_why(fake_vis):
    p = _panel(fake_vis, "polynomial", layers=4)
    assert p.controls["bond"].options == ("stack", "running")
    p.controls["bond"].value = "running"
    assert p.design.bond == "running" and p.error is None and p.wait_for_analysis(60)
    assert p.report.stands
    p.set_design(preset("parallel", layers=3))
    p.controls["bond"].value = "running"
    assert p.design.bond == "running" and p.error is None  # runs with ends: closed by half bricks
    assert len(p.column) == 8 + 10 + 8
    assert "26 bricks (4 half bricks, 47.5 mm)" in p.dimensions.value
    p.set_design(preset("square", layers=3, brick_length_m=0.03, gap_m=0.04))
    p.controls["bond"].value = "running"
    assert p.design.bond == "stack" and "half bricks" in p.message.value  # the last valid design is kept


def test_a_design_that_stands_with_its_margin_needs_no_variant(fake_vis):
    p = _panel(fake_vis, "square", layers=4)
    assert p.wait_for_analysis(60)
    p.remedy.button.click()
    assert p.remedy.wait(120)
    assert "stands dry in every build state" in p.remedy.words.value
    assert "no variant is needed" in p.remedy.status.value and p.remedy.search is None


def test_a_load_factor_is_explained_and_only_just_is_said(fake_vis):
    p = _panel(fake_vis, "square", gap_m=0.05)
    p.load_factor_box.value = True
    assert p.wait_for_analysis(120)
    s = p.summary.value
    assert "stands dry, but only just" in s and "the slightest push or tilt could bring it down" in s


def test_a_script_exits_at_once_while_an_answer_is_still_being_searched_for():
    # the interpreter joins its process pools' threads before atexit's hooks, and they wait for
    # the call running in the worker: a tall column's search kept a finished script alive for
    # minutes
    code = textwrap.dedent(
        """
        from workbench.design import preset
        from workbench.viz.panel import DesignerPanel
        from workbench.viz.scene import ColumnScene

        class Vis:  # a viewer that takes every command
            def __getitem__(self, path):
                return self

            def __getattr__(self, name):
                return lambda *args, **kwargs: None

        panel = DesignerPanel(ColumnScene(Vis()).setup(), preset("orthogonal", layers=60))
        assert panel.wait_for_analysis(120)
        panel.remedy.start(variants=True)
        assert not panel.remedy.wait(2.0), "the answers came before the exit: nothing to stop"
        print("exiting", flush=True)
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "exiting"
        t0 = time.monotonic()
        assert proc.wait(timeout=60) == 0
        assert time.monotonic() - t0 < 20
    finally:
        proc.kill()

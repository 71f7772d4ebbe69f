"""Widget logic without a browser: values become designs, designs reach the scene."""
import json

import numpy as np
import pytest

from workbench.design import PRESETS, preset
from workbench.io import read_poses_csv
from workbench.io.assembly_json import from_compas
from workbench.viz.panel import DesignerPanel
from workbench.viz.panel_values import design_from_values, values_from_design
from workbench.viz.scene import BRICKS, ColumnScene


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_values_round_trip_every_preset(name):
    d = PRESETS[name]
    assert design_from_values(values_from_design(d)) == d


def _panel(fake_vis, name="square", **kw):
    return DesignerPanel(ColumnScene(fake_vis).setup(), preset(name), out_dir=kw.pop("out_dir", "out"), **kw)


def test_slider_change_updates_design_scene_and_summary(fake_vis):
    p = _panel(fake_vis)
    n_sent = len(fake_vis.objects(BRICKS))
    p.controls["phi_deg"].value = 10.0
    assert p.design.phi_deg == 10.0
    assert len(fake_vis.objects(BRICKS)) == n_sent + 1
    last = fake_vis.objects(BRICKS)[-1]
    yaw_top = np.rad2deg(p.column.yaw_rad[-1] - p.column.yaw_rad[7])
    assert yaw_top % 180 == pytest.approx((16 * 10.0) % 180)
    assert last.vertices.shape[0] == 8 * len(p.column)
    assert "design check: passed" in p.summary.value and "136 in 17 layers" in p.summary.value
    p.controls["layers"].value = 3
    assert len(p.column) == 24 and "24 in 3 layers" in p.summary.value
    assert "12 pairs touch, no gap" in p.summary.value  # the square's corners meet


def test_preset_and_family_switches(fake_vis):
    p = _panel(fake_vis)
    p.preset.value = "orthogonal"
    assert p.design.name == "orthogonal" and len(p.column) == 153
    assert len(p.segment_rows.children) == 3
    p.segment_rows.children[0].children[0].value = 7  # the bar's brick count
    assert p.design.segments[0].bricks == 7 and len(p.column) == 17 * 11
    p.family.value = "star"
    assert p.design.family == "star"
    p.controls["points"].value = 7
    assert len(p.column) == 17 * 14 * p.design.bricks_per_side
    p.preset.value = "polynomial"
    assert p.design.coefficients == (-0.09, 0.0, 1.0)


def test_invalid_combination_keeps_last_valid_preview(fake_vis):
    p = _panel(fake_vis, "polynomial")
    good = p.design
    n_sent = len(fake_vis.objects(BRICKS))
    p.controls["domain_b"].value = 0.4  # f(0.4) != 0: the loop does not close
    assert "Not applied" in p.message.value and "f(b) = f(0.4)" in p.message.value
    assert p.design == good and len(fake_vis.objects(BRICKS)) == n_sent
    p.controls["coefficients"].value = "a, b"
    assert "coefficients must be numbers" in p.message.value
    p.controls["coefficients"].value = "-0.16, 0, 1"
    p.controls["domain_b"].value = 0.4
    p.controls["domain_a"].value = -0.4
    assert p.error is None and p.message.value == "" and p.design.domain == (-0.4, 0.4)


def test_failing_design_shows_failures_and_red_bricks(fake_vis):
    p = _panel(fake_vis, "square")
    p.controls["brick_length_m"].value = 100.0  # mm
    p.preset.value = "parallel"
    # Drive the two rows onto each other: overlaps are reported and drawn in red.
    row = p.segment_rows.children[1]
    row.segment["anchor_xy_m"] = [0.0, 0.0]
    p.refresh()
    assert not p.report.passed and "FAILED" in p.summary.value and "overlap" in p.summary.value
    colours = fake_vis.objects(BRICKS)[-1].color.reshape(-1, 8, 3)[:, 0]
    assert np.any(np.all(np.isclose(colours, (0.86, 0.08, 0.08)), axis=1))


def test_exports_write_files_and_show_paths(fake_vis, tmp_path):
    p = _panel(fake_vis, "triangle", out_dir=tmp_path)
    p.export_csv_button.click()
    p.export_design_button.click()
    assert (tmp_path / "design.json").exists() and "design.json" in p.exported.value
    p.export_mesh_button.click()
    assert len(read_poses_csv(tmp_path / "triangle_poses.csv")) == 102
    assert (tmp_path / "triangle.glb").stat().st_size > 1000
    assert "triangle.glb" in p.exported.value
    assert p.export_csv(tmp_path) is None and "export failed" in p.exported.value  # a folder, not a file


def test_segments_can_be_added_and_removed(fake_vis):
    p = _panel(fake_vis, "parallel")
    p.add_segment.click()
    assert len(p.design.segments) == 3
    p.remove_segment.click()
    p.remove_segment.click()
    assert len(p.design.segments) == 1
    p.remove_segment.click()  # never below one
    assert len(p.design.segments) == 1


def test_robot_site_toggle_shows_the_planned_base_and_reach(fake_vis):
    p = _panel(fake_vis, show_robot=True)
    assert fake_vis.objects("workbench/robot_site/reach")
    base = np.asarray(p.layout.robot_base_xy_m)
    assert 0.3 < np.linalg.norm(base) < 0.8  # beside the column, within the arm's reach
    assert "reach margin" in p.reach.value and p.layout.reach_margin_m > 0
    p.show_robot.value = False
    assert fake_vis.log[-1][0] == "delete" and p.reach.value == ""
    p.controls["layers"].value = 60  # taller than the arm reaches from its pedestal
    p.show_robot.value = True
    assert p.layout.reach_margin_m < 0 and "out of the arm" in p.reach.value
    panda = p.layout
    p.robot.value = "ur5"  # the paper's cell: its own reach, its own pedestal
    assert p.layout != panda and p.layout.robot_base_z_m == 0.30


def test_the_family_area_shows_the_familys_own_widgets_and_hides_none(fake_vis):
    p = _panel(fake_vis, "square")

    def shown():  # a slider shows inside its TypedSlider (with its number box)
        sliders = {id(t.widget): t.slider for t in p.typed.values()}
        return [sliders.get(id(cell), cell) for cell in p.family_area.children[0].children]

    c = p.controls
    assert shown() == [c["sides"], c["bricks_per_side"], c["corner_gap_m"]]
    assert all(ctrl.layout.display != "none" for ctrl in c.values())  # one Layout per widget
    p.family.value = "star"
    assert shown() == [c["points"], c["radius_ratio"], c["bricks_per_side"], c["corner_gap_m"]]
    p.family.value = "polynomial"
    assert shown() == [c["coefficients"], c["domain_a"], c["domain_b"], c["kappa_m"]]
    assert c["domain_a"].description == "curve ends a (m)" and "ascending powers" in c["coefficients"].placeholder
    p.family.value = "segments"
    assert p.segment_rows in shown() and "180 = free end" in shown()[0].value


def test_one_export_button_per_3d_format_writes_that_format(fake_vis, tmp_path):
    import ifcopenshell
    import rhino3dm
    import trimesh

    p = _panel(fake_vis, "triangle", out_dir=tmp_path)
    assert list(p.export_mesh_buttons) == ["glb", "obj", "stl", "3dm", "ifc", "json"]
    for fmt, button in p.export_mesh_buttons.items():
        button.click()
        name = "triangle.compas.json" if fmt == "json" else f"triangle.{fmt}"
        assert name in p.exported.value and "export failed" not in p.exported.value
    n = len(p.column)  # 102 bricks
    assert len(trimesh.load_scene(tmp_path / "triangle.glb").graph.nodes_geometry) == n
    assert len(trimesh.load_scene(tmp_path / "triangle.obj", split_objects=True, group_material=False).geometry) == n
    assert len(trimesh.load(tmp_path / "triangle.stl").faces) == 12 * n
    assert len(rhino3dm.File3dm.Read(str(tmp_path / "triangle.3dm")).Objects) == n
    assert len(ifcopenshell.open(str(tmp_path / "triangle.ifc")).by_type("IfcBuildingElementPart")) == n
    assert len(from_compas(tmp_path / "triangle.compas.json")) == n
    assert p.export_mesh(tmp_path / "triangle.fbx") is None and ".3dm, .ifc" in p.exported.value


def test_after_an_edit_the_design_is_custom_and_the_preset_box_follows(fake_vis, tmp_path):
    p = _panel(fake_vis, "square", out_dir=tmp_path)
    assert p.preset.value == "square" and p.design.name == "square"
    p.family.value = "star"  # the preset no longer describes it
    assert p.preset.value == "" and p.preset.label == "square, edited"
    assert p.design.name == "custom" and p.name.value == "custom"
    p.export_design()
    assert json.loads((tmp_path / "design.json").read_text())["name"] == "custom"
    assert p.export_mesh().name == "custom.glb"
    p.preset.value = "square"  # choosing the preset again brings it back
    assert p.design == preset("square") and p.family.value == "polygon"
    p.controls["layers"].value = 9
    assert p.design.name == "custom" and p.preset.label == "square, edited"
    p.controls["layers"].value = 17  # back where the preset is: it is the preset again
    assert p.design.name == "square" and p.preset.value == "square"
    assert list(p.preset.options) == list(PRESETS)  # no "edited" entry while it is a preset


def test_a_name_the_user_gives_is_kept_and_names_the_exports(fake_vis, tmp_path):
    p = _panel(fake_vis, "square", out_dir=tmp_path)
    p.name.value = "Atrium pier 3"
    p.controls["phi_deg"].value = 6.0
    assert p.design.name == "Atrium pier 3" and p.preset.label == "square, edited"
    assert p.export_csv().name == "Atrium_pier_3_poses.csv"


def test_the_view_refits_as_the_column_grows_and_shows_its_size(fake_vis):
    p = _panel(fake_vis, "square")
    framed = p.scene.framed_size_m
    aims = len([1 for kind, path, _ in fake_vis.log if kind == "set_transform" and path == "/Cameras/default"])
    p.controls["phi_deg"].value = 5.0  # the same size: the camera stays where the user put it
    assert p.scene.framed_size_m == framed
    p.controls["layers"].value = 60  # 1.5 m: refitted
    assert p.scene.framed_size_m > 3 * framed
    assert len([1 for kind, path, _ in fake_vis.log if kind == "set_transform" and path == "/Cameras/default"]) > aims
    assert "height <b>1.500 m</b>" in p.dimensions.value and "plan <b>" in p.dimensions.value
    assert "on the ground" in p.summary.value and "first course's bricks" in p.summary.value


def test_too_many_bricks_to_analyse_is_said_in_plain_words(fake_vis):
    from workbench.viz.panel_analysis import PANEL_ANALYSIS_MAX_BRICKS

    p = _panel(fake_vis, "concave-decagon")
    p.controls["layers"].value = 60  # 600 bricks: the slider's tallest column is analysed
    assert len(p.column) == 600 <= PANEL_ANALYSIS_MAX_BRICKS and p.analysing
    p.set_design(p.design.replace(layers=2 * PANEL_ANALYSIS_MAX_BRICKS // 10))
    assert len(p.column) > PANEL_ANALYSIS_MAX_BRICKS and not p.analysing
    assert f"the designer analyses up to {PANEL_ANALYSIS_MAX_BRICKS} bricks while you edit" in p.summary.value
    assert "stability='screen' was asked for" not in p.summary.value


def test_a_button_warns_before_replacing_a_file_or_exporting_a_failing_design(fake_vis, tmp_path):
    p = _panel(fake_vis, "square", out_dir=tmp_path)
    p.export_mesh_button.click()
    first = tmp_path / "square.glb"
    assert first.exists() and "wrote" in p.exported.value
    stamp = first.stat().st_mtime_ns
    p.export_mesh_button.click()  # the file is there: not replaced without a second word
    assert "exists and would be replaced" in p.exported.value and first.stat().st_mtime_ns == stamp
    assert p.export_anyway.layout.display is None
    p.export_anyway.click()
    assert "wrote" in p.exported.value and p.export_anyway.layout.display == "none"
    p.set_design(preset("parallel", layers=6))
    assert p.wait_for_analysis(60) and not p.report.passed
    p.export_csv_button.click()
    assert "fails its checks" in p.exported.value and not (tmp_path / "custom_poses.csv").exists()
    p.export_anyway.click()
    assert (tmp_path / "custom_poses.csv").exists()  # six layers of parallel is a custom design
    assert p.export_csv(tmp_path / "code.csv") is not None  # code that asks for an export gets it


def test_the_report_button_writes_the_report_in_the_background_and_asks_before_replacing_one(fake_vis, tmp_path):
    from workbench.report import REPORT_FILES

    p = DesignerPanel(ColumnScene(fake_vis).setup(), preset("square", layers=2), out_dir=tmp_path)
    assert p.wait_for_analysis(60)
    p.export_report(confirmed=False, wait=True).join()
    folder = tmp_path / "custom_report"  # two layers of the square is a custom design
    assert all((folder / name).exists() for name in REPORT_FILES)
    assert "wrote the report" in p.exported.value and "report.pdf" in p.exported.value
    before = (folder / "report.html").stat().st_mtime_ns
    assert p.export_report(confirmed=False) is None and "holds a report that would be replaced" in p.exported.value
    assert (folder / "report.html").stat().st_mtime_ns == before
    p._export_pending().join()
    assert "wrote the report" in p.exported.value


def test_the_widgets_speak_in_words_and_millimetres_while_the_design_stays_in_metres(fake_vis):
    p = _panel(fake_vis, "parallel")
    c = p.controls
    assert c["phi_deg"].description == "rotation per course (deg)" and c["layers"].description == "courses"
    assert c["gap_m"].description == "joint gap (mm)" and c["brick_length_m"].description == "brick length (mm)"
    assert c["gap_m"].value == 5.0 and (c["gap_m"].min, c["gap_m"].max, c["gap_m"].step) == (0.0, 50.0, 1.0)
    assert "gap_m" in c["gap_m"].tooltip  # the JSON's key, for the engineer
    c["gap_m"].value = 3.0
    assert p.design.gap_m == 0.003 and p.design.to_dict()["gap_m"] == 0.003  # exactly, in metres
    c["brick_width_m"].value = 60.0
    assert p.design.brick_width_m == 0.06
    p.set_design(preset("square", gap_m=0.012))
    assert c["gap_m"].value == 12.0 and p.design.replace(name="square") == preset("square", gap_m=0.012)


def test_a_value_typed_beyond_the_slider_is_never_clamped_silently(fake_vis):
    p = _panel(fake_vis, "square")
    gap = p.typed["gap_m"]
    gap.box.value = 2000.0  # mm: beyond the design's range (0 to 1 m)
    assert p.design.gap_m == 0.01 and gap.box.value == 10.0  # not applied, the box shows what holds
    assert "joint gap must be from 0 to 1000 mm; 2000 mm was not applied (it stays 10 mm)" in gap.note.value
    gap.box.value = 300.0  # the case: beyond the slider (50 mm), a gap the design takes
    assert p.design.gap_m == 0.3 and p.controls["gap_m"].max == 300.0  # applied as typed, not 50 mm
    assert "300 mm is beyond the slider's usual range" in gap.note.value
    p.controls["gap_m"].value = 12.0  # the slider moves the box
    assert gap.box.value == 12.0 and p.design.gap_m == 0.012
    p.typed["layers"].box.value = 0
    assert p.design.layers == 17 and "courses must be from 1 to" in p.typed["layers"].note.value


def test_undo_and_redo_step_through_the_designs_a_drag_being_one_step(fake_vis, monkeypatch):
    import workbench.viz.panel_history as history

    clock = iter(range(0, 10_000, 10))  # every change 10 s after the last: one step each
    monkeypatch.setattr(history, "_now", lambda: next(clock))
    p = _panel(fake_vis, "square")
    start = p.design
    assert p.undo_button.disabled and not p.undo()
    p.controls["phi_deg"].value = 6.0
    p.controls["layers"].value = 5
    after = p.design
    assert p.undo() and p.design.layers == 17 and p.design.phi_deg == 6.0 and not p.redo_button.disabled
    assert p.undo() and p.design == start and p.undo_button.disabled
    assert p.redo() and p.redo() and p.design == after and p.redo_button.disabled
    p.undo()
    p.controls["gap_m"].value = 3.0  # a new edit drops what redo would have given
    assert p.redo_button.disabled and not p.redo()
    # A drag: values 0.1 s apart are one step.
    quick = iter(x / 10 for x in range(200_000, 300_000))
    monkeypatch.setattr(history, "_now", lambda: next(quick))
    before_drag = p.design
    for phi in (7.0, 8.0, 9.0, 10.0):
        p.controls["phi_deg"].value = phi
    assert p.undo() and p.design == before_drag


def test_a_design_file_loads_into_the_panel_and_a_bad_one_is_named(fake_vis, tmp_path):
    from workbench.io import write_design_json
    from workbench.io.assembly_json import write_assembly_json
    from workbench.design import generate_column

    p = _panel(fake_vis, "square")
    write_design_json(tmp_path / "d.json", preset("triangle", layers=3))
    p.load_path.value = str(tmp_path / "d.json")
    p.load_button.click()
    assert p.design == preset("triangle", layers=3).replace(name=p.design.name) and p.family.value == "polygon"
    write_assembly_json(generate_column(preset("parallel", layers=2)), tmp_path / "a.json")
    assert p.load_design(tmp_path / "a.json") and p.design.family == "segments" and p.design.layers == 2
    assert p.undo() and p.design.sides == 3  # a load is a step too
    (tmp_path / "bad.json").write_text("{not json")
    assert not p.load_design(tmp_path / "bad.json") and "could not load" in p.message.value
    assert not p.load_design(tmp_path / "missing.json") and "missing.json" in p.message.value


def test_the_preset_box_says_what_a_design_was_made_from(fake_vis, tmp_path, monkeypatch):
    from workbench.explore import Space, Study, parse_axis, run_study
    from workbench.io import write_design_json
    from workbench.viz import explore_view, panel

    p = _panel(fake_vis, "square")
    write_design_json(tmp_path / "pier.json", preset("triangle", layers=3).replace(name="Atrium pier 3"))
    assert p.load_design(tmp_path / "pier.json") and p.preset.label == "custom"  # no preset it came from
    p.preset.value = "triangle"  # a preset chosen from the box applies it
    assert p.design == preset("triangle")
    with pytest.raises(ValueError, match="based_on must be one of .*'pentagon'"):
        p.set_design(preset("square"), based_on="pentagon")

    # A variant of a study opened in the designer: its base preset, edited.
    results = run_study(Study(preset("square"), Space((parse_axis("phi_deg=2,6"),))), tmp_path / "study",
                        serial=True, progress=False)
    monkeypatch.setattr(panel, "open_designer", lambda design, **kw: _panel_of(fake_vis, design, **kw))
    chooser = explore_view.VariantChooser(results, ("height_m:max",), n=2)
    opened = chooser.open(results.keys[results.column("phi_deg").tolist().index(6.0)])
    assert opened.design.phi_deg == 6.0 and opened.design.name.startswith("square: rotation per course 6")
    assert opened.preset.label == "square, edited"
    opened.preset.value = "square"
    assert opened.design == preset("square")


def _panel_of(fake_vis, design, **kw):
    return DesignerPanel(ColumnScene(fake_vis).setup(), design, **kw)

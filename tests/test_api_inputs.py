"""The public Python API names a wrong argument where it is given: TypeError (or ValueError)
naming the parameter and what it accepts, never an AttributeError from deep inside."""

import pytest

from workbench.design import generate_column, preset
from workbench.design.checks import check_column
from workbench.explore import Space, Study, load_study, parse_axis, run_study
from workbench.io import export_mesh, read_design_json, read_poses_csv, write_poses_csv
from workbench.io.design_json import write_design_json
from workbench.io.run_folder import load_run


@pytest.mark.parametrize("call, words", [
    (lambda: generate_column("square"), r"^design must be a ColumnDesign, e\.g\. preset\('square'\).*got str 'square'$"),
    (lambda: check_column("x"), r"^column must be a Column, e\.g\. generate_column\(design\).*got str 'x'$"),
    (lambda: check_column(preset("square")), r"^column must be a Column.*got ColumnDesign"),
    (lambda: Study(base="square"), r"^base must be a ColumnDesign.*got str 'square'$"),
    (lambda: Study(preset("square"), space={"vary": {}}), r"^space must be a Space"),
    (lambda: Space(axes=["phi_deg=0:1:2"]), r"^axes must be a tuple of Axis"),
    (lambda: Space(axes=("phi_deg=0:1:2",)), r"^axes\[i\] must be an Axis, e\.g\. parse_axis"),
    (lambda: Space(constraints=("height_m <= 2",)), r"^constraints\[i\] must be a Constraint"),
    (lambda: run_study("square", "out"), r"^study must be a Study"),
    (lambda: run_study(Study(preset("square")), None), r"^out_dir must be a folder path, got NoneType None$"),
])
def test_a_wrong_type_is_a_type_error_naming_the_parameter(call, words):
    with pytest.raises(TypeError, match=words):
        call()


def test_a_count_given_as_text_and_a_column_that_is_not_there_are_named(tmp_path):
    with pytest.raises(ValueError, match=r"^samples must be an integer, got '3'$"):
        Space(samples="3")
    space = Space((parse_axis("phi_deg=0:4:2"),))
    results = run_study(Study(preset("square", layers=2), space), tmp_path, serial=True, progress=False)
    assert len(results.column("phi_deg")) == 2 and len(results.column("segments")) == 2  # any design parameter
    with pytest.raises(ValueError, match=r"^results have no column 'bogus'; columns: key, design_json, "):
        load_study(tmp_path).column("bogus")


def test_simulate_and_the_notebook_helper_name_their_design():
    from workbench.notebook import simulate_live
    from workbench.sim.run import simulate

    with pytest.raises(TypeError, match=r"^column must be a Column"):
        simulate(preset("square"))
    with pytest.raises(TypeError, match=r"^design must be a ColumnDesign.*got str 'square'$"):
        simulate_live("square", live=False)


SQUARE_1 = generate_column(preset("square", layers=1))


@pytest.mark.parametrize("call, words", [
    (lambda: write_poses_csv(None, SQUARE_1), r"^path must be a file path, got NoneType None$"),
    (lambda: write_poses_csv("p.csv", "square"), r"^table must be a Column"),
    (lambda: export_mesh(SQUARE_1, None), r"^path must be a file path ending in one of \.glb"),
    (lambda: read_design_json(None), r"^path must be the path of a design file"),
    (lambda: read_poses_csv(None), r"^path must be the path of a pose CSV"),
    (lambda: write_design_json(None, preset("square")), r"^path must be a file path"),
    (lambda: load_study(None), r"^out_dir must be the path of a study folder, got NoneType None$"),
    (lambda: load_run(None), r"^folder must be the path of a run"),
])
def test_none_as_a_path_is_named(call, words):
    with pytest.raises(TypeError, match=words):
        call()

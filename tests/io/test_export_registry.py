"""The export registry: a new format is one writer module and one registration, and then the CLI's
``--mesh``, the designer panel's 3D buttons and ``export_mesh`` all offer it."""

import pytest

import workbench.io.exports as exports
from workbench.cli import main
from workbench.design import generate_column, preset
from workbench.io.exports import EXPORT_FORMATS, ExportFormat, ExportFormatError, export_format, register_export

TOY_WRITER = '''
from workbench.io.atomic import atomic_write


def write_toy(column, path):
    return atomic_write(path, f"{len(column)} bricks\\n")
'''


class _Viewer:
    """Stands in for meshcat: takes every call and draws nothing."""

    def __getattr__(self, name):
        return lambda *args, **kwargs: self

    def __getitem__(self, path):
        return self


@pytest.fixture
def toy(tmp_path, monkeypatch):
    """The toy format registered for one test: its writer module, and its registration line."""
    (tmp_path / "toy_writer.py").write_text(TOY_WRITER)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(exports, "EXPORT_FORMATS", dict(EXPORT_FORMATS))
    return register_export(ExportFormat("toy", "toy_writer:write_toy", "Toy", "a toy format: the brick count",
                                        client="tests"))


def test_a_registered_format_is_offered_by_the_cli_and_the_panel(toy, tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["design", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert ".glb, .obj, .stl, .3dm (Rhino), .ifc (IFC4), .json (COMPAS) or .toy (tests)" in help_text

    rc = main(["design", "square", "--set", "layers=2", "--out", str(tmp_path / "p.csv"),
               "--mesh", str(tmp_path / "c.TOY")])
    assert rc == 0, capsys.readouterr().err
    assert (tmp_path / "c.TOY").read_text() == "16 bricks\n"
    rc = main(["design", "square", "--out", str(tmp_path / "p.csv"), "--mesh", str(tmp_path / "c.dwg")])
    assert rc == 2 and "--mesh must end in one of .glb, .obj, .stl, .3dm, .ifc, .json, .toy, got" in capsys.readouterr().err

    from workbench.viz.panel import DesignerPanel
    from workbench.viz.scene import ColumnScene

    panel = DesignerPanel(ColumnScene(_Viewer()).setup(), preset("square", layers=2), out_dir=tmp_path / "out")
    panel.wait_for_analysis()
    assert list(panel.export_mesh_buttons) == ["glb", "obj", "stl", "3dm", "ifc", "json", "toy"]
    button = panel.export_mesh_buttons["toy"]
    assert (button.description, button.tooltip) == ("Toy", "a toy format: the brick count")
    button.click()
    # Two layers of the square is not the square preset: the designer calls it "custom".
    assert (tmp_path / "out" / "custom.toy").read_text() == "16 bricks\n" and "custom.toy" in panel.exported.value


def test_the_registry_lists_the_six_formats_in_order():
    assert list(EXPORT_FORMATS) == ["glb", "obj", "stl", "3dm", "ifc", "json"]
    assert export_format("column.GLB").writer == "workbench.io.mesh:write_glb"
    assert (EXPORT_FORMATS["3dm"].requires, EXPORT_FORMATS["ifc"].requires) == ("rhino3dm", "ifcopenshell")
    assert (EXPORT_FORMATS["json"].requires, EXPORT_FORMATS["json"].file_suffix) == ("compas_assembly", ".compas.json")
    assert EXPORT_FORMATS["glb"].file_suffix == ".glb"
    with pytest.raises(ExportFormatError, match=r"must end in one of \.glb, \.obj, \.stl, \.3dm, \.ifc, \.json, got 'c\.fbx'"):
        export_format("out/c.fbx")


@pytest.mark.parametrize("fmt, message", [
    (ExportFormat("glb", "x:y", "GLB", ""), r"suffix \.glb is taken by workbench\.io\.mesh:write_glb"),
    (ExportFormat(".usd", "x:y", "USD", ""), r"suffix must be lower-case letters and digits without the dot, got '\.usd'"),
    (ExportFormat("USD", "x:y", "USD", ""), r"suffix must be lower-case .* got 'USD'"),
    (ExportFormat("usd", "write_usd", "USD", ""), r"writer must be 'module:function', got 'write_usd'"),
])
def test_a_bad_registration_is_refused_by_name(fmt, message, monkeypatch):
    monkeypatch.setattr(exports, "EXPORT_FORMATS", dict(EXPORT_FORMATS))
    with pytest.raises(ValueError, match=message):
        register_export(fmt)
    assert fmt.suffix not in exports.EXPORT_FORMATS or fmt.suffix == "glb"


def test_a_missing_optional_writer_package_is_named_with_its_install(tmp_path, monkeypatch):
    monkeypatch.setattr(exports, "EXPORT_FORMATS", dict(EXPORT_FORMATS))
    register_export(ExportFormat("toy", "no_such_module:write", "Toy", "", requires="toypkg",
                                 install="pip install toypkg"))
    with pytest.raises(ExportFormatError, match=r"c\.toy: writing \.toy needs toypkg \(.*no_such_module.*\); pip install toypkg"):
        exports.export_mesh(generate_column(preset("square", layers=1)), tmp_path / "c.toy")
    assert not list(tmp_path.iterdir())

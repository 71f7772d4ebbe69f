"""Every export read back by a real reader (trimesh, assimp, rhino3dm, ifcopenshell), never by ours.

The `square` preset has 136 bricks in 17 layers; the pose CSV of the same column is the truth
every file is compared with.
"""

import json
import re
import shutil
import struct
import subprocess
import sys

import ifcopenshell
import numpy as np
import pytest
import rhino3dm
import trimesh

from workbench.cli import main
from workbench.design import Column, generate_column, preset
from workbench.io import read_poses_csv, write_poses_csv
from workbench.io.brick_labels import brick_names
from workbench.io.brick_geometry import layer_colors_rgba
from workbench.io.exports import EXPORT_FORMATS, export_mesh

BRICK_NAME = re.compile(r"^L\d{2}_B\d{3}$")
needs_assimp = pytest.mark.skipif(shutil.which("assimp") is None,
                                  reason="the assimp binary (Debian assimp-utils) is not installed")


@pytest.fixture(scope="module")
def square():
    return generate_column(preset("square"))


@pytest.fixture(scope="module")
def csv(square, tmp_path_factory):
    """The pose CSV of the column, as written and read back."""
    return read_poses_csv(write_poses_csv(tmp_path_factory.mktemp("csv") / "poses.csv", square))


@pytest.fixture(scope="module")
def files(square, tmp_path_factory):
    folder = tmp_path_factory.mktemp("exports")
    return {fmt: export_mesh(square, folder / f"square.{fmt}") for fmt in EXPORT_FORMATS}


def _assimp_info(path) -> str:
    out = subprocess.run(["assimp", "info", str(path)], capture_output=True, text=True, timeout=120, check=True)
    return out.stdout


def _assimp_box(info: str):
    """assimp's scene bounding box (it applies the node transforms): (min (3,), max (3,))."""
    lo = re.search(r"Minimum point\s+\(([^)]*)\)", info).group(1)
    hi = re.search(r"Maximum point\s+\(([^)]*)\)", info).group(1)
    return np.array(lo.split(), dtype=float), np.array(hi.split(), dtype=float)


def _assimp_count(info: str, what: str) -> int:
    return int(re.search(rf"^{what}:\s+(\d+)", info, re.M).group(1))


def _glb_json(path) -> dict:
    """The JSON chunk of a GLB container (glTF 2.0 specification, Binary glTF Layout: a 12-byte
    header, then the JSON chunk: length, type, data)."""
    data = path.read_bytes()
    magic, version, _ = struct.unpack_from("<4sII", data, 0)
    length, kind = struct.unpack_from("<I4s", data, 12)
    assert (magic, version, kind) == (b"glTF", 2, b"JSON")
    return json.loads(data[20:20 + length])


def _glb_bin_length(path) -> int:
    data = path.read_bytes()
    json_length = struct.unpack_from("<I", data, 12)[0]
    return struct.unpack_from("<I", data, 20 + json_length)[0]


# ----- GLB ----------------------------------------------------------------------------------------
def test_glb_through_trimesh_is_y_up_one_named_node_per_brick_under_its_layer(files, csv, square):
    scene = trimesh.load_scene(files["glb"])
    nodes = scene.graph.nodes_geometry
    assert len(nodes) == 136 and all(BRICK_NAME.match(n) for n in nodes)
    assert set(nodes) == set(brick_names(square))
    parents = scene.graph.transforms.parents
    assert parents["L05_B042"] == "L05" and parents["L05"] == "square"  # the example brick
    assert {parents[n] for n in nodes} == {f"L{k:02d}" for k in range(17)}

    # Upright: the height (17 x 0.025 m) runs along +Y, the footprint lies in x and z.
    lo, hi = scene.bounds
    assert lo[1] == pytest.approx(0.0, abs=1e-6) and hi[1] == pytest.approx(0.425, abs=1e-6)
    assert hi[0] - lo[0] < 0.4 and hi[2] - lo[2] < 0.4

    edges = scene.graph.transforms.edge_data
    for i in range(len(csv)):
        name = f"L{csv.layer[i]:02d}_B{csv.brick_id[i]:03d}"
        matrix, geometry = scene.graph[name]
        x, y, z = csv.positions_m[i]
        np.testing.assert_allclose(matrix[:3, 3], [x, z, -y], atol=1e-12)  # world (x, y, z) -> (x, z, -y)
        yaw = np.radians(csv.yaw_deg[i])
        # A turn by yaw about world +z is a turn by yaw about glTF +Y.
        np.testing.assert_allclose(matrix[:3, :3], [[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0],
                                                    [-np.sin(yaw), 0, np.cos(yaw)]], atol=1e-12)
        extras = edges[(parents[name], name)]["metadata"]
        assert extras == {"brick_id": int(csv.brick_id[i]), "layer": int(csv.layer[i]),
                          "index": int(csv.index[i]), "yaw_deg": float(csv.yaw_deg[i])}
        assert geometry == f"brick_L{csv.layer[i]:02d}"

    # One coloured box per course, named like the Rhino layers. glTF colour factors are linear:
    # shown on screen (linear -> sRGB) they must be the ramp of the workbench's view.
    assert len(scene.geometry) == 17
    ramp = layer_colors_rgba(np.arange(17), 17)
    for k in range(17):
        material = scene.geometry[f"brick_L{k:02d}"].visual.material
        assert material.name == f"Course {k:02d}"
        linear = material.baseColorFactor[:3] / 255.0
        shown = np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * linear ** (1 / 2.4) - 0.055)
        np.testing.assert_allclose(255 * shown, ramp[k][:3], atol=3.0)  # uint8 rounding of dark channels
        assert material.baseColorFactor[3] == 255

    l, w, h = square.brick_dims_m
    for mesh in scene.geometry.values():
        box = mesh.copy()
        box.merge_vertices()  # the file's box is unwelded for flat shading
        assert box.is_watertight and box.volume == pytest.approx(l * w * h, rel=1e-6)
    assert scene.to_mesh().volume == pytest.approx(136 * l * w * h, rel=1e-6)


def test_glb_bricks_instance_one_shared_box(files, tmp_path):
    gltf = _glb_json(files["glb"])
    assert len(gltf["meshes"]) == 17 and len(gltf["materials"]) == 17
    # Indices, positions and normals of one box: every course's mesh points at the same three.
    assert len(gltf["accessors"]) == 3
    prims = [m["primitives"][0] for m in gltf["meshes"]]
    assert len({json.dumps([p["indices"], p["attributes"]], sort_keys=True) for p in prims}) == 1
    assert gltf["accessors"][prims[0]["attributes"]["POSITION"]]["count"] == 36  # flat-shaded box

    # The binary geometry does not grow with the column: 2,000 bricks hold the same box.
    big = export_mesh(generate_column(preset("square", layers=250)), tmp_path / "big.glb")
    assert _glb_bin_length(big) == _glb_bin_length(files["glb"])
    assert big.stat().st_size < 400 * 2000  # the node table: about 340 bytes a brick


@needs_assimp
def test_glb_through_assimp_is_upright_with_136_brick_nodes(files):
    info = _assimp_info(files["glb"])
    lo, hi = _assimp_box(info)
    assert lo[1] == pytest.approx(0.0, abs=1e-5) and hi[1] == pytest.approx(0.425, abs=1e-5)
    assert abs(lo[2] + hi[2]) < 1e-5 and hi[2] - lo[2] < 0.4  # the footprint is centred in x-z
    hierarchy = info.split("Node hierarchy:")[1]
    brick_nodes = re.findall(r"(L\d{2}_B\d{3}) \(mesh \d+\)", hierarchy)
    assert len(brick_nodes) == 136 and len(set(brick_nodes)) == 136
    assert len(re.findall(r"[├└]╴L\d{2}\n", hierarchy)) == 17
    assert _assimp_count(info, "Meshes") == 17 and _assimp_count(info, "Materials") == 17


# ----- OBJ, STL ---------------------------------------------------------------------------------
def test_obj_has_one_named_closed_object_per_brick(files, csv, square):
    scene = trimesh.load_scene(files["obj"], split_objects=True, group_material=False)
    assert len(scene.geometry) == 136 and set(scene.geometry) == set(brick_names(square))
    l, w, h = square.brick_dims_m
    for i in (0, 42, 135):
        mesh = scene.geometry[f"L{csv.layer[i]:02d}_B{csv.brick_id[i]:03d}"]
        assert mesh.is_watertight and mesh.volume == pytest.approx(l * w * h, rel=1e-6)
        np.testing.assert_allclose(mesh.vertices.mean(axis=0), csv.positions_m[i], atol=1e-8)  # z up
    assert scene.bounds[1][2] == pytest.approx(0.425)


@needs_assimp
def test_obj_and_stl_through_assimp(files):
    info = _assimp_info(files["obj"])
    assert _assimp_count(info, "Meshes") == 136
    assert len(set(re.findall(r"L\d{2}_B\d{3}", info.split("Node hierarchy:")[1]))) == 136
    lo, hi = _assimp_box(info)
    assert lo[2] == pytest.approx(0.0, abs=1e-6) and hi[2] == pytest.approx(0.425, abs=1e-6)
    stl = _assimp_info(files["stl"])
    assert _assimp_count(stl, "Meshes") == 1 and _assimp_count(stl, "Faces") == 12 * 136  # one solid


# ----- Rhino .3dm -------------------------------------------------------------------------------
def test_3dm_through_rhino3dm_layers_names_user_text_closed_boxes(files, csv, square):
    model = rhino3dm.File3dm.Read(str(files["3dm"]))
    assert model.Settings.ModelUnitSystem == rhino3dm.UnitSystem.Meters
    assert model.ApplicationName.startswith("spiral brick column workbench")
    layers = list(model.Layers)
    assert [layer.Name for layer in layers] == [f"Course {k:02d}" for k in range(17)]
    ramp = layer_colors_rgba(np.arange(17), 17)
    assert [tuple(layer.Color) for layer in layers] == [tuple(int(c) for c in rgba) for rgba in ramp]
    materials = [model.Materials[layer.RenderMaterialIndex] for layer in layers]
    assert [(m.Name, tuple(m.DiffuseColor)) for m in materials] == [
        (layer.Name, tuple(layer.Color)) for layer in layers]
    objects = list(model.Objects)
    assert len(objects) == 136
    l, w, h = square.brick_dims_m
    from scipy.spatial import ConvexHull

    for i, obj in enumerate(objects):
        attrs = obj.Attributes
        assert attrs.Name == f"L{csv.layer[i]:02d}_B{csv.brick_id[i]:03d}"
        assert layers[attrs.LayerIndex].Name == f"Course {csv.layer[i]:02d}"
        text = dict(attrs.GetUserStrings())
        assert (int(text["brick_id"]), int(text["layer"]), int(text["index"])) == (
            csv.brick_id[i], csv.layer[i], csv.index[i])
        assert float(text["yaw_deg"]) == csv.yaw_deg[i]  # repr round trip: bit-identical
        solid = obj.Geometry
        assert isinstance(solid, rhino3dm.Extrusion) and solid.IsSolid
        brep = solid.ToBrep(True)
        assert brep.IsSolid and brep.IsValid and len(brep.Faces) == 6
        corners = np.array([[v.Location.X, v.Location.Y, v.Location.Z] for v in brep.Vertices])
        assert len(corners) == 8
        assert ConvexHull(corners).volume == pytest.approx(l * w * h, rel=1e-9)  # turned, not grown
        np.testing.assert_allclose(corners.mean(axis=0), csv.positions_m[i], atol=1e-12)


# ----- IFC --------------------------------------------------------------------------------------
def test_ifc_through_ifcopenshell_assembly_placements_material_psets(files, csv):
    import ifcopenshell.util.element as element
    import ifcopenshell.util.placement as placement
    import ifcopenshell.util.unit as unit

    f = ifcopenshell.open(str(files["ifc"]))
    assert f.schema == "IFC4" and unit.calculate_unit_scale(f) == 1.0  # metres
    header = f.header.file_name
    assert header.name == "square.ifc" and header.originating_system.startswith("spiral brick column workbench")
    (assembly,) = f.by_type("IfcElementAssembly")
    parts = f.by_type("IfcBuildingElementPart")
    assert len(parts) == 136
    assert set(element.get_decomposition(assembly)) == set(parts)
    assert element.get_container(assembly).is_a("IfcBuildingStorey")
    assert element.get_aggregate(element.get_aggregate(element.get_container(assembly))).is_a("IfcSite")
    by_name = {p.Name: p for p in parts}
    for i in range(len(csv)):
        part = by_name[f"L{csv.layer[i]:02d}_B{csv.brick_id[i]:03d}"]
        m = placement.get_local_placement(part.ObjectPlacement)
        np.testing.assert_allclose(m[:3, 3], csv.positions_m[i], rtol=0, atol=1e-9)
        yaw = np.radians(csv.yaw_deg[i])
        np.testing.assert_allclose(m[:3, 0], [np.cos(yaw), np.sin(yaw), 0.0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(m[:3, 2], [0.0, 0.0, 1.0], rtol=0, atol=1e-12)
        pset = element.get_psets(part)["Workbench_Brick"]
        assert (pset["brick_id"], pset["layer"], pset["index"]) == (csv.brick_id[i], csv.layer[i], csv.index[i])
        assert pset["yaw_deg"] == csv.yaw_deg[i] and part.Tag == str(csv.brick_id[i])
        assert element.get_material(part, should_inherit=True).Name == "Brick"


def test_ifc_brick_geometry_is_the_csv_box(files, csv, square):
    """ifcopenshell's geometry kernel builds each brick where the CSV says, with the brick's size."""
    import ifcopenshell.geom
    import ifcopenshell.util.shape as shape

    f = ifcopenshell.open(str(files["ifc"]))
    settings = ifcopenshell.geom.settings()
    settings.set("use-world-coords", True)
    by_name = {p.Name: p for p in f.by_type("IfcBuildingElementPart")}
    l, w, h = square.brick_dims_m
    for i in (0, 42, 135):
        geometry = ifcopenshell.geom.create_shape(settings, by_name[brick_names(square)[i]]).geometry
        verts = np.array(geometry.verts).reshape(-1, 3)
        assert shape.get_volume(geometry) == pytest.approx(l * w * h, rel=1e-9)
        np.testing.assert_allclose(verts.mean(axis=0), csv.positions_m[i], atol=1e-9)
        assert verts[:, 2].min() == pytest.approx(csv.positions_m[i][2] - h / 2, abs=1e-12)


def test_ifc_passes_ifcopenshell_validate_with_express_rules(tmp_path):
    """Schema and WHERE rules; three layers (24 bricks), as every brick is written alike and the
    rule checks cost about 30 ms a brick."""
    import ifcopenshell.validate

    path = export_mesh(generate_column(preset("square", layers=3)), tmp_path / "square.ifc")
    log = ifcopenshell.validate.json_logger()
    ifcopenshell.validate.validate(str(path), log, express_rules=True)
    assert log.statements == []


def test_ifc_global_ids_are_stable_per_column(tmp_path, square):
    def ids(column, name):
        f = ifcopenshell.open(str(export_mesh(column, tmp_path / name)))
        return [e.GlobalId for e in f.by_type("IfcRoot")]

    first, again = ids(square, "a.ifc"), ids(square, "b.ifc")
    assert first == again and len(set(first)) == len(first)
    other = ids(generate_column(preset("square", layers=16)), "c.ifc")
    assert not set(other) & set(first)


@pytest.mark.parametrize("layers, first, last", [
    (1, "L00_B000", "L00_B007"), (17, "L00_B000", "L16_B135"),
    (130, "L000_B0000", "L129_B1039"), (1250, "L0000_B0000", "L1249_B9999"),
])
def test_names_sort_in_build_order_however_large_the_column(layers, first, last):
    names = brick_names(generate_column(preset("square", layers=layers)))
    assert (names[0], names[-1]) == (first, last)
    assert sorted(names) == list(names) and len(set(names)) == len(names)


# ----- dispatch, CLI, atomicity -----------------------------------------------------------------
def test_cli_design_writes_the_format_of_the_mesh_suffix(tmp_path, capsys):
    for suffix in ("3dm", "ifc", "obj"):
        rc = main(["design", "square", "--set", "layers=2", "--out", str(tmp_path / "p.csv"),
                   "--mesh", str(tmp_path / f"c.{suffix}")])
        assert rc == 0, capsys.readouterr().err
    assert len(rhino3dm.File3dm.Read(str(tmp_path / "c.3dm")).Objects) == 16
    assert len(ifcopenshell.open(str(tmp_path / "c.ifc")).by_type("IfcBuildingElementPart")) == 16
    rc = main(["design", "square", "--out", str(tmp_path / "p.csv"), "--mesh", str(tmp_path / "c.dwg")])
    err = capsys.readouterr().err
    assert rc == 2 and "--mesh must end in one of .glb, .obj, .stl, .3dm, .ifc, .json, got" in err and "c.dwg" in err


def test_poses_read_from_a_csv_export_too(tmp_path, csv):
    """A column without its design (poses from a file or a build) is exported under the name "column"."""
    column = csv.to_column()
    for fmt in EXPORT_FORMATS:
        export_mesh(column, tmp_path / f"c.{fmt}")
    assert trimesh.load_scene(tmp_path / "c.glb").graph.transforms.parents["L05"] == "column"
    assert len(rhino3dm.File3dm.Read(str(tmp_path / "c.3dm")).Objects) == 136
    assert ifcopenshell.open(str(tmp_path / "c.ifc")).by_type("IfcElementAssembly")[0].Name == "column"


def test_suffix_is_case_blind_and_empty_columns_are_refused(tmp_path, square):
    assert trimesh.load_scene(export_mesh(square, tmp_path / "UPPER.GLB")).graph.nodes_geometry
    with pytest.raises(ValueError, match="no bricks"):
        export_mesh(Column(positions_m=np.zeros((0, 3)), yaw_rad=np.zeros(0), layer=np.zeros(0),
                           index=np.zeros(0), brick_dims_m=square.brick_dims_m), tmp_path / "empty.3dm")


@pytest.mark.parametrize("suffix, package, module", [("3dm", "rhino3dm", "workbench.io.rhino"),
                                                     ("ifc", "ifcopenshell", "workbench.io.ifc")])
def test_a_missing_writer_library_is_named_in_one_line(tmp_path, square, monkeypatch, suffix, package, module):
    monkeypatch.setitem(sys.modules, package, None)  # import now raises ImportError
    monkeypatch.delitem(sys.modules, module, raising=False)
    with pytest.raises(ValueError, match=rf"c\.{suffix}: writing \.{suffix} needs {package} .*pip install {package}"):
        export_mesh(square, tmp_path / f"c.{suffix}")
    assert not list(tmp_path.iterdir())


def test_failed_3dm_write_keeps_the_old_file_and_leaves_no_temp(tmp_path, square, monkeypatch):
    target = tmp_path / "column.3dm"
    target.write_bytes(b"previous export")
    monkeypatch.setattr(rhino3dm.File3dm, "Write", lambda self, path, version=0: False)
    with pytest.raises(OSError, match=r"cannot write .*column.3dm.: rhino3dm could not write it"):
        export_mesh(square, target)
    assert target.read_bytes() == b"previous export"
    assert [p.name for p in tmp_path.iterdir()] == ["column.3dm"]


# ----- Blender (optional client) ----------------------------------------------------------------
_BLENDER_PROBE = r'''
import json, sys
import numpy
numpy.bool = bool  # Blender 3.4's glTF importer still calls numpy.bool (removed in numpy 1.24)
import bpy
glb, obj = sys.argv[sys.argv.index("--") + 1:]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=glb)
bricks = [o for o in bpy.data.objects if o.type == "MESH"]
b = bpy.data.objects["L05_B042"]
z = [(o.matrix_world @ v.co).z for o in bricks for v in o.data.vertices]
out = {"bricks": len(bricks), "parents": [b.parent.name, b.parent.parent.name],
       "props": {k: b[k] for k in ("brick_id", "layer", "index", "yaw_deg")},
       "location": list(b.matrix_world.translation), "yaw": b.matrix_world.to_euler().z,
       "z": [min(z), max(z)], "meshes": len({o.data.name for o in bricks}),
       "material": b.active_material.name}
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.wm.obj_import(filepath=obj, forward_axis="Y", up_axis="Z")
out["obj_names"] = sorted(o.name for o in bpy.data.objects if o.type == "MESH")
print("PROBE " + json.dumps(out))
'''


@pytest.mark.skipif(shutil.which("blender") is None, reason="Blender is not installed (optional client)")
def test_blender_imports_the_glb_standing_with_named_bricks_and_properties(files, csv, square, tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text(_BLENDER_PROBE)
    run = subprocess.run(["blender", "-b", "--factory-startup", "--python", str(probe), "--",
                          str(files["glb"]), str(files["obj"])], capture_output=True, text=True, timeout=300)
    line = next((l for l in run.stdout.splitlines() if l.startswith("PROBE ")), None)
    assert line, run.stdout[-2000:] + run.stderr[-2000:]
    got = json.loads(line[6:])
    # Blender turns glTF's Y-up back into its Z-up: the brick stands where the CSV puts it.
    assert got["bricks"] == 136 and got["parents"] == ["L05", "square"]
    assert got["props"] == {"brick_id": 42, "layer": 5, "index": 2, "yaw_deg": float(csv.yaw_deg[42])}
    np.testing.assert_allclose(got["location"], csv.positions_m[42], atol=1e-6)  # float32 in Blender
    assert got["yaw"] == pytest.approx(np.radians(csv.yaw_deg[42]), abs=1e-6)
    assert got["z"] == pytest.approx([0.0, 0.425], abs=1e-6)
    assert got["meshes"] == 17 and got["material"] == "Course 05"  # a course shares one mesh
    assert got["obj_names"] == sorted(brick_names(square))

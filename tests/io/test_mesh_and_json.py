"""Meshes (GLB, STL, OBJ) and design JSON files."""

import numpy as np
import pytest
import trimesh

from workbench.design import ColumnDesign, DesignError, generate_column, preset
from workbench.io import read_design_json, write_design_json
from workbench.io.exports import export_mesh
from workbench.io.mesh import column_mesh


@pytest.mark.parametrize("name", ["orthogonal", "concave-decagon", "polynomial"])
def test_column_mesh_is_one_closed_solid_per_brick(name):
    c = generate_column(preset(name, layers=3))
    m = column_mesh(c)
    l, w, h = c.brick_dims_m
    assert m.is_watertight and m.is_winding_consistent
    assert m.volume == pytest.approx(len(c) * l * w * h, rel=1e-9)  # positive: normals face out
    assert len(m.faces) == 12 * len(c)
    lo, hi = m.bounds
    assert lo[2] == pytest.approx(0.0) and hi[2] == pytest.approx(3 * h)
    # Bottom-layer and top-layer bricks get different colours.
    assert not np.array_equal(m.visual.face_colors[0], m.visual.face_colors[-1])


@pytest.mark.parametrize("fmt", ["glb", "stl", "obj"])
def test_mesh_files_load_back(tmp_path, fmt):
    c = generate_column(preset("square", layers=2))
    p = export_mesh(c, tmp_path / f"column.{fmt}")
    back = trimesh.load(p, force="mesh")
    assert len(back.faces) == 12 * len(c)
    assert back.volume == pytest.approx(len(c) * 0.1 * 0.05 * 0.025, rel=1e-6)


def test_mesh_format_is_checked(tmp_path):
    with pytest.raises(ValueError, match=r"mesh path must end in one of \.glb, \.obj, \.stl, \.3dm, \.ifc, \.json, got 'column.fbx'"):
        export_mesh(generate_column(preset("square", layers=1)), tmp_path / "column.fbx")


def test_design_json_file_round_trip(tmp_path):
    d = preset("orthogonal", layers=5, phi_deg=-3.5)
    p = write_design_json(tmp_path / "d.json", d)
    assert read_design_json(p) == d
    p.write_text('{"family": "polygon", "sides": 1}')
    with pytest.raises(DesignError, match=r"d.json: sides must be an integer in \[3, 10000\]"):
        read_design_json(p)
    with pytest.raises(DesignError, match="cannot be read"):
        read_design_json(tmp_path / "nope.json")
    assert isinstance(read_design_json(write_design_json(tmp_path / "e.json", ColumnDesign(family="star"))), ColumnDesign)

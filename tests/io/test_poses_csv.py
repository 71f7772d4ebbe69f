"""Brick-pose CSV: schema, bit-identical round trips, validation with line numbers, atomicity."""

import os

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from workbench.design import PRESETS, generate_column, preset
from workbench.io import POSE_COLUMNS, CsvFormatError, pose_table, read_poses_csv, write_poses_csv
from workbench.io.atomic import atomic_write


def test_header_is_the_documented_schema(tmp_path):
    p = write_poses_csv(tmp_path / "poses.csv", generate_column(preset("square")))
    lines = p.read_text().splitlines()
    assert lines[0] == "brick_id,layer,index,x_m,y_m,z_m,qx,qy,qz,qw,yaw_deg,length_m,width_m,height_m"
    assert len(lines) == 1 + 136
    first = lines[1].split(",")
    assert first[:3] == ["0", "0", "0"] and float(first[5]) == 0.0125


@given(
    name=st.sampled_from(sorted(PRESETS)),
    layers=st.integers(1, 20),
    phi=st.floats(-90, 90),
    x=st.floats(-5, 5),
    yaw=st.floats(-180, 180),
)
def test_round_trip_is_bit_identical(tmp_path_factory, name, layers, phi, x, yaw):
    c = generate_column(preset(name, layers=layers, phi_deg=phi, base_xy_m=(x, -x), base_yaw_deg=yaw))
    d = tmp_path_factory.mktemp("csv")
    p1 = write_poses_csv(d / "a.csv", c)
    t = read_poses_csv(p1)
    ref = pose_table(c)
    assert np.array_equal(t.positions_m, ref.positions_m)  # exact, not approximate
    assert np.array_equal(t.quaternions_xyzw, ref.quaternions_xyzw)
    assert np.array_equal(t.yaw_deg, ref.yaw_deg)
    assert np.array_equal(t.layer, c.layer) and np.array_equal(t.index, c.index)
    p2 = write_poses_csv(d / "b.csv", t)
    assert p1.read_bytes() == p2.read_bytes()
    back = t.to_column()
    assert np.array_equal(back.positions_m, c.positions_m)
    assert np.allclose(back.yaw_rad, c.yaw_rad, atol=1e-15)


def _corrupt(tmp_path, line_no, field, value):
    p = write_poses_csv(tmp_path / "poses.csv", generate_column(preset("triangle", layers=2)))
    lines = p.read_text().splitlines()
    parts = lines[line_no - 1].split(",")
    parts[POSE_COLUMNS.index(field)] = value
    lines[line_no - 1] = ",".join(parts)
    p.write_text("\n".join(lines) + "\n")
    return p


@pytest.mark.parametrize(
    "line_no, field, value, message",
    [
        (5, "x_m", "abc", "line 5: x_m must be a number, got 'abc'"),
        (7, "z_m", "nan", "line 7: z_m must be finite"),
        (3, "brick_id", "0", "line 3: brick_id 0 follows brick_id 0; ids increase"),
        (4, "layer", "-1", "line 4: layer must be >= 0"),
        (6, "width_m", "0", "line 6: width_m must be > 0"),
        (2, "qw", "0.5", "line 2: quaternion (qx, qy, qz, qw) must have unit norm"),
        (9, "yaw_deg", "12.0", "line 9: yaw_deg 12.0 disagrees with the quaternion"),
        (10, "layer", "0", "line 10: layer 0 follows layer 1"),
    ],
)
def test_reader_reports_first_bad_line(tmp_path, line_no, field, value, message):
    p = _corrupt(tmp_path, line_no, field, value)
    with pytest.raises(CsvFormatError) as err:
        read_poses_csv(p)
    assert err.value.line == line_no
    assert message in str(err.value)


def test_reader_rejects_bad_header_and_short_rows(tmp_path):
    p = tmp_path / "p.csv"
    p.write_text("brick_id,layer,x_m\n0,0,1.0\n")
    with pytest.raises(CsvFormatError, match="line 1: header lacks column 'index'"):
        read_poses_csv(p)
    p.write_text(",".join(POSE_COLUMNS) + "\n0,0,0,1.0\n")
    with pytest.raises(CsvFormatError, match="line 2: has 4 fields, the header has 14"):
        read_poses_csv(p)
    p.write_text("")
    with pytest.raises(CsvFormatError, match="line 1: file is empty"):
        read_poses_csv(p)
    with pytest.raises(ValueError, match="cannot be read"):
        read_poses_csv(tmp_path / "missing.csv")


def test_extra_columns_are_allowed(tmp_path):
    p = write_poses_csv(tmp_path / "p.csv", generate_column(preset("square", layers=1)))
    lines = p.read_text().splitlines()
    lines = [lines[0] + ",note"] + [l + ",x" for l in lines[1:]]
    p.write_text("\n".join(lines) + "\n")
    assert len(read_poses_csv(p)) == 8


def test_atomic_write_keeps_the_old_file_on_failure(tmp_path, monkeypatch):
    target = tmp_path / "poses.csv"
    target.write_text("old content\n")

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        atomic_write(target, "new content\n")
    assert target.read_text() == "old content\n"
    assert sorted(os.listdir(tmp_path)) == ["poses.csv"]  # no temporary file left behind


def test_atomic_write_refuses_a_folder(tmp_path):
    with pytest.raises(ValueError, match="is a folder"):
        atomic_write(tmp_path, "x")

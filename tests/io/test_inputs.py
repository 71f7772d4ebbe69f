"""Files in: every bad design file is named with what was expected; poses out: what is written reads back."""

import codecs

import numpy as np
import pytest

from workbench.design import DesignError, generate_column, preset
from workbench.io import CsvFormatError, pose_table, read_design_json, read_poses_csv, write_poses_csv
from workbench.io.poses_csv import PoseTable


@pytest.mark.parametrize(
    "content, message",
    [
        (bytes(range(0x80, 0x100)) * 4, r"^design file '.*d.json' is not UTF-8 text \(byte 0x80 at offset 0\); expected a UTF-8 JSON design$"),
        ('{"family": "polygon"}'.encode("utf-16"), r"^design file '.*d.json' is UTF-16 text; expected a UTF-8 JSON design"),
        ('{"family": "polygon"}'.encode("utf-32"), r"^design file '.*d.json' is UTF-32 text"),
        (b'{"family": "polygon", "name": "caf\xe9"}', r"is not UTF-8 text \(byte 0xe9 at offset 34\)"),
        (b"[" * 100_000, r"^d.json: design JSON is nested too deeply to read"),
        (b'{"family": "polygon", "layers": ' + b"7" * 5000 + b"}", r"^d.json: layers must be an integer in \[1, 100000\], got an integer of 5000 digits$"),
        (b'{"family": "polygon", "name": "\\udc80"}', r"^d.json: name must be valid Unicode text"),
    ],
)
def test_bad_design_files_name_the_file_and_what_was_expected(tmp_path, content, message):
    p = tmp_path / "d.json"
    p.write_bytes(content)
    with pytest.raises(DesignError, match=message):
        read_design_json(p)


def test_design_files_with_a_utf8_mark_are_read_and_endless_files_refused(tmp_path):
    p = tmp_path / "d.json"
    p.write_bytes(codecs.BOM_UTF8 + b'{"family": "polygon", "layers": 3}')
    assert read_design_json(p).layers == 3
    with pytest.raises(DesignError, match=r"^design file '/dev/zero' is a character device, not a file"):
        read_design_json("/dev/zero")  # endless: refused before it is read
    big = tmp_path / "big.json"
    with open(big, "wb") as fh:
        fh.truncate(11_000_000)  # sparse: no disk used
    with pytest.raises(DesignError, match=r"^design file '.*big.json' is larger than 10 MB"):
        read_design_json(big)


def test_pose_files_that_are_not_utf8_are_named(tmp_path):
    p = tmp_path / "p.csv"
    p.write_bytes(b"\xff\xfe" + "brick_id".encode("utf-16-le"))
    with pytest.raises(ValueError, match=r"^pose file '.*p.csv' is not UTF-8 text \(byte 0xff at offset 0\)"):
        read_poses_csv(p)


def _table(**change):
    t = pose_table(generate_column(preset("triangle", layers=2)))
    fields = {k: np.array(getattr(t, k), copy=True) for k in PoseTable.__dataclass_fields__}
    for key, (row, col, value) in change.items():
        if col is None:
            fields[key][row] = value
        else:
            fields[key][row, col] = value
    return PoseTable(**fields)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"positions_m": (3, 0, np.nan)}, "line 5: cannot be written: x_m must be finite, got nan"),
        ({"positions_m": (0, 2, np.inf)}, "line 2: cannot be written: z_m must be finite, got inf"),
        ({"yaw_deg": (4, None, np.nan)}, "line 6: cannot be written: yaw_deg must be finite"),
        ({"layer": (2, None, -1)}, "line 4: cannot be written: layer must be >= 0, got -1"),
        ({"layer": (8, None, 0)}, "line 10: cannot be written: layer 0 follows layer 1"),
        ({"brick_id": (2, None, 1)}, "line 4: cannot be written: brick_id 1 follows brick_id 1; ids increase in build order"),
        ({"dims_m": (5, 1, 0.0)}, "line 7: cannot be written: width_m must be > 0"),
        ({"quaternions_xyzw": (1, 3, 0.5)}, "line 3: cannot be written: quaternion (qx, qy, qz, qw) must have unit norm"),
        ({"yaw_deg": (7, None, 12.0)}, "line 9: cannot be written: yaw_deg 12.0 disagrees with the quaternion"),
    ],
)
def test_the_writer_refuses_what_the_reader_would(tmp_path, change, message):
    with pytest.raises(CsvFormatError) as err:
        write_poses_csv(tmp_path / "p.csv", _table(**change))
    assert message in str(err.value)
    assert not (tmp_path / "p.csv").exists()




def test_an_as_built_table_of_the_placed_bricks_only_round_trips(tmp_path):
    # A build that failed or stopped lists the placed bricks only: their ids skip the others.
    t = pose_table(generate_column(preset("square", layers=2)))
    keep = np.array([0, 1, 3, 4, 9, 15])
    subset = PoseTable(*(np.asarray(getattr(t, k))[keep] for k in PoseTable.__dataclass_fields__))
    back = read_poses_csv(write_poses_csv(tmp_path / "as_built.csv", subset))
    assert np.array_equal(back.brick_id, keep) and np.array_equal(back.positions_m, subset.positions_m)

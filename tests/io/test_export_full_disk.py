"""An export whose library fails on a full disk (rhino3dm returns False, ifcopenshell raises a
bare RuntimeError) says so in one line with the file and the space left, exit 2, no file left."""

import os

import pytest

from workbench import cli


class _FullDisk:
    f_bavail, f_frsize = 10, 4096


@pytest.mark.parametrize("suffix, library", [("3dm", "rhino3dm"), ("ifc", "ifcopenshell")])
def test_a_full_disk_is_named_for_the_cad_and_bim_exports(tmp_path, capsys, monkeypatch, suffix, library):
    module = pytest.importorskip(library)
    if suffix == "3dm":
        monkeypatch.setattr(module.File3dm, "Write", lambda self, path, version: False)
    else:
        def write(self, path):
            raise RuntimeError("")
        monkeypatch.setattr(module.file, "write", write)
    monkeypatch.setattr(os, "statvfs", lambda path: _FullDisk())
    target = tmp_path / f"column.{suffix}"
    code = cli.main(["design", "square", "--set", "layers=1", "--out", str(tmp_path / "p.csv"), "--mesh", str(target)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert f"cannot write '{target}': {library} could not write it: the disk holding" in err and "40,960 bytes free" in err
    assert not target.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]

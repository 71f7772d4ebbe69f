"""``workbench explore`` on the command line: runs, resumes, bad input exits 2 with one line."""

import numpy as np
import pytest

from workbench.cli import main
from workbench.explore import load_study


def test_explore_runs_a_grid_and_resumes(tmp_path, capsys):
    out = tmp_path / "study"
    args = ["explore", "square", "--vary", "phi_deg=0:12:3", "--vary", "layers=2:4:2", "--set", "gap_m=0.02",
            "--stages", "geometry", "--out", str(out), "--serial", "--no-progress"]
    assert main(args) == 0
    first = capsys.readouterr().out
    assert "6 variants" in first
    results = load_study(out)
    assert len(results) == 6 and set(results.column("gap_m")) == {0.02}
    assert main(args) == 0 and len(load_study(out)) == 6
    assert main(args[:4] + ["--vary", "layers=2:6:3"] + args[6:]) == 0  # a wider range: only the new ones run
    assert len(load_study(out)) == 9


def test_a_study_file_gives_the_same_study(tmp_path, capsys):
    (tmp_path / "s.toml").write_text('base = "triangle"\nstages = "geometry"\n[vary]\nlayers = [1, 3]\n'
                                     'phi_deg = "0:4:2"\n')
    assert main(["explore", "--study", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--serial",
                 "--no-progress"]) == 0
    results = load_study(tmp_path / "o")
    assert len(results) == 4 and set(results.column("family")) == {"polygon"} and set(results.column("sides")) == {3}


def test_sampling_from_the_command_line(tmp_path):
    assert main(["explore", "concave-decagon", "--vary", "phi_deg=0:8", "--vary", "layers=1:3",
                 "--sample", "sobol", "--samples", "5", "--seed", "3", "--constraint", "height_m <= 0.05",
                 "--out", str(tmp_path), "--serial", "--no-progress"]) == 0
    results = load_study(tmp_path)
    assert 1 <= len(results) <= 5 and np.all(results.column("layers") <= 2)


@pytest.mark.parametrize("extra, words", [
    (["--vary", "phi_deg=0:12"], "phi_deg: a grid needs"),
    (["--vary", "layers=1:10:3"], "layers is an integer"),
    (["--vary", "phi_deg=0:1:2", "--stages", "simulate"], "stages must start with geometry"),
    (["--vary", "phi_deg=0:1:2", "--constraint", "__import__('os') < 1"], "constraint"),
    (["--vary", "phi_deg=0:1:2", "--samples", "0"], "--samples must be"),
    (["--vary", "phi_deg=0:1:2", "--scheduler", "nowhere"], "--scheduler must be a Dask scheduler's address"),
    (["--vary", "phi_deg=0:1:2", "--workers", "0"], "--workers must be"),
])
def test_bad_input_exits_2_naming_the_parameter(tmp_path, capsys, extra, words):
    assert main(["explore", "square", *extra, "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1


"""Bad study input is refused in one line naming the file and the key (exit 2), never a
traceback, a hang or a study written somewhere else."""

import os

import pytest

from workbench import cli

BASE = 'base = "square"\n'


def _explore(capsys, *argv):
    code = cli.main(["explore", *argv, "--serial", "--no-progress"])
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return code, err


@pytest.mark.parametrize("text, words", [
    (BASE + "settings = 5\n", "settings must be a table of the stages' settings, got 5"),
    (BASE + "vary = 5\n", "vary must be a table of parameter = range or list"),
    (BASE + "stages = [[]]\n", "stages must name stages (geometry, buildable, simulate), got []"),
    ('design = []\n', "design must be the path of a design file, got []"),
    (BASE + "name = 3\n", "name must be text, got 3"),
    (BASE + "[vary]\nphi_deg = [1979-05-27T07:32:00Z]\n", "study.vary.phi_deg[0] must be a number, text, a list or a table, got a datetime"),
    (BASE + "seed = " + "9" * 5000 + "\n", "not valid TOML: it holds an integer of more than"),
    (BASE + "seed = 5000000000\n", "seed must be an integer in [0, 4294967295], got 5000000000"),
    (BASE + "[settings]\nseed = -1\n", "seed must be an integer in [0, 4294967295], got -1"),
    (BASE + "[vary]\nphi_deg = [1.0, nan]\n", "phi_deg: values must be finite numbers, got nan"),
])
def test_a_study_file_of_the_wrong_shape_is_named_with_its_key(tmp_path, capsys, text, words):
    path = tmp_path / "study.toml"
    path.write_text(text)
    code, err = _explore(capsys, "--study", str(path), "--out", str(tmp_path / "out"))
    assert code == 2 and "study.toml" in err and words in err, err
    assert not (tmp_path / "out" / "results").exists()


def test_a_study_nested_thousands_deep_is_refused(tmp_path, capsys):
    deep = tmp_path / "deep.json"
    deep.write_text('{"base": "square", "vary": ' + "[" * 5000 + "]" * 5000 + "}")
    code, err = _explore(capsys, "--study", str(deep), "--out", str(tmp_path / "out"))
    assert code == 2 and "deep.json: nested too deeply" in err
    shallow = tmp_path / "deep.toml"  # deep enough to be refused, not to break the parser
    shallow.write_text(BASE + "[vary]\nphi_deg = " + "[" * 20 + "1" + "]" * 20 + "\n")
    code, err = _explore(capsys, "--study", str(shallow), "--out", str(tmp_path / "out"))
    assert code == 2 and "nested more than 16 levels deep" in err


@pytest.mark.parametrize("option, what", [("--study", "study file"), ("--design", "design file")])
def test_a_fifo_or_a_folder_is_refused_without_waiting_on_it(tmp_path, capsys, option, what):
    fifo = tmp_path / "input.fifo"
    os.mkfifo(fifo)
    argv = [option, str(fifo), "--out", str(tmp_path / "out")] + ([] if option == "--study" else ["--vary", "phi_deg=0:2:2"])
    code, err = _explore(capsys, *argv)  # reading it would block for ever: no writer
    assert code == 2 and f"{what} '{fifo}' is a FIFO, not a file" in err
    code, err = _explore(capsys, option, str(tmp_path), *argv[2:])
    assert code == 2 and "is a folder, not a file" in err


def test_a_utf16_study_file_says_so(tmp_path, capsys):
    path = tmp_path / "study.toml"
    path.write_text(BASE, encoding="utf-16")
    code, err = _explore(capsys, "--study", str(path), "--out", str(tmp_path / "out"))
    assert code == 2 and "is UTF-16 text" in err and "study.toml" in err


@pytest.mark.parametrize("vary", ["phi_deg=nan,1", "phi_deg=1,-inf", "phi_deg=1e400,2", "phi_deg=nan:2:3"])
def test_non_finite_values_to_vary_are_refused(tmp_path, capsys, vary):
    code, err = _explore(capsys, "square", "--vary", vary, "--out", str(tmp_path / "out"))
    assert code == 2 and "phi_deg:" in err and "finite number" in err, err


@pytest.mark.parametrize("argv, words", [
    (["--out", ""], "--out must name the study's folder, got ''"),
    (["--out", "OUT", "--seed", "4294967296"], "--seed must be an integer in [0, 4294967295]"),
    (["--out", "OUT", "--seed", "-1"], "--seed must be an integer in [0, 4294967295]"),
    (["--out", "OUT", "--stages", ""], "--stages must name at least one stage"),
    (["--out", "OUT", "--stages", " , "], "--stages must name at least one stage"),
])
def test_options_out_of_range_are_refused(tmp_path, capsys, monkeypatch, argv, words):
    monkeypatch.chdir(tmp_path)
    code, err = _explore(capsys, "square", "--vary", "phi_deg=0:2:2", *argv)
    assert code == 2 and words in err, err
    assert not any(tmp_path.iterdir())  # nothing written, least of all into the current folder


@pytest.mark.parametrize("address, words", [
    (":", "it is not HOST:PORT"), ("tcp://", "it is not HOST:PORT"), ("tcp://[::1:8786", "it is not HOST:PORT"),
    ("inproc://x", "it is not HOST:PORT"), ("udp://127.0.0.1:8786", "the protocol udp:// is not supported"),
    ("tls://127.0.0.1:8786", "the protocol tls:// is not supported"), ("tcp://127.0.0.1:99999", "port 99999 is out of range"),
    ("tcp://300.1.1.1:8786", "'300.1.1.1' is not a host name or an IP address"),
])
def test_a_malformed_scheduler_address_is_refused_at_once(tmp_path, capsys, address, words):
    code = cli.main(["explore", "square", "--vary", "phi_deg=0:2:2", "--out", str(tmp_path / "out"), "--scheduler",
                     address, "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "--scheduler must be a Dask scheduler's address" in err, err
    assert words in err and not (tmp_path / "out").exists()


def test_well_formed_addresses_are_taken_as_tcp(monkeypatch):
    from workbench.explore.engine import SCHEDULER_ENV, scheduler_address

    assert scheduler_address("localhost:8786") == "tcp://localhost:8786"
    assert scheduler_address("tcp://[::1]:8786") == "tcp://[::1]:8786"
    monkeypatch.setenv(SCHEDULER_ENV, "tcp://h:0")
    with pytest.raises(ValueError, match=r"^\$DASK_SCHEDULER_ADDRESS must be .*port 0 is out of range"):
        scheduler_address(None)


def test_an_unwritable_out_or_a_full_disk_names_the_folder(tmp_path, capsys, monkeypatch):
    import errno

    import pyarrow.parquet as pq

    code, err = _explore(capsys, "square", "--vary", "phi_deg=0:2:2", "--out", "/proc/workbench-study")
    assert code == 2 and "--out '/proc/workbench-study' cannot be made in '/proc'" in err

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(pq, "write_table", full)
    out = tmp_path / "out"
    code, err = _explore(capsys, "square", "--vary", "phi_deg=0:2:2", "--out", str(out))
    assert code == 2 and f"cannot write the study's rows into '{out / 'results'}': No space left on device" in err
    assert not list((out / "results").glob(".part-*"))  # no half-written part left behind

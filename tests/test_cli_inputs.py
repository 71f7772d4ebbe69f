"""The workbench command under bad input, odd paths, closed pipes and signals (issue 13):
every bad input is one line naming the option or parameter, with the documented exit code."""

import contextlib
import io
import json
import os
import random
import signal
import stat
import subprocess
import sys
import textwrap

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from workbench.cli import main
from workbench.design import design_parameters

WORKBENCH = [sys.executable, "-m", "workbench.cli"]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}


def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out = capsys.readouterr()
    return rc, out.out, out.err


def _one_line_error(rc, err, code=2):
    assert rc == code, err
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith("workbench: error: ") and "Traceback" not in err
    return err.strip()


def _temps(folder):
    return sorted(n for n in os.listdir(folder) if ".tmp" in n)


@pytest.mark.parametrize(
    "args, message",
    [
        (["check", "square", "--set", 'domain={"a":1,"b":2}'], "domain must be a pair of numbers in [-100, 100], got {'a': 1, 'b': 2}"),
        (["check", "square", "--set", 'base_xy_m={"a":1,"b":2}'], "base_xy_m must be a pair of numbers"),
        (["check", "square", "--set", "bricks_per_side=10000", "--set", "layers=100000"],
         "layers: 100,000 layers of 40,000 bricks (sides x bricks_per_side) make 4,000,000,000 bricks, at most 1,000,000"),
        (["check", "square", "--set", "brick_width_m=0.001"], "brick_width_m must be in [0.005, 2], got 0.001"),
        (["check", "polynomial", "--set", "kappa_m=1"], "kappa_m: the gap between two bricks"),
        (["check", "polynomial", "--set", "coefficients=1e308,0,1e308"], "coefficients: f overflows on the domain"),
        (["check", "square", "--set", "layers=" + "9" * 5000], "layers must be an integer in [1, 100000], got an integer of 5000 digits"),
        (["check", "square", "--set", "layers=" + "[" * 50_000], "layers is nested too deeply to read"),
        (["simulate", "square", "--seed", "-1", "--out", "x"], "--seed must be an integer in [0, 4294967295], got -1"),
        (["simulate", "square", "--seed", str(2**32), "--out", "x"], "--seed must be an integer in [0, 4294967295]"),
    ],
)
def test_bad_values_are_named_with_exit_2(capsys, args, message):
    rc, _, err = run(capsys, *args)
    assert message in _one_line_error(rc, err)


@pytest.mark.parametrize(
    "content, message",
    [
        (b"[" * 100_000 + b"]" * 100_000, "d.json: design JSON is nested too deeply to read"),
        (random.Random(0).randbytes(64).replace(b"{", b"\xff") + b"\xff", "is not UTF-8 text (byte 0x"),
        ('{"family": "polygon"}'.encode("utf-16"), "d.json' is UTF-16 text; expected a UTF-8 JSON design"),
        (b'{"family": "polygon", "name": "\\ud800"}', "d.json: name must be valid Unicode text"),
        (b'{"family": "polygon", "layers": ' + b"1" * 5000 + b"}", "d.json: layers must be an integer in [1, 100000], got an integer of 5000 digits"),
    ],
)
def test_bad_design_files_are_named_with_exit_2(tmp_path, capsys, content, message):
    (tmp_path / "d.json").write_bytes(content)
    for command in ("check", "design"):
        extra = ["--out", tmp_path / "p.csv", "--json", tmp_path / "o.json"] if command == "design" else []
        rc, _, err = run(capsys, command, "--design", tmp_path / "d.json", *extra)
        assert message in _one_line_error(rc, err)
    assert not (tmp_path / "p.csv").exists() and not (tmp_path / "o.json").exists()


# -- outputs -------------------------------------------------------------------------------------
def test_two_outputs_naming_one_file_are_refused_before_writing(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "real.csv").write_text("old")
    (tmp_path / "link.csv").symlink_to("real.csv")
    for a, b in (("same.csv", "same.csv"), ("same.csv", "./same.csv"), ("same.csv", str(tmp_path / "x" / ".." / "same.csv")),
                 ("link.csv", "real.csv")):
        rc, _, err = run(capsys, "design", "square", "--out", a, "--json", b)
        assert "--out and --json name the same file" in _one_line_error(rc, err)
    rc, _, err = run(capsys, "design", "square", "--out", "m.glb", "--mesh", "./m.glb")
    assert "--out and --mesh name the same file" in _one_line_error(rc, err)
    assert sorted(os.listdir(tmp_path)) == ["link.csv", "real.csv"] and (tmp_path / "real.csv").read_text() == "old"


def test_outputs_that_are_not_regular_files_are_refused(tmp_path, capsys):
    os.mkfifo(tmp_path / "fifo")
    cases = [(tmp_path / "fifo", "is a FIFO, not a regular file; refusing to replace it"),
             (tmp_path, "is a folder, expected a file name")]
    try:
        os.mknod(tmp_path / "null", 0o666 | stat.S_IFCHR, os.makedev(1, 3))
        cases.append((tmp_path / "null", "is a character device, not a regular file; refusing to replace it"))
    except PermissionError:
        pass
    for path, message in cases:
        for option in ("--out", "--json"):
            other = ["--out", tmp_path / "p.csv"] if option == "--json" else []
            rc, _, err = run(capsys, "design", "square", *other, option, path)
            line = _one_line_error(rc, err)
            assert f"{option} {str(path)!r} {message}" in line
    assert stat.S_ISFIFO(os.lstat(tmp_path / "fifo").st_mode)
    assert not (tmp_path / "p.csv").exists() and _temps(tmp_path) == []


def test_a_symlinked_output_is_written_through_and_files_honour_the_umask(tmp_path, capsys):
    old = os.umask(0o022)
    try:
        (tmp_path / "real.csv").write_text("old")
        (tmp_path / "link.csv").symlink_to("real.csv")
        rc, _, err = run(capsys, "design", "square", "--set", "layers=2", "--out", tmp_path / "link.csv",
                         "--mesh", tmp_path / "c.glb", "--json", tmp_path / "d.json")
        assert rc == 0, err
    finally:
        os.umask(old)
    assert (tmp_path / "link.csv").is_symlink() and (tmp_path / "real.csv").read_text().startswith("brick_id,")
    for name in ("real.csv", "c.glb", "d.json"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o644, name


def test_a_failure_half_way_through_a_multi_file_export_keeps_the_old_files(tmp_path, capsys, monkeypatch):
    import workbench.io.exports as exports
    from workbench.io.atomic import atomic_path

    for name in ("p.csv", "c.glb"):
        (tmp_path / name).write_text("old")

    def full_disk(column, path):
        with atomic_path(path) as tmp:
            tmp.write_bytes(b"half a mesh")
            raise OSError(28, "No space left on device")

    monkeypatch.setattr(exports, "export_mesh", full_disk)
    rc, _, err = run(capsys, "design", "square", "--out", tmp_path / "p.csv", "--mesh", tmp_path / "c.glb",
                     "--json", tmp_path / "d.json")
    line = _one_line_error(rc, err)
    assert f"--mesh: cannot write {str(tmp_path / 'c.glb')!r}: No space left on device" in line
    assert (tmp_path / "p.csv").read_text() == "old" and (tmp_path / "c.glb").read_text() == "old"
    assert not (tmp_path / "d.json").exists() and _temps(tmp_path) == []


def _unwritable_folder():
    # /sys refuses new files even to root, where chmod would not.
    try:
        os.close(os.open("/sys/.workbench-test", os.O_CREAT | os.O_WRONLY))
    except OSError:
        return "/sys"
    os.unlink("/sys/.workbench-test")
    pytest.skip("no unwritable folder on this machine")


def test_an_unwritable_output_folder_is_named_by_its_option(capsys, tmp_path):
    folder = _unwritable_folder()
    rc, _, err = run(capsys, "design", "square", "--out", tmp_path / "p.csv", "--json", f"{folder}/d.json")
    assert _one_line_error(rc, err) == f"workbench: error: --json '{folder}/d.json' cannot be written: Permission denied"
    assert not (tmp_path / "p.csv").exists()
    rc, _, err = run(capsys, "simulate", "square", "--out", f"{folder}/run")
    assert f"--out '{folder}/run' cannot be made in '{folder}'" in _one_line_error(rc, err)


def test_simulate_checks_its_output_folder_before_the_first_step(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    rc, _, err = run(capsys, "simulate", "square", "--out", tmp_path / "file" / "sub")
    assert "--out '" in _one_line_error(rc, err) and "which is a file, not a folder" in err
    rc, _, err = run(capsys, "simulate", "square", "--out", tmp_path / "file")
    assert "is a file, expected a folder" in _one_line_error(rc, err)
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "metrics.csv").mkdir()
    rc, _, err = run(capsys, "simulate", "square", "--out", tmp_path / "run")
    assert "holds 'metrics.csv', which is a folder" in _one_line_error(rc, err)


def test_simulate_gui_without_a_display_cannot_run(capsys, monkeypatch, tmp_path):
    if not sys.platform.startswith("linux"):
        pytest.skip("DISPLAY is an X11 matter")
    monkeypatch.delenv("DISPLAY", raising=False)
    rc, _, err = run(capsys, "simulate", "square", "--gui", "--out", tmp_path / "run")
    assert _one_line_error(rc, err, code=3) == (
        "workbench: error: simulation cannot run: --gui needs a display and DISPLAY is not set; "
        "run without --gui to build headless")
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("args", [["--seed", "-1"], ["--set", "kappa_m=1"], ["--set", "phi_deg=999"]])
def test_simulate_argument_errors_come_before_pybullet_loads(tmp_path, args):
    res = subprocess.run([*WORKBENCH, "simulate", "polynomial", *args, "--out", str(tmp_path / "run")],
                         capture_output=True, text=True, env=ENV, timeout=120)
    assert res.returncode == 2
    assert res.stdout == "" and len(res.stderr.splitlines()) == 1, res.stderr  # no "pybullet build time" banner
    assert not (tmp_path / "run").exists()


# -- pipes and signals ---------------------------------------------------------------------------
def test_a_closed_pipe_ends_quietly(tmp_path):
    proc = subprocess.Popen([*WORKBENCH, "check", "square", "--json-report"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=ENV)
    proc.stdout.close()  # the reader is gone before the first byte, as with `| head -0`
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141
    assert err == ""
    res = subprocess.run(f"{' '.join(WORKBENCH)} check concave-decagon --json-report | head -2",
                         shell=True, capture_output=True, text=True, env=ENV, timeout=300)
    assert res.stderr == "" and len(res.stdout.splitlines()) == 2


_SLOW_EXPORT = textwrap.dedent("""
    import signal, sys, time
    import workbench.io.design_json as dj
    # A shell that starts jobs in the background hands them SIGINT ignored: restore both.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    from workbench.cli import main

    def slow(path, design):  # the CSV and the mesh are written (to temporary files) by now
        print("ready", flush=True)
        time.sleep(60)

    dj.write_design_json = slow
    sys.exit(main(sys.argv[1:]))
""")


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, -signal.SIGTERM)])
def test_a_signal_during_an_export_leaves_the_old_files_and_no_temporary_file(tmp_path, sig, code):
    for name in ("p.csv", "c.glb", "d.json"):
        (tmp_path / name).write_text("old")
    proc = subprocess.Popen(
        [sys.executable, "-c", _SLOW_EXPORT, "design", "square", "--out", str(tmp_path / "p.csv"),
         "--mesh", str(tmp_path / "c.glb"), "--json", str(tmp_path / "d.json")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    assert proc.stdout.readline().strip() == "ready", proc.stderr.read()
    assert len(_temps(tmp_path)) == 2  # the CSV's and the mesh's
    proc.send_signal(sig)
    assert proc.wait(timeout=60) == code
    assert _temps(tmp_path) == []
    assert all((tmp_path / n).read_text() == "old" for n in ("p.csv", "c.glb", "d.json"))
    if sig == signal.SIGINT:
        assert proc.stderr.read().strip() == "workbench: interrupted"


# -- random input --------------------------------------------------------------------------------
_garbage = st.text(st.characters(blacklist_categories=("Cs",)), max_size=12)
_values = st.one_of(
    st.integers(-5, 60).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(min_value=10**6, max_value=10**30).map(str),
    st.sampled_from(["", "nan", "-inf", "[]", "{}", '{"a": 1}', "[1]", "[1, 2, 3]", "-0.3,0.3", "[[0, 0]]",
                     "null", "true", '"text"', "[" * 3000, "9" * 5000, "1e999", "0.001", "0.3",
                     '[{"bricks": 2}]', '[{"bricks": 0}]', "polygon", "star", "segments", "polynomial"]),
    _garbage,
)
_names = ["family", "name", *(p.name for p in design_parameters())]
_keys = st.one_of(st.sampled_from(_names), st.sampled_from(["segments.0.bricks", "segments.1.heading_deg",
                                                                  "segments.x.bricks", "segments.9.bricks",
                                                                  "segments.0.colour", ".", "colour"]),
                  _garbage.filter(lambda k: "=" not in k))


@settings(max_examples=80)
@example(command="check", name="square", sets=[("domain", '{"a": 1, "b": 2}')])  # KeyError, exit 1, before
@example(command="design", name="polynomial", sets=[("base_xy_m", '{"x": 0}'), ("layers", "2")])
@example(command="check", name="orthogonal", sets=[("segments", "[" * 3000)])  # RecursionError, exit 3, before
@example(command="design", name="square", sets=[("name", "x"), ("layers", "9" * 5000)])
@given(command=st.sampled_from(["design", "check"]), name=st.sampled_from(["square", "orthogonal", "polynomial",
                                                                           "concave-decagon"]),
       sets=st.lists(st.tuples(_keys, _values), max_size=3))
def test_random_sets_exit_0_1_or_2_without_a_traceback(tmp_path_factory, command, name, sets):
    out = tmp_path_factory.mktemp("cli")
    argv = [command, name]
    for key, value in sets:
        argv += ["--set", f"{key}={value}"]
    if command == "design":
        argv += ["--out", str(out / "p.csv"), "--json", str(out / "d.json")]
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        rc = main(argv)
    err = stderr.getvalue()
    assert rc in (0, 1, 2), (argv, err)
    assert "Traceback" not in err
    if rc == 2:
        _one_line_error(rc, err)
    if command == "design" and rc == 0:
        assert json.loads((out / "d.json").read_text())["family"]


def test_random_looking_sets_in_a_subprocess_exit_2_without_a_traceback():
    res = subprocess.run([*WORKBENCH, "check", "square", "--set", "layers=3", "--set", 'domain={"a":1,"b":2}'],
                         capture_output=True, text=True, env=ENV, timeout=120)
    assert res.returncode == 2 and "Traceback" not in res.stderr and len(res.stderr.splitlines()) == 1


def test_an_output_name_that_is_not_utf8_is_written_and_shown(tmp_path):
    out = os.fsencode(tmp_path) + b"/\xff.csv"
    res = subprocess.run([*WORKBENCH, "design", "square", "--out", out], capture_output=True, env=ENV, timeout=120)
    assert res.returncode == 0, res.stderr
    assert os.path.exists(out) and b"wrote " + os.fsencode(tmp_path) + b"/\\udcff.csv" in res.stdout

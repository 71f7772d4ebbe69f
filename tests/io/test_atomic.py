"""Atomic writes behave like ordinary files: umask, symlinks, non-regular targets, signals,
stale temporary files of killed writers, several files as one."""

import os
import signal
import socket
import stat
import subprocess
import sys
import textwrap

import pytest

from workbench.io import atomic
from workbench.io.atomic import (
    OutputPathError, OutputWriteError, atomic_files, atomic_path, atomic_write, output_target,
    sweep_stale_temps,
)


def _temps(folder):
    return sorted(n for n in os.listdir(folder) if ".tmp" in n)


@pytest.fixture
def umask():
    old = os.umask(0o022)
    yield lambda m: os.umask(m)
    os.umask(old)


def test_new_files_honour_the_umask_and_replaced_files_keep_their_mode(tmp_path, umask):
    umask(0o022)
    assert stat.S_IMODE(atomic_write(tmp_path / "a.csv", "x").stat().st_mode) == 0o644
    umask(0o077)
    assert stat.S_IMODE(atomic_write(tmp_path / "b.csv", "x").stat().st_mode) == 0o600
    umask(0o022)
    (tmp_path / "c.csv").write_text("old")
    os.chmod(tmp_path / "c.csv", 0o640)
    atomic_write(tmp_path / "c.csv", "new")
    assert stat.S_IMODE((tmp_path / "c.csv").stat().st_mode) == 0o640
    assert (tmp_path / "c.csv").read_text() == "new"


def test_a_symlink_is_written_through_to_its_target(tmp_path):
    real = tmp_path / "real.csv"
    real.write_text("old")
    (tmp_path / "link.csv").symlink_to("real.csv")
    atomic_write(tmp_path / "link.csv", "new")
    assert (tmp_path / "link.csv").is_symlink() and real.read_text() == "new"
    (tmp_path / "dangling.csv").symlink_to("sub/made.csv")
    atomic_write(tmp_path / "dangling.csv", "made")
    assert (tmp_path / "dangling.csv").is_symlink() and (tmp_path / "sub" / "made.csv").read_text() == "made"


def _special_files(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    sock_path = tmp_path / "sock"
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(sock_path))
    out = [(fifo, "is a FIFO, not a regular file"), (sock_path, "is a socket, not a regular file"),
           (tmp_path, "is a folder, expected a file name")]
    try:
        os.mknod(tmp_path / "null", 0o666 | stat.S_IFCHR, os.makedev(1, 3))
        out.append((tmp_path / "null", "is a character device, not a regular file; refusing to replace it"))
    except PermissionError:
        pass  # not root: the FIFO and the socket stand for every other kind
    return out, sock


def test_anything_but_a_regular_file_is_refused_not_replaced(tmp_path):
    specials, sock = _special_files(tmp_path)
    try:
        for path, message in specials:
            before = os.lstat(path)
            with pytest.raises(OutputPathError, match=message):
                atomic_write(path, "x")
            after = os.lstat(path)
            assert (after.st_ino, after.st_mode) == (before.st_ino, before.st_mode), path
        (tmp_path / "link").symlink_to("fifo")
        with pytest.raises(OutputPathError, match="'.*link' is a FIFO"):
            atomic_write(tmp_path / "link", "x")
        (tmp_path / "file").write_text("x")
        with pytest.raises(OutputPathError, match="which is a file, not a folder"):
            atomic_write(tmp_path / "file" / "sub.csv", "x")
    finally:
        sock.close()
    assert _temps(tmp_path) == []


def test_write_errors_name_the_target_not_the_temporary_file(tmp_path, monkeypatch):
    real_open = os.open

    def denied(path, *a, **k):
        if ".tmp" in os.fspath(path):
            raise PermissionError(13, "Permission denied", os.fspath(path))
        return real_open(path, *a, **k)

    monkeypatch.setattr(os, "open", denied)
    with pytest.raises(OutputWriteError) as err:
        atomic_write(tmp_path / "p.csv", "x")
    assert str(err.value) == f"cannot write {str(tmp_path / 'p.csv')!r}: Permission denied"
    assert err.value.path == str(tmp_path / "p.csv")


def test_an_unwritable_folder_is_named_by_the_target():
    # /sys refuses new files even to root, where chmod would not.
    probe = "/sys/workbench-probe"
    if not os.path.isdir("/sys") or os.access("/sys", os.W_OK) and _can_create(probe):
        pytest.skip("no unwritable folder on this machine")
    with pytest.raises(OutputWriteError, match=r"^cannot write '/sys/poses.csv': "):
        atomic_write("/sys/poses.csv", "x")


def _can_create(path):
    try:
        os.close(os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except OSError:
        return False
    os.unlink(path)
    return True


def _dead_pid():
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_stale_temporary_files_of_dead_writers_are_swept_on_the_next_write(tmp_path):
    target = tmp_path / "poses.csv"
    host = atomic._HOST
    dead = tmp_path / f".poses.csv.{host}.{_dead_pid()}.0badc0de.tmp.csv"
    alive = tmp_path / f".poses.csv.{host}.{os.getppid()}.0badc0de.tmp.csv"
    elsewhere = tmp_path / f".poses.csv.otherhost.{_dead_pid()}.0badc0de.tmp.csv"
    unrelated = tmp_path / ".poses.csv.notes"
    other_target = tmp_path / f".other.csv.{host}.{_dead_pid()}.0badc0de.tmp.csv"
    for p in (dead, alive, elsewhere, unrelated, other_target):
        p.write_text("leftover")
    atomic_write(target, "new")
    assert not dead.exists()
    assert alive.exists() and elsewhere.exists() and unrelated.exists() and other_target.exists()
    assert sweep_stale_temps(tmp_path / "other.csv") == [other_target]


_HOLD = textwrap.dedent("""
    import signal, sys, time
    from workbench.io.atomic import atomic_files, atomic_path
    # A shell that starts jobs in the background hands them SIGINT ignored: restore both.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    mode, *targets = sys.argv[1:]
    if mode == "one":
        with atomic_path(targets[0]) as tmp:
            tmp.write_text("half")
            print("ready", flush=True)
            time.sleep(60)
    else:
        with atomic_files(targets):
            for t in targets:
                with atomic_path(t) as tmp:
                    tmp.write_text("half")
            print("ready", flush=True)
            time.sleep(60)
""")


def _hold_a_write(tmp_path, mode, *targets):
    proc = subprocess.Popen([sys.executable, "-c", _HOLD, mode, *map(str, targets)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert proc.stdout.readline().strip() == "ready", proc.stderr.read()
    assert len(_temps(tmp_path)) == len(targets)
    return proc


@pytest.mark.parametrize("mode", ["one", "batch"])
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_during_a_write_leaves_no_temporary_file_and_the_old_file(tmp_path, mode, sig):
    targets = [tmp_path / "poses.csv", tmp_path / "column.glb"][: 1 if mode == "one" else 2]
    for t in targets:
        t.write_text("old")
    proc = _hold_a_write(tmp_path, mode, *targets)
    proc.send_signal(sig)
    rc = proc.wait(timeout=30)
    assert rc != 0
    if sig == signal.SIGTERM:
        assert rc == -signal.SIGTERM  # still dies of the signal, as the parent expects
    assert _temps(tmp_path) == []
    assert all(t.read_text() == "old" for t in targets)


def test_a_killed_writers_leftover_is_swept_by_the_next_write(tmp_path):
    target = tmp_path / "poses.csv"
    proc = _hold_a_write(tmp_path, "one", target)
    proc.kill()
    proc.wait(timeout=30)
    assert len(_temps(tmp_path)) == 1  # SIGKILL cannot be caught...
    atomic_write(target, "new")
    assert _temps(tmp_path) == [] and target.read_text() == "new"  # ...but it does not pile up


def test_signal_handlers_are_restored_after_a_write(tmp_path):
    atomic_write(tmp_path / "a", "x")
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
    mine = lambda *a: None  # noqa: E731
    old = signal.signal(signal.SIGTERM, mine)
    try:
        with atomic_path(tmp_path / "b"):
            assert signal.getsignal(signal.SIGTERM) is mine  # somebody else's handler is kept
    finally:
        signal.signal(signal.SIGTERM, old)


def test_atomic_files_writes_all_or_nothing(tmp_path):
    a, b, c = tmp_path / "p.csv", tmp_path / "c.glb", tmp_path / "d.json"
    a.write_text("old a")
    b.write_text("old b")
    with pytest.raises(RuntimeError, match="mesh failed"):
        with atomic_files([a, b, c]):
            atomic_write(a, "new a")
            with atomic_path(b) as tmp:
                tmp.write_text("half a mesh")
                raise RuntimeError("mesh failed")
    assert (a.read_text(), b.read_text(), c.exists()) == ("old a", "old b", False)
    assert _temps(tmp_path) == []
    with atomic_files([a, b, c]):
        atomic_write(a, "new a")
        atomic_write(str(tmp_path / "." / "c.glb"), "new b")  # another spelling of b
        assert a.read_text() == "old a"  # nothing renamed before the end
        atomic_write(c, "new c")
    assert (a.read_text(), b.read_text(), c.read_text()) == ("new a", "new b", "new c")
    assert _temps(tmp_path) == []


def test_atomic_files_puts_the_old_files_back_when_a_rename_fails(tmp_path, monkeypatch):
    a, b, c = tmp_path / "p.csv", tmp_path / "c.glb", tmp_path / "d.json"
    a.write_text("old a")
    b.write_text("old b")
    real_replace = os.replace
    calls = []

    def second_fails(src, dst):
        if ".bak" not in os.fspath(src):
            calls.append(dst)
            if len(calls) == 2:
                raise OSError(28, "No space left on device")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", second_fails)
    with pytest.raises(OutputWriteError, match=r"cannot write '.*c.glb': No space left on device"):
        with atomic_files([a, b, c]):
            for p in (a, b, c):
                atomic_write(p, "new")
    assert (a.read_text(), b.read_text(), c.exists()) == ("old a", "old b", False)
    assert _temps(tmp_path) == []


def test_atomic_files_refuses_two_names_for_one_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    (tmp_path / "x.csv").write_text("x")
    os.link(tmp_path / "x.csv", tmp_path / "hard.csv")
    (tmp_path / "link.csv").symlink_to("x.csv")
    for pair in (["same.csv", "same.csv"], ["same.csv", "./sub/../same.csv"], ["x.csv", "link.csv"],
                 ["x.csv", str(tmp_path / "hard.csv")]):
        with pytest.raises(OutputPathError, match="name the same file"):
            with atomic_files(pair):
                pytest.fail("entered the block")
    assert not (tmp_path / "same.csv").exists()


def test_output_target_follows_links_and_checks_the_folder(tmp_path):
    (tmp_path / "real.csv").write_text("x")
    (tmp_path / "link.csv").symlink_to("real.csv")
    assert output_target(tmp_path / "link.csv") == (tmp_path / "real.csv").resolve()
    assert output_target(tmp_path / "new" / "deeper" / "p.csv") == (tmp_path / "new" / "deeper" / "p.csv").resolve()
    with pytest.raises(OutputPathError, match="is empty"):
        output_target("")


def test_long_names_still_get_a_temporary_file(tmp_path):
    name = "n" * 200 + ".csv"
    assert atomic_write(tmp_path / name, "x").read_text() == "x"
    assert _temps(tmp_path) == []


def test_temporary_names_are_recognisable(tmp_path):
    with atomic_path(tmp_path / "poses.csv") as tmp:
        assert tmp.name.startswith(".poses.csv.") and tmp.name.endswith(".tmp.csv")
        assert f".{os.getpid()}." in tmp.name
        assert stat.S_IMODE(tmp.stat().st_mode) == 0o666 & ~_current_umask()
        tmp.write_text("x")
    assert not tmp.exists()


def _current_umask():
    m = os.umask(0)
    os.umask(m)
    return m

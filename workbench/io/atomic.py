"""Atomic file writes: readers see the old file or the new one, never half of one.

A write goes to a temporary file beside its target and is renamed onto it once complete. The
temporary file is named ``.NAME.HOST.PID.RANDOM.tmp[SUFFIX]``: recognisable, and carrying its
writer's host and process id, so that the next write of the same target removes the leftovers
of a writer that was killed outright (SIGKILL, power loss) instead of letting them pile up.
SIGTERM and SIGHUP, when nothing else handles them, remove the live temporary files before the
process dies of the signal; SIGINT (KeyboardInterrupt) and any other exception remove them on
the way out of the ``with`` block.

The result behaves like a file written by ``cp``: a new file gets ``0666 & ~umask`` (0644 under
the usual umask 022), a replaced file keeps its permission bits, a symlink is written through
to its target, and anything that is not a regular file (a folder, a device such as /dev/null,
a FIFO) is refused rather than replaced.

:func:`atomic_files` writes several files as one: every temporary file is written before any
is renamed, so a failure half way leaves all the old files in place.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import re
import signal
import socket
import stat
import threading
from pathlib import Path

__all__ = [
    "OutputPathError", "OutputWriteError", "atomic_files", "atomic_path", "atomic_write",
    "file_identity", "output_folder", "output_target", "probe_writable", "sweep_stale_temps",
]

# The longest target-name stem kept in a temporary name: the rest of the temporary name takes
# at most ~75 bytes and a file name at most 255 (NAME_MAX on Linux, macOS, Windows).
_MAX_STEM_BYTES = 150
_MAX_SUFFIX_CHARS = 16
_HOST = re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname())[:32] or "host"
_TEMP_TAIL = re.compile(r"(?P<host>[A-Za-z0-9-]+)\.(?P<pid>\d+)\.(?P<rand>[0-9a-f]{8})\.tmp(\..*)?")

_NOT_REGULAR = (
    (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISSOCK, "a socket"),
)


class OutputPathError(ValueError):
    """An output path that cannot be written as a file; ``path`` is the path as given."""

    def __init__(self, path, reason: str):
        self.path = os.fspath(path)
        super().__init__(f"{self.path!r} {reason}")


class OutputWriteError(OSError):
    """Writing ``path`` failed (permissions, disk full); names the target, not the temporary file."""

    def __init__(self, path, exc: OSError):
        self.path = os.fspath(path)
        super().__init__(f"cannot write {self.path!r}: {exc.strerror or exc}")
        self.errno = exc.errno


# -- where a write lands ----------------------------------------------------------------------
def _nearest_existing(path: Path) -> Path:
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def output_target(path) -> Path:
    """The file that writing ``path`` replaces or creates: symlinks followed.

    Raises :class:`OutputPathError` unless that is a regular file or nothing yet, inside a
    folder (or a path whose nearest existing ancestor is a folder, created on write).
    """
    given = os.fspath(path)
    if not given:
        raise OutputPathError(given, "is empty, expected a file name")
    target = Path(os.path.realpath(given))
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    except NotADirectoryError:
        st = None  # reported below, naming the file that stands where a folder should
    except OSError as exc:
        raise OutputPathError(given, f"cannot be used: {exc.strerror}") from None
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise OutputPathError(given, "is a folder, expected a file name")
        for test, kind in _NOT_REGULAR:
            if test(st.st_mode):
                raise OutputPathError(given, f"is {kind}, not a regular file; refusing to replace it")
        return target
    ancestor = _nearest_existing(target.parent)
    if not ancestor.is_dir():
        raise OutputPathError(given, f"lies inside {str(ancestor)!r}, which is a file, not a folder")
    return target


def file_identity(target: Path):
    """The same file whatever the spelling: (device, inode) for an existing file (hard links
    too), the resolved path otherwise."""
    try:
        st = os.stat(target)
        return (st.st_dev, st.st_ino)
    except OSError:
        return str(target)


def probe_writable(folder, shown=None) -> None:
    """Raise :class:`OutputPathError` unless a file can be created in ``folder`` (or, if it does
    not exist yet, in its nearest existing ancestor, where it would be made). Creating a file is
    the only test that also holds for root, read-only mounts and network drives."""
    shown = os.fspath(folder) if shown is None else shown
    where = _nearest_existing(Path(os.path.realpath(folder)))
    probe = where / f".workbench-probe.{_HOST}.{os.getpid()}.{os.urandom(4).hex()}.tmp"
    try:
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
    except OSError as exc:
        place = "cannot be written" if where == Path(os.path.realpath(folder)) else f"cannot be made in {str(where)!r}"
        raise OutputPathError(shown, f"{place}: {exc.strerror}") from None
    with contextlib.suppress(OSError):
        os.unlink(probe)


def output_folder(path, files=()) -> Path:
    """Check a folder to be written into (a run folder), before any work: it must be a folder
    or not exist yet below a folder, it must accept new files, and each of ``files`` already in
    it must be a regular file (or a symlink to one). Returns the resolved folder."""
    given = os.fspath(path)
    if not given:
        raise OutputPathError(given, "is empty, expected a folder")
    folder = Path(os.path.realpath(given))
    if folder.exists() and not folder.is_dir():
        raise OutputPathError(given, "is a file, expected a folder")
    ancestor = _nearest_existing(folder)
    if not ancestor.is_dir():
        raise OutputPathError(given, f"lies inside {str(ancestor)!r}, which is a file, not a folder")
    probe_writable(folder, given)
    for name in files:
        try:
            output_target(folder / name)
        except OutputPathError as exc:
            raise OutputPathError(given, f"holds {name!r}, which {str(exc).split(' ', 1)[1]}") from None
    return folder


# -- temporary files --------------------------------------------------------------------------
def _stem(name: str) -> str:
    while len(os.fsencode(name)) > _MAX_STEM_BYTES:
        name = name[:-1]
    return name


def _temp_prefix(target: Path) -> str:
    return f".{_stem(target.name)}."


def _temp_name(target: Path, suffix: str | None = None) -> str:
    suffix = target.suffix if suffix is None else suffix
    if len(suffix) > _MAX_SUFFIX_CHARS:
        suffix = ""
    return f"{_temp_prefix(target)}{_HOST}.{os.getpid()}.{os.urandom(4).hex()}.tmp{suffix}"


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid() or os.name == "nt":  # on Windows os.kill(pid, 0) sends CTRL_C_EVENT
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: it exists under another user; anything else: assume it lives
        return True
    return True


def sweep_stale_temps(path) -> list[Path]:
    """Remove the temporary files of ``path`` left by writers on this host that have died.

    Returns what was removed. A live writer's files, other hosts' files (a shared drive) and
    files not named like ours are left alone.
    """
    target = Path(path)
    prefix = _temp_prefix(target)
    try:
        names = os.listdir(target.parent)
    except OSError:
        return []
    removed = []
    for name in names:
        if not name.startswith(prefix):
            continue
        m = _TEMP_TAIL.fullmatch(name[len(prefix):])
        if m is None or m["host"] != _HOST or _pid_alive(int(m["pid"])):
            continue
        with contextlib.suppress(OSError):
            os.unlink(target.parent / name)
            removed.append(target.parent / name)
    return removed


# Temporary files of this process not yet renamed: what a fatal signal must remove. Plain set
# operations, no lock: the signal handler runs on the main thread between bytecodes and would
# deadlock on a lock that thread holds.
_LIVE: set[Path] = set()
# Nesting depth of the guard below and the handlers it set; only the main thread touches them.
_GUARD = {"depth": 0, "installed": {}}
_FATAL_SIGNALS = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n))


def _on_fatal_signal(signum, frame):
    for tmp in list(_LIVE):
        with contextlib.suppress(OSError):
            os.unlink(tmp)
    # Die of the signal as if we had not handled it, so the parent sees the real cause.
    signal.signal(signum, signal.SIG_DFL)
    os.kill(os.getpid(), signum)


@contextlib.contextmanager
def _cleanup_on_fatal_signals():
    """While writing, a SIGTERM/SIGHUP that would kill the process outright removes the live
    temporary files first. Only the main thread can set handlers; a handler someone else set
    (the simulator's, a notebook's) is left in place: it raises, and the ``except`` cleans up."""
    on_main = threading.current_thread() is threading.main_thread()
    if on_main:
        if _GUARD["depth"] == 0:
            for sig in _FATAL_SIGNALS:
                if signal.getsignal(sig) == signal.SIG_DFL:
                    signal.signal(sig, _on_fatal_signal)
                    _GUARD["installed"][sig] = True
        _GUARD["depth"] += 1
    try:
        yield
    finally:
        if on_main:
            _GUARD["depth"] -= 1
            if _GUARD["depth"] == 0:
                for sig in list(_GUARD["installed"]):
                    if signal.getsignal(sig) is _on_fatal_signal:  # someone else's since: theirs stays
                        signal.signal(sig, signal.SIG_DFL)
                    del _GUARD["installed"][sig]


def _new_temp(target: Path, shown) -> Path:
    """Create an empty temporary file beside ``target``; new files get 0666 minus the umask
    (``os.open`` applies it, as ``cp`` does), a replaced file's permission bits are kept."""
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputWriteError(shown, exc) from None
    try:
        keep_mode = stat.S_IMODE(os.stat(target).st_mode)
    except OSError:
        keep_mode = None
    for _ in range(100):
        tmp = target.parent / _temp_name(target)
        _LIVE.add(tmp)  # before it exists: a signal between create and add would leak it
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o666)
        except FileExistsError:
            _LIVE.discard(tmp)
            continue
        except OSError as exc:
            _LIVE.discard(tmp)
            raise OutputWriteError(shown, exc) from None
        os.close(fd)
        if keep_mode is not None:
            try:
                os.chmod(tmp, keep_mode)
            except OSError as exc:
                _drop(tmp)
                raise OutputWriteError(shown, exc) from None
        return tmp
    raise OutputWriteError(shown, FileExistsError(17, "no free temporary file name"))


def _drop(tmp: Path) -> None:
    with contextlib.suppress(OSError):
        os.unlink(tmp)
    _LIVE.discard(tmp)


def _fsync_file(tmp: Path) -> None:
    with open(tmp, "rb+") as fh:
        os.fsync(fh.fileno())


def _fsync_dir(folder: Path) -> None:
    # Makes the rename itself durable; not every platform or file system can open a folder.
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


# -- one file ----------------------------------------------------------------------------------
_BATCH: contextvars.ContextVar = contextvars.ContextVar("workbench_atomic_batch", default=None)


@contextlib.contextmanager
def atomic_path(path):
    """Context manager for writers that want a file name (rhino3dm, ifcopenshell, trimesh):
    yields a temporary ``Path`` in the target's folder, with the target's suffix, and renames it
    onto ``path`` when the block ends without an exception; removes it otherwise.

    Inside :func:`atomic_files`, a path that the batch holds is renamed with the rest of the
    batch instead, when the batch ends.
    """
    target = output_target(path)
    batch = _BATCH.get()
    if batch is not None and batch.holds(target):
        with batch.member(target) as tmp:
            yield tmp
        return
    with _cleanup_on_fatal_signals():
        sweep_stale_temps(target)
        tmp = _new_temp(target, path)
        try:
            yield tmp
            _fsync_file(tmp)
            os.replace(tmp, target)
        except OutputWriteError:
            _drop(tmp)
            raise
        except OSError as exc:
            _drop(tmp)
            raise OutputWriteError(path, exc) from None
        except BaseException:
            _drop(tmp)
            raise
        _LIVE.discard(tmp)
        _fsync_dir(target.parent)


def atomic_write(path, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    payload = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    with atomic_path(path) as tmp:
        tmp.write_bytes(payload)
    return Path(path)


# -- several files as one ----------------------------------------------------------------------
class _Batch:
    def __init__(self, paths):
        self.shown: dict[Path, str] = {}
        seen: dict = {}
        for p in paths:
            target = output_target(p)
            key = file_identity(target)
            if key in seen:
                raise OutputPathError(p, f"and {seen[key]!r} name the same file")
            seen[key] = os.fspath(p)
            self.shown[target] = os.fspath(p)
        self.temps: dict[Path, Path] = {}

    def holds(self, target: Path) -> bool:
        return target in self.shown

    @contextlib.contextmanager
    def member(self, target: Path):
        tmp = self.temps.get(target)
        if tmp is None:
            sweep_stale_temps(target)
            tmp = self.temps[target] = _new_temp(target, self.shown[target])
        try:
            yield tmp
            _fsync_file(tmp)
        except OutputWriteError:
            raise
        except OSError as exc:
            raise OutputWriteError(self.shown[target], exc) from None

    def discard(self) -> None:
        for tmp in self.temps.values():
            _drop(tmp)

    def commit(self) -> None:
        """Rename every temporary file onto its target. Each target that exists is first
        hard-linked to a backup, so that a rename failing half way can put the earlier ones
        back (where the file system has no hard links, that one target cannot be restored)."""
        backups: dict[Path, Path | None] = {}
        done: list[Path] = []
        try:
            for target in self.temps:
                backups[target] = None
                if target.exists():
                    backup = target.parent / _temp_name(target, ".bak")
                    _LIVE.add(backup)
                    try:
                        os.link(target, backup)
                        backups[target] = backup
                    except OSError:
                        _LIVE.discard(backup)
            for target, tmp in self.temps.items():
                try:
                    os.replace(tmp, target)
                except OSError as exc:
                    raise OutputWriteError(self.shown[target], exc) from None
                _LIVE.discard(tmp)
                done.append(target)
        except BaseException:
            for target in reversed(done):
                with contextlib.suppress(OSError):
                    if backups[target] is not None:
                        os.replace(backups[target], target)
                    else:
                        os.unlink(target)
            raise
        finally:
            for backup in backups.values():
                if backup is not None:
                    _drop(backup)
        for folder in {t.parent for t in done}:
            _fsync_dir(folder)


@contextlib.contextmanager
def atomic_files(paths):
    """Write several files as one: inside the block, every write through :func:`atomic_path`
    or :func:`atomic_write` to one of ``paths`` (any spelling of it) goes to a temporary file;
    when the block ends they are all renamed, and if it raises, none is.

    Every path is checked first (:func:`output_target`), and two paths naming the same file
    raise :class:`OutputPathError`. Yields the list of target paths. The batch belongs to the
    current thread (and asyncio task); writes from other threads are atomic one by one.
    """
    batch = _Batch(list(paths))
    token = _BATCH.set(batch)
    try:
        with _cleanup_on_fatal_signals():
            try:
                yield list(batch.shown)
                batch.commit()
            except BaseException:
                batch.discard()
                raise
    finally:
        _BATCH.reset(token)

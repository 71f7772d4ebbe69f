"""One study per folder at a time: the folder's lock, stale part files, each key read once."""

import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

from workbench.design import preset
from workbench.explore import Space, Study, load_study, parse_axis, run_study
from workbench.explore.lock import LOCK_FILE, StudyFolderBusy, study_folder_lock
from workbench.explore.store import ResultStore


def small_study(base=None):
    space = Space((parse_axis("phi_deg=0:8:3"), parse_axis("layers=1:2:2")))
    return Study(base or preset("square"), space, stages=("geometry",))


def test_a_second_run_into_a_running_studys_folder_is_refused_naming_the_first(tmp_path):
    with study_folder_lock(tmp_path):  # as a running study holds it
        with pytest.raises(StudyFolderBusy, match=rf"in use by a study still running \(process {os.getpid()} on "):
            run_study(small_study(), tmp_path, serial=True, progress=False)
    assert not ResultStore(tmp_path).part_files()  # nothing was evaluated or written
    results = run_study(small_study(), tmp_path, serial=True, progress=False)  # free again
    assert len(results) == 6


def test_the_command_refuses_it_in_one_line(tmp_path, capsys):
    from workbench import cli

    with study_folder_lock(tmp_path):
        code = cli.main(["explore", "square", "--vary", "phi_deg=0:8:3", "--out", str(tmp_path), "--serial",
                         "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "is in use by a study still running" in err, err


def test_a_killed_holder_leaves_no_lock(tmp_path):
    code = (f"import time; from workbench.explore.lock import study_folder_lock\n"
            f"with study_folder_lock({str(tmp_path)!r}):\n    print('held', flush=True); time.sleep(60)")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE)
    assert proc.stdout.readline().strip() == b"held"
    with pytest.raises(StudyFolderBusy, match=f"process {proc.pid} "):
        with study_folder_lock(tmp_path):
            pass
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    deadline = time.monotonic() + 10
    while True:  # the kernel drops the lock with the process
        try:
            with study_folder_lock(tmp_path):
                break
        except StudyFolderBusy:
            assert time.monotonic() < deadline
            time.sleep(0.05)
    assert (tmp_path / LOCK_FILE).exists()


def test_a_stale_part_file_is_removed_by_the_next_run(tmp_path):
    store = ResultStore(tmp_path)
    store.dir.mkdir(parents=True)
    stale = store.dir / ".part-00000000000000000001-999-000001.parquet.tmp"
    stale.write_bytes(b"half a parquet file")
    run_study(small_study(), tmp_path, serial=True, progress=False)
    assert not stale.exists() and len(store.part_files()) >= 1


def test_a_key_written_twice_is_read_once(tmp_path):
    first = run_study(small_study(), tmp_path, serial=True, progress=False)
    parts = ResultStore(tmp_path).part_files()  # one or more: rows are flushed every 0.25 s
    shutil.copy(parts[0], parts[0].with_name(parts[0].name.replace("part-", "part-9")))  # as a second writer once did
    again = load_study(tmp_path)
    assert len(ResultStore(tmp_path).part_files()) == len(parts) + 1
    assert sorted(again.keys) == sorted(first.keys) and len(again) == len(first) == 6
    assert ResultStore(tmp_path).read(["status"]).column_names == ["status"]  # a column asked for, key or not


def test_a_folder_holds_one_study_another_base_is_refused(tmp_path):
    run_study(small_study(), tmp_path, serial=True, progress=False)
    with pytest.raises(ValueError, match=r"holds a study of another base design \('square', family polygon\)"):
        run_study(small_study(preset("triangle")), tmp_path, serial=True, progress=False)
    assert len(load_study(tmp_path)) == 6 and load_study(tmp_path).study.base.name == "square"


def test_a_foreign_parquet_file_in_results_is_named_not_read_as_nulls(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    run_study(small_study(), tmp_path, serial=True, progress=False)
    foreign = ResultStore(tmp_path).dir / "part-zzz-foreign.parquet"
    pq.write_table(pa.table({"x": [1, 2, 3]}), foreign)
    with pytest.raises(ValueError, match=r"part-zzz-foreign.parquet is not a part of a workbench study \(it has no "
                                         r"design_json, key, status column\)"):
        load_study(tmp_path)
    foreign.write_bytes(b"not parquet at all")
    with pytest.raises(ValueError, match=r"part-zzz-foreign.parquet is not a Parquet file of this study"):
        load_study(tmp_path)

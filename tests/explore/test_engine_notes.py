"""Where a study's notes go: stderr in a terminal, stdout in a notebook (red stderr there reads
as a failure)."""

import sys
import types

from workbench.explore import engine


def test_notes_go_to_stderr_in_a_terminal_and_to_stdout_in_a_notebook(monkeypatch):
    monkeypatch.delitem(sys.modules, "ipykernel", raising=False)
    assert engine._notes_stream() is sys.stderr
    monkeypatch.setitem(sys.modules, "ipykernel", types.ModuleType("ipykernel"))
    assert engine._notes_stream() is sys.stdout

"""The line a long command shows on a terminal while it works."""

import io
import time

import pytest

from workbench import cli, cli_progress
from workbench.cli_progress import elapsed


class Terminal(io.StringIO):
    def isatty(self):
        return True


@pytest.fixture
def quick(monkeypatch):
    monkeypatch.setattr(cli_progress, "FIRST_S", 0.05)
    monkeypatch.setattr(cli_progress, "EVERY_S", 0.05)


def test_a_terminal_sees_what_runs_and_for_how_long_then_a_clean_line(quick):
    out = Terminal()
    with elapsed("checking 24 bricks", out):
        time.sleep(0.3)
    text = out.getvalue()
    assert text.count("\rchecking 24 bricks: 0 s") >= 2  # written over in place
    assert text.endswith("\r" + " " * len("checking 24 bricks: 0 s") + "\r")  # and cleared


def test_nothing_is_written_to_a_pipe_when_switched_off_or_for_a_quick_command(quick, monkeypatch):
    pipe = io.StringIO()
    with elapsed("checking", pipe):
        time.sleep(0.2)
    off = Terminal()
    with elapsed("checking", off, enabled=False):
        time.sleep(0.2)
    assert pipe.getvalue() == "" and off.getvalue() == ""
    monkeypatch.setattr(cli_progress, "FIRST_S", 5.0)
    quick_one = Terminal()
    with elapsed("checking", quick_one):
        pass
    assert quick_one.getvalue() == ""


def test_the_line_is_cleared_before_an_error_is_shown(quick):
    out = Terminal()
    with pytest.raises(KeyboardInterrupt):
        with elapsed("checking", out):
            time.sleep(0.2)
            raise KeyboardInterrupt
    assert out.getvalue().endswith("\r")
    out.write("workbench: interrupted")
    assert out.getvalue().rsplit("\r", 1)[-1] == "workbench: interrupted"


def test_check_says_what_it_analyses_on_a_terminal_and_nothing_with_no_progress(quick, monkeypatch, capsys):
    err = Terminal()
    monkeypatch.setattr(cli_progress.sys, "stderr", err)
    monkeypatch.setattr(cli_progress, "FIRST_S", 0.0)
    assert cli.main(["check", "square", "--set", "layers=3"]) == 0
    assert "checking 24 bricks (the complete column, every build state and its margin): 0 s" in err.getvalue()
    assert "design check: PASSED" in capsys.readouterr().out
    err.seek(0)
    err.truncate()
    assert cli.main(["check", "square", "--set", "layers=3", "--stability", "column", "--no-progress"]) == 0
    assert err.getvalue() == ""

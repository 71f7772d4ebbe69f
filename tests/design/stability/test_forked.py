"""The build-state sweep on two processes: the same answers as one, whatever the child does."""

import logging
import os
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import workbench.design.stability.forked as forked
import workbench.design.stability.parallel_sweep as ps
from workbench.design import generate_column, preset
from workbench.design.stability import AnalysisCancelled, JointModel, StabilityAnalysis
from workbench.design.stability.build_states import _sweep, sweep_build_states
from workbench.design.stability.contacts import column_contacts
from workbench.design.stability.programmes import EquilibriumSystem

pytestmark = pytest.mark.skipif(not forked.can_fork(), reason="the sweep forks on Linux only")


def _system(name, layers, **changes):
    c = generate_column(preset(name, layers=layers, **changes))
    return EquilibriumSystem(c, column_contacts(c), JointModel())


@pytest.fixture
def small_splits(monkeypatch):
    """Columns of a few hundred bricks split as a tall one would be."""
    monkeypatch.setattr(ps, "SPLIT_FROM_STATES", 50)
    monkeypatch.setattr(ps, "FORK_AFTER_STATES", 10)


@pytest.fixture
def children(monkeypatch):
    """The children the sweeps of a test forked (their parent-side holds)."""
    made = []
    init = forked.Forked.__init__

    def spy(self, *args):
        init(self, *args)
        made.append(self)

    monkeypatch.setattr(forked.Forked, "__init__", spy)
    return made


def _reaped(pid: int) -> bool:
    try:
        os.waitpid(pid, os.WNOHANG)
    except ChildProcessError:
        return True
    return False


def test_the_split_lies_past_the_middle_and_only_where_it_can_pay():
    n = ps.SPLIT_FROM_STATES
    assert ps.split_state(1, 2 * n, workers=2, dry=True) == 1 + round(ps.SPLIT_FRACTION * 2 * n)
    assert ps.split_state(11, 10 + n, workers=2, dry=True) == 11 + round(ps.SPLIT_FRACTION * n)
    assert ps.split_state(1, n - 1, workers=2, dry=True) is None  # too few states
    assert ps.split_state(1, 2 * n, workers=1, dry=True) is None  # one core
    assert ps.split_state(1, 2 * n, workers=2, dry=False) is None  # mortar: grown programmes start cold
    assert 0.5 < ps.SPLIT_FRACTION < 1


@pytest.mark.parametrize("name, layers, changes", [("concave-decagon", 40, {}), ("square", 40, {}),
                                                    ("concave-decagon", 30, {"points": 6})])
def test_a_column_swept_by_two_processes_stands_as_swept_by_one(small_splits, children, name, layers, changes):
    c = generate_column(preset(name, layers=layers, **changes))
    one = StabilityAnalysis(c, JointModel(), workers=1).build_states()
    two_analysis = StabilityAnalysis(c, JointModel(), workers=2)
    two = two_analysis.build_states()
    assert one.failing is None and two.failing is None and one.split_at is None
    assert two.split_at == 1 + round(ps.SPLIT_FRACTION * len(c))
    assert two.by_load_paths + two.by_programme == len(c)  # every state proven once
    assert len(children) == 1 and _reaped(children[0].pid)
    system = two_analysis._system  # the states either side of the split stand, as fresh solves say
    for k in (two.split_at - 1, two.split_at, len(c)):
        assert system.solve_state(k).stands


@pytest.mark.parametrize("fraction", [0.65, 0.99])
def test_the_first_state_that_falls_is_found_in_either_range(small_splits, monkeypatch, children, fraction):
    # the 28-course triangle falls at state 163: in the child's range, then in this process'
    monkeypatch.setattr(ps, "SPLIT_FRACTION", fraction)
    s = _system("triangle", 28)
    one = sweep_build_states(s)
    two = sweep_build_states(_system("triangle", 28), workers=2)
    assert one.failing.n_bricks == two.failing.n_bricks == 163
    assert two.split_at == (ps.split_state(1, 168, 2, True) if fraction < 0.9 else None)
    assert two.failing.tension_w == pytest.approx(one.failing.tension_w, rel=1e-6)
    assert two.by_load_paths + two.by_programme == 163
    assert not s.solve_state(163).stands and s.solve_state(162).stands
    assert len(children) == 1 and _reaped(children[0].pid)  # killed when this process' range fell


def _expect_fallback(caplog, children, why: str, **sweep):
    """The sweep of a 40-course decagon, whose child fails: the one-process answer, from here."""
    s = _system("concave-decagon", 40)
    one = sweep_build_states(_system("concave-decagon", 40), friction_column=True)
    with caplog.at_level(logging.WARNING, logger=forked.__name__):
        two = sweep_build_states(s, friction_column=True, workers=2, **sweep)
    assert two.split_at is None and two.failing is None and one.failing is None
    assert two.by_load_paths + two.by_programme == len(s.column)
    assert any(why in r.getMessage() and "done in this one" in r.getMessage() for r in caplog.records)
    assert len(children) == 1 and _reaped(children[0].pid)


def test_a_child_that_dies_leaves_its_states_to_this_process(small_splits, monkeypatch, caplog, children):
    monkeypatch.setattr(forked, "_child", lambda *args: os._exit(3))
    _expect_fallback(caplog, children, "ended with status", cancelled=lambda: time.sleep(0.01))


def test_a_child_whose_sweep_raises_leaves_its_states_to_this_process(small_splits, monkeypatch, caplog, children):
    parent = os.getpid()

    def sweep_range(system, cancelled, first, last, friction_column, stop=None):
        if os.getpid() != parent:
            raise MemoryError("out of memory")
        return _sweep(system, cancelled, first, last, friction_column, stop)

    s = _system("concave-decagon", 40)
    with caplog.at_level(logging.WARNING, logger=forked.__name__):
        two = ps.sweep_in_two(sweep_range, s, None, 1, 300, len(s.column), True)
    assert two.split_at is None and two.failing is None and two.by_load_paths + two.by_programme == len(s.column)
    assert any("MemoryError: out of memory" in r.getMessage() for r in caplog.records)
    assert len(children) == 1 and _reaped(children[0].pid)


def test_a_child_that_hangs_is_killed_and_its_states_swept_here(small_splits, monkeypatch, caplog, children):
    monkeypatch.setattr(ps, "STALL_S", 0.5)

    def hang(*args):
        time.sleep(600)
        os._exit(0)

    monkeypatch.setattr(forked, "_child", hang)
    _expect_fallback(caplog, children, "no progress in")


def test_a_sweep_cancelled_while_it_waits_for_its_child_kills_it(small_splits, monkeypatch, children):
    monkeypatch.setattr(forked, "_child", lambda *args: (time.sleep(600), os._exit(0)))
    s = _system("concave-decagon", 40)
    split = ps.split_state(1, len(s.column), 2, True)
    asked = []
    with pytest.raises(AnalysisCancelled):  # cancelled once this process' own range is done
        sweep_build_states(s, cancelled=lambda: asked.append(1) or len(asked) > split - 1, friction_column=True,
                           workers=2)
    assert len(asked) == split and len(children) == 1 and _reaped(children[0].pid)


_ORPHANED = """
import os, sys, time
import workbench.design.stability.forked as forked
import workbench.design.stability.parallel_sweep as ps
from workbench.design import generate_column, preset
from workbench.design.stability import JointModel
from workbench.design.stability.contacts import column_contacts
from workbench.design.stability.programmes import EquilibriumSystem

c = generate_column(preset("square", layers=5))
s = EquilibriumSystem(c, column_contacts(c), JointModel())
parent, made = os.getpid(), []
ps.FORK_AFTER_STATES = 1
import workbench.design.stability.forked as forked
init = forked.Forked.__init__
forked.Forked.__init__ = lambda self, *a: (init(self, *a), made.append(self))[0]

def sweep_range(system, cancelled, first, last, friction_column, stop=None):
    if os.getpid() != parent:
        time.sleep(600)  # the child hangs...
    cancelled()  # the child is forked at the first state decided here
    print(made[0].pid, flush=True)
    os._exit(0)  # ...and its parent dies without stopping it

ps.sweep_in_two(sweep_range, s, None, 1, 20, len(c), False)
"""


def test_a_child_dies_with_its_parent():
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", _ORPHANED], capture_output=True, text=True, timeout=120, check=True)
    pid = int(out.stdout.split()[0])
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and _running(pid):
        time.sleep(0.05)
    assert not _running(pid)


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has ended
    except FileNotFoundError:
        return False


def test_a_column_that_falls_before_the_fork_forks_no_child(small_splits, monkeypatch, children):
    monkeypatch.setattr(ps, "FORK_AFTER_STATES", 200)  # the triangle falls at state 163
    two = sweep_build_states(_system("triangle", 28), workers=2)
    assert two.failing.n_bricks == 163 and two.split_at is None and not children


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(fraction=st.floats(0.05, 0.99), fork_after=st.integers(1, 120))
def test_wherever_the_split_and_the_fork_the_first_state_that_falls_is_the_same(monkeypatch, fraction, fork_after):
    monkeypatch.setattr(ps, "SPLIT_FROM_STATES", 50)
    monkeypatch.setattr(ps, "SPLIT_FRACTION", fraction)
    monkeypatch.setattr(ps, "FORK_AFTER_STATES", fork_after)
    two = sweep_build_states(_system("triangle", 28), workers=2)
    split = ps.split_state(1, 168, 2, True)
    assert two.failing.n_bricks == 163 and two.by_load_paths + two.by_programme == 163
    # the child's answer counts where it swept the state that fell: forked before the split, split before 163
    assert two.split_at == (split if fork_after < split and split <= 163 else None)


@pytest.mark.parametrize("name, layers, falls_at", [("concave-decagon", 40, None), ("triangle", 28, 163)])
def test_a_child_that_is_done_takes_the_top_of_this_process_range(small_splits, monkeypatch, children, name,
                                                                  layers, falls_at):
    # the first child's range is short and this process slow (10 ms a state): the child is done
    # long before, and the second core goes on to children that take the top of what is left here
    monkeypatch.setattr(ps, "SPLIT_FRACTION", 0.95)
    monkeypatch.setattr(ps, "TAKE_FROM_STATES", 20)
    one = sweep_build_states(_system(name, layers), friction_column=name != "triangle")
    s = _system(name, layers)
    split = ps.split_state(1, len(s.column), 2, True)
    two = sweep_build_states(s, cancelled=lambda: time.sleep(0.01), friction_column=name != "triangle", workers=2)
    assert len(children) >= 2 and all(_reaped(child.pid) for child in children)
    assert (two.failing is None) == (one.failing is None) == (falls_at is None)
    if falls_at is None:
        assert two.by_load_paths + two.by_programme == len(s.column)  # every state proven once
        assert two.split_at is not None and two.split_at < split  # a child's answer from below the split
        for k in (two.split_at - 1, two.split_at):  # either side of where a child took over
            assert s.solve_state(k).stands
    else:
        assert two.failing.n_bricks == one.failing.n_bricks == falls_at
        assert two.by_load_paths + two.by_programme == falls_at
        assert two.failing.tension_w == pytest.approx(one.failing.tension_w, rel=1e-6)


def _slow_child(swept_here: list, heeds_stop: bool = True):
    """A sweep_range whose child takes 10 ms a state more (and ignores where it is told to stop
    unless ``heeds_stop``); the ranges this process sweeps go into ``swept_here``."""
    parent = os.getpid()

    def sweep_range(system, cancelled, first, last, friction_column, stop=None):
        if os.getpid() == parent:
            swept_here.append((first, last))
        else:
            decided = cancelled
            stop = stop if heeds_stop else None

            def cancelled():
                time.sleep(0.01)
                return decided()

        return _sweep(system, cancelled, first, last, friction_column, stop)

    return sweep_range


@pytest.mark.parametrize("name, layers, falls_at", [("concave-decagon", 40, None), ("triangle", 28, 163)])
def test_this_process_done_takes_the_top_of_a_slow_childs_range(small_splits, monkeypatch, children, name, layers,
                                                                 falls_at):
    # the child is slow: this process, done with its own range long before, tells it to stop
    # below the top of what it has left and sweeps those states itself
    monkeypatch.setattr(ps, "TAKE_FROM_STATES", 20)
    swept_here = []
    sweep_range = _slow_child(swept_here)

    friction = name != "triangle"
    one = sweep_build_states(_system(name, layers), friction_column=friction)
    s = _system(name, layers)
    split = ps.split_state(1, len(s.column), 2, True)
    two = ps.sweep_in_two(sweep_range, s, None, 1, split, len(s.column), friction)
    taken = [(first, last) for first, last in swept_here if first > split]
    assert taken and all(_reaped(child.pid) for child in children) and len(children) == 1
    assert (two.failing is None) == (one.failing is None) == (falls_at is None)
    if falls_at is None:
        assert two.by_load_paths + two.by_programme == len(s.column)  # every state proven once
        assert two.split_at == split and taken[0][1] == len(s.column)
        for k in (taken[-1][0] - 1, taken[-1][0]):  # either side of where this process took over
            assert s.solve_state(k).stands
    else:
        assert two.failing.n_bricks == one.failing.n_bricks == falls_at
        assert two.by_load_paths + two.by_programme == falls_at
        assert two.failing.tension_w == pytest.approx(one.failing.tension_w, rel=1e-6)


def test_a_child_that_goes_on_past_where_it_was_told_to_stop_has_its_range_swept_here(small_splits, monkeypatch,
                                                                                      children):
    monkeypatch.setattr(ps, "TAKE_FROM_STATES", 20)
    swept_here = []
    s = _system("concave-decagon", 40)
    split = ps.split_state(1, len(s.column), 2, True)
    two = ps.sweep_in_two(_slow_child(swept_here, heeds_stop=False), s, None, 1, split, len(s.column), True)
    # its answer ran to the column's top: not counted, its states swept here below the ones taken
    assert two.failing is None and two.by_load_paths + two.by_programme == len(s.column)
    assert two.split_at is None and any(first == split for first, _ in swept_here) and len(swept_here) >= 3


def test_a_child_that_failed_is_not_followed_by_another(small_splits, monkeypatch, caplog, children):
    # as slow here and as quickly done as where children take over (above), but it failed
    monkeypatch.setattr(ps, "SPLIT_FRACTION", 0.95)
    monkeypatch.setattr(ps, "TAKE_FROM_STATES", 20)
    monkeypatch.setattr(forked, "_child", lambda *args: os._exit(3))
    _expect_fallback(caplog, children, "ended with status", cancelled=lambda: time.sleep(0.01))

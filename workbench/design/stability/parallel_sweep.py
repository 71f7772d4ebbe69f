"""The build-state sweep on two cores: the later states swept by a forked process.

The sweep (:mod:`~workbench.design.stability.build_states`) decides one state after the other on
one core. With two cores to use and from :data:`SPLIT_FROM_STATES` states on, the states from
:data:`SPLIT_FRACTION` of them on are swept by a child process, forked from this one once its
first :data:`FORK_AFTER_STATES` states stand (:mod:`~workbench.design.stability.forked`), from
that state's own programme, while this process sweeps the states before it. The child inherits
the system as it stands: its programmes, and the complete column's solutions that the verdict
solved and the continuations weight towards, so it starts at once. Each range is decided by
the same proofs as one sweep (every "stands" a checked certificate, every "falls" a
programme's), and the first state that falls is the first of this process' range, else of the
child's. A child that fails or hangs leaves its states to this process. A child that is done
while this process has :data:`TAKE_FROM_STATES` or more states left is followed by another that
takes the top of them, and so on; and where this process is done while a child has as many
left, it takes the top of the child's where that pays: as many as would have both end at once,
by the child's pace and what its start cost it (measured on a 6-point star of 167 courses: the
child's last 700 states cost it 10 s alone, its first 1,304 this process 3 to 4 s; two
processes 11.5 -> 8.8 to 9.8 s). The ranges' answers are read in state order.

The later states cost more (their chains are longer) and the child starts with a programme, so
the split lies past the middle. Measured on this 2-core machine, each run side by side with
one process: see ``docs/stability.md``.
"""

from __future__ import annotations

import time
from dataclasses import replace

from workbench.design.stability.forked import Forked, can_fork
from workbench.design.stability.model import AnalysisCancelled

#: From this many states on, a dry column's sweep is split between two processes (fewer: the
#: child's first programme and the fork cost about what they save; measured, 1,000 states of
#: `square` and `concave-decagon` 1.02 to 1.04 times as fast, 2,000 of them 0.9 to 1.5, the
#: 2,000-brick stars 1.4 to 1.7).
SPLIT_FROM_STATES = 1500
#: The share of the states this process sweeps; the child sweeps the rest.
SPLIT_FRACTION = 0.65
#: The child is forked once this process has decided this many states: a column that falls
#: before, as the stack bonds and `triangle` do (at 28 to 163 states), pays neither the fork
#: nor a child solving large programmes beside it (measured: a 10,002-brick `triangle`'s
#: states 3.38 -> 4.24 s with the child forked at the start).
FORK_AFTER_STATES = 250
#: A child that is done takes the top of this process' range where at least this many of its
#: states are left (fewer: a child's first programme and chain cost about what it saves).
TAKE_FROM_STATES = 200
#: This process, done with its own range, takes the top of a child's where that pays, from the
#: child's pace over at least this many of its states.
PACE_STATES = 8
#: A child whose count of states decided has not moved for this long (or for as long as this
#: process took for its own range, if longer) is taken to hang, killed, and its states swept here.
STALL_S = 60.0


def split_state(start: int, n_states: int, workers: int, dry: bool) -> int | None:
    """The first state the child sweeps, of the states ``start`` to ``n_states``, or None where
    one process sweeps them all: fewer than 2 ``workers``, joints not dry (their grown
    programmes start cold at any state but the first), fewer than :data:`SPLIT_FROM_STATES`
    states, or no fork."""
    count = n_states - start + 1
    if workers < 2 or not dry or count < SPLIT_FROM_STATES or not can_fork():
        return None
    return start + int(round(SPLIT_FRACTION * count))


def sweep_in_two(sweep_range, system, cancelled, start: int, split: int, last: int, friction_column: bool):
    """The states ``start`` to ``last`` of ``system``, those from ``split`` on swept by a child
    process: ``sweep_range(system, cancelled, first, last, friction_column, stop=None) -> Sweep``
    sweeps one range (in either process; ``stop(k)``, where given, True where the range ends
    before state k). The child is forked once this process has decided
    :data:`FORK_AFTER_STATES` states. Where a child is done while this process has at least
    :data:`TAKE_FROM_STATES` states of its range left, a new child takes the top of them (from
    :data:`SPLIT_FRACTION` of them on), and so on: the second core works until the end. Where
    this process is done while a child has as many left and taking some pays (by the child's
    pace over :data:`PACE_STATES` states and what its first state cost it), it tells the child
    to stop below the top of them (the shared ``progress[1]``: the first state not to decide)
    and sweeps those itself, and so on. A child that went on past where it
    was told to stop (it had passed there already) has its range swept here again. Returns
    the whole range's Sweep, with the ``split_at`` the children's answers start from (None where
    every answer is this process' own: a state before them fell, or they failed and their
    states were swept here)."""
    t0 = time.perf_counter()
    children: list[tuple[int, int, Forked]] = []  # (first, last, child), highest range first
    answers: dict[int, object] = {}  # a child's answer by its first state, once read (None: it failed)
    asked = 0
    own_last = split - 1  # this process' range ends here; lowered as children take its top

    def in_child(first: int, end: int) -> None:
        def work(progress):  # in the child: its states decided, counted for the parent
            def decided():
                progress[0] += 1
                return False

            # progress[1]: where this process took the top of its range from, 0 where it did not
            return sweep_range(system, decided, first, end, friction_column, stop=lambda k: 0 < progress[1] <= k)

        forked_at = time.perf_counter()
        child = Forked.start(work, f"the build states {first} to {end}")
        if child is not None:
            children.append((first, end, child))
            started[first] = [forked_at, None]

    def watch() -> None:  # when each child decided its first state: its own programme's and chain's cost
        for first, _, child in children:
            if started[first][1] is None and int(child.progress[0]) >= 2:
                started[first][1] = time.perf_counter()

    def answer(first: int, child: Forked):
        if first not in answers:
            answers[first] = child.result(cancelled, max(STALL_S, time.perf_counter() - t0))
        return answers[first]

    def own_cancelled():
        nonlocal asked, own_last
        asked += 1
        watch()
        k = start + asked - 1  # the state about to be decided here
        if asked == FORK_AFTER_STATES:
            in_child(split, last)
        elif children and own_last - k + 1 >= TAKE_FROM_STATES:
            first, _, child = children[-1]
            # the second core is free; a child that failed is not followed by another
            if child.ready() and answer(first, child) is not None:
                first = k + int(round(SPLIT_FRACTION * (own_last - k + 1)))
                in_child(first, own_last)
                if children[-1][0] == first:
                    own_last = first - 1
        return cancelled is not None and cancelled()

    def take_from_child() -> bool:
        # the child with the most time left, where it has TAKE_FROM_STATES states or more left
        # and taking some pays: the top of them are swept here, the child told to stop below
        # them (True: one more range here that stands)
        waited_from = time.perf_counter()
        # a child that has not yet decided a few states gives no pace to go by: wait for it
        while any(not child.ready() and int(child.progress[0]) < PACE_STATES for _, _, child in children):
            if cancelled is not None and cancelled():
                raise AnalysisCancelled()
            if time.perf_counter() - waited_from > STALL_S:
                return False
            watch()
            time.sleep(0.005)
        watch()
        now, best = time.perf_counter(), None
        for i, (first, end, child) in enumerate(children):
            forked_at, first_done = started[first]
            done = int(child.progress[0])
            if child.ready() or first_done is None or done < PACE_STATES:
                continue
            left = end - first - done + 1
            left_s = left * (now - first_done) / (done - 1)  # at its pace since its first state
            if left >= TAKE_FROM_STATES and left_s > 0.0 and (best is None or left_s > best[0]):
                # a range's start (its first state's programme and chain) costs about in
                # proportion to the state's bricks
                best = left_s, i, left, (first_done - forked_at) * end / first
        if best is None:
            return False
        left_s, i, left, start_s = best
        # both done at once: this process' start and share of the time left against the child's
        share = int(0.5 * (1.0 - start_s / left_s) * left)
        if share < TAKE_FROM_STATES // 2:
            return False
        first, end, child = children[i]
        cut = end - share  # the child's last state now
        child.progress[1] = cut + 1
        children[i] = (first, cut, child)
        taken[cut + 1] = sweep_range(system, cancelled, cut + 1, end, friction_column), end
        return taken[cut + 1][0].failing is None

    taken: dict[int, tuple] = {}  # a range this process took from a child: its answer and last state
    started: dict[int, list] = {}  # by a child's first state: when it was forked, when it decided that one
    try:
        own = sweep_range(system, own_cancelled, start, split - 1, friction_column, stop=lambda k: k > own_last)
        if own.failing is not None:
            return replace(own, time_s=time.perf_counter() - t0)
        while take_from_child():
            pass
        done, split_at = own, None
        # the states after this process' own: the children's ranges (the first child's is the
        # last states), or all of them here where no child was forked
        ranges = children + [(first, end, None) for first, (_, end) in taken.items()] if children else [
            (split, last, None)]
        ranges.sort(key=lambda r: r[0])
        for first, end, child in ranges:
            rest = answer(first, child) if child is not None else taken.get(first, (None,))[0]
            if rest is not None and child is not None and rest.failing is None and (
                    first + rest.by_load_paths + rest.by_programme - 1 != end):
                rest = None  # it went on past where it was told to stop: its range is swept here
            if rest is None:
                rest = sweep_range(system, cancelled, first, end, friction_column)
            elif child is not None and split_at is None:
                split_at = first
            done = replace(rest, by_load_paths=done.by_load_paths + rest.by_load_paths,
                           by_programme=done.by_programme + rest.by_programme)
            if rest.failing is not None:
                break
        return replace(done, time_s=time.perf_counter() - t0, split_at=split_at)
    finally:
        for _, _, child in children:
            child.stop()

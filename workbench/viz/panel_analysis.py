"""The designer's equilibrium analysis in a worker process.

The solver holds the GIL while it works, so the analysis runs in one spawned worker process per
kernel (shared by every panel). Each panel owns a slot of a shared array holding the token of its
newest request; a running analysis reads it between programmes and stops when it is stale.
The worker runs the stages of one :class:`~workbench.design.stability.StabilityAnalysis` in two
requests (the complete column's verdict, then the rest), keeping it in between.
"""

from __future__ import annotations

import atexit
import itertools
import os
import threading

from workbench.design.stability import AnalysisCancelled, JointModel, StabilityAnalysis

#: Bricks past this count get no equilibrium analysis in the designer: above the sliders'
#: tallest column (60 courses, at most 600 bricks), whose every state it analyses in the
#: background, and small enough that an analysis a slider makes stale is soon replaced.
PANEL_ANALYSIS_MAX_BRICKS = 1000

_worker = None  # (executor, shared array: the newest job token of each panel slot), started on first use
tokens = itertools.count(1)  # job tokens, unique across panels
slots = itertools.count()  # each panel's slot in the shared array
SLOTS = 1024
_worker_lock = threading.Lock()
_job_generation = None  # in the worker process: the shared array of newest tokens
_last = None  # in the worker process: (slot, token, StabilityAnalysis) of the last verdict, for the rest
_exiting = False
_stop_registered = False


def _init_worker(counter) -> None:
    global _job_generation
    _job_generation = counter


#: The remedy worker's niceness: on a machine of two cores its seconds of work would otherwise
#: take the core the kernel's main thread needs for the sliders (measured: the slider refresh of
#: `polynomial` 17 -> 34 ms while its remedy ran at normal priority).
REMEDY_NICENESS = 10


def _init_remedy_worker(counter) -> None:
    os.nice(REMEDY_NICENESS)
    _init_worker(counter)


#: The worker's threads for an analysis: one, so that the kernel's main thread keeps a core for
#: the sliders on a machine of two.
WORKER_THREADS = 1


def _stale(slot: int, generation: int):
    return lambda: _job_generation[slot] != generation


def verdict_in_worker(column, slot: int, generation: int, model: JointModel | None = None):
    """Runs in the worker process: (stands, what decided) for the complete column alone, or None
    when a newer request of the same panel made it stale. ``model``: the panel's joints (dry)."""
    global _last
    analysis = StabilityAnalysis(column, model or JointModel(), workers=WORKER_THREADS)
    try:
        verdict = analysis.column_verdict(cancelled=_stale(slot, generation))
    except AnalysisCancelled:
        return None
    _last = (slot, generation, analysis)
    return verdict.stands, verdict.proof


def analyse_in_worker(column, margins: bool, slot: int, generation: int, model: JointModel | None = None):
    """Runs in the worker process: the equilibrium analysis (continuing the verdict's, when it
    was this request's), or None when a newer request of the same panel made it stale (checked
    between programmes through the shared array)."""
    global _last
    same = _last is not None and _last[:2] == (slot, generation)
    analysis = _last[2] if same else StabilityAnalysis(column, model or JointModel(), workers=WORKER_THREADS)
    _last = None
    try:
        return analysis.report(build_states=True, load_factor=margins, cancelled=_stale(slot, generation))
    except AnalysisCancelled:
        return None


def analysis_worker():
    """One worker process for every panel of this kernel. The solver holds the GIL while it
    works (measured: stalls of 0.4 to 0.5 s of the kernel's main thread per programme), so a
    thread would freeze the sliders; a process does not."""
    global _worker
    with _worker_lock:
        if _exiting:
            raise RuntimeError("the interpreter is exiting")
        if _worker is None:
            _worker = _new_worker(_init_worker)
        return _worker


def _new_worker(initializer):
    """(A pool of one spawned worker process, the shared array of each panel's newest token.)

    At exit the interpreter joins every pool's threads before it runs ``atexit``'s hooks, and a
    pool's thread waits for the call its worker is running: a remedy search of a tall column
    kept a finished script from exiting for minutes (measured: ``bench_viz.py``, 5 minutes and
    more). So the workers are stopped first, by the hook the pools' own is registered with
    (run in reverse order of registration: ours, registered after, runs before)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    global _stop_registered
    if not _stop_registered and hasattr(threading, "_register_atexit"):
        threading._register_atexit(_stop_analyses)
        _stop_registered = True
    ctx = mp.get_context("spawn")  # no fork of a kernel with zmq and widget threads
    counter = ctx.Array("q", SLOTS, lock=False)
    return ProcessPoolExecutor(1, mp_context=ctx, initializer=initializer, initargs=(counter,)), counter


@atexit.register
def _stop_analyses() -> None:
    """Stop the worker (ours, by its process ids) rather than wait for a stale analysis."""
    global _worker, _remedy_worker, _exiting
    _exiting = True
    for worker in (_worker, _remedy_worker):
        if worker is None:
            continue
        executor, counter = worker
        for i in range(SLOTS):
            counter[i] = -1
        procs = list(getattr(executor, "_processes", {}).values())
        executor.shutdown(wait=False, cancel_futures=True)
        for proc in procs:
            proc.terminate()
            proc.join(5)
    _worker = _remedy_worker = None


def mark_stale(slot: int, generation: int) -> None:
    """Tell a running analysis of ``slot`` that ``generation`` is now the newest request."""
    for worker in (_worker, _remedy_worker):
        if worker is not None:
            worker[1][slot] = generation


# ----- the "make it stand" answers: a second worker, so the slider analyses never wait for them --
_remedy_worker = None


def remedy_worker():
    """The worker process of the "make it stand" answers (seconds to tens of seconds): apart from
    the analyses' worker, so a slider's analysis never queues behind a search."""
    global _remedy_worker
    with _worker_lock:
        if _exiting:
            raise RuntimeError("the interpreter is exiting")
        if _remedy_worker is None:
            _remedy_worker = _new_worker(_init_remedy_worker)
        return _remedy_worker


def remedy_in_worker(design, slot: int, generation: int):
    """Runs in the remedy worker: :func:`~workbench.design.remedy.make_it_stand` of ``design``,
    or None when the panel's design changed meanwhile."""
    from workbench.design.remedy import make_it_stand

    try:
        return make_it_stand(design, cancelled=_stale(slot, generation))
    except AnalysisCancelled:
        return None


def variants_in_worker(design, slot: int, generation: int, want: int = 3):
    """Runs in the remedy worker: the standing variants near ``design``
    (:func:`~workbench.explore.standing.search_standing_variants`), or None when stale."""
    from workbench.explore.standing import search_standing_variants

    try:
        return search_standing_variants(design, want=want, cancelled=_stale(slot, generation))
    except AnalysisCancelled:
        return None

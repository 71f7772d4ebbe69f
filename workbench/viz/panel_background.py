"""The designer's analysis in the background: one request at a time, only the newest run next.

Mixed into :class:`~workbench.viz.panel.DesignerPanel`. A request is the column's verdict first
(shown as soon as it lands) and then the rest of its analysis (the build states, the margins);
a request that a newer edit made stale is dropped between the two and stops at its next
programme in the worker (:mod:`workbench.viz.panel_analysis`).
"""

from __future__ import annotations

import time

from workbench.design.checks import with_equilibrium
from workbench.viz import panel_analysis
from workbench.viz.panel_summary import error_html, summary_html


class BackgroundAnalysis:
    """Uses the panel's ``_lock``, ``_idle``, ``_pending``, ``_running``, ``_slot``,
    ``_generation``, ``joint_model``, ``summary``, ``message``, ``remedy``, ``_draw`` and ``_show_colours``."""

    def _start_analysis(self, generation: int, column, screen_report) -> None:
        """Queue the analysis of this design; only the newest request is ever run next."""
        with self._lock:
            self._pending = (generation, column, screen_report, self.load_factor_box.value, time.perf_counter())
            self._idle.clear()
            if self._running:  # the running one learns it is stale and ends at its next programme
                panel_analysis.analysis_worker()[1][self._slot] = generation
                return
        self._submit_pending()

    def _submit_pending(self) -> None:
        with self._lock:
            if self._pending is None:
                self._running = False
                self._idle.set()
                return
            generation, column, screen_report, margins, t0 = self._pending
            self._pending = None
            self._running = True
        try:
            executor, counter = panel_analysis.analysis_worker()
            counter[self._slot] = generation
            future = executor.submit(panel_analysis.verdict_in_worker, column, self._slot, generation,
                                     self.joint_model)
        except RuntimeError:  # the interpreter is exiting and the worker is gone
            self._finish_running()
            return
        future.add_done_callback(lambda f: self._land_verdict(f, generation, screen_report, column, margins, t0))

    def _finish_running(self) -> None:
        with self._lock:
            self._running = False
            self._idle.set()

    def _land_verdict(self, future, generation, screen_report, column, margins, t0) -> None:
        """In the executor's thread: show the complete column's verdict, then queue the rest."""
        try:
            verdict = future.result()
        except Exception:  # the full analysis reports what went wrong
            verdict = None
        with self._lock:
            stale = generation != self._generation or self._pending is not None
        if stale:
            self._submit_pending()
            return
        if verdict is not None:
            self.summary.value = summary_html(screen_report, time.perf_counter() - t0, pending=True,
                                              column_verdict=verdict)
        try:
            executor, _ = panel_analysis.analysis_worker()
            future = executor.submit(panel_analysis.analyse_in_worker, column, margins, self._slot, generation,
                                     self.joint_model)
        except RuntimeError:
            self._finish_running()
            return
        future.add_done_callback(lambda f: self._land(f, generation, screen_report, column, margins, t0))

    def _land(self, future, generation, screen_report, column, margins, t0) -> None:
        """In the executor's thread: show the analysis if it is still the current design's."""
        try:
            eq, error = future.result(), None
        except Exception as exc:  # never a traceback in the notebook; say what went wrong
            eq, error = None, f"{type(exc).__name__}: {exc}"
        if generation == self._generation:
            if error is not None:
                self.message.value = error_html(f"stability analysis failed: {error}")
                self.analysing = False
            elif eq is not None:  # None: a newer request of this panel stopped it
                report = with_equilibrium(screen_report, eq, "full" if margins else "states",
                                          "the designer's analysis")
                self.report = report
                self._draw(self._show_colours, column, report)
                self.summary.value = summary_html(report, time.perf_counter() - t0)
                self.analysing = False
                if (eq.swept and not eq.verdict or report.only_just) and self.joint_model.dry:
                    self.remedy.start(variants=False)  # the verdict's remedies, in words, by themselves
        self._submit_pending()

    def cancel_analysis(self) -> None:
        """Drop any queued or running analysis (the running one stops at its next programme)."""
        with self._lock:
            self._pending = None
            self._generation = next(panel_analysis.tokens)
            self.analysing = False
            panel_analysis.mark_stale(self._slot, self._generation)

    def wait_for_analysis(self, timeout_s: float = 60.0) -> bool:
        """Block until no analysis is queued or running (True) or the timeout passed (False)."""
        return self._idle.wait(timeout_s)

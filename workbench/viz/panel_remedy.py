"""The designer's "make it stand" answers: the verdict in plain words with its remedies, each one
click from being applied.

The answers come from a worker process of their own (``panel_analysis.remedy_worker``), so the
sliders and the designer's own analysis never wait for them: the verdict with the least mortar
and the dry limits (seconds; asked for by itself when the designer's analysis finds the column
falls or stands only just), then, on the button, the standing variants near the design (tens of
seconds). A change of design makes them stale: a running search stops at its next candidate and
the panel says to ask again.
"""

from __future__ import annotations

import html
import threading

from workbench.design.stability.model import courses_text
from workbench.viz import panel_analysis

#: Standing variants the panel asks for.
PANEL_VARIANTS = 3


class RemedyPanel:
    """The "make it stand" box of a :class:`~workbench.viz.panel.DesignerPanel`: ``widget``.

    ``panel`` gives the design (``panel.design``), applies a design (``panel.set_design``) and a
    mortar (``panel.set_mortar``)."""

    def __init__(self, panel):
        import ipywidgets as w

        self._w = w
        self.panel = panel
        self.button = w.Button(description="What makes it stand?", icon="wrench", layout=w.Layout(width="200px"),
                               tooltip="the least mortar, the most courses and the largest rotation that stand, and "
                                       "the nearest designs that stand: in the background")
        self.status = w.HTML()
        self.words = w.HTML()
        self.actions = w.VBox()
        self.variants = w.VBox()
        self.widget = w.VBox([w.HTML("<b>make it stand</b>"), self.button, self.status, self.words, self.actions,
                              self.variants])
        self.button.on_click(lambda _: self.start())
        self.remedy = None
        self.search = None
        self._asked = None  # the design the answers are for
        self._want_variants = False
        self._generation = 0
        self._idle = threading.Event()
        self._idle.set()

    # ----- asking and landing --------------------------------------------------------------------
    def start(self, variants: bool = True) -> None:
        """Ask for the answers of the panel's current design: the verdict's remedies and, with
        ``variants``, the standing designs near it (the remedies already shown are kept)."""
        design = self.panel.design
        if self.remedy is not None and self._asked == design:
            if variants and self.search is None and self._idle.is_set() and (not self.remedy.stands
                                                                                 or self.remedy.only_just):
                self._search(design, self._generation)
            return
        self._asked, self._want_variants = design, variants
        self._generation = generation = next(panel_analysis.tokens)
        self.remedy = self.search = None
        self.words.value, self.actions.children, self.variants.children = "", (), ()
        self.status.value = "<i>analysing: the least mortar, the dry limits…</i>"
        self._idle.clear()
        try:
            executor, counter = panel_analysis.remedy_worker()
            counter[self.panel.slot] = generation
            future = executor.submit(panel_analysis.remedy_in_worker, design, self.panel.slot, generation)
        except RuntimeError:  # the interpreter is exiting
            self._idle.set()
            return
        future.add_done_callback(lambda f: self._land_remedy(f, design, generation))

    def stale(self, design) -> None:
        """The panel now shows ``design``: answers for another design stop and are cleared."""
        if self._generation == 0 or design == self._asked:
            return
        self._generation = next(panel_analysis.tokens)
        self._asked = None
        panel_analysis.mark_stale(self.panel.slot, self._generation)
        if self.remedy is not None or not self._idle.is_set():
            self.status.value = "<i>the design changed: ask again for its answers</i>"
        self.words.value, self.actions.children, self.variants.children = "", (), ()
        self.remedy = self.search = None
        self._idle.set()

    def wait(self, timeout_s: float = 120.0) -> bool:
        """Block until every answer asked for has landed (True) or the timeout passed."""
        return self._idle.wait(timeout_s)

    def _failed(self, exc: BaseException) -> None:
        self.status.value = (f"<span style='color:#c62828'>the answers failed: "
                             f"{html.escape(type(exc).__name__)}: {html.escape(str(exc))}</span>")
        self._idle.set()

    def _land_remedy(self, future, design, generation) -> None:
        try:
            remedy = future.result()
        except Exception as exc:  # never a traceback in the notebook
            if generation == self._generation:
                self._failed(exc)
            return
        if generation != self._generation or remedy is None:
            return
        self.remedy = remedy
        self.words.value = "<div class='wb-remedy'>" + "".join(
            f"<p style='margin:0.2em 0'>{html.escape(s)}</p>" for s in remedy.sentences()) + "</div>"
        self.actions.children = self._remedy_buttons(remedy)
        if self._want_variants and (not remedy.stands or remedy.only_just):
            self._search(design, generation)
        else:
            self.status.value = ("" if not self._want_variants else
                                 f"<i>it stands with the margin asked for ({remedy.min_load_factor:g} g): "
                                 "no variant is needed</i>")
            self._idle.set()

    def _search(self, design, generation) -> None:
        self.status.value = "<i>searching the nearest designs that stand…</i>"
        self._idle.clear()
        try:
            executor, _ = panel_analysis.remedy_worker()
            nxt = executor.submit(panel_analysis.variants_in_worker, design, self.panel.slot, generation,
                                  PANEL_VARIANTS)
        except RuntimeError:
            self._idle.set()
            return
        nxt.add_done_callback(lambda f: self._land_variants(f, generation))

    def _land_variants(self, future, generation) -> None:
        try:
            search = future.result()
        except Exception as exc:
            if generation == self._generation:
                self._failed(exc)
            return
        if generation != self._generation or search is None:
            return
        self.search = search
        w = self._w
        rows = []
        for v in search.variants:
            changes = ", ".join(f"{k} {old} → {new}" if isinstance(new, str) else f"{k} {old:g} → {new:g}"
                                for k, (old, new) in v.changes.items())
            button = w.Button(description="apply", layout=w.Layout(width="70px"), tooltip=v.design.name)
            button.on_click(lambda _, d=v.design: self.panel.set_design(d))
            rows.append(w.HBox([button, w.HTML(f"<span style='line-height:28px'>{html.escape(changes)} "
                                               f"(load factor {v.load_factor:.3f} g)</span>")]))
        margin = self.remedy.min_load_factor if self.remedy is not None else None
        head = (f"nearest designs that stand dry in every build state with a load factor of at least {margin:g} g "
                f"({search.analysed} analysed):" if search.variants else
                f"no design near it stands dry with a load factor of at least {margin:g} g "
                f"({search.analysed} analysed, changing {', '.join(search.searched)})")
        self.variants.children = [w.HTML(f"<div>{html.escape(head)}</div>"), *rows]
        self.status.value = ""
        self._idle.set()

    def _remedy_buttons(self, remedy) -> tuple:
        w = self._w
        design, limits, mortar = remedy.design, remedy.limits, remedy.mortar
        out = []

        def button(text, action):
            b = w.Button(description=text, layout=w.Layout(width="auto"))
            b.on_click(lambda _: action())
            out.append(b)

        if limits.phi_max_dry_deg is not None and not remedy.stands:
            sign = -1.0 if design.phi_deg < 0 else 1.0
            phi = sign * limits.phi_max_dry_deg
            button(f"turn {phi:g} deg per course", lambda: self.panel.set_design(design.replace(phi_deg=phi)))
        if not remedy.stands and limits.standing_layers >= 1:
            n = limits.standing_layers
            button(f"build {n} course{'s' if n > 1 else ''}", lambda: self.panel.set_design(design.replace(layers=n)))
        if mortar is not None and mortar.mpa is not None and mortar.mpa > 0:
            button(f"mortar {mortar.mpa:.3g} MPa in {courses_text(mortar.layers)}",
                   lambda: self.panel.set_mortar(mortar.mpa, mortar.layers))
        running = remedy.running
        if running is not None and running.stands:
            button("use a running bond" + (" (only just)" if running.only_just else ""),
                   lambda: self.panel.set_design(running.design))
        return tuple(out)

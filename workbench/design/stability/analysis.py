"""The stability of one column under one joint model, in stages: the one door to the package.

    analysis = StabilityAnalysis(column, JointModel())
    analysis.screen()                    # the centre-of-mass screen (a necessary condition)
    analysis.column_verdict()            # the complete column: tens of milliseconds
    analysis.build_states(cancelled)     # every build state, up to the first that falls
    analysis.load_factor(cancelled)      # the complete column's horizontal load factor
    analysis.least_mortar(cancelled)     # the least mortar that makes every build state stand
    analysis.report(...)                 # the stages asked for, as one EquilibriumReport

Each stage is computed once and kept; a later stage reuses what an earlier one built (the
contacts, the assembled programmes). ``cancelled`` is a callable checked between programmes:
when it returns True the stage raises :class:`~workbench.design.stability.model.AnalysisCancelled`
and keeps nothing, so the designer drops analyses that a newer slider value has made stale.
"""

from __future__ import annotations

import time
from dataclasses import replace
from functools import cached_property

import numpy as np

from workbench.design.column import Column
from workbench.design.stability.build_states import Sweep, sweep_build_states
from workbench.design.stability.contacts import ContactPieces, Contacts, column_contacts, contact_pieces
from workbench.design.stability.least_mortar import LeastMortar, least_mortar
from workbench.design.stability.load_factor import LoadFactor, load_factors, parallel_workers
from workbench.design.stability.model import AnalysisCancelled, JointModel
from workbench.design.stability.programmes import EquilibriumSystem, StateResult
from workbench.design.stability.report import EquilibriumReport, tension_joints
from workbench.design.stability.screen import ComScreen, com_screen


def _check(cancelled) -> None:
    if cancelled is not None and cancelled():
        raise AnalysisCancelled()


class StabilityAnalysis:
    """The stages of the stability analysis of ``column`` under ``model`` (dry, mu = 0.6 by
    default), each computed on first use and kept (see the module docstring). The contacts are
    computed once, for the screen and the programmes alike. ``workers``: the threads the load
    factor's directions may run on, and the processes a tall column's build states may be swept
    by (None: every core this process may use,
    :func:`~workbench.design.stability.load_factor.parallel_workers`)."""

    def __init__(self, column: Column, model: JointModel | None = None, *, workers: int | None = None):
        self.column = column
        self.model = model or JointModel()
        self.workers = workers
        self._timings_s: dict[str, float] = {}
        self._screen: ComScreen | None = None
        self._verdict: StateResult | None = None
        self._tension_map: StateResult | None = None
        self._sweep: Sweep | None = None
        self._load_factor: LoadFactor | None = None
        self._least_mortar: LeastMortar | None = None

    # ----- what every stage shares ----------------------------------------------------------
    @cached_property
    def pieces(self) -> ContactPieces:
        """The contacts as clipped (the support shares and the screen read these)."""
        t0 = time.perf_counter()
        out = contact_pieces(self.column)
        self._timings_s["contacts"] = time.perf_counter() - t0
        return out

    @cached_property
    def contacts(self) -> Contacts:
        """The contact polygons of the programmes, made from :attr:`pieces`."""
        pieces = self.pieces
        t0 = time.perf_counter()
        out = column_contacts(self.column, pieces)
        self._timings_s["contacts"] += time.perf_counter() - t0
        return out

    @cached_property
    def _system(self) -> EquilibriumSystem:
        return EquilibriumSystem(self.column, self.contacts, self.model)

    @property
    def brick_weight_n(self) -> float:
        return self._system.brick_weight_n

    # ----- the stages -----------------------------------------------------------------------
    def screen(self) -> ComScreen:
        """The centre-of-mass screen: failing it proves the column falls, passing proves nothing."""
        if self._screen is None:
            self._screen = com_screen(self.column, self.pieces)
        return self._screen

    def column_verdict(self, cancelled=None) -> StateResult:
        """The complete column's equilibrium by the quickest exact proof (the vertical forces,
        the top layers alone, or the friction programme)."""
        if self._verdict is None:
            _check(cancelled)
            t0 = time.perf_counter()
            self._verdict = self._system.solve_state(len(self.column))
            # What a caller waits for from the start: the contacts, then the verdict.
            self._timings_s["column_verdict"] = self._timings_s["contacts"] + time.perf_counter() - t0
        return self._verdict

    def tension_map(self, cancelled=None) -> StateResult:
        """The complete column's least-tension solution (friction credited): where tension or
        mortar must go. The verdict itself where its programme gave that map."""
        verdict = self.column_verdict(cancelled)
        if verdict.least_tension:
            return verdict
        if self._tension_map is None:
            _check(cancelled)
            t0 = time.perf_counter()
            self._tension_map = self._system.solve_state(len(self.column), least_tension=True)
            self._timings_s["tension_map"] = time.perf_counter() - t0
        return self._tension_map

    def build_states(self, cancelled=None) -> Sweep:
        """Every build state in build order, up to the first that does not stand."""
        if self._sweep is None:
            verdict = self.column_verdict(cancelled)
            self._sweep = sweep_build_states(self._system, cancelled,
                                             friction_column=verdict.stands and verdict.proof == "friction model",
                                             workers=self.workers or parallel_workers())
            self._timings_s["build_states"] = self._sweep.time_s
        return self._sweep

    def load_factor(self, cancelled=None, stop_below: float | None = None, which=None) -> LoadFactor | None:
        """The complete column's horizontal load factor in every direction of
        :data:`~workbench.design.stability.load_factor.LOAD_DIRECTIONS`; None where the complete
        column does not stand (or has no bricks). ``stop_below``, ``which``: stop at the first
        direction below it, compute only those directions (a search that asks whether a margin
        holds, :func:`~workbench.design.stability.load_factor.load_factors`); a partial answer
        is not kept."""
        if self._load_factor is None:
            if not len(self.column) or not self.tension_map(cancelled).stands:
                return None
            factor = load_factors(self._system, cancelled=cancelled, stop_below=stop_below, which=which,
                                  workers=self.workers)
            if not np.isnan(factor.factors).any():
                self._load_factor = factor
                self._timings_s["load_factor"] = factor.time_s
            return factor
        return self._load_factor

    def least_mortar(self, cancelled=None) -> LeastMortar:
        """The least joint tensile strength at which every build state stands, and the courses
        to mortar (:mod:`~workbench.design.stability.least_mortar`), with this analysis'
        friction and density; the dry build states are this analysis' own when it is dry."""
        if self._least_mortar is None:
            if self.model.dry:
                failing = self.build_states(cancelled).failing
                self._least_mortar = least_mortar(self._system, cancelled,
                                                  dry_failing=None if failing is None else failing.n_bricks)
            else:
                dry = EquilibriumSystem(self.column, self.contacts, replace(self.model, joint_tensile_mpa=0.0,
                                                                            mortar_layers=None))
                self._least_mortar = least_mortar(dry, cancelled)
            self._timings_s["least_mortar"] = self._least_mortar.time_s
        return self._least_mortar

    # ----- the record -----------------------------------------------------------------------
    def report(self, *, build_states: bool = True, load_factor: bool = True, cancelled=None) -> EquilibriumReport:
        """The complete column's verdict and least-tension map, and with ``build_states`` every
        build state, with ``load_factor`` the load factor (when the column stands), as one
        record. Stages already run are not run again."""
        column, n = self.column, len(self.column)
        verdict = self.column_verdict(cancelled)
        weight = self.brick_weight_n
        contacts = self.contacts
        out = dict(model=self.model, n_bricks=n, n_layers=column.n_layers, brick_weight_n=weight)
        stages = ["contacts", "column_verdict"]
        if build_states and n:
            sweep = self.build_states(cancelled)
            _check(cancelled)
            failing = sweep.failing
            out["states_checked"] = failing.n_bricks if failing else n
            out["states_by_load_paths"] = sweep.by_load_paths
            if failing is not None:
                b = failing.n_bricks - 1
                out.update(first_failing_state=failing.n_bricks, failing_brick=b, failing_layer=int(column.layer[b]),
                           failing_tension_n=failing.tension_w * weight,
                           failing_joints=tension_joints(contacts, failing.contact_tension_w, weight))
            stages.append("build_states")
        final = self.tension_map(cancelled)
        if final is not verdict:
            stages.append("tension_map")
        brick_tension = np.bincount(contacts.upper[:len(final.contact_tension_w)], weights=final.contact_tension_w,
                                    minlength=n) * weight
        brick_tension.setflags(write=False)
        out.update(stands=final.stands, tension_n=final.tension_w * weight, proof=verdict.proof,
                   joints=tension_joints(contacts, final.contact_tension_w, weight), brick_tension_n=brick_tension)
        factor = self.load_factor(cancelled) if load_factor else None
        if factor is not None:
            out.update(load_factor=factor.worst, load_direction_deg=factor.worst_direction_deg)
            stages.append("load_factor")
        system = self._system
        sizes = {"vertical_forces": system.state_size(n, friction=False),
                 "friction": system.state_size(n, friction=True)}
        return EquilibriumReport(**out, timings_s={k: self._timings_s[k] for k in stages}, sizes=sizes)

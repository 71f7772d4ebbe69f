"""What makes a design stand: the verdict with its margin, the least mortar, the dry limits, a
running bond, in figures and in plain words.

Every figure is an analysed design (design/stability): the least mortar is confirmed by the
build-state sweep with that mortar, the limits of layers and rotation are designs swept dry.
The designs near it that stand are searched by the explore engine
(:mod:`workbench.explore.standing`), which builds on this.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from workbench.design.checks import MIN_SUPPORT, support_shares
from workbench.design.column import generate_column
from workbench.design.dry_limits import PHI_SEARCH_MAX_DEG, DryLimits, dry_limits
from workbench.design.errors import DesignError, check_type
from workbench.design.spec import ColumnDesign
from workbench.design.stability import MIN_LOAD_FACTOR, JointModel, StabilityAnalysis
from workbench.design.stability.least_mortar import LeastMortar
from workbench.design.stability.load_factor import LOAD_DIRECTIONS, narrowest_first
from workbench.design.stability.model import courses_text

#: Published bond strengths of common mortars, MPa, to set the least mortar against:
#: (mortar, what was measured, MPa, where the figure comes from). All are flexural bond
#: strengths from the bond wrench (ASTM C1072), which assumes an elastic stress distribution;
#: the analysis' joint strength is a tension spread over the joint as the equilibrium needs it,
#: so read these as an upper end, and direct tension tests can differ by a factor of three
#: (Kuenning and Witt, ASTM Journal of Materials).
MORTAR_BOND_STRENGTHS_MPA = (
    ("Type N portland cement-lime mortar (ASTM C270)", "suggested minimum flexural bond strength", 0.48,
     "Masonry Construction, 'Specifying bond strength' (70 psi, ASTM C1072)"),
    ("Type S portland cement-lime mortar (ASTM C270)", "suggested minimum flexural bond strength", 0.62,
     "Masonry Construction, 'Specifying bond strength' (90 psi, ASTM C1072)"),
    ("Type S portland cement-lime mortar (ASTM C270)", "mean of 135 tests on 27 bricks (1964)", 0.85,
     "Structural Clay Products Institute study, reported in Masonry Construction (123 psi)"),
)


@dataclass(frozen=True)
class RunningBond:
    """The design again with a running bond (``design``, or None and ``reason`` when the design
    cannot take one): whether every build state stands dry, the first that falls, and the
    complete column's load factor across its narrowest side (None when it falls): the worst
    direction's is no larger, so below the margin it is ``only_just``, and above it the other
    directions are left to the variants' full check. ``half_bricks`` of ``n_bricks`` close its runs."""

    design: ColumnDesign | None
    stands: bool
    failing_state: int | None
    load_factor: float | None
    only_just: bool
    half_bricks: int
    n_bricks: int
    reason: str = ""
    min_support: float = 1.0

    def summary(self) -> dict:
        return {"stands": self.stands, "only_just": self.only_just, "first_failing_state": self.failing_state,
                "load_factor": None if self.load_factor is None else round(self.load_factor, 4),
                "half_bricks": self.half_bricks, "bricks": self.n_bricks, "min_support": round(self.min_support, 4),
                "reason": self.reason or None}

    def sentence(self, min_load_factor: float) -> str:
        if self.design is None:
            return f"A running bond is not open to it: {self.reason}."
        halves = f", {self.half_bricks} half bricks closing its runs" if self.half_bricks else ""
        how = f"With a running bond (every other course shifted half a brick{halves})"
        if not self.stands:
            return f"{how} it still falls: build state {self.failing_state} of {self.n_bricks} is the first that falls."
        support = ("" if self.min_support >= MIN_SUPPORT else
                   f"; but a brick rests on only {100 * self.min_support:.0f} % of its footprint, below the "
                   f"{100 * MIN_SUPPORT:.0f} % the design check asks")
        if self.only_just:
            return (f"{how} it stands dry in every build state, but only just: a load factor of at most "
                    f"{self.load_factor:.3f} g, below the {min_load_factor:g} g asked for{support}.")
        return (f"{how} it stands dry in every build state, with a load factor of {self.load_factor:.3f} g across "
                f"its narrowest side (the other directions are checked when it is chosen){support}.")


def running_bond(design: ColumnDesign, model: JointModel, min_load_factor: float = MIN_LOAD_FACTOR,
                 cancelled=None) -> RunningBond | None:
    """``design`` with ``bond="running"`` analysed dry (None when it has a running bond already)."""
    if design.bond == "running":
        return None
    try:
        other = design.replace(bond="running")
    except DesignError as exc:
        return RunningBond(None, False, None, None, False, 0, 0, str(exc))
    column = generate_column(other)
    analysis = StabilityAnalysis(column, model)
    failing = analysis.build_states(cancelled).failing
    halves = int(np.sum(column.lengths_m < column.brick_dims_m[0]))
    support = float(support_shares(column, analysis.pieces)[0].min(initial=1.0))
    if failing is not None:
        return RunningBond(other, False, failing.n_bricks, None, False, halves, len(column), min_support=support)
    # One direction, the one a column usually tips in (a programme a direction: about 1 s at 170
    # bricks); the full margin is the designer's and the variant search's to check.
    which = narrowest_first(column, range(LOAD_DIRECTIONS))[:1]
    load = analysis.load_factor(cancelled, which=which).worst if len(column) else 0.0
    return RunningBond(other, True, None, load, load < min_load_factor, halves, len(column), min_support=support)


@dataclass(frozen=True)
class Remedy:
    """What the analysis says about making ``design`` stand.

    stands : every build state stands dry (under the model's friction).
    load_factor : the complete column's horizontal load factor, fraction of g (None: it does
        not stand); ``only_just``: it stands with a load factor below ``min_load_factor``.
    mortar : the least mortar that makes every build state stand (None when it stands dry).
    limits : the most layers that stand dry at its rotation, the largest rotation at its height.
    running : the same design with a running bond (None: it has one already, or it stands with
        its margin and no remedy is needed).
    model : the joint model used (dry; its friction and density).
    """

    design: ColumnDesign
    model: JointModel
    stands: bool
    n_bricks: int
    failing_state: int | None
    load_factor: float | None
    min_load_factor: float
    mortar: LeastMortar | None
    limits: DryLimits
    time_s: float
    running: RunningBond | None = None

    @property
    def only_just(self) -> bool:
        return self.stands and self.load_factor is not None and self.load_factor < self.min_load_factor

    @property
    def tilt_deg(self) -> float | None:
        return None if self.load_factor is None else float(np.degrees(np.arctan(self.load_factor)))

    def summary(self) -> dict:
        """JSON-ready figures (the ``suggest --json`` object, without its variants)."""
        m, lim = self.mortar, self.limits
        binding = None if m is None or m.mpa is None else m.binding_state
        return {
            "design": self.design.name,
            "stands": self.stands,
            "only_just": self.only_just,
            "load_factor": None if self.load_factor is None else round(self.load_factor, 4),
            "tilt_deg": None if self.tilt_deg is None else round(self.tilt_deg, 2),
            "min_load_factor": self.min_load_factor,
            "friction": self.model.friction,
            "bricks": self.n_bricks,
            "layers": self.design.layers,
            "first_failing_state": self.failing_state,
            "standing_layers": lim.standing_layers,
            "mortar_mpa": None if m is None or m.mpa is None else round(m.mpa, 5),
            "mortar_binding_state": binding,
            "mortar_layers": None if m is None or m.mpa is None else list(m.layers),
            "mortar_area_m2": None if m is None or m.mpa is None else round(m.area_m2, 5),
            "mortar_reason": None if m is None else (m.reason or None),
            "phi_deg": self.design.phi_deg,
            "phi_max_dry_deg": lim.phi_max_dry_deg,
            "phi_limit_found": lim.phi_limit_found,
            "running_bond": None if self.running is None else self.running.summary(),
            "time_s": round(self.time_s, 3),
        }

    def sentences(self) -> list[str]:
        """The verdict and its remedies in plain words, one sentence a line."""
        d, lim, m = self.design, self.limits, self.mortar
        turn = f"{abs(d.phi_deg):g} deg"
        out = []
        if self.stands:
            lf = f"it resists a sideways load of {self.load_factor:.3f} g (a tilt of {self.tilt_deg:.1f} deg)"
            if self.only_just:
                out.append(f"{d.name} stands dry, but only just: {lf}, below the {self.min_load_factor:g} g asked for.")
            else:
                out.append(f"{d.name} stands dry in every build state; {lf}.")
        else:
            out.append(f"{d.name} does not stand dry: it stands up to {lim.standing_layers} course"
                       f"{'' if lim.standing_layers == 1 else 's'} at {turn}; build state {self.failing_state} of "
                       f"{self.n_bricks} is the first that falls.")
        if m is not None:
            if m.mpa is None:
                out.append(f"No mortar makes it stand: {m.reason}.")
            else:
                strongest_weak = min(s for _, _, s, _ in MORTAR_BOND_STRENGTHS_MPA)
                out.append(f"At {d.layers} courses it stands with mortar of {m.mpa:.3g} MPa in the bed joints of "
                           f"{courses_text(m.layers)} ({m.area_m2:.3g} m^2 of joints; build state "
                           f"{m.binding_state} needs the most), {strongest_weak / m.mpa:.0f} times less than a "
                           f"Type N cement-lime mortar's suggested bond strength ({strongest_weak:g} MPa)."
                           if m.mpa < strongest_weak else
                           f"At {d.layers} courses it needs mortar of {m.mpa:.3g} MPa in the bed joints of "
                           f"{courses_text(m.layers)}: more than common mortars' bond strength "
                           f"({strongest_weak:g} MPa for Type N cement-lime): do not rely on mortar.")
        if lim.phi_max_dry_deg is None:
            out.append(f"No rotation makes it stand dry at {d.layers} courses, not even phi = 0.")
        elif not self.stands:
            out.append(f"Dry, it stands at {d.layers} courses with a rotation of at most {lim.phi_max_dry_deg:g} deg "
                       f"per course (now {turn}).")
        elif lim.phi_limit_found:
            out.append(f"It stays standing dry up to a rotation of {lim.phi_max_dry_deg:g} deg per course.")
        else:
            out.append(f"It stays standing dry at every rotation tried, up to {PHI_SEARCH_MAX_DEG:g} deg per course.")
        if self.running is not None:
            out.append(self.running.sentence(self.min_load_factor))
        return out


def make_it_stand(design: ColumnDesign, *, friction: float = 0.6, density_kg_m3: float = 1800.0,
                  min_load_factor: float = MIN_LOAD_FACTOR, cancelled=None) -> Remedy:
    """The verdict of ``design`` dry-stacked with its margin, its least mortar (when it does not
    stand dry) and its dry limits (see :class:`Remedy`)."""
    check_type("design", design, ColumnDesign, "a ColumnDesign, e.g. preset('square')")
    t0 = time.perf_counter()
    model = JointModel(friction=friction, density_kg_m3=density_kg_m3)
    column = generate_column(design)
    analysis = StabilityAnalysis(column, model)
    failing = analysis.build_states(cancelled).failing
    stands = failing is None
    load = analysis.load_factor(cancelled) if stands and len(column) else None
    mortar = None if stands else analysis.least_mortar(cancelled)
    limits = dry_limits(design, model, analysis=analysis, cancelled=cancelled)
    needs_remedy = not stands or (load is not None and load.worst < min_load_factor)
    running = running_bond(design, model, min_load_factor, cancelled) if needs_remedy else None
    return Remedy(design=design, model=model, stands=stands, n_bricks=len(column),
                  failing_state=None if stands else failing.n_bricks,
                  load_factor=None if load is None else load.worst, min_load_factor=float(min_load_factor),
                  mortar=mortar, limits=limits, time_s=time.perf_counter() - t0, running=running)

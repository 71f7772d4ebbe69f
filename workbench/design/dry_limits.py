"""How far a design stands dry-stacked: the most layers at its rotation, and the largest rotation
at its height.

Both come from the build-state sweep of the equilibrium analysis, the verdict itself: a column
of fewer layers is a prefix of the build states of a taller one (every layer is the same layout
turned by phi), so the first dry state that falls gives the most layers that stand. The rotation
limit is searched: the design's own |phi| is known, larger rotations are tried in widening steps
until one falls, and the last interval from standing to falling is halved until it is
:data:`PHI_TOLERANCE_DEG` wide. Both ends are analysed designs: at the limit every build state
stands, :data:`PHI_TOLERANCE_DEG` above it one does not. Rotations between the probes are not
all analysed: on every preset the standing rotations form one interval from 0 (measured in steps
of 0.25 deg to 20 deg, docs/stability.md), which is what the search assumes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from workbench.design.column import generate_column
from workbench.design.spec import ColumnDesign
from workbench.design.stability import JointModel, StabilityAnalysis

#: The rotation limit is found to within this, deg.
PHI_TOLERANCE_DEG = 0.05
#: Rotations tried above a standing design's own, deg: the widening steps stop here, where the
#: designer's slider range (20 deg) is well passed.
PHI_SEARCH_MAX_DEG = 45.0
_FIRST_STEP_DEG = 1.0


@dataclass(frozen=True)
class DryLimits:
    """How far a design stands dry.

    standing_layers : the most layers that stand dry, every build state, at its rotation
        (its own layers when it stands).
    phi_max_dry_deg : the largest |phi| at its height for which every build state stands dry,
        within :data:`PHI_TOLERANCE_DEG` (same sign as the design's phi); None when not even
        phi = 0 stands; :data:`PHI_SEARCH_MAX_DEG` when every rotation tried up to there stands
        (``phi_limit_found`` False).
    phi_limit_found : a rotation PHI_TOLERANCE_DEG above ``phi_max_dry_deg`` was analysed and falls.
    designs_analysed : designs whose build states were swept for the search; time_s: wall time.
    """

    standing_layers: int
    phi_max_dry_deg: float | None
    phi_limit_found: bool
    designs_analysed: int
    time_s: float


def every_state_stands(design: ColumnDesign, model: JointModel, cancelled=None) -> bool:
    """Every build state of ``design``'s column stands under ``model``."""
    return StabilityAnalysis(generate_column(design), model).build_states(cancelled).failing is None


def dry_limits(design: ColumnDesign, model: JointModel | None = None, analysis: StabilityAnalysis | None = None,
               cancelled=None) -> DryLimits:
    """The most layers that stand dry at ``design``'s rotation and the largest rotation that stands
    dry at its height (see the module docstring). ``model``: its friction and density are used,
    dry. ``analysis``: the design's own dry analysis when the caller has one (its sweep is reused)."""
    t0 = time.perf_counter()
    model = JointModel(friction=(model or JointModel()).friction, density_kg_m3=(model or JointModel()).density_kg_m3)
    if analysis is None or not analysis.model.dry:
        analysis = StabilityAnalysis(generate_column(design), model)
    failing = analysis.build_states(cancelled).failing
    column = analysis.column
    standing = design.layers if failing is None else int(column.layer[failing.n_bricks - 1])
    sign = -1.0 if design.phi_deg < 0 else 1.0
    analysed = 0

    def stands(phi: float) -> bool:
        nonlocal analysed
        analysed += 1
        return every_state_stands(design.replace(phi_deg=sign * phi), model, cancelled)

    def limits(phi_max, found):
        return DryLimits(standing, phi_max, found, analysed, time.perf_counter() - t0)

    here = abs(design.phi_deg)
    if failing is not None and here == 0.0:
        return limits(None, False)
    # Widen from the rotation known to stand (the design's own, or 0, assumed and checked last) up
    # to the one known to fall (none, or the design's own): a falling design's limit is usually
    # far below its rotation, and a probe that stands costs a tenth of one that falls.
    lo, known_falls = (here, None) if failing is None else (0.0, here)
    hi, step = None, _FIRST_STEP_DEG
    while hi is None and lo < PHI_SEARCH_MAX_DEG:
        probe = min(lo + step, PHI_SEARCH_MAX_DEG)
        if known_falls is not None and probe >= known_falls:
            hi = known_falls
        elif stands(probe):
            lo, step = probe, 2 * step
        else:
            hi = probe
    if hi is None:
        return limits(PHI_SEARCH_MAX_DEG, False)
    # Halve on a grid of hundredths of a degree, so the limit shown is a rotation analysed.
    lo_c, hi_c = round(lo * 100), round(hi * 100)
    while hi_c - lo_c > round(PHI_TOLERANCE_DEG * 100):
        mid = (lo_c + hi_c) // 2
        if stands(mid / 100):
            lo_c = mid
        else:
            hi_c = mid
    if lo_c == 0 and not stands(0.0):
        return limits(None, False)
    return limits(lo_c / 100 if lo_c != round(here * 100) else here, True)

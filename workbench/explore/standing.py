"""Standing variants near a design: the closest designs, in its family's own parameters, whose
every build state stands dry with the verdict's margin.

In the spirit of Whiting, Ochsendorf and Durand ("Procedural modeling of structurally-sound
masonry buildings", SIGGRAPH Asia 2009), who tune a procedural model's free parameters until it
stands, but by search rather than by gradient: our verdict is a yes or no per build state.

Each free parameter (the rotation, the gap, the brick's size, the bond, the family's own
parameters; the caller pins any) gets a ladder of values on both sides of the design's, 1, 2, 4
and 8 slider steps away within the slider's range (a choice: its other values). A change costs
its distance, the step over the slider's span (a choice: :data:`CHOICE_DISTANCE`), summed over
the parameters changed. Round one tries single changes, nearest first; if it
finds fewer standing variants than asked for, round two combines the single changes that came
closest to standing (the most courses standing), two at a time; round three pulls each change of
every variant found back towards the base, one ladder value at a time, while that still stands.
The search is local, not exhaustive: a nearer standing design can exist that no ladder reaches. Each candidate is the explore
engine's ``geometry`` stage with the full analysis (overlaps, support, every build state, the
load factor): a variant is shown only when its design check passes, margin included. The
candidates are screened in 4 of the 8 load directions (:data:`SCREEN_DIRECTIONS`) and the
nearest that pass are checked in the other 4 before they are shown. On a Dask client the candidates
of a round run on the cluster.

A rotation of 0 is not offered: the column would not be a spiral.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from typing import Any, Callable, Iterable

from workbench.design import ColumnDesign, DesignError
from workbench.design.families import family as find_family
from workbench.design.parameters import SHARED_PARAMETERS, Parameter
from workbench.explore.stages import StageSettings

#: Slider steps of the ladder on each side of a parameter's value.
LADDER_STEPS = (1, 2, 4, 8)
#: What changing a choice (the bond) costs, against a number's step over its slider's span:
#: about as much as turning 4 deg more or less per course.
CHOICE_DISTANCE = 0.1
#: The rotation's ladder: these fractions of the design's (snapped to the slider's step).
PHI_FACTORS = (0.75, 1.25, 0.5, 1.5, 0.25, 2.0, 0.125)
#: Parameters never searched: where the column stands and how it is turned as a whole change
#: nothing about whether it stands; the layers are its height, which the user asked for.
NOT_SEARCHED = ("layers", "base_xy_m", "base_yaw_deg")
#: The single changes of each parameter combined in round two: those nearest to standing (the
#: most courses standing, then the largest load factor).
PAIR_SOURCES_PER_PARAMETER = 2
#: Rounds of pulling the changes of the variants found back towards the base.
REFINE_ROUNDS = 2
#: The load directions a candidate is screened in (every 90 deg of the 8): the margin there is
#: an upper bound of the margin in all 8, so a candidate below it fails; one that passes is
#: shown only once all 8 directions hold (the nearest first, until enough have).
SCREEN_DIRECTIONS = (0, 2, 4, 6)
#: The other four, computed for the candidates shown.
OTHER_DIRECTIONS = (1, 3, 5, 7)


@dataclass(frozen=True)
class StandingVariant:
    """A design near the base whose every build state stands dry with the margin.

    changes : {parameter: (old, new)}; distance : the sum of |new - old| / slider span;
    load_factor : its complete column's horizontal load factor, fraction of g.
    """

    design: ColumnDesign
    changes: dict
    distance: float
    load_factor: float

    def summary(self) -> dict:
        return {"design": self.design.to_dict(), "changes": {k: list(v) for k, v in self.changes.items()},
                "stands": True, "load_factor": round(self.load_factor, 4), "distance": round(self.distance, 4)}


@dataclass(frozen=True)
class Search:
    """The variants found (nearest first), the candidates analysed, the parameters searched."""

    variants: tuple[StandingVariant, ...]
    analysed: int
    searched: tuple[str, ...]


def searchable(design: ColumnDesign, pinned: Iterable[str] = ()) -> tuple[Parameter, ...]:
    """The parameters of ``design`` the search may change: numbers with a slider, not pinned."""
    pinned = set(pinned)
    known = {p.name for p in SHARED_PARAMETERS} | {p.name for p in find_family(design.family).parameters}
    unknown = sorted(pinned - known)
    if unknown:
        raise DesignError(f"pin: {unknown[0]!r} is not a parameter of a {design.family} design; "
                          f"allowed: {', '.join(sorted(known))}")
    params = SHARED_PARAMETERS + find_family(design.family).parameters
    return tuple(p for p in params if (p.kind in ("int", "float") and p.slider is not None
                                       or p.kind == "choice" and ladder(design, p))
                 and p.name not in NOT_SEARCHED and p.name not in pinned)


def _step_distance(p: Parameter, old, new) -> float:
    if p.kind == "choice":
        return CHOICE_DISTANCE
    lo, hi, _ = p.slider
    return abs(new - old) / float(hi - lo)


def ladder(design: ColumnDesign, p: Parameter) -> list[Any]:
    """The values tried for ``p``, nearest first: :data:`LADDER_STEPS` slider steps either side
    (the rotation: :data:`PHI_FACTORS` of it), snapped to the slider's step, within its range
    and the parameter's bounds (rotation 0 left out)."""
    here = getattr(design, p.name)
    if p.kind == "choice":  # the other words the design takes
        return [c for c in p.choices if c != here and _accepts(design, p.name, c)]
    lo, hi, step = p.slider
    if p.name == "phi_deg":  # the rotation in proportion: a smaller turn is the usual remedy
        values = [here * f for f in PHI_FACTORS]
    else:
        values = [here + sign * k * step for k in LADDER_STEPS for sign in (-1, 1)]
    out = []
    for v in values:
        v = int(round(v)) if p.kind == "int" else round(round(float(v) / step) * step, 9)
        if not (lo <= v <= hi) or v == here or v in out or (p.name == "phi_deg" and v == 0):
            continue
        try:
            p.validated(v)
        except DesignError:
            continue
        out.append(v)
    return out


def _accepts(design: ColumnDesign, name: str, value) -> bool:
    try:
        design.replace(**{name: value})
    except DesignError:
        return False
    return True


def _distance(changes: dict, by_name: dict[str, Parameter]) -> float:
    return sum(_step_distance(by_name[k], old, new) for k, (old, new) in changes.items())


def _named(base: ColumnDesign, changes: dict) -> ColumnDesign:
    words = ", ".join(f"{k} {new:g}" if not isinstance(new, str) else f"{k} {new}" for k, (_, new) in changes.items())
    return base.replace(name=f"{base.name} ({words})", **{k: new for k, (_, new) in changes.items()})


def search_standing_variants(design: ColumnDesign, *, pinned: Iterable[str] = (), want: int = 3,
                             settings: StageSettings | None = None, client=None,
                             cancelled: Callable[[], bool] | None = None) -> Search:
    """The ``want`` nearest designs to ``design`` that pass the design check with the full
    analysis (see the module docstring). ``settings``: the check's friction, density, support
    and margin (its stability scope is not read: every candidate gets every build state);
    ``client``: a ``distributed.Client`` to run the
    candidates on (None: in this process); ``cancelled``: checked between candidates."""
    if isinstance(want, bool) or not isinstance(want, int) or want < 1:
        raise DesignError(f"want must be an integer >= 1, got {want!r}")
    settings = settings or StageSettings()
    params = searchable(design, pinned)
    by_name = {p.name: p for p in params}
    tried: set[str] = set()
    analysed = [0]
    found: list[StandingVariant] = []
    closeness: list[tuple[tuple, dict]] = []  # ((courses standing, load factor), changes)

    def enough(distance: float) -> bool:
        """``want`` variants found, all nearer than ``distance``: the rest cannot rank higher."""
        return len(found) >= want and sorted(v.distance for v in found)[want - 1] < distance

    def run(candidates: list[dict]) -> None:
        queued = []
        for changes in sorted(candidates, key=lambda c: _distance(c, by_name)):
            try:
                d = _named(design, changes)
            except DesignError:
                continue  # the family refuses the combination (a loop that no longer closes, ...)
            key = d.replace(name=design.name).to_json()
            if key not in tried:
                tried.add(key)
                queued.append((changes, d))
        # Nearest first; the farther candidates are dropped (on a cluster: cancelled) once
        # enough are found nearer than every one still to come.
        pending = {i: _distance(changes, by_name) for i, (changes, _) in enumerate(queued)}
        if not pending or enough(min(pending.values())):
            return
        outcomes = _outcomes([d.to_json() for _, d in queued], settings, client, cancelled, SCREEN_DIRECTIONS)
        try:
            for i, row in outcomes:
                changes, d = queued[i]
                del pending[i]
                analysed[0] += 1
                if row.get("passed"):
                    found.append(StandingVariant(d, changes, _distance(changes, by_name), float(row["load_factor"])))
                elif row.get("standing_layers") is not None and not row.get("overlaps"):
                    closeness.append(((row["standing_layers"], row.get("load_factor") or 0.0), changes))
                if not pending or enough(min(pending.values())):
                    return
        finally:
            outcomes.close()

    singles = [{p.name: (getattr(design, p.name), v)} for p in params for v in ladder(design, p)]
    run(singles)
    if len(found) < want:
        # The single changes nearest to standing, PAIR_SOURCES_PER_PARAMETER of each parameter,
        # combined across parameters.
        near: dict[str, list[dict]] = {}
        for _, changes in sorted(closeness, key=lambda t: t[0], reverse=True):
            per = near.setdefault(next(iter(changes)), [])
            if len(per) < PAIR_SOURCES_PER_PARAMETER:
                per.append(changes)
        sources = [c for per in near.values() for c in per]
        run([{**a, **b} for a, b in itertools.combinations(sources, 2) if not set(a) & set(b)])
    # Round three: each variant found, each change pulled back towards the base along its
    # ladder (a smaller change that still stands ranks higher).
    for _ in range(REFINE_ROUNDS):
        before = len(found)
        pulled = []
        for v in found:
            for k, (old, new) in v.changes.items():
                if by_name[k].kind == "choice":
                    continue
                for value in ladder(design, by_name[k]):
                    if min(old, new) < value < max(old, new):
                        pulled.append({**v.changes, k: (old, value)})
        run(pulled)
        if len(found) == before:
            break
    # The screened, nearest first, checked in the other four directions until ``want`` hold.
    found.sort(key=lambda v: (v.distance, -v.load_factor))
    shown: list[StandingVariant] = []
    step = want if client is None else max(want, 2 * len(client.nthreads()))
    for start in range(0, len(found), step):
        if len(shown) >= want:
            break
        batch = found[start:start + step]
        outcomes = _outcomes([v.design.to_json() for v in batch], settings, client, cancelled, OTHER_DIRECTIONS)
        shown += [replace(batch[i], load_factor=min(batch[i].load_factor, float(row["load_factor"])))
                  for i, row in outcomes if row.get("passed")]
    shown.sort(key=lambda v: (v.distance, -v.load_factor))
    return Search(tuple(shown[:want]), analysed[0], tuple(by_name))


def standing_outcome(design_json: str, settings: StageSettings, which=None) -> dict:
    """One candidate, as the search needs it: the design check with every build state
    (overlaps, support, the sweep) and, when that passes, the complete column's load factor.
    Keys: ``passed`` (the check with the margin), ``standing_layers`` (None before the sweep),
    ``load_factor`` (None where it falls; where it stands only just, the first direction found
    below the margin), ``overlaps``, and ``reason`` where the design cannot be made. ``which``:
    the load directions to try (None: all; the search screens with :data:`SCREEN_DIRECTIONS`)."""
    from threadpoolctl import threadpool_limits

    from workbench.design import generate_column
    from workbench.design.checks import check_column
    from workbench.design.stability import JointModel, StabilityAnalysis
    from workbench.design.stability.load_factor import narrowest_first

    with threadpool_limits(limits=1):
        try:
            column = generate_column(ColumnDesign.from_json(design_json))
            # The geometry checks alone; the sweep below is the verdict (its last state is the
            # complete column), which stops at the first state that falls.
            report = check_column(column, density_kg_m3=settings.density_kg_m3, min_support=settings.min_support,
                                  stability="screen")
        except (DesignError, MemoryError) as exc:
            return {"passed": False, "standing_layers": None, "load_factor": None, "reason": str(exc)}
        out = {"passed": False, "standing_layers": None, "load_factor": None, "overlaps": len(report.overlaps)}
        if report.overlaps or len(report.low_support_bricks) or len(report.floating_bricks):
            return out
        analysis = StabilityAnalysis(column, JointModel(friction=settings.friction, density_kg_m3=settings.density_kg_m3))
        failing = analysis.build_states().failing
        out["standing_layers"] = design_layers(column) if failing is None else int(column.layer[failing.n_bricks - 1])
        if failing is None:
            if which is not None:
                which = narrowest_first(column, which)
            factor = analysis.load_factor(stop_below=settings.min_load_factor, which=which)
            out["load_factor"] = None if factor is None else factor.worst
            out["passed"] = factor is not None and factor.worst >= settings.min_load_factor
        return out


def design_layers(column) -> int:
    return int(column.layer.max()) + 1 if len(column) else 0


def _outcomes(design_jsons: list[str], settings: StageSettings, client, cancelled, which=None):
    """(index, outcome) of ``design_jsons`` as they finish: in this process in order, or on
    ``client`` (closing the generator cancels the tasks not yet finished)."""
    if client is None:
        for i, text in enumerate(design_jsons):
            if cancelled is not None and cancelled():
                from workbench.design.stability import AnalysisCancelled

                raise AnalysisCancelled()
            yield i, standing_outcome(text, settings, which)
        return
    from workbench.explore.engine import map_unordered

    for i, row, error in map_unordered(client, standing_outcome, design_jsons, settings=settings, which=which):
        yield i, row if error is None else {"passed": False, "standing_layers": None, "load_factor": None,
                                            "reason": f"{type(error).__name__}: {error}"}

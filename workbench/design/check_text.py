"""The design check's report in words: the failure lines and the text of :func:`format_report`
(what ``str(report)`` and ``workbench check`` print). Brick ids are build-order indices."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from workbench.design.stability import LOAD_DIRECTIONS

if TYPE_CHECKING:
    from workbench.design.checks import CheckReport

#: Failures of one kind listed one by one before the rest are counted.
LISTED_FAILURES = 20


def _brick(report: CheckReport, b: int) -> str:
    return f"brick {b} (layer {report.layer_of[b]}, index {report.index_of[b]})"


def _joint_text(report: CheckReport, j, weight_n: float) -> str:
    below = "the ground" if j.lower < 0 else f"brick {j.lower}"
    return f"{_brick(report, j.upper)} on {below}: {j.tension_n:.1f} N ({j.tension_n / weight_n:.2f} brick weights)"


def _listed(items, describe, rest) -> list[str]:
    """One line per item up to LISTED_FAILURES, then one line counting the rest."""
    lines = [describe(x) for x in items[:LISTED_FAILURES]]
    if len(items) > LISTED_FAILURES:
        lines.append(rest(len(items) - LISTED_FAILURES))
    return lines


def failure_lines(r: CheckReport) -> list[str]:
    """Every failure of ``r`` as one line each (the report data, put in words)."""
    out = _listed(r.overlaps, lambda o: f"overlap: bricks {o.brick_a} and {o.brick_b} in layer {o.layer} overlap "
                  f"by {1e3 * o.depth_m:.2f} mm", lambda k: f"overlap: {k} more overlapping pairs")
    out += _listed(r.low_support_bricks, lambda b: f"support: {_brick(r, b)} rests {100 * r.support_share[b]:.1f} % "
                   f"of its footprint on layer {r.layer_of[b] - 1} (required {100 * r.min_support_required:.0f} %)",
                   lambda k: f"support: {k} more bricks below the required support")
    out += _listed(r.floating_bricks, lambda b: f"stability: {_brick(r, b)} has nothing under it",
                   lambda k: f"stability: {k} more bricks with nothing under them")
    eq = r.equilibrium
    if eq is None:
        # The screen is a necessary condition: where it fails, the column falls.
        screen = "stability (centre-of-mass screen)"
        leaning = [b for b in r.unstable_bricks if b not in set(r.floating_bricks)]
        out += _listed(leaning, lambda b: f"{screen}: {_brick(r, b)} has its centre {-1e3 * r.brick_margin_m[b]:.1f} mm "
                       f"outside its contact with layer {r.layer_of[b] - 1}",
                       lambda k: f"{screen}: {k} more bricks unstable as placed")
        out += _listed(r.unstable_interfaces, lambda k: f"{screen}: after brick {r.interface_worst_brick[k]} is placed, "
                       f"the centre of mass of layers >= {k} lies {-1e3 * r.interface_margin_m[k]:.1f} mm outside "
                       f"their contact with {'the ground' if k == 0 else f'layer {k - 1}'}",
                       lambda k: f"{screen}: {k} more interfaces")
        if r.n_bricks and not r.screen_failed:
            out.append(f"stability: not verified ({r.scope_reason}); the centre-of-mass screen passes, which is "
                       "necessary but not sufficient")
        return out
    w = eq.brick_weight_n
    if eq.first_failing_state is not None and not len(r.floating_bricks):
        b = eq.failing_brick
        where = "; ".join(_joint_text(r, j, w) for j in eq.failing_joints[:3])
        out.append(f"stability: build state {eq.first_failing_state} (placing {_brick(r, b)}) is not in equilibrium: "
                   f"it needs {eq.failing_tension_n:.1f} N ({eq.failing_tension_n / w:.2f} brick weights) of tension"
                   + (f", most at {where}" if where else ""))
    if r.only_just:
        out.append(f"stability: stands, but only just: the complete column's horizontal load factor is "
                   f"{eq.load_factor:.3f} g (it topples if tilted {eq.tilt_deg:.1f} deg), below the "
                   f"{r.min_load_factor:g} g asked for; the slightest push or tilt could bring it down")
    if not eq.stands and not len(r.floating_bricks):
        where = "; ".join(_joint_text(r, j, w) for j in eq.joints[:3])
        out.append(f"stability: the complete column is not in equilibrium ({eq.model.describe()}): it needs "
                   f"{eq.tension_n:.1f} N ({eq.tension_brick_weights:.1f} brick weights) of tension in "
                   f"{len(eq.joints)} joints, most at {where}")
    return out


def _stability_lines(r: CheckReport) -> list[str]:
    eq = r.equilibrium
    screen = (f"  screen            centre-of-mass rule (not a verdict): margin {1e3 * r.com_screen_margin_m:.1f} mm "
              f"(bricks as placed {1e3 * r.brick_margin_m.min():.1f} mm, structure above each interface "
              f"{1e3 * r.interface_margin_m.min():.1f} mm)")
    if eq is None:
        verdict = "FALLS (the screen fails)" if r.screen_failed else "NOT VERIFIED"
        return [f"  stability         {verdict}: equilibrium not analysed ({r.scope_reason})", screen]
    w = eq.brick_weight_n
    verdict = "STANDS, BUT ONLY JUST" if r.only_just else "STANDS" if eq.verdict else "DOES NOT STAND"
    lines = [f"  stability         {verdict} "
             f"({'mortar' if not eq.model.dry else 'dry-stacked'}); model: {eq.model.describe()}"]
    if eq.swept:
        # of the states that stand (the failing one, if any, is its programme's too)
        by_programme = eq.states_checked - eq.states_by_load_paths - (eq.first_failing_state is not None)
        proofs = (f"{eq.states_by_load_paths} by their load paths"
                  + (f", {by_programme} by their programme" if by_programme else ""))
        if eq.first_failing_state is None:
            lines.append(f"  build states      all {eq.states_checked} stand, in build order ({proofs})")
        else:
            lines.append(f"  build states      {eq.states_checked - 1} stand ({proofs}); state {eq.first_failing_state} "
                         f"(placing {_brick(r, eq.failing_brick)}) does not: the design stands up to "
                         f"{eq.standing_layers} complete layers")
    else:
        lines.append(f"  build states      not checked ({r.scope_reason})")
    lines.append(f"  complete column   {'in equilibrium' if eq.stands else 'not in equilibrium'}"
                 + ("" if eq.stands else f": {eq.proof}" if not np.isfinite(eq.tension_n) else
                    f": needs {eq.tension_n:.1f} N ({eq.tension_brick_weights:.1f} brick "
                    f"weights of {w:.2f} N) of tension in {len(eq.joints)} joints")
                 + (f"; mortar carries tension in {len(eq.joints)} joints" if eq.stands and eq.joints else ""))
    for j in eq.joints[:5]:
        lines.append(f"    tension         {_joint_text(r, j, w)}")
    if eq.load_factor is not None:
        lines.append(f"  stability margin  horizontal load factor {eq.load_factor:.3f} g (worst of "
                     f"{LOAD_DIRECTIONS} directions, at {eq.load_direction_deg:.0f} deg), tilt at failure {eq.tilt_deg:.1f} deg"
                     f" ({'below' if r.only_just else 'at least'} the {r.min_load_factor:g} g asked for)")
    elif eq.stands:
        lines.append(f"  stability margin  load factor not computed ({r.scope_reason})")
    t = eq.timings_s
    lines.append(f"  analysis          programmes of up to {eq.sizes['friction'][0]} rows x {eq.sizes['friction'][1]} "
                 f"columns (friction) and {eq.sizes['vertical_forces'][0]} x {eq.sizes['vertical_forces'][1]} "
                 f"(vertical forces); " + ", ".join(f"{k.replace('_', ' ')} {v:.2f} s" for k, v in t.items()))
    lines.append(screen)
    return lines


def format_report(r: CheckReport) -> str:
    """The report as text: headline, one line per figure, then every failure."""
    lo, hi = np.asarray(r.bbox_min_m), np.asarray(r.bbox_max_m)
    size = hi - lo
    per_layer = sorted(set(r.bricks_per_layer))
    # Not verified, and nothing else wrong: say so rather than "failed".
    status = "PASSED" if r.passed else ("NOT VERIFIED" if r.stands is None and len(r.failures) == 1 else "FAILED")
    lines = [
        f"design check: {status}",
        f"  bricks            {r.n_bricks} in {r.n_layers} layers ({', '.join(map(str, per_layer)) or 0} per layer)",
        *(["  brick sizes       " + ", ".join(f"{n} of {' x '.join(f'{1e3 * v:g}' for v in dims)} mm"
                                              for dims, n in r.brick_sizes)] if len(r.brick_sizes) > 1 else []),
        f"  overlaps          {len(r.overlaps)}",
        f"  min support       {100 * r.min_support:.1f} % of a footprint (required {100 * r.min_support_required:.0f} %)",
    ]
    if r.n_bricks:
        lines += _stability_lines(r)
    lines += [
        "  joints            " + (
            f"{len(r.touching_pairs)} neighbour pairs touch with no gap (brick tolerances need one)"
            if r.touching_pairs else (f"smallest gap between neighbours {1e3 * r.min_joint_gap_m:.1f} mm"
                                      if np.isfinite(r.min_joint_gap_m) else "no neighbours in a layer")),
        f"  footprint         {r.footprint_area_m2:.4f} m^2 on the ground; plan {size[0]:.3f} x {size[1]:.3f} m",
        f"  height            {r.height_m:.3f} m",
        f"  bounding box      [{lo[0]:.3f}, {lo[1]:.3f}, {lo[2]:.3f}] to [{hi[0]:.3f}, {hi[1]:.3f}, {hi[2]:.3f}] m",
        f"  mass              {r.mass_kg:.1f} kg at {r.density_kg_m3:g} kg/m^3",
    ]
    lines += [f"  FAIL {f}" for f in r.failures]
    return "\n".join(lines)

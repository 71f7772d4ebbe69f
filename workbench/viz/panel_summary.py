"""The designer's check summary (HTML) and the stability colours of its 3D view."""

from __future__ import annotations

import html

import numpy as np

from workbench.viz.scene import FLAGGED_RGB

#: Colours of the stability view (RGB in [0, 1]). Where it shows anything, the bricks without a
#: finding turn light grey, so that the findings stand out: the brick whose placement is the
#: first build state that falls, in magenta; bricks that overlap, lack support or rest on
#: nothing, in red; joints that carry tension, and the bricks resting on them, on a ramp from
#: light to dark blue by the tension.
PLAIN_RGB = (0.82, 0.82, 0.80)
FAILING_RGB = (0.85, 0.0, 0.85)
TENSION_LOW_RGB = (0.62, 0.79, 0.95)
TENSION_HIGH_RGB = (0.03, 0.19, 0.52)


def _stability_rows(report, pending: bool, column_verdict=None) -> list[tuple[str, str]]:
    eq = report.equilibrium
    if pending:
        if column_verdict is None:
            return [("stability", "analysing…")]
        stands, proof = column_verdict
        return [("stability", f"complete column {'stands' if stands else 'DOES NOT STAND'} dry ({proof}); "
                              "build states analysing…")]
    if eq is None:
        if report.n_bricks == 0:
            return []
        return [("stability", f"not analysed: {html.escape(report.scope_reason)}; the centre-of-mass screen "
                              "is not a verdict")]
    w = eq.brick_weight_n
    verdict = ("stands" if eq.verdict else "DOES NOT STAND") + (" dry" if eq.model.dry else " with mortar")
    rows = [("stability", verdict + (", but only just" if report.only_just else ""))]
    if eq.swept:
        rows.append(("stands up to", f"{eq.standing_layers} layers" + (
            "" if eq.first_failing_state is None else
            f" (falls placing brick {eq.failing_brick}, layer {eq.failing_layer})")))
    if eq.joints:
        rows.append(("tension needed" if not eq.stands else "mortar in use",
                     f"{eq.tension_n if not eq.stands else sum(j.tension_n for j in eq.joints):.0f} N in "
                     f"{len(eq.joints)} joints (brick weight {w:.2f} N)"))
    if eq.load_factor is not None:
        meaning = (f"below the {report.min_load_factor:g} g asked for: the slightest push or tilt could bring it down"
                   if report.only_just else f"it resists a sideways push of {eq.load_factor:.2f} of its weight")
        rows.append(("load factor", f"{eq.load_factor:.3f} g, tilt {eq.tilt_deg:.1f}° ({meaning})"))
    return rows


def plan_size_m(summary) -> tuple[float, float]:
    """(x, y) extent of the column in plan, metres, from a check summary's bounding box."""
    (x0, y0, _), (x1, y1, _) = summary["bbox_m"]
    return x1 - x0, y1 - y0


def dimensions_html(report) -> str:
    """The column's size under the view: height, plan outline, bricks, mass."""
    s = report.summary()
    x, y = plan_size_m(s)
    return (f"<div class='wb-dimensions' style='color:#444'>height <b>{s['height_m']:.3f} m</b> · plan "
            f"<b>{x:.3f} × {y:.3f} m</b> · {s['bricks']} bricks{half_bricks_words(s)} in {s['layers']} courses · {s['mass_kg']:.1f} kg</div>")


def half_bricks_words(summary: dict) -> str:
    """" (32 half bricks, 47.5 mm)" after a brick count, or "" for bricks of one size."""
    sizes = summary.get("brick_sizes", [])
    shorter = ", ".join(f"{s['count']} half bricks, {1e3 * s['dims_m'][0]:g} mm" for s in sizes[1:])
    return f" ({shorter})" if shorter else ""


def summary_html(report, elapsed_s: float | None = None, pending: bool = False, column_verdict=None) -> str:
    """The check summary; ``pending``: the equilibrium analysis has not landed yet, though the
    complete column's ``column_verdict`` (stands, what decided) may have."""
    s = report.summary()
    # While the analysis runs, the screen's "not verified" line is not a failure yet.
    failures = [f for f in report.failures if not (pending and f.startswith("stability: not verified"))]
    if pending and column_verdict is not None and not column_verdict[0]:
        failures.append(f"stability: the complete column is not in equilibrium dry ({column_verdict[1]})")
    ok = not failures if pending else s["passed"]
    colour = "#1a7f37" if ok else "#c62828"
    rows = [
        ("bricks", f"{s['bricks']} in {s['layers']} layers{half_bricks_words(s)}"),
        ("overlaps", str(s["overlaps"])),
        ("min support", f"{100 * s['min_support']:.1f} %"),
        *_stability_rows(report, pending, column_verdict),
        ("screen margin", f"{s['com_screen_margin_mm']:.1f} mm (centre-of-mass rule)"),
        ("joints", f"{s['touching_pairs']} pairs touch, no gap" if s["touching_pairs"] else
         ("no neighbours" if s["min_joint_gap_mm"] is None else f"gap ≥ {s['min_joint_gap_mm']:.1f} mm")),
        ("on the ground", f"{s['footprint_area_m2']:.4f} m² (the first course's bricks)"),
        ("plan", "{:.3f} × {:.3f} m (outline of every course)".format(*plan_size_m(s))),
        ("height", f"{s['height_m']:.3f} m"),
        ("mass", f"{s['mass_kg']:.1f} kg"),
    ]
    body = "".join(f"<tr><td style='padding-right:1em'>{k}</td><td><b>{val}</b></td></tr>" for k, val in rows)
    fails = "".join(f"<li>{html.escape(f)}</li>" for f in failures[:8])
    more = f"<li>… {len(failures) - 8} more</li>" if len(failures) > 8 else ""
    timing = f"<div style='color:#777;font-size:85%'>updated in {1e3 * elapsed_s:.0f} ms</div>" if elapsed_s else ""
    status = ("passed" if ok else "FAILED") + (" so far; build states analysing…" if pending and ok else "")
    return (
        f"<div class='wb-summary'><div style='color:{colour};font-weight:bold'>design check: "
        f"{status}</div><table>{body}</table>"
        + (f"<ul style='color:#c62828;margin:0.3em 0'>{fails}{more}</ul>" if fails else "")
        + timing + "</div>"
    )


def tension_rgb(tension_n, most_n: float) -> np.ndarray:
    """(k, 3) float RGB of tensions ``tension_n`` (k,) N on the ramp up to ``most_n``."""
    f = np.clip(np.asarray(tension_n, float) / max(most_n, 1e-12), 0.0, 1.0)[:, None]
    return (1 - f) * np.array(TENSION_LOW_RGB) + f * np.array(TENSION_HIGH_RGB)


def stability_colours(column, report):
    """(N, 3) float RGB per brick, or None to keep the layer ramp (nothing to show): see the
    colours above; a brick's tension is that of its bed joints (the joints under it)."""
    eq = report.equilibrium
    flagged = report.flagged_bricks
    if (eq is None or not len(eq.joints)) and not len(flagged):
        return None
    rgb = np.tile(np.array(PLAIN_RGB), (len(column), 1))
    if eq is not None and len(eq.joints):
        t = np.asarray(eq.brick_tension_n, float)
        need = t > 0
        rgb[need] = tension_rgb(t[need], t.max())
    rgb[flagged] = FLAGGED_RGB
    if eq is not None and eq.failing_brick is not None:
        rgb[eq.failing_brick] = FAILING_RGB
    return rgb


def tension_joints_xy(column, report):
    """The joints that carry tension, where they are: a list of (polygon (k, 2) float metres
    world frame, z of the joint plane in metres, tension N), from the analysis' joints."""
    from workbench.design.stability.contacts import GROUND, contact_pieces

    eq = report.equilibrium
    if eq is None or not len(eq.joints):
        return []
    pieces = contact_pieces(column)
    where = {(int(u), int(lo)): i for i, (u, lo) in enumerate(zip(pieces.upper, pieces.lower))}
    h = float(column.brick_dims_m[2])
    out = []
    for j in eq.joints:
        z = float(column.positions_m[j.upper, 2]) - h / 2
        if j.lower == GROUND:
            out.append((pieces.footprints_xy[j.upper], z, j.tension_n))
        elif (j.upper, j.lower) in where:
            i = where[(j.upper, j.lower)]
            out.append((pieces.vertices_xy_m[i, :pieces.count[i]], z, j.tension_n))
    return out


def _swatch(rgb) -> str:
    r, g, b = (int(round(255 * c)) for c in rgb)
    return f"<span style='display:inline-block;width:14px;height:14px;background:rgb({r},{g},{b});" \
           "vertical-align:middle;border:1px solid #999;margin-right:4px'></span>"


def _ramp(rgbs, width_px: int = 90) -> str:
    stops = ", ".join(f"rgb{tuple(int(round(255 * c)) for c in rgb)}" for rgb in rgbs)
    return (f"<span style='display:inline-block;width:{width_px}px;height:12px;vertical-align:middle;"
            f"border:1px solid #999;background:linear-gradient(to right, {stops})'></span>")


def legend_html(column, report) -> str:
    """The legend of every colour the 3D view uses, with units: the course ramp when there is
    nothing to show of the stability, else the colours of its verdict."""
    if stability_colours(column, report) is None:
        from workbench.io.brick_geometry import layer_colors_rgba

        top = max(column.n_layers, 1)
        ends = layer_colors_rgba(np.array([0, top - 1]), top)[:, :3] / 255.0
        return ("<div class='wb-legend' style='font-size:90%;line-height:1.6'><b>colours</b><br>"
                f"the bricks by course: course 1 (bottom) {_ramp(ends)} course {top} (top)</div>")
    eq = report.equilibrium
    items = []
    if eq is not None and eq.failing_brick is not None:
        items.append(f"{_swatch(FAILING_RGB)}the brick whose placement falls first (build state "
                     f"{eq.first_failing_state}: brick {eq.failing_brick}, course {eq.failing_layer + 1})")
    flagged = set(map(int, report.flagged_bricks)) - ({eq.failing_brick} if eq is not None else set())
    if flagged:
        items.append(f"{_swatch(FLAGGED_RGB)}{len(flagged)} brick{'s' if len(flagged) > 1 else ''} that overlap, "
                     "lack support or rest on nothing")
    if eq is not None and len(eq.joints):
        most = float(np.max(eq.brick_tension_n))
        ramp = _ramp((TENSION_LOW_RGB, TENSION_HIGH_RGB))
        what = "tension the mortar carries" if eq.stands else "tension needed"
        items.append(f"{what} in the bed joint under a brick (and the joint drawn there): 0 N {ramp} "
                     f"{most:.0f} N ({len(eq.joints)} joints; a brick weighs {eq.brick_weight_n:.2f} N)")
    items.append(f"{_swatch(PLAIN_RGB)}every other brick")
    return ("<div class='wb-legend' style='font-size:90%;line-height:1.6'><b>colours</b><br>"
            + "<br>".join(items) + "</div>")


def view_error_html(reason: str) -> str:
    """The 3D view could not be drawn (``reason``), though the design, its checks and its
    analysis are current: not an input refused, so not :func:`error_html`'s "not applied"."""
    return (
        "<div class='wb-error' style='color:#c62828'><b>The 3D view could not be updated:</b> "
        f"{html.escape(reason)}.<br><span style='color:#777'>The design, its checks and its analysis are up to "
        "date; run the designer's cell again for a new view.</span></div>"
    )


def error_html(message: str) -> str:
    return (
        "<div class='wb-error' style='color:#c62828'><b>Not applied:</b> "
        f"{html.escape(message)}<br><span style='color:#777'>The preview shows the last valid design.</span></div>"
    )

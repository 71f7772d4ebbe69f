"""The designer's check summary (HTML) and the stability colours of its 3D view."""

from __future__ import annotations

import html

import numpy as np

#: Colours of the stability view (RGB in [0, 1]): the brick whose placement falls; the ends of
#: the ramp of bricks whose bottom joints need tension (least to most).
FAILING_RGB = (0.86, 0.08, 0.08)
TENSION_LOW_RGB = (1.0, 0.85, 0.2)
TENSION_HIGH_RGB = (0.85, 0.25, 0.05)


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
        return [("stability", "not analysed (too many bricks): centre-of-mass screen only, not a verdict")]
    w = eq.brick_weight_n
    rows = [("stability", ("stands" if eq.verdict else "DOES NOT STAND") + (" dry" if eq.model.dry else " with mortar"))]
    if eq.swept:
        rows.append(("stands up to", f"{eq.standing_layers} layers" + (
            "" if eq.first_failing_state is None else
            f" (falls placing brick {eq.failing_brick}, layer {eq.failing_layer})")))
    if eq.joints:
        rows.append(("tension needed" if not eq.stands else "mortar in use",
                     f"{eq.tension_n if not eq.stands else sum(j.tension_n for j in eq.joints):.0f} N in "
                     f"{len(eq.joints)} joints (brick weight {w:.2f} N)"))
    if eq.load_factor is not None:
        rows.append(("load factor", f"{eq.load_factor:.3f} g, tilt {eq.tilt_deg:.1f}°"))
    return rows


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
        ("bricks", f"{s['bricks']} in {s['layers']} layers"),
        ("overlaps", str(s["overlaps"])),
        ("min support", f"{100 * s['min_support']:.1f} %"),
        *_stability_rows(report, pending, column_verdict),
        ("screen margin", f"{s['com_screen_margin_mm']:.1f} mm (centre-of-mass rule)"),
        ("joints", f"{s['touching_pairs']} pairs touch, no gap" if s["touching_pairs"] else
         ("no neighbours" if s["min_joint_gap_mm"] is None else f"gap ≥ {s['min_joint_gap_mm']:.1f} mm")),
        ("footprint", f"{s['footprint_area_m2']:.4f} m²"),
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


def stability_colours(column, report):
    """(N, 3) float RGB per brick, or None to keep the layer ramp: bricks whose bottom joints
    need tension on a yellow-to-red ramp (by tension), the brick whose placement falls first and
    the bricks failing support or overlapping in red."""
    from workbench.io.brick_geometry import layer_colors_rgba

    eq = report.equilibrium
    flagged = report.flagged_bricks
    if (eq is None or not len(eq.joints)) and not len(flagged):
        return None
    rgb = layer_colors_rgba(column.layer, column.n_layers)[:, :3].astype(float) / 255.0
    if eq is not None and len(eq.joints):
        t = np.asarray(eq.brick_tension_n, float)
        need = t > 0
        f = (t[need] / t.max())[:, None]
        rgb[need] = (1 - f) * np.array(TENSION_LOW_RGB) + f * np.array(TENSION_HIGH_RGB)
    rgb[flagged] = FAILING_RGB
    return rgb


def error_html(message: str) -> str:
    return (
        "<div class='wb-error' style='color:#c62828'><b>Not applied:</b> "
        f"{html.escape(message)}<br><span style='color:#777'>The preview shows the last valid design.</span></div>"
    )

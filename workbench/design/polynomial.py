"""Closed polynomial curves: bricks laid as chords along the loop formed by f and -f.

The designer gives f on [a, b] with f(a) = f(b) = 0. The loop runs along one branch from a to b
and back along the other (counter-clockwise). Each brick is a chord of length l with its centre
on the chord midpoint; the gap to the next brick (a chord distance) is the paper's
``m = w*sin((pi - theta)/2) + kappa`` with theta the angle between the two bricks (pi when
collinear). The bricks are laid greedily from the tip at x = a; whatever loop length is left over
is spread evenly over all the gaps so the loop closes with every gap meeting its rule.

The marching runs on plain Python floats over a dense polyline: for a dozen bricks per layer
that is several times faster than numpy scalar arithmetic.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass

import numpy as np

from workbench.design.errors import DesignError
from workbench.design.families import Family
from workbench.design.geometry import wrap_half_turn_rad
from workbench.design.parameters import MAX_MARGIN_M, Parameter

SAMPLES_PER_BRANCH = 512
MAX_COEFFICIENTS = 16
MAX_DOMAIN_M = 100.0
#: Bricks in one layer: the layout marches brick by brick in Python (about 0.4 ms a brick), so
#: 10,000 bricks take a few seconds; the count is bounded from the loop's length before laying any.
MAX_POLYNOMIAL_BRICKS_PER_LAYER = 10_000


def _tolerance(coefficients, domain) -> float:
    span = max(abs(domain[0]), abs(domain[1]), 1.0)
    return 1e-9 * sum(abs(c) * span**i for i, c in enumerate(coefficients)) + 1e-12


def validate_polynomial(coefficients, domain) -> None:
    """Raise DesignError unless f and -f on [a, b] form a simple closed loop."""

    a, b = domain
    f = np.polynomial.Polynomial(coefficients)
    with np.errstate(over="ignore", invalid="ignore"):  # overflow is reported below, in words
        samples = f(np.linspace(a, b, 2049))
        tol = _tolerance(coefficients, domain)
    if not (np.all(np.isfinite(samples)) and math.isfinite(tol)):
        raise DesignError(
            "coefficients: f overflows on the domain (its values pass the largest floating-point "
            "number, about 1.8e308), so no loop can be laid; scale the coefficients down"
        )
    for name, x in (("a", a), ("b", b)):
        if abs(f(x)) > tol:
            raise DesignError(
                f"coefficients and domain: f({name}) = f({x:g}) = {f(x):.6g} must be 0 so that f and -f "
                "meet and close the loop (choose a domain between two roots of f)"
            )
    y = samples[1:-1]
    if np.all(np.abs(y) <= tol):
        raise DesignError("coefficients: f is zero on the whole domain, so the loop encloses nothing")
    if y.min() < -tol and y.max() > tol:
        raise DesignError(
            "coefficients and domain: f changes sign inside (a, b), so f and -f cross and the loop "
            "self-intersects; choose a domain between two consecutive roots of f"
        )


@dataclass(frozen=True)
class PolynomialLayout:
    """One layer on a polynomial loop.

    centres_xy : (n, 2) float, metres, layer frame. yaw_rad : (n,) float.
    extra_gap_m : leftover loop length added to every gap so the loop closes.
    closing_leftover_m : what is left of the closing gap beyond its rule (0 to about 20 um; a
        brick sliding over a tip of the loop makes the leftover jump, so it cannot always be 0).
    loop_length_m : arc length of the loop.
    """

    centres_xy: np.ndarray
    yaw_rad: np.ndarray
    extra_gap_m: float
    closing_leftover_m: float
    loop_length_m: float


def loop_length_m(coefficients, domain) -> float:
    """Length of the polyline the bricks are laid on (both branches), metres; inf if it overflows."""
    with np.errstate(over="ignore", invalid="ignore"):
        return float(_Loop(coefficients, domain).length)


class _Loop:
    """Arc-length parameterised closed polyline, evaluated on Python floats."""

    def __init__(self, coefficients, domain):
        a, b = domain
        f = np.polynomial.Polynomial(coefficients)
        x = np.linspace(a, b, SAMPLES_PER_BRANCH + 1)
        y = f(x)
        sign = -1.0 if np.mean(y) > 0 else 1.0  # walk the lower branch first: counter-clockwise
        xs = np.concatenate([x, x[::-1][1:]])
        ys = np.concatenate([sign * y, -sign * y[::-1][1:]])
        seg = np.hypot(np.diff(xs), np.diff(ys))
        self.x, self.y = xs.tolist(), ys.tolist()
        self.s = np.concatenate([[0.0], np.cumsum(seg)]).tolist()
        self.ux = (np.diff(xs) / seg).tolist()
        self.uy = (np.diff(ys) / seg).tolist()
        self.length = self.s[-1]
        self.step = self.length / len(self.ux)

    def point(self, s: float) -> tuple[float, float, int]:
        s %= self.length
        i = min(bisect_right(self.s, s) - 1, len(self.ux) - 1)
        t = s - self.s[i]
        return self.x[i] + t * self.ux[i], self.y[i] + t * self.uy[i], i

    def chord(self, s0: float, d: float, x0: float, y0: float, what: str = "brick") -> tuple[float, float, float]:
        """(s, x, y): the first arc parameter s > s0 whose point (x, y) lies at straight-line
        distance d from (x0, y0) = point(s0). ``what`` ("brick" or "gap") says which parameter
        to blame when there is none."""
        xs, ys, ss, ux, uy, total = self.x, self.y, self.s, self.ux, self.uy, self.length
        last = len(ux) - 1
        # A chord is never longer than its arc, so s0 + d is at or short of the first crossing.
        # Approach it from below (Newton with short steps, or the deficit along the arc where
        # the chord shrinks past a tip), then safeguarded Newton in the bracket once passed.
        lo, hi = s0 + d, None
        s = lo
        for _ in range(200):
            sm = s % total
            i = bisect_right(ss, sm) - 1
            if i > last:
                i = last
            t = sm - ss[i]
            dx, dy = xs[i] + t * ux[i] - x0, ys[i] + t * uy[i] - y0
            dist = math.hypot(dx, dy)
            f = dist - d
            if -1e-12 < f < 1e-12:
                return s, dx + x0, dy + y0
            if f < 0:
                lo = s
            else:
                hi = s
            slope = (ux[i] * dx + uy[i] * dy) / dist if dist > 0 else 0.0
            cand = s - f / slope if slope > 1e-3 else None
            if hi is None:
                # At least one polyline segment: an overshoot is caught by the bracket.
                s = cand if cand is not None and lo < cand <= lo + 0.25 * d else lo + max(-f, self.step)
            else:
                s = cand if cand is not None and lo < cand < hi else 0.5 * (lo + hi)
                if hi - lo < 1e-13:
                    return (s, *self.point(s)[:2])
            if s - s0 > total:
                break

        if what == "gap":
            raise DesignError(
                f"kappa_m: the gap between two bricks ({d:g} m, kappa_m plus the allowance for the "
                f"turn between them) does not fit the polynomial loop (length {self.length:.4g} m); "
                "lower kappa_m or widen the domain"
            )
        raise DesignError(
            f"brick_length_m: no chord of {d:g} m fits the polynomial loop (length {self.length:.4g} m)"
        )


def _next_brick(loop: _Loop, e0, p0, d0, l, gap, total=None):
    """(start, end, end point, direction) of the brick after the one ending at arc e0.

    p0 = point(e0), d0 the previous brick's direction. The gap rule depends on the next brick's
    direction, which depends on where it starts: a fixed point s1 = F(s1),
    F(s) = chord(e0, gap(d0, d1(s))). Iterating F from the collinear guess contracts
    (about 20x a step) onto the nearest root; a spurious root across a thin loop (a brick laid
    backwards on the other branch) is never reached. Aitken's extrapolation of three iterates
    saves most of the steps. ``total``: the arc where the layout ends (its start + the loop's
    length; the loop's length when None).
    """
    total = loop.length if total is None else total

    def brick_from(s1, x1, y1):
        e1, xe, ye = loop.chord(s1, l, x1, y1)
        return s1, e1, (xe, ye), ((xe - x1) / l, (ye - y1) / l)

    def F(prev_dir):
        s1, x1, y1 = loop.chord(e0, gap(d0, prev_dir), *p0, what="gap")
        if s1 >= total:
            return s1, 0.0, p0, d0
        return brick_from(s1, x1, y1)

    history = []
    cur = F(d0)
    for _ in range(40):
        if cur[0] >= total:
            return cur
        nxt = F(cur[3])
        if abs(nxt[0] - cur[0]) < 1e-10 or nxt[0] >= total:
            return nxt
        history.append(cur[0])
        cur = nxt
        if len(history) == 2:
            s_a, s_b, s_c = history[0], history[1], cur[0]
            denom = (s_c - s_b) - (s_b - s_a)
            if denom != 0:
                s_x = s_c - (s_c - s_b) ** 2 / denom
                if abs(s_x - s_c) <= 2 * abs(s_c - s_b) and s_x > e0:
                    cur = brick_from(s_x, *loop.point(s_x)[:2])
            history.clear()
    return cur


def _layout(loop: _Loop, l, w, kappa, delta, count=None, start=0.0):
    """Lay bricks from arc ``start`` with every gap = rule + delta.

    Returns (starts, ends, closing_residual_m): the residual is the closing gap minus its rule
    (>= 0 means the loop closes without overlap). With ``count`` None, lays as many as close.
    """

    def gap(d0, d1):
        turn = math.acos(max(-1.0, min(1.0, d0[0] * d1[0] + d0[1] * d1[1])))
        return w * math.sin(0.5 * turn) + kappa + delta

    end = start + loop.length
    x0, y0, _ = loop.point(start)
    e, xe, ye = loop.chord(start, l, x0, y0)
    starts, ends, end_points = [start], [e], [(xe, ye)]
    dirs = [((xe - x0) / l, (ye - y0) / l)]
    first_dir = dirs[0]

    def closing_residual(e, d):
        if e >= end:  # past the first brick's start: negative, and continuous in e
            return -(e - end) - gap(d, first_dir)
        x, y, _ = loop.point(e)
        return math.hypot(x0 - x, y0 - y) - gap(d, first_dir)

    while count is None or len(starts) < count:
        s1, e1, p1, d1 = _next_brick(loop, ends[-1], end_points[-1], dirs[-1], l, gap, end)
        if s1 >= end:
            if count is None:
                break
            return starts, ends, -(s1 - end) - l
        if count is None and closing_residual(e1, d1) < 0:
            break
        starts.append(s1)
        ends.append(e1)
        end_points.append(p1)
        dirs.append(d1)
    return starts, ends, closing_residual(ends[-1], dirs[-1])


def _spread_leftover(residual, r0, tol_m=2e-5, resolution_m=1e-7):
    """An extra gap delta >= 0 with 0 <= residual(delta) <= tol_m, or the best feasible found.

    Returns (delta, residual(delta)). The residual falls with delta, mostly smoothly, but it can
    jump (a brick sliding over a tip of the loop), so the search approaches the root from the
    feasible side: secant steps aimed just short of it, bisection towards the first infeasible
    point, and a stop when the feasible and infeasible points are ``resolution_m`` apart.
    """
    a, r_a = 0.0, r0
    b = 0.5 * r0
    r_b = residual(b)
    hi = None
    if r_b < 0:
        hi, b, r_b = b, a, r_a
    for _ in range(60):
        if 0 <= r_b <= tol_m:
            return b, r_b
        if hi is not None and hi - b < resolution_m:
            break
        slope = (r_a - r_b) / (b - a) if b != a else 0.0
        step = 0.98 * r_b / slope if slope > 0 else max(b - a, r_b)
        proposal = b + step
        if hi is not None and not b < proposal < hi:
            proposal = 0.5 * (b + hi)
        r_p = residual(proposal)
        if r_p >= 0:
            a, r_a, b, r_b = b, r_b, proposal, r_p
        else:
            hi = proposal
    return b, r_b


def polynomial_layout(coefficients, domain, length_m, width_m, kappa_m, running: bool = False) -> PolynomialLayout:
    """Bricks on the loop of f and -f; see the module docstring. ``running``: the odd courses of
    a running bond, laid from half a brick pitch further along the loop (their count may differ
    from layer 0's by the closing)."""

    loop = _Loop(coefficients, domain)
    start = 0.0
    if running:
        first = polynomial_layout(coefficients, domain, length_m, width_m, kappa_m)
        start = 0.5 * loop.length / len(first.yaw_rad)
    starts, ends, r0 = _layout(loop, length_m, width_m, kappa_m, 0.0, start=start)
    n = len(starts)
    if running and n < len(first.yaw_rad):
        # Laid from elsewhere the loop may close one brick short; keep layer 0's count where it fits.
        more = _layout(loop, length_m, width_m, kappa_m, 0.0, len(first.yaw_rad), start)
        if len(more[0]) == len(first.yaw_rad) and more[2] >= 0:
            starts, ends, r0 = more
            n = len(starts)
    if n < 3 or r0 < 0:
        raise DesignError(
            f"coefficients and domain: the loop ({loop.length:.4g} m) holds fewer than 3 bricks of "
            f"length {length_m:g} m with kappa_m = {kappa_m:g}; widen the domain or shorten the bricks"
        )
    delta, leftover = _spread_leftover(lambda d: _layout(loop, length_m, width_m, kappa_m, d, n, start)[2], r0)
    starts, ends, _ = _layout(loop, length_m, width_m, kappa_m, delta, n, start)
    p0 = np.array([loop.point(s)[:2] for s in starts])
    p1 = np.array([loop.point(e)[:2] for e in ends])
    d = p1 - p0
    return PolynomialLayout(
        centres_xy=0.5 * (p0 + p1),
        yaw_rad=wrap_half_turn_rad(np.arctan2(d[:, 1], d[:, 0])),
        extra_gap_m=float(delta),
        closing_leftover_m=float(leftover),
        loop_length_m=float(loop.length),
    )


def polynomial_layer(design, running: bool = False):
    """Layer 0 of the ``polynomial`` family (with ``running``, the odd courses of a running
    bond): (centres (n, 2), yaw (n,))."""
    lay = polynomial_layout(
        design.coefficients, design.domain, design.brick_length_m, design.brick_width_m, design.kappa_m, running
    )
    return lay.centres_xy, lay.yaw_rad


def _check_polynomial(design) -> None:
    """The loop closes, and is short enough to lay (each brick takes at least its length of the
    loop and each gap at least kappa_m)."""
    a, b = design.domain
    if not a < b:
        raise DesignError(f"domain must satisfy a < b, got {design.domain!r}")
    validate_polynomial(design.coefficients, design.domain)
    bound = loop_length_m(design.coefficients, design.domain) / (design.brick_length_m + design.kappa_m)
    if not bound <= MAX_POLYNOMIAL_BRICKS_PER_LAYER:
        raise DesignError(
            f"coefficients, domain and brick_length_m: the loop is long enough for about {bound:.3g} "
            f"bricks a layer, at most {MAX_POLYNOMIAL_BRICKS_PER_LAYER:,} are laid (shorten the loop "
            "or lengthen the bricks)"
        )


POLYNOMIAL = Family(
    name="polynomial",
    parameters=(
        Parameter("coefficients", "numbers", (-0.09, 0.0, 1.0), max_items=MAX_COEFFICIENTS,
                  help="c0, c1, c2, ... (ascending powers)", label='curve coefficients'),
        Parameter("domain", "pair", (-0.3, 0.3), (-MAX_DOMAIN_M, MAX_DOMAIN_M), unit="m",
                  help="a and b, with f(a) = f(b) = 0", label='curve ends'),
        Parameter("kappa_m", "float", 0.012, (0.0, MAX_MARGIN_M), slider=(0.0, 0.10, 0.001), unit="m",
                  help="the paper's kappa: the gap between bricks, beyond the allowance for their turn", label='joint allowance'),
    ),
    layer=polynomial_layer,
    bricks_per_layer=None,
    running_layer=lambda design: (*polynomial_layer(design, running=True), None),  # whole bricks only
    counted_as="the polynomial loop's layout",
    check=_check_polynomial,
    in_every_design=True,
)

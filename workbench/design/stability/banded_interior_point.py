"""A primal-dual interior point method for the column's programmes, on their banded normal
equations (:mod:`~workbench.design.stability.normal_equations`): a step costs in proportion to
the number of bricks, where a general sparse solver factors the whole programme's system.

The method is Mehrotra's predictor-corrector (Wright, *Primal-Dual Interior-Point Methods*,
1997, ch. 10) from his starting point, with upper bounds as slacks. It stops where the
equations balance to ``tol_feas`` of the largest sum of forces one of them balances, the dual
residual is below ``tol_feas`` and the gap (the duality gap plus what the residuals could
hide) below ``tol_gap``; every answer states the residuals and gap measured at the end, and
whether it is only *almost* solved (stalled within :data:`ALMOST_GAP`). Where it does not get
there (an infeasible programme, a factor that breaks down) it returns None and the caller asks
another solver.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numba import njit

from workbench.design.stability.normal_equations import Band, NormalEquations, band_of, one_blas_thread

#: Stopping tolerances (as Clarabel's defaults).
TOL_FEAS = 1e-8
TOL_GAP = 1e-8
MAX_ITERATIONS = 80
#: Given up where the worst of the residuals and the relative gap has not halved over the last
#: half of this many iterations, and neither has the worst of the primal residual and the gap
#: itself (in the equations' units) over the last half of twice as many. A tension programme's
#: least is 0: while its two costs close in on it from either side, their relative gap stays
#: near 2 however far they have come. Measured on states of a 7-point star near the one that
#: falls: at 1,077 bricks the gap went 6e4 -> 64 brick weights and the relative gap 2.6 -> 2.2
#: over 16 iterations, given up there and solved by Clarabel in 2.5 s; let run, 7 iterations
#: more to 7e-9, 0.95 s in all. At 1,140 bricks, 47 iterations (0.9 s, against Clarabel's 5.5 s),
#: the gap halving every 8 to 15 of them from the 15th on.
STALL_ITERATIONS = 16
#: Where round-off stops the gap short of ``tol_gap`` (the dual residual times forces of
#: thousands of brick weights: a 200-course `concave-decagon`'s vertical-force programme stalls
#: at 2e-8 to 4e-8), a feasible answer within this gap is taken where the last half of this
#: many iterations did not halve it; its gap is stated with it.
#: (Clarabel's answer to that programme, "solved", was 4.5e-5 above the simplex's optimum.)
STALLED_GAP = 1e-6
STALLED_GAP_ITERATIONS = 6
#: A feasible answer stopped within this gap is returned *almost solved* (``solved`` False), for
#: the caller to take where that accuracy decides what it asks (as Clarabel's reduced tolerance:
#: a 10,002-brick `triangle`'s tension map, 4.36 million brick weights, stalls at 1.3e-6).
ALMOST_GAP = 5e-5
#: Added to every column's ``z/x`` (a proximal term): bounds ``d`` so that the normal equations
#: stay solvable to working precision where the columns at zero and those in the solution part
#: (without it the steps of a falling `triangle`'s 2,000-brick tension map stalled at a 1e-5
#: residual).
PRIMAL_REGULARISATION = 1e-10
#: A step's solve of the normal equations is refined up to this many times, until what it leaves
#: in the step's equations is a tenth of the feasibility tolerance (a falling `triangle`'s
#: 2,000-brick tension map: its primal residual grew from 3e-8 to 5e-6 in its last ten steps
#: with a residual relative to the right-hand side). The predictor's direction only sets the
#: centring and the second-order term: not refined.
REFINEMENTS = 3
PREDICTOR_REFINEMENTS = 0
#: Fraction of the step to the boundary taken (keeps the iterates strictly interior).
STEP_FRACTION = 0.995
#: A warm start's forces and reduced costs are lifted to at least this hundredth of their
#: largest, and this thousandth more. Measured on states of a 7-point star of 143 courses, from
#: the solution of a state 1 to 50 bricks before: iterations 50 -> 31, 10 -> 6, 13 -> 9 and
#: 29 -> 14 at 0.1, against 30, 14, 32 and 13 at 0.01 (too close to the boundary).
WARM_START_SHIFT = 0.1


@dataclass(frozen=True)
class InteriorPointResult:
    """x : (n,) float, the solution, within [0, u]. y : (m,) float, the equations' multipliers.
    iterations; primal_residual, dual_residual : relative, at the end; gap : how far the cost
    of x can be above the least, relative to 1 + |cost|: the duality gap plus what the residuals
    could hide (within ``tol_gap``, or within :data:`STALLED_GAP` where round-off stopped it).
    solved : within those; else only *almost* solved, stalled within :data:`ALMOST_GAP`, or
    accepted : stopped before, where the caller's test took the iterate as its answer."""

    x: np.ndarray
    y: np.ndarray
    iterations: int
    primal_residual: float
    dual_residual: float
    gap: float
    solved: bool = True
    accepted: bool = False


def banded_interior_point(a, cost, ub, rhs, tol_feas: float = TOL_FEAS, tol_gap: float = TOL_GAP,
                          max_iterations: int = MAX_ITERATIONS, band: Band | None = None,
                          order: np.ndarray | None = None, start=None, accept=None,
                          keep=None) -> InteriorPointResult | None:
    """min cost.x subject to a x = rhs, 0 <= x <= ub (a: (m, n) sparse; ub may be infinite) by
    the banded predictor-corrector method (see the module docstring); None where its band is too
    wide or it does not converge. ``band``: :func:`band_of` this programme (or one with the same
    sparse columns and bounds), made here if None, trying the row order ``order``. ``start``:
    (x (n,), y (m,)), a solution of a programme like it (a leading block of it, the rest NaN), to
    start from (:data:`WARM_START_SHIFT`) rather than from Mehrotra's point. ``accept``: a test of
    an iterate whose equations balance to ``tol_feas`` (x (n,), within [0, u]; with ``keep``,
    of every iterate after the first step, rid of the other columns), True where it answers what
    the caller asks already (a build state's: it needs no tension, a certificate the
    caller checks); the method stops there, ``solved`` False and ``accepted`` True. ``keep``: (n,)
    bool, the columns such an answer may use alone (a certificate's compressions): each iterate
    is tested without the others, the equations balanced again by the kept columns' least-norm
    change weighted as the last step's (:func:`_kept_only`)."""
    band = band or band_of(a, ub, order)
    if band is None:
        return None
    # One BLAS thread: a band this narrow gains nothing from more, and threads that wait for a
    # busy core made a factorisation 9 to 100 times slower (measured, 2 cores, another process).
    # An infeasible programme drives the iterates to infinity: caught as non-finite residuals.
    with one_blas_thread(), np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return _solve(band, sp.csc_matrix(a, dtype=float), np.asarray(cost, float), np.asarray(ub, float),
                      np.asarray(rhs, float), tol_feas, tol_gap, max_iterations, start, accept, keep)


@njit(cache=True, nogil=True)
def _step_to_boundary(v, dv) -> float:
    """The largest t with v + t dv >= 0 (inf where dv >= 0): one pass, no temporaries (as numpy
    it took a tenth of a 2,000-brick column's step)."""
    t = np.inf
    for i in range(len(v)):
        if dv[i] < 0.0:
            t = min(t, -v[i] / dv[i])
    return t


def _shifted_inside(start, columns, order, c, transpose_times):
    """The warm start (x, y) in the solver's columns and rows (NaN: a column or row it does not
    know, started at the median of the others' values, and 0), every x and z = c - A^T y lifted
    to at least a thousandth of its largest and a ten-thousandth more (:data:`WARM_START_SHIFT`):
    a solution's own point lies on the boundary, where Newton's steps are blocked at once."""
    x0, y0 = start
    x = np.asarray(x0, float)[columns]
    y = np.nan_to_num(np.asarray(y0, float))
    if order is not None:
        y = y[order]
    unknown = np.isnan(x)
    x[unknown] = float(np.median(x[~unknown])) if np.any(~unknown) else 1.0
    z = c - transpose_times(y)
    for v in (x, z):
        size = max(float(np.abs(v).max(initial=0.0)), 1.0)
        np.maximum(v, WARM_START_SHIFT * 1e-2 * size, out=v)
        v += WARM_START_SHIFT * 1e-3 * size
    return x, y, z


def _stalled(history, iterations: int) -> bool:
    """The least of the last half of ``iterations`` values of ``history`` is not half the
    least before them."""
    half = iterations // 2
    return len(history) > iterations and min(history[-half:]) > 0.5 * min(history[:-half])


def not_converging(history, progress) -> bool:
    """Given up (:data:`STALL_ITERATIONS`): ``history``, each iteration's worst of the residuals
    and the relative gap, and ``progress``, its worst of the primal residual and the gap in the
    equations' units, both stalled."""
    return _stalled(history, STALL_ITERATIONS) and _stalled(progress, 2 * STALL_ITERATIONS)


#: An iterate rid of the columns an answer may not use (:func:`_kept_only`) is balanced again
#: only where they leave at most this share of the largest load unbalanced (before, the kept
#: columns' change pulls: measured on a star turned 8 degrees a course, state 442, the
#: iterations that left 0.57 to 23 brick weights), by at most this many refinements.
KEPT_UNBALANCED = 0.1
KEPT_REFINEMENTS = 4


def _kept_only(x, kept, d, normal, b, b_scale, target):
    """The iterate ``x`` (solver's columns) without the columns not ``kept``, its equations
    ``a x = b`` balanced again to ``target`` by the kept columns' change weighted by ``d`` (the
    last step's): ``dx = d_kept a^T (a d a^T)^-1 r``, refined up to :data:`KEPT_REFINEMENTS`
    times. The factor of ``a d a^T`` is the last step's, whose dropped columns' weights ``x / z``
    are small once they near zero (where it matters): each refinement leaves a few hundredths.
    None where the dropped columns leave more than :data:`KEPT_UNBALANCED` of ``b_scale``, a
    kept column would go below zero or the target is not reached."""
    xk = np.where(kept, x, 0.0)
    dk = np.where(kept, d, 0.0)
    r = b - normal.times(xk)
    if float(np.abs(r).max(initial=0.0)) > KEPT_UNBALANCED * b_scale:
        return None
    for _ in range(KEPT_REFINEMENTS):
        if float(np.abs(r).max(initial=0.0)) <= target:
            return xk
        xk = xk + dk * normal.transpose_times(normal.solve(r))
        if float(xk.min(initial=0.0)) < 0.0:
            return None
        r = b - normal.times(xk)
    return xk if float(np.abs(r).max(initial=0.0)) <= target else None


def _solve(band, a, c, u, b, tol_feas, tol_gap, max_iterations, start=None, accept=None, keep=None):
    m, n = a.shape
    order, columns = band.order, band.columns
    a_dense = a[:, columns[band.n_sparse:]].toarray()
    if order is not None:
        a_dense, b = a_dense[order], b[order]
    c, u = c[columns], u[columns]
    nk = len(columns)
    bounded = np.flatnonzero(np.isfinite(u))
    ub_b = u[bounded]

    normal = NormalEquations(band, a_dense)
    times, transpose_times = normal.times, normal.transpose_times
    kept = None if keep is None else np.asarray(keep, bool)[columns]
    if start is not None:
        x, y, z = _shifted_inside(start, columns, order, c, transpose_times)
    else:
        # Mehrotra's starting point: least-norm x and least-squares dual, shifted inside.
        if not normal.factor_at(np.ones(nk)):
            return None
        x = transpose_times(normal.solve(b, REFINEMENTS))
        y = normal.solve(times(c), REFINEMENTS)
        z = c - transpose_times(y)
        x += max(-1.5 * float(x.min(initial=0.0)), 0.0)
        z += max(-1.5 * float(z.min(initial=0.0)), 0.0)
        x[bounded] = np.minimum(x[bounded], 0.9 * ub_b)
        x = np.maximum(x, 1e-8)
        z = np.maximum(z, 1e-8)
        xz = float(x @ z)
        x += 0.5 * xz / float(z.sum())
        z += 0.5 * xz / float(x.sum())
    if len(bounded):
        x[bounded] = np.minimum(x[bounded], 0.9 * ub_b)
    s = np.maximum(ub_b - x[bounded], 1e-8 * (1.0 + ub_b))
    w = np.full(len(bounded), float(z.mean()))
    n_comp = nk + len(bounded)
    b_scale, c_scale = 1.0 + float(np.abs(b).max(initial=0.0)), 1.0 + float(np.abs(c).max(initial=0.0))
    u_scale = 1.0 + float(np.abs(ub_b).max(initial=0.0))

    abs_sparse = abs(band.a_sparse)
    abs_dense = np.abs(a_dense)

    def force_scale(x):
        # the equations' residuals are measured against the largest sum of forces they balance
        # (a falling column's tension map: millions of brick weights)
        return max(b_scale, 1.0 + float((abs_sparse @ x[:band.n_sparse] + abs_dense @ x[band.n_sparse:]).max()))

    def directions(rb, ru, rc, r_xz, r_sw, refinements=REFINEMENTS):
        # Newton's step reduced to the normal equations (see NormalEquations).
        q = -rc + r_xz / x
        if len(bounded):
            q[bounded] -= (r_sw - w * ru) / s
        # a step's primal residual is what its solve leaves: refined to a tenth of the tolerance
        dy = normal.solve(rb - times(d * q), refinements, 0.1 * tol_feas * p_scale)
        dx = d * (transpose_times(dy) + q)
        dz = (r_xz - z * dx) / x
        ds = ru - dx[bounded]
        dw = (r_sw - w * ds) / s
        return dx, dy, dz, ds, dw

    def in_callers(v):
        out = np.zeros(n)
        out[columns] = np.clip(v, 0.0, u)
        return out

    def answer(v, *figures, accepted=False):
        y_out = y if order is None else np.empty(m)
        if order is not None:
            y_out[order] = y
        return InteriorPointResult(in_callers(v), y_out, *figures, accepted=accepted)

    history: list[float] = []
    progress: list[float] = []
    d = None  # the last step's weights, once there is one
    for it in range(max_iterations + 1):
        rb = b - times(x)
        ru = ub_b - x[bounded] - s
        rc = c - transpose_times(y) - z
        if len(bounded):
            rc[bounded] += w
        primal_obj = float(c @ x)
        dual_obj = float(b @ y - ub_b @ w)
        p_scale = force_scale(x)
        p_res = max(float(np.abs(rb).max(initial=0.0)) / p_scale, float(np.abs(ru).max(initial=0.0)) / u_scale)
        d_res = float(np.abs(rc).max(initial=0.0)) / c_scale
        # How far c.x can be above the least cost: the gap, and what the residuals could hide
        # (each residual times what it multiplies in the dual and primal costs).
        hidden = float(np.abs(rc) @ x) + float(np.abs(rb) @ np.abs(y)) + float(np.abs(ru) @ w)
        gap = (abs(primal_obj - dual_obj) + hidden) / (1.0 + abs(primal_obj))
        if not (np.isfinite(p_res) and np.isfinite(d_res) and np.isfinite(gap)):
            return None
        history.append(max(p_res, d_res, gap))
        progress.append(max(p_res, abs(primal_obj - dual_obj) / b_scale))
        last = it == max_iterations
        stopped = last or _stalled(history, STALLED_GAP_ITERATIONS)
        feasible = p_res <= tol_feas and d_res <= tol_feas
        solved = feasible and (gap <= tol_gap or (gap <= STALLED_GAP and stopped))
        if solved or (feasible and gap <= ALMOST_GAP and (last or _stalled(history, STALL_ITERATIONS))):
            return answer(x, it, p_res, d_res, gap, solved)
        # rid of the columns not kept, an iterate's equations are balanced again, feasible or not
        if accept is not None and (p_res <= tol_feas if kept is None else d is not None):
            candidate = x if kept is None else _kept_only(x, kept, d, normal, b, b_scale, 0.1 * tol_feas * p_scale)
            if candidate is not None and accept(in_callers(candidate)):
                return answer(candidate, it, p_res, d_res, gap, False, accepted=True)
        if last or not_converging(history, progress):
            return None  # not converging (an infeasible programme, or steps the round-off blocks)
        mu = (float(x @ z) + float(s @ w)) / n_comp
        dinv = z / x
        if len(bounded):
            dinv[bounded] += w / s
        d = 1.0 / (dinv + PRIMAL_REGULARISATION)
        if not normal.factor_at(d):
            return None
        # predictor (affine scaling), then the corrector: centring and the second-order term
        dx, dy, dz, ds, dw = directions(rb, ru, rc, -x * z, -s * w, PREDICTOR_REFINEMENTS)
        ap = min(1.0, _step_to_boundary(x, dx), _step_to_boundary(s, ds))
        ad = min(1.0, _step_to_boundary(z, dz), _step_to_boundary(w, dw))
        mu_aff = (float((x + ap * dx) @ (z + ad * dz)) + float((s + ap * ds) @ (w + ad * dw))) / n_comp
        sigma = (mu_aff / mu) ** 3
        dx, dy, dz, ds, dw = directions(rb, ru, rc, sigma * mu - x * z - dx * dz, sigma * mu - s * w - ds * dw)
        ap = min(1.0, STEP_FRACTION * _step_to_boundary(x, dx), STEP_FRACTION * _step_to_boundary(s, ds))
        ad = min(1.0, STEP_FRACTION * _step_to_boundary(z, dz), STEP_FRACTION * _step_to_boundary(w, dw))
        x, s = x + ap * dx, s + ap * ds
        y, z, w = y + ad * dy, z + ad * dz, w + ad * dw
    return None

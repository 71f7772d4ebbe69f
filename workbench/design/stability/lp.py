"""The linear-programme solvers of the equilibrium analysis, behind three calls: HiGHS's dual
simplex (exact vertices, warm starts), an interior point method (the large, degenerate friction
programmes: the banded one of :mod:`~workbench.design.stability.banded_interior_point`, then
Clarabel's) and one programme kept in HiGHS and grown state by state (the sweep).

Every programme is min cost.x subject to a x = rhs, 0 <= x <= ub, with ``a`` sparse (CSC).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from workbench.design.stability.banded_interior_point import TOL_GAP, banded_interior_point
from workbench.design.stability.normal_equations import band_of


def highs_lp(a, cost, col_upper, row_lower, row_upper):
    """A HiGHS model of min cost.x, row_lower <= a x <= row_upper, 0 <= x <= col_upper (a: CSC;
    infinite bounds allowed)."""
    import highspy

    inf = highspy.kHighsInf
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = a.shape[1], a.shape[0]
    lp.col_cost_ = cost
    lp.col_lower_ = np.zeros(a.shape[1])
    lp.col_upper_ = np.clip(col_upper, -inf, inf)
    lp.row_lower_, lp.row_upper_ = np.clip(row_lower, -inf, inf), np.clip(row_upper, -inf, inf)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_, lp.a_matrix_.index_, lp.a_matrix_.value_ = a.indptr, a.indices, a.data
    return lp


def simplex(a, cost, ub, rhs, what: str, presolve: bool = True) -> np.ndarray:
    """Solve min cost.x, a x = rhs, 0 <= x <= ub (a: CSC) by HiGHS's dual simplex; returns x.

    HiGHS is called directly: scipy's ``linprog`` adds about 4 ms per call, which is most of
    the time of a small programme.
    """
    import highspy

    h = highspy.Highs()
    h.silent()
    h.setOptionValue("solver", "simplex")
    h.setOptionValue("simplex_strategy", 1)  # dual
    if not presolve:
        h.setOptionValue("presolve", "off")
    h.passModel(highs_lp(a, cost, ub, rhs, rhs))
    h.run()
    if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        # Always feasible and bounded by construction; anything else is a bug.
        raise RuntimeError(f"{what}: {h.modelStatusToString(h.getModelStatus())}")
    return np.clip(np.asarray(h.getSolution().col_value), 0.0, None)


class WarmStart:
    """The last solution of a run of programmes each a leading block of the next (a sweep's
    states: their rows and columns come first in the next's), for the next one's interior point
    method to start from (:func:`interior_point`)."""

    def __init__(self):
        self.x: np.ndarray | None = None
        self.y: np.ndarray | None = None
        #: the caller's mark of the programme solved (a sweep's: its state)
        self.at = -1

    def forget(self) -> None:
        """No start for the next programme (its solution is kept as ever)."""
        self.x = self.y = None

    def start(self, shape) -> tuple[np.ndarray, np.ndarray] | None:
        """The last solution padded with NaN (unknown) to a programme of ``shape`` (rows,
        columns), or None (none yet, or it does not fit)."""
        if self.x is None or len(self.x) > shape[1] or len(self.y) > shape[0]:
            return None
        x, y = np.full(shape[1], np.nan), np.full(shape[0], np.nan)
        x[:len(self.x)], y[:len(self.y)] = self.x, self.y
        return x, y


def interior_point(a, cost, ub, rhs, what: str, allow_infeasible: bool = False, almost=None,
                   gap: float | None = None, order: np.ndarray | None = None,
                   warm: WarmStart | None = None, band=None, accept=None, keep=None) -> np.ndarray | None:
    """The same programme by an interior point method: the banded one of
    :mod:`~workbench.design.stability.banded_interior_point` (measured on 2,000-brick columns'
    friction programmes: 0.35 to 0.88 s, against Clarabel's 1.8 to 4.4 s), where it does not converge
    Clarabel's (a direct sparse LDL factorisation of the whole KKT system), and where that does
    not finish the dual simplex. A programme without a solution
    returns None with ``allow_infeasible`` (the load factor's, where even gravity alone is too
    much) and raises RuntimeError otherwise (a bug: the tension programmes always have one).

    ``almost``: a test of a solution only *almost* solved (stalled within about 5e-5 of the
    objective, by either method), True where that accuracy decides what the caller asks; else
    (and by default) the next method solves it. Measured: a 2,000-brick `polynomial`'s
    friction programme, almost solved in 4.2 s, took the simplex 102 s more. ``gap``: the
    relative and absolute objective gap to stop at (Clarabel's default 1e-8), for an answer that
    is a figure rather than a proof. ``order``: a row order for the banded method to try (a
    column's programme: :meth:`~workbench.design.stability.programmes.EquilibriumSystem.row_order`).
    ``warm``: the banded method starts from its solution (where it fits; from Mehrotra's point
    where that does not converge) and keeps its own there. ``band``: the banded method's
    :class:`~workbench.design.stability.normal_equations.Band` of this programme (made there
    where None). ``accept`` and ``keep``: a test of the banded method's iterates (rid of the
    columns not kept), which stops it at one that answers what the caller asks
    (:func:`~workbench.design.stability.banded_interior_point.banded_interior_point`).

    The friction programmes are large and degenerate: HiGHS's simplex and its interior point
    method (which solves its normal equations iteratively) took 17 to 50 s on a 600-brick
    column that Clarabel solves in 1.1 s, and 4.8 s on a 1,000-brick one against 1.2 s. Its
    answer is the centre of the optimal face rather than a vertex: the least total tension is
    the same, shared among the joints more evenly.
    """
    import clarabel

    tol_gap = TOL_GAP if gap is None else gap
    start = None if warm is None else warm.start(a.shape)
    band = band or band_of(a, ub, order)
    banded = None if band is None else banded_interior_point(a, cost, ub, rhs, tol_gap=tol_gap, band=band, start=start,
                                                             accept=accept, keep=keep)
    if band is not None and start is not None and (banded is None or not (banded.solved or banded.accepted)):
        banded = banded_interior_point(a, cost, ub, rhs, tol_gap=tol_gap, band=band, accept=accept, keep=keep)
    if banded is not None and (banded.solved or banded.accepted or (almost is not None and almost(banded.x))):
        if warm is not None:
            warm.x, warm.y = banded.x, banded.y
        return banded.x
    m, n = a.shape
    bounded = np.flatnonzero(np.isfinite(ub))
    # Rows: a x + s = rhs with s = 0; -x + s = 0 and x + s = ub with s >= 0.
    g = sp.vstack([a, -sp.identity(n, format="csc"),
                   sp.csc_matrix((np.ones(len(bounded)), (np.arange(len(bounded)), bounded)), shape=(len(bounded), n))],
                  format="csc")
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    if gap is not None:
        settings.tol_gap_rel = settings.tol_gap_abs = gap
    solver = clarabel.DefaultSolver(sp.csc_matrix((n, n)), np.asarray(cost, float), g,
                                    np.r_[rhs, np.zeros(n), ub[bounded]],
                                    [clarabel.ZeroConeT(m), clarabel.NonnegativeConeT(n + len(bounded))], settings)
    result = solver.solve()
    if result.status == clarabel.SolverStatus.Solved:
        return np.clip(np.asarray(result.x), 0.0, ub)
    if result.status == clarabel.SolverStatus.AlmostSolved and almost is not None:
        x = np.clip(np.asarray(result.x), 0.0, ub)
        if almost(x):
            return x
    if allow_infeasible and result.status == clarabel.SolverStatus.PrimalInfeasible:
        return None
    try:
        return simplex(a, cost, ub, rhs, what)
    except RuntimeError:
        if not allow_infeasible:
            raise
        return None



class GrowingProgramme:
    """One of the complete column's programmes kept in HiGHS and grown state by state.

    Every column starts closed and every row free; :meth:`solve` (k) opens the columns of the
    contacts of bricks up to k and imposes their equations, then restarts from the last basis.
    Presolve is off: it would discard that basis. With ``leading_block`` HiGHS holds only a
    leading block of the programme, the first :attr:`FIRST_CAPACITY` bricks' or twice the
    state's, built anew with twice the bricks when a state outgrows it: a few states of a tall
    column do not pay for the whole column's rows at every pivot (measured: the 163 states of a
    333-course `triangle` up to the one that falls, 7.1 s down to 3.2 s). Without it the whole
    programme is in HiGHS from the start (a subclass may add rows and columns of its own).
    """

    FIRST_CAPACITY = 256

    def __init__(self, assembled, first_vertex, leading_block: bool = True):
        import highspy

        a, cost, ub, kind, rhs, n_rows, n_dir = assembled
        self._highspy, self.kind, self.rhs, self.n_rows, self.n_dir = highspy, kind, rhs, n_rows, n_dir
        self._a, self._cost = a, cost
        self.first_col = n_dir * np.asarray(first_vertex)
        self.n_bricks = len(self.first_col) - 1
        self.upper = np.where(np.isinf(ub), highspy.kHighsInf, ub)
        self.h, self.k, self.capacity, self._leading = None, 0, 0, leading_block
        if not leading_block:
            h = highspy.Highs()
            h.silent()
            h.setOptionValue("presolve", "off")
            h.passModel(highs_lp(a, cost, np.zeros(a.shape[1]), np.full(a.shape[0], -np.inf),
                                 np.full(a.shape[0], np.inf)))
            self.h, self.capacity = h, self.n_bricks

    def _build(self, bricks: int):
        """A HiGHS model of the first ``bricks`` bricks' rows and columns, those of the states
        solved so far open."""
        highspy = self._highspy
        rows, cols = self.n_rows * bricks, int(self.first_col[bricks])
        a = sp.csc_matrix((self._a.data[:self._a.indptr[cols]], self._a.indices[:self._a.indptr[cols]],
                           self._a.indptr[:cols + 1]), shape=(rows, cols))
        col_upper = np.zeros(cols)
        open_cols = int(self.first_col[self.k])
        col_upper[:open_cols] = self.upper[:open_cols]
        row_lower, row_upper = np.full(rows, -np.inf), np.full(rows, np.inf)
        done = self.n_rows * self.k
        row_lower[:done] = row_upper[:done] = self.rhs[:done]
        h = highspy.Highs()
        h.silent()
        h.setOptionValue("presolve", "off")
        h.passModel(highs_lp(a, self._cost[:cols], col_upper, row_lower, row_upper))
        self.h, self.capacity = h, bricks

    def solve(self, k: int) -> float:
        """Solve state k (k >= the last state solved); returns the optimal objective."""
        if k > self.capacity:
            self._build(min(self.n_bricks, max(self.FIRST_CAPACITY, 2 * k)))
        if k > self.k:
            cols = np.arange(self.first_col[self.k], self.first_col[k], dtype=np.int32)
            self.h.changeColsBounds(len(cols), cols, np.zeros(len(cols)), self.upper[cols])
            rows = np.arange(self.n_rows * self.k, self.n_rows * k, dtype=np.int32)
            rhs = self.rhs[rows]
            self.h.changeRowsBounds(len(rows), rows, rhs, rhs)
            self.k = k
        self.h.run()
        status = self.h.getModelStatus()
        if status != self._highspy.HighsModelStatus.kOptimal:
            raise RuntimeError(f"equilibrium programme of {k} bricks: {self.h.modelStatusToString(status)}")
        return self.h.getInfo().objective_function_value

    def solution(self, k: int) -> np.ndarray:
        """The last solution's values of state k's columns, clipped at 0 (solver round-off)."""
        return np.clip(np.asarray(self.h.getSolution().col_value)[:self.first_col[k]], 0.0, None)

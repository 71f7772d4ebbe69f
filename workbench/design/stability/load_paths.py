"""Load paths: a compression-only equilibrium of every build state at once, from one linear rule.

Each brick hands what it carries (its weight and the reactions of the bricks on it: a vertical
force and two tipping moments, ``u_b``) to the vertices of its bottom contacts in fixed shares:

    f_b = W_b A_b^T (A_b W_b A_b^T)^-1 u_b

the least W-weighted forces that balance it exactly (``A_b`` (3, m): what a unit vertical force at
each of its m support vertices does to it; ``W_b``: positive weights, one per vertex). The rule is
linear and a brick only rests on earlier bricks, so one triangular solve over the bricks gives the
forces of every build state: the state of the first k bricks is the sum of the first k bricks'
own load paths, each carried down to the ground.

A state all of whose forces are compressions is proven to stand: a compression-only equilibrium
without friction is a solution of every equilibrium programme of :mod:`programmes` with no
tension at all, for any friction and any mortar. With mortar, a pull at a vertex within the
mortar's capacity there is allowed too: the programme's mortar carries it, and nothing beyond. Each such proof is checked by its residual
(every equation of the state, recomputed from the forces). Where a force would pull, nothing is
proven either way, and the linear programme decides that state. The weights only steer how often
the rule succeeds: with the forces of one equilibrium of the complete column as weights, the rule
reproduces that equilibrium exactly (its vertical-force row is all ones), and the partial states
differ from it by the loads not yet placed.

Units as in :mod:`programmes`: forces in brick weights, lengths in brick lengths.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

#: A state's equations must hold to this many brick weights per brick of the state.
RESIDUAL_TOLERANCE_W = 1e-8
#: A brick whose weighted support matrix is this ill-conditioned (supports on a line, a point)
#: gets no rule: the states that hold it are left to the programme.
MAX_CONDITION = 1e10
#: States solved together: the first block holds this many, each next one twice as many as the
#: one before (a column that falls early pays for few), up to the largest.
FIRST_BLOCK_STATES, MAX_BLOCK_STATES = 16, 256


def weights_from(forces, vertex_upper, share: float) -> np.ndarray:
    """Rule weights from the forces of one equilibrium, (V,) >= 0 brick weights: each vertex's
    force plus ``share`` of the mean force of its brick's supports (a little of every vertex, so
    each brick's rule spans its whole support). (V,) float > 0."""
    forces, vertex_upper = np.asarray(forces, float), np.asarray(vertex_upper)
    mean = np.bincount(vertex_upper, weights=forces) / np.maximum(np.bincount(vertex_upper), 1)
    return forces + share * mean[vertex_upper] + 1e-12


class LoadPaths:
    """Load-path proofs of the build states of one column under one rule, computed in blocks of
    states on demand.

    a_force : (3n, V) sparse, the vertical-force programme's compression columns: a unit vertical
        force at vertex v on its upper brick's rows (vertical force, two moments) and, negated,
        on its lower brick's; bricks in build order, vertices sorted by upper brick.
    vertex_upper : (V,) int, the brick each vertex carries.
    brick_rhs : (3,) or (3n,) float, what each brick's rows (or all bricks' rows, brick-major)
        must sum to (its weight, no moment).
    weights : (V,) float > 0, the rule's weights (None: all equal).
    tension_tolerance_w : a state passes with at most this many brick weights of pull per brick,
        beyond the mortar's capacity.
    capacity_w : (V,) float >= 0, the pull each vertex's mortar carries, brick weights (None: dry).
    """

    def __init__(self, a_force, vertex_upper, brick_rhs, weights=None, tension_tolerance_w: float = 1e-6,
                 capacity_w=None):
        a = sp.csc_matrix(a_force)
        n3, n_v = a.shape
        self.n_bricks = n = n3 // 3
        self.rhs = np.broadcast_to(np.asarray(brick_rhs, float).reshape(-1, 3), (n, 3)).ravel()
        self.tolerance_w = tension_tolerance_w
        w = np.ones(n_v) if weights is None else np.asarray(weights, float)
        if w.shape != (n_v,) or not np.all(w > 0):
            raise ValueError(f"weights must be {n_v} floats > 0, one per vertex")
        self.capacity_w = np.zeros(n_v) if capacity_w is None else np.asarray(capacity_w, float)
        if self.capacity_w.shape != (n_v,) or not np.all(self.capacity_w >= 0):
            raise ValueError(f"capacity_w must be {n_v} floats >= 0, one per vertex")
        vertex_upper = np.asarray(vertex_upper)
        self.first_vertex = np.searchsorted(vertex_upper, np.arange(n + 1))
        coo = a.tocoo()
        own = coo.row // 3 == vertex_upper[coo.col]
        up = np.zeros((n_v, 3))
        up[coo.col[own], coo.row[own] % 3] = coo.data[own]
        low = sp.csr_matrix((coo.data[~own], (coo.row[~own], coo.col[~own])), shape=a.shape)
        self.a = a.tocsr()
        p_rows, p_cols, p_vals, ruled = self._rules(up, w)
        self._p = sp.csr_matrix((p_vals, (p_rows, p_cols)), shape=(n_v, n3))
        # u = rhs - low f and f = p u: (I + low p) u = rhs, upper triangular (supports come first).
        self._m = (sp.identity(n3, format="csr") + low @ self._p).tocsr()
        # The first brick without a rule: no state that holds it is proven here.
        self.unruled = int(np.argmin(ruled)) if not ruled.all() else n
        self._done, self._block = 0, FIRST_BLOCK_STATES
        self._carry = np.zeros(n3)
        self._stands = np.zeros(n, bool)
        #: (n,) float: the pull (brick weights) in each state's forces beyond the mortar's
        #: capacity; NaN: not computed yet.
        self.tension_w = np.full(n, np.nan)

    def _rules(self, up, w):
        """Every brick's share matrix P_b (m, 3), batched by support size: (rows, cols, values)
        of the sparse (V, 3n) block matrix, and per brick whether it has a rule."""
        n = self.n_bricks
        m = np.diff(self.first_vertex)
        ruled = np.zeros(n, bool)
        rows, cols, vals = [], [], []
        for size in np.unique(m[m > 0]):
            bricks = np.flatnonzero(m == size)
            idx = self.first_vertex[bricks][:, None] + np.arange(size)  # (g, m)
            a_b = up[idx].transpose(0, 2, 1)  # (g, 3, m)
            w_b = w[idx]
            g = np.einsum("gim,gm,gjm->gij", a_b, w_b, a_b)
            ok = np.linalg.cond(g) < MAX_CONDITION
            ruled[bricks[ok]] = True
            p = w_b[ok][:, :, None] * np.einsum("gim,gij->gmj", a_b[ok], np.linalg.inv(g[ok]))  # (g, m, 3)
            rows.append(np.broadcast_to(idx[ok][:, :, None], p.shape).ravel())
            cols.append(np.broadcast_to(3 * bricks[ok][:, None, None] + np.arange(3), p.shape).ravel())
            vals.append(p.ravel())
        cat = (lambda parts, dtype: np.concatenate(parts) if parts else np.zeros(0, dtype))
        return cat(rows, int), cat(cols, int), cat(vals, float), ruled

    def _loads(self, k0: int, k1: int, n_rows: int | None = None) -> np.ndarray:
        """(n_rows, k1 - k0) (all 3n rows where None): column j the rows of brick k0 + j's own
        load alone."""
        out = np.zeros((3 * self.n_bricks if n_rows is None else n_rows, k1 - k0))
        for i in range(3):
            rows = 3 * np.arange(k0, k1) + i
            out[rows, np.arange(k1 - k0)] = self.rhs[rows]
        return out

    def _wrenches(self, loads):
        """Per brick, what it carries (3n, ...) under ``loads`` (3n, ...): its own and, through
        the rule, everything resting on it."""
        return spla.spsolve_triangular(self._m, loads, lower=False, unit_diagonal=True)

    def state_forces(self, k: int) -> np.ndarray:
        """The rule's vertical force at each vertex of the state of the first ``k`` bricks,
        (V,) float, brick weights (the vertices of later bricks carry 0)."""
        if not 1 <= k <= self.n_bricks:
            raise ValueError(f"k must be an integer in [1, {self.n_bricks}], got {k!r}")
        return np.asarray(self._p @ self._wrenches(self._loads(0, k).sum(axis=1)))

    def stands(self, k: int) -> bool:
        """The state of the first ``k`` bricks (1 <= k <= n) is proven to stand by its load paths."""
        if not 1 <= k <= self.n_bricks:
            raise ValueError(f"k must be an integer in [1, {self.n_bricks}], got {k!r}")
        while self._done < k:
            self._next_block()
        return bool(self._stands[k - 1])

    def _next_block(self):
        n, k0 = self.n_bricks, self._done
        k1 = min(n, k0 + self._block)
        self._block = min(2 * self._block, MAX_BLOCK_STATES)
        count = np.arange(k0 + 1, k1 + 1)  # bricks of each state of the block
        # Only the first k1 bricks carry anything in these states, and a brick rests on earlier
        # ones only: their rows and vertices alone, exactly (measured, one rule's states up to
        # 300: a 2,000-brick star turned 8 degrees a course 0.23 -> 0.05 s, a 10,000-brick
        # `square` 2.76 -> 0.03 s)
        rows, n_v = 3 * k1, int(self.first_vertex[k1])
        loads = self._loads(k0, k1, rows)
        # Column j: the load of brick k0 + j alone; summed, the states k0 + 1 .. k1.
        u = self._carry[:rows, None] + np.cumsum(spla.spsolve_triangular(
            self._m[:rows, :rows], loads, lower=False, unit_diagonal=True), axis=1)
        self._carry[:rows] = u[:, -1]
        f = np.asarray(self._p[:n_v, :rows] @ u)
        tension = np.maximum(-f - self.capacity_w[:n_v, None], 0.0).sum(axis=0)
        # The proof is checked against the state's equations themselves, not the rule.
        expected = np.where((np.arange(rows) // 3)[:, None] < count[None, :], self.rhs[:rows, None], 0.0)
        residual = np.abs(np.asarray(self.a[:rows, :n_v] @ f) - expected).max(axis=0)
        self.tension_w[k0:k1] = tension
        self._stands[k0:k1] = ((tension <= self.tolerance_w * count) & (residual <= RESIDUAL_TOLERANCE_W * count)
                               & (count <= self.unruled))
        self._done = k1

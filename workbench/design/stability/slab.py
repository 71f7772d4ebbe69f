"""One slab of a chain (:mod:`~workbench.design.stability.slab_chain`): its weighted least-norm
map, laid at some state, the increments handed to it since, the forces it holds where they are,
and its anchor, the state at which it last evaluated every force, from which a bound tells which
forces could have reached zero since. Its arrays live in the chain's :class:`SlabBuffers`, so
that one compiled step (:func:`~workbench.design.stability.slab_kernels.chain_step`) reads every
slab's."""

from __future__ import annotations

import numpy as np

from workbench.design.stability.base_response import ROUND_OFF_W, BaseResponse
from workbench.design.stability.slab_kernels import anchor_radius, near_forces

#: A slab keeps the forces this many nearest zero from its anchor in order; where the increments
#: reach further, or as many rows were changed by holds, every force is evaluated and the anchor
#: moves (measured on that column's 3,000 states: 256 rows 5.8 s, 512 rows 5.3 s, 1,024 6.1 s).
ANCHOR_ROWS = 512
#: The increments' scales: the changes from one anchor to the next, at least this share of the
#: largest, and at least this share of the scales before (so that an increment that paused does
#: not make the next anchor's bound tight; measured on a 100-course column's 400 states over its
#: base, full evaluations 1,062 with the changes alone, 792 so).
SCALE_FLOOR = 0.2
SCALE_MEMORY = 0.9


class SlabBuffers:
    """Every slab's arrays of one chain, as flat arrays with each slab's place in them, so that
    one compiled step reads them all (:func:`~workbench.design.stability.slab_kernels.chain_step`).

    A slab of the columns ``c0`` to ``c1`` on the bricks ``lowest`` to ``floor`` keeps its
    forces at ``x0[c0:c1]``, its map and what it hands on from ``e[c0 * cap]`` and
    ``out[c0 * cap]`` (at most ``cap`` increments, and no more bricks under it than columns),
    its increments and anchor at ``vec[r * lowest]`` (no more increments than its bricks' rows)
    and its nearest rows and held changes at ``[c0]``: places no two slabs share, and a slab laid
    anew keeps its own. Pages are only touched where a slab writes."""

    def __init__(self, n_columns: int, n_rows: int, cap: int):
        self.cap = cap
        self.x0 = np.zeros(n_columns)
        self.e = np.zeros(n_columns * cap)
        self.out = np.zeros(n_columns * cap)
        self.inp, self.anchor, self.scale, self.staged = (np.zeros(n_rows) for _ in range(4))
        self.radius = np.zeros(n_columns)
        self.order = np.zeros(n_columns, np.int64)
        self.extra = np.zeros(n_columns, np.int64)


class Slab:
    """One slab: its map (laid at some state, changed by the columns held since) and the
    increments handed to it since it was laid, its arrays in the chain's :class:`SlabBuffers`.

    response : the slab as it was laid (``response.x0``: its forces then).
    contacts : its columns' contacts: ``contact`` (m,) int, each column's (a label per upper and
        lower brick), ``members`` and ``starts`` (the columns of each, in order), and ``wrench``
        (m, 2, r) float, what a unit force along each column does to its upper brick and to its
        lower brick (zero on the ground)."""

    __slots__ = ("response", "c0", "vec", "x0", "e", "out", "inp", "anchor", "scale", "staged", "radius", "order",
                 "extra", "n_near", "n_extra", "anchored", "reach", "contact", "members", "starts", "wrench", "held",
                 "residual_w", "_hold_residual_w", "holds")

    def __init__(self, response: BaseResponse, buffers: SlabBuffers, c0: int, vec: int, contacts,
                 residual_w: float = 0.0):
        self.response, self.c0, self.vec = response, c0, vec
        m, d, cap = len(response.x0), len(response.dofs), buffers.cap
        if d > cap or len(response.out_dofs) > m or d > len(buffers.inp) - vec:
            raise ValueError(f"a slab of {m} columns and {d} increments does not fit its place")
        self.x0 = buffers.x0[c0:c0 + m]
        self.e = buffers.e[c0 * cap:c0 * cap + m * d].reshape(m, d)
        self.out = buffers.out[c0 * cap:c0 * cap + len(response.out_dofs) * d].reshape(-1, d)
        self.inp, self.anchor, self.scale, self.staged = (b[vec:vec + d] for b in (
            buffers.inp, buffers.anchor, buffers.scale, buffers.staged))
        self.radius, self.order, self.extra = (b[c0:c0 + m] for b in (buffers.radius, buffers.order, buffers.extra))
        self.x0[:], self.e[:], self.out[:] = response.x0, response.e, response.out
        self.inp[:] = 0.0
        self.n_near = self.n_extra = 0
        self.anchored, self.reach = False, 0.0
        self.contact, self.members, self.starts, self.wrench = contacts
        self.held = np.zeros(m, bool)
        #: what its earlier layings and holds left in its equations, brick weights
        self.residual_w = residual_w
        #: what the holds' changes of ``E`` leave per unit increment
        self._hold_residual_w = 0.0
        self.holds = 0

    def _anchor_at(self, inp):
        """Every force at ``inp``, and the anchor moved there: (the least force, its column, the
        sum of the negatives' sizes).

        How far the increments may go from the anchor before a force could reach zero,
        measured in the largest change of one over its scale ``s`` (d,), is the force over its
        row's ``|E| s``. The scales follow the changes from one anchor to the next (the next are
        likely to be alike; any positive scales bound it); the :data:`ANCHOR_ROWS` nearest rows
        are kept in order."""
        step = np.abs(inp - self.anchor) if self.anchored else np.ones(len(inp))
        floor_w = SCALE_FLOOR * max(float(step.max(initial=0.0)), 1e-12)
        scale = np.maximum(step, floor_w)
        self.scale[:] = np.maximum(scale, SCALE_MEMORY * self.scale) if self.anchored else scale
        radius = np.empty(len(self.x0))
        least = anchor_radius(self.x0, self.e, inp, self.scale, radius)
        k = min(ANCHOR_ROWS, len(radius) - 1)
        near = np.argpartition(radius, k)[:k + 1] if k > 0 else np.arange(len(radius))
        near = near[np.argsort(radius[near], kind="stable")]
        self.n_near = len(near) - 1
        self.order[:self.n_near], self.radius[:self.n_near] = near[:-1], radius[near[:-1]]
        self.reach = float(radius[near[-1]])  # beyond this, some row not kept could pull
        self.anchor[:], self.n_extra, self.anchored = inp, 0, True
        return least

    def check(self, inp) -> tuple[float | None, int]:
        """What setting the slab's round-off negatives to zero at the increments ``inp`` (d,)
        leaves (None where a force pulls beyond round-off there), and the column that pulls
        most (-1: none). Only the forces that could have reached zero since the anchor are
        evaluated, and those changed by a hold since; where more could, every force, and the
        anchor moves here."""
        near = False
        if self.anchored and self.n_extra <= ANCHOR_ROWS:
            near, least, worst, negative = near_forces(self.x0, self.e, inp, self.anchor, self.scale,
                                                       self.radius[:self.n_near], self.order, self.reach, self.extra,
                                                       self.n_extra)
        if not near:
            least, worst, negative = self._anchor_at(inp)
        if least >= -ROUND_OFF_W:
            return negative, -1
        return None, worst

    def hold(self, column: int) -> bool:
        """Hold ``column`` at its force now, the other free columns of its contact taking its
        share from here on (their least change weighted by the slab's weights that leaves the
        contact's wrench as it is): False where they cannot (too few, or on a line)."""
        c = int(column)
        label = self.contact[c]
        group = self.members[self.starts[label]:self.starts[label + 1]]
        group = group[~self.held[group] & (group != c)]
        r = self.wrench.shape[2]
        if len(group) < r:
            return False
        w = self.response.weights[group]
        a_k = self.wrench[group, 0].T  # (r, k): on the upper brick
        g = (a_k * w) @ a_k.T
        try:
            lam = np.linalg.solve(g, self.wrench[c, 0])
        except np.linalg.LinAlgError:
            return False
        v = -w * (a_k.T @ lam)  # with a unit force more at c, no change of the contact's wrench
        # what the change leaves on both bricks (zero but for round-off)
        left_w = float(np.abs(np.tensordot(v, self.wrench[group], 1) + self.wrench[c]).max())
        if not left_w <= 1e-9:
            return False
        e_c = self.e[c].copy()
        shift = float(e_c @ self.inp)
        self.e[group] -= v[:, None] * e_c
        self.x0[group] += v * shift
        self.x0[c] += shift
        self.e[c] = 0.0
        self.held[c] = True
        if self.anchored:
            # the changed rows are checked from now on where they could reach zero from the anchor
            f = self.x0[group] + self.e[group] @ self.anchor
            near = group[f < self.reach * (np.abs(self.e[group]) @ self.scale)]
            if len(near):
                extra = np.union1d(self.extra[:self.n_extra], near)
                self.n_extra = len(extra)
                self.extra[:self.n_extra] = extra
        self.residual_w += left_w * abs(shift)
        self._hold_residual_w += left_w * float(np.abs(e_c).sum())
        self.holds += 1
        return True

    @property
    def residual_per_dof_w(self) -> float:
        """What the slab's map leaves per unit increment: ``E``'s when laid, and its holds'."""
        return self.response.residual_per_dof_w + self._hold_residual_w

    def forces(self) -> np.ndarray:
        """(its columns,) float >= 0: the slab's forces now (round-off negatives set to zero)."""
        return np.maximum(self.x0 + self.e @ self.inp, 0.0)

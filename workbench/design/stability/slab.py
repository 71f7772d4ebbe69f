"""One slab of a chain (:mod:`~workbench.design.stability.slab_chain`): its weighted least-norm
map, laid at some state, the increments handed to it since, the forces it holds where they are,
and its anchor, the state at which it last evaluated every force, from which a bound tells which
forces could have reached zero since. Its arrays live in the chain's :class:`SlabBuffers`, so
that one compiled step (:func:`~workbench.design.stability.slab_kernels.chain_step`) reads every
slab's."""

from __future__ import annotations

import mmap

import numpy as np

from workbench.design.stability.base_response import ROUND_OFF_W, BaseResponse
from workbench.design.stability.slab_kernels import adapt_scales, anchor_bounds, every_force, hold_column, near_forces

#: A slab keeps the forces this many nearest zero from its anchor in order; where the increments
#: reach further, or as many rows were changed by holds, every force is evaluated and the anchor
#: moves (measured on that column's 3,000 states: 256 rows 5.8 s, 512 rows 5.3 s, 1,024 6.1 s).
ANCHOR_ROWS = 512


#: Buffers from this size on are mapped in huge pages where the system offers them: a slab's map
#: is written to pages never touched before, and on this machine a first touch of a 4 KB page
#: cost 17 microseconds (a new slab's 2.4 MB map 10 ms; in 2 MB pages, 0.2 to 0.6 ms).
HUGE_PAGES_FROM_BYTES = 1 << 24


def _zeros(shape, dtype=float) -> np.ndarray:
    """``np.zeros(shape, dtype)``; a large one in anonymous memory advised into huge pages
    (Linux; elsewhere, or where the advice is refused, as numpy allocates it)."""
    size = int(np.prod(shape)) * np.dtype(dtype).itemsize
    if size < HUGE_PAGES_FROM_BYTES or not hasattr(mmap, "MADV_HUGEPAGE"):
        return np.zeros(shape, dtype)
    memory = mmap.mmap(-1, size, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
    try:
        memory.madvise(mmap.MADV_HUGEPAGE)
    except OSError:
        pass  # the pages stay small: still zeros
    return np.frombuffer(memory, dtype).reshape(shape)  # the array keeps the mapping alive


class SlabBuffers:
    """Every slab's arrays of one chain, as flat arrays with each slab's place in them, so that
    one compiled step reads them all (:func:`~workbench.design.stability.slab_kernels.chain_step`).

    A slab of the columns ``c0`` to ``c1`` on the bricks ``lowest`` to ``floor`` keeps its
    forces at ``x0[c0:c1]``, its increments and anchor at ``vec[r * lowest]`` (no more
    increments than its bricks' rows) and its nearest rows and held changes at ``[c0]``: places
    no two slabs share. Its map and what it hands on (at most ``cap`` increments, and no more
    bricks under it than columns) are placed one after the other in ``e`` and ``out`` as slabs
    are made (:meth:`place`), so that the pages touched are the maps' own; a slab laid anew
    keeps its places."""

    def __init__(self, n_columns: int, n_rows: int, cap: int):
        self.cap = cap
        #: the first free place in ``e`` and ``out``
        self.e_end = self.out_end = 0
        self.x0 = _zeros(n_columns)
        self.e = _zeros(n_columns * cap)
        self.out = _zeros(n_columns * cap)
        self.inp, self.anchor, self.scale, self.direction, self.staged = (_zeros(n_rows) for _ in range(5))
        self.radius = _zeros(n_columns)
        self.order = _zeros(n_columns, np.int64)
        self.near = _zeros((n_columns, 3))
        self.extra = _zeros(n_columns, np.int64)

    def place(self, e_size: int, out_size: int) -> tuple[int, int]:
        """Places for a new slab's map of ``e_size`` numbers and what it hands on, ``out_size``."""
        if self.e_end + e_size > len(self.e) or self.out_end + out_size > len(self.out):
            raise ValueError("the chain's buffers are full")
        at = self.e_end, self.out_end
        self.e_end += e_size
        self.out_end += out_size
        return at


class Slab:
    """One slab: its map (laid at some state, changed by the columns held since) and the
    increments handed to it since it was laid, its arrays in the chain's :class:`SlabBuffers`.

    response : the slab as it was laid (``response.x0``: its forces then).
    contacts : its columns' contacts: ``contact`` (m,) int, each column's (a label per upper and
        lower brick), ``members`` and ``starts`` (the columns of each, in order), and ``wrench``
        (m, 2, r) float, what a unit force along each column does to its upper brick and to its
        lower brick (zero on the ground)."""

    __slots__ = ("response", "c0", "vec", "e_at", "out_at", "x0", "e", "out", "inp", "anchor", "scale", "direction",
                 "staged", "radius", "order", "near", "extra", "n_near", "n_extra", "anchored", "reach", "tau",
                 "contact", "members", "starts", "wrench", "held", "residual_w", "_hold_residual_w", "holds",
                 "explicit")

    def __init__(self, response: BaseResponse, buffers: SlabBuffers, c0: int, vec: int, contacts,
                 residual_w: float = 0.0, like: Slab | None = None):
        self.response, self.c0, self.vec = response, c0, vec
        m, d, d_out = len(response.x0), len(response.dofs), len(response.out_dofs)
        if d > buffers.cap or d_out > m or d > len(buffers.inp) - vec:
            raise ValueError(f"a slab of {m} columns and {d} increments does not fit its place")
        if like is not None and like.e.shape == (m, d) and like.out.shape == (d_out, d):
            self.e_at, self.out_at = like.e_at, like.out_at
        else:
            self.e_at, self.out_at = buffers.place(m * d, d_out * d)
        self.x0 = buffers.x0[c0:c0 + m]
        self.e = buffers.e[self.e_at:self.e_at + m * d].reshape(m, d)
        self.out = buffers.out[self.out_at:self.out_at + d_out * d].reshape(d_out, d)
        self.inp, self.anchor, self.scale, self.direction, self.staged = (b[vec:vec + d] for b in (
            buffers.inp, buffers.anchor, buffers.scale, buffers.direction, buffers.staged))
        self.radius, self.order, self.near, self.extra = (b[c0:c0 + m] for b in (
            buffers.radius, buffers.order, buffers.near, buffers.extra))
        self.x0[:], self.e[:], self.out[:] = response.x0, response.e, response.out
        self.inp[:], self.anchor[:], self.scale[:], self.direction[:] = 0.0, 0.0, 1.0, 0.0
        self.n_near = self.n_extra = 0
        self.anchored, self.reach, self.tau = False, 0.0, 1.0
        self.explicit = False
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

        How far the increments may go from the anchor before a force could reach zero is
        bounded from three numbers a row (:func:`~workbench.design.stability.slab_kernels.near_forces`):
        its force, its change along the *direction* (the change from the anchor before to this
        one: the next is likely to be alike, as a slab deep in a column sees its load grow in
        one pattern) and its ``|E| s``, the most the rest of the change can move it, measured in
        the largest change of an increment over its scale ``s`` (d,). The scales follow the
        changes from one anchor to the next (any positive scales bound it); the
        :data:`ANCHOR_ROWS` rows nearest zero are kept in order."""
        if self.anchored:
            self.tau = adapt_scales(inp, self.anchor, self.scale, self.direction)
        else:
            self.scale[:], self.direction[:], self.tau = 1.0, 0.0, 1.0
        m = len(self.x0)
        radius, force, along_e, spread = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
        least = anchor_bounds(self.x0, self.e, inp, self.scale, self.direction, self.tau, radius, force, along_e,
                              spread)
        k = min(ANCHOR_ROWS, m - 1)
        near = np.argpartition(radius, k)[:k + 1] if k > 0 else np.arange(m)
        near = near[np.argsort(radius[near], kind="stable")]
        self.n_near = n = len(near) - 1
        self.order[:n], self.radius[:n] = near[:-1], radius[near[:-1]]
        self.near[:n, 0], self.near[:n, 1], self.near[:n, 2] = force[near[:-1]], along_e[near[:-1]], spread[near[:-1]]
        self.reach = float(radius[near[-1]])  # beyond this, some row not kept could pull
        self.anchor[:], self.n_extra, self.anchored = inp, 0, True
        return least

    def set_explicit(self, explicit: bool) -> None:
        """With no anchor, every force evaluated at every check (the chain's top slab, whose
        increments turn with each brick around the course above); its scales and direction
        still follow its increments state by state (the chain step keeps them, taking each
        state's increments as its anchor), so that once it is not, its first anchor's bounds are
        as good as if it had moved its anchor at every state."""
        if self.explicit and not explicit:
            # the anchor moves at the next check, from the last state's increments
            self.anchored, self.n_extra = True, ANCHOR_ROWS + 1
        self.explicit = explicit

    def check(self, inp) -> tuple[float | None, int]:
        """What setting the slab's round-off negatives to zero at the increments ``inp`` (d,)
        leaves (None where a force pulls beyond round-off there), and the column that pulls
        most (-1: none). Only the forces that could have reached zero since the anchor are
        evaluated, and those changed by a hold since; where more could, every force, and the
        anchor moves here. Every force, and no anchor, where the slab is :attr:`explicit`."""
        near = False
        if self.explicit:
            least, worst, negative = every_force(self.x0, self.e, inp)
            near = True
        elif self.anchored and self.n_extra <= ANCHOR_ROWS:
            near, least, worst, negative = near_forces(self.x0, self.e, inp, self.anchor, self.scale, self.direction,
                                                       self.tau, self.radius[:self.n_near], self.order, self.near,
                                                       self.reach, self.extra, self.n_extra)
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
        group, left_w, shift, e_sum = hold_column(c, self.members[self.starts[label]:self.starts[label + 1]],
                                                  self.held, self.wrench, self.response.weights, self.response.x0,
                                                  self.e, self.x0, self.inp)
        if group is None:
            return False
        if self.anchored:
            # the changed rows are checked from now on where they could reach zero from the anchor
            e_group = self.e[group]
            f, along = self.x0[group] + e_group @ self.anchor, e_group @ self.direction
            rate = np.maximum(-along, 0.0) + self.tau * (np.maximum(along, 0.0) + np.abs(e_group) @ self.scale)
            near = group[f < self.reach * rate * (1.0 + 1e-9)]
            if self.x0[c] < 0.0:  # held at a round-off negative: counted at every state
                near = np.append(near, c)
            if len(near):
                extra = np.union1d(self.extra[:self.n_extra], near)
                self.n_extra = len(extra)
                self.extra[:self.n_extra] = extra
        self.residual_w += left_w * abs(shift)
        self._hold_residual_w += left_w * e_sum
        self.holds += 1
        return True

    def arrays(self) -> tuple[np.ndarray, ...]:
        """Its places in the chain's buffers (a slab laid anew in them overwrites them)."""
        return (self.x0, self.e, self.out, self.inp, self.anchor, self.scale, self.direction, self.radius, self.order,
                self.near, self.extra)

    @property
    def residual_per_dof_w(self) -> float:
        """What the slab's map leaves per unit increment: ``E``'s when laid, and its holds'."""
        return self.response.residual_per_dof_w + self._hold_residual_w

    def forces(self) -> np.ndarray:
        """(its columns,) float >= 0: the slab's forces now (round-off negatives set to zero)."""
        return np.maximum(self.x0 + self.e @ self.inp, 0.0)

"""Continued load paths: the certificate of the state before, carried one brick further.

A build state differs from the one before by one brick on top. Given a compression-only
equilibrium ``x`` of the state before (a certificate that it stands), the new brick's weight is
passed down brick by brick, each brick handing the increment of what it carries to its supports
in proportion to the forces they already carry:

    dx_b = W_b A_b^T (A_b W_b A_b^T)^-1 du_b,
    W_b = x_b + share * mean(x_b) + blend * (sum(x_b) / sum(ref_b)) * ref_b

(``A_b`` (r, m): what a unit force along each of its m support columns does to the brick's r
equations; ``du_b``: the increment of its own load and of the reactions of the bricks above;
``ref_b``: a reference equilibrium's forces there, the complete column's interior solution, at
the size of what the brick carries now, or as it is for a brick that carries nothing yet). A
support whose force would pull is held at zero and the step solved again without it (an
active-set step). The split is exact for any positive weights, so a brick's weights and factor
are kept while what it carries stays within :data:`CONTINUATION_DRIFT` of what it carried when
they were made (deep in a column, almost every step).
Where a brick's carried wrench grows in proportion, its forces grow in proportion too and stay
compressions; deep in a column one brick more is a small relative change, so the increment
stays inside the forces already there. Weights of the forces alone drift: a support that keeps
gaining keeps gaining more, until a brick rests on one vertex and the next moment makes it pull
(measured on a 250-course `square`: from 313 bricks, against 1,721 with the reference's shape
30 times as heavy in the weights). This is the fixed rule of
:mod:`~workbench.design.stability.load_paths` with its weights renewed at every state from the
state's own certificate: a fixed rule's weights drift ever further from the loads of the states
it is applied to, and its errors grow as they go down (measured on a 250-course `square`: the
fixed rule's pull at the base grows about 2 % a course), where these weights follow the state.

The increment is exact algebra; every state it proves has all its forces >= 0 and its equations'
residual bounded by the sum of each brick's own residual as it was updated (accumulated, not
estimated). A brick whose increment would make a force pull stops the continuation: nothing is
proven either way, and the caller decides that state another way and may restart from its
certificate. The same kernel works without friction (r = 3: vertical force and the two tipping
moments; one column per vertex) and with it (r = 6; one column per edge of each vertex's
friction pyramid).

Two things keep a tall column's carrying going where brick by brick alone would pull: under a
floor a few courses below the top, a *base* answers what reaches it as one body
(:mod:`~workbench.design.stability.base_response`; vertical forces, from
``base_from_bricks``) or, with friction, a chain of slabs of a few courses each
(:mod:`~workbench.design.stability.slab_chain`, from ``slabs_from_bricks``); and a pull in the
bottom few courses is repaired by solving the bricks under a floor just above it at once, the
ground under them (their compression-only programme). All keep every force >= 0 and state their
residual.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from workbench.design.stability.base_response import ROUND_OFF_W, base_response
from workbench.design.stability.continuation_kernels import add_brick
from workbench.design.stability.load_paths import RESIDUAL_TOLERANCE_W
from workbench.design.stability.lp import interior_point
from workbench.design.stability.normal_equations import band_of
from workbench.design.stability.programmes import VertexColumns
from workbench.design.stability.slab_chain import TOP_WINDOW_SLABS, SlabChain

#: Weights: each column's force plus this share of the mean force of its brick's columns, so a
#: support carrying nothing yet can take a share of the increment, plus the reference's shape
#: this many times as heavy (measured on a 250-course `square`, the first step that would pull:
#: 1,211 bricks at 1, 1,569 at 10, 1,721 at 30).
CONTINUATION_SHARE = 1e-3
CONTINUATION_BLEND = 30.0
#: A brick's weights and the factor of its weighted normal matrix are used again while what it
#: carries stays within this share of what it carried when they were made.
CONTINUATION_DRIFT = 0.05


#: Over a base (:mod:`~workbench.design.stability.base_response`): its floor this many courses
#: under the top course, and a new floor laid after this many states (the bricks the top carries
#: brick by brick stay few; measured on a 625-course `square`, a base at the top course's floor
#: answered 1,100 to 1,400 states before a force of it would have pulled).
BASE_DEPTH_COURSES = 3
BASE_STATES = 512
#: A brick whose force would pull in one of the bottom :data:`GROUND_WINDOW_COURSES` courses is
#: answered by the programme of the courses up to :data:`GROUND_WINDOW_ABOVE` above it (measured
#: on a 100-course `concave-decagon` with friction: the three states the carrying could not take
#: failed in its second course, and each went to the whole state's programme, 0.4 to 1.4 s; with
#: the kept splits, a 200-course one failed once in its sixth course).
GROUND_WINDOW_COURSES = 8
GROUND_WINDOW_ABOVE = 3
#: A base that answered fewer states than this is not worth its factorisation: the next
#: :data:`BASE_PAUSE_STATES` states are carried through the whole column.
BASE_MIN_STATES = 16
BASE_PAUSE_STATES = 256
#: A state decided by its programme ends such a pause, unless a chain was given up within this
#: many states of being laid, this many states before or fewer (near a fall, where states go to
#: their programmes every second to fourth state, a chain laid after each failed within one or
#: two: measured on a 7-point star of 143 courses, 0.1 to 0.2 s a chain).
CHAIN_AFTER_PROGRAMME_STATES = 4
#: A pull in the top slab (:meth:`~workbench.design.stability.slab_chain.SlabChain.carry_top`)
#: gives the chain up all the same where its slabs were laid anew more than this many times a
#: state since it was laid: the whole state's programme and a new chain re-centre every slab's
#: forces, where the top courses' programme leaves the slabs under them as they drifted
#: (measured on a 167-course 6-point star: with no such limit, slabs laid anew 556 -> 817 and
#: their own programmes 52 -> 119, the sweep 13.1 -> 15.5 s; with it, 602 and 70, and on a
#: star turned 8 degrees a course, 156 slabs laid anew in 1,400 states, no change).
TOP_WINDOW_RELAYS_PER_STATE = 0.2


class Continuation:
    """The continuation of one programme's compression columns (see the module docstring).

    a_force : (r n, C) sparse, the compression columns of a dry programme (the vertical-force
        programme, r = 3, or the friction programme's pyramid edges, r = 6): a unit force along
        column c on its upper brick's rows and, negated, on its lower brick's; bricks in build
        order, columns sorted by upper brick.
    columns : the same columns by their geometry
        (:class:`~workbench.design.stability.programmes.VertexColumns`), which the carrying
        works from.
    brick_rhs : (r n,) float, each brick's loads (its weight, no moment).
    reference : (C,) float >= 0, the reference equilibrium's forces (None: none, the weights are
        the forces alone).
    reference_bricks : the bricks ``reference`` holds (None: all); a caller may write a larger
        one into :attr:`reference` in place as the states reach them.
    layer : (n,) int, each brick's course, non-decreasing; with ``base_from_bricks``, states of
        that many bricks and more are carried down to a floor :data:`BASE_DEPTH_COURSES` courses
        under the top only, the base under it answering as one body
        (:mod:`~workbench.design.stability.base_response`), a new floor laid every
        :data:`BASE_STATES` states or where the base would pull.
    brick_order : (n,) int, the bricks in the order a chain's slabs take their rows in
        (:class:`~workbench.design.stability.slab_chain.SlabChain`; None: build order).
    """

    def __init__(self, a_force, columns: VertexColumns, brick_rhs, reference=None, layer=None,
                 base_from_bricks: int | None = None, slabs_from_bricks: int | None = None,
                 reference_bricks: int | None = None, brick_order=None):
        a = a_force.tocsc()
        a.sort_indices()
        self._a = a
        r, n_e = len(columns.rows), len(columns.directions)
        self.r, self.n_bricks = r, a.shape[0] // r
        n_c = a.shape[1]
        if n_c != n_e * (len(columns.lower)) or len(columns.first_vertex) != self.n_bricks + 1:
            raise ValueError(f"columns must describe the {n_c} columns of a_force on {self.n_bricks} bricks")
        vertical = list(columns.rows) == [2, 3, 4] and np.array_equal(columns.directions, [[0.0, 0.0, 1.0]])
        if list(columns.rows) != [0, 1, 2, 3, 4, 5] and not vertical:
            raise ValueError("columns must keep all six rows, or rows (2, 3, 4) with one vertical direction")
        self.first_column = n_e * np.asarray(columns.first_vertex, np.int64)
        #: (C,) int: the brick each column carries, and the brick under it (-1: the ground).
        self.column_upper = np.repeat(np.arange(self.n_bricks), np.diff(self.first_column))
        self.low_brick = np.repeat(np.asarray(columns.lower, np.int64), n_e)
        self.rhs = np.asarray(brick_rhs, float).reshape(self.n_bricks, r).copy()
        self.reference = np.zeros(n_c) if reference is None else np.asarray(reference, float)
        self.reference_bricks = self.n_bricks if reference_bricks is None else int(reference_bricks)
        self._x = np.zeros(n_c)
        self.k = 0
        self._residual_w = 0.0
        #: The brick whose force would have pulled at the last ``add`` that failed.
        self.failed_brick = -1
        self._du = np.zeros((self.n_bricks, r))
        self._factor, self._factor_total = np.zeros((self.n_bricks, r, r)), np.zeros(self.n_bricks)
        self._weight, self._held = np.zeros(n_c), np.zeros(n_c, bool)
        self._first_vertex = np.ascontiguousarray(columns.first_vertex, np.int64)
        self._offset_upper = np.ascontiguousarray(columns.offset_upper, float)
        self._offset_lower = np.ascontiguousarray(columns.offset_lower, float)
        self._vertex_lower = np.ascontiguousarray(columns.lower, np.int64)
        self._directions = np.ascontiguousarray(columns.directions, float)
        self._rows = np.ascontiguousarray(columns.rows, np.int64)
        self._force = np.empty((max(1, int(np.diff(self._first_vertex).max(initial=1))), 3))
        self._new = np.zeros(n_c)
        self._pending = np.zeros(self.n_bricks * r)
        self._layer = None if layer is None else np.asarray(layer, np.int64)
        self._brick_order = brick_order
        self.base_from_bricks = base_from_bricks if layer is not None else None
        self._base = None
        self._base_until = self._base_started = self._no_base_until = 0
        # the state a chain was last given up at within CHAIN_AFTER_PROGRAMME_STATES of being laid
        self._lifted_at = -CHAIN_AFTER_PROGRAMME_STATES - 1
        self.slabs_from_bricks = slabs_from_bricks if layer is not None else None
        self._chain: SlabChain | None = None
        self._box, self._tight, self._clipped_w = None, None, 0.0
        #: Bases laid, the states proven over one, and repairs near the ground.
        self.bases = self.over_base = self.ground_repairs = 0
        self._ground_bands: dict[int, object] = {}  # a repair's band by its floor (_repair_near_ground)

    @property
    def x(self) -> np.ndarray:
        """(C,) float >= 0: the current state's certificate (a copy while a base answers)."""
        if self._chain is not None:
            self._chain.write()
        if self._base is None:
            return self._x
        out = self._x.copy()
        out[:self._base.n_columns] = self._base_forces()[0]
        return out

    @property
    def residual_w(self) -> float:
        """Bound of the current certificate's largest equation residual, brick weights."""
        chain = 0.0 if self._chain is None else self._chain.residual_w
        if self._base is None:
            return self._residual_w + chain
        return self._residual_w + self._base_residual_w()

    def restart(self, k: int, x, residual_w: float) -> None:
        """Continue from the state of the first ``k`` bricks with its certificate ``x`` (C,) >= 0
        (its later columns 0) whose residual is ``residual_w`` brick weights."""
        x = np.asarray(x, float)
        if x.shape != self._x.shape or np.any(x < 0):
            raise ValueError(f"x must be {len(self._x)} forces >= 0")
        self._base = self._chain = None
        # a base or chain that failed soon paused them while carrying brick by brick was the
        # cheaper way on; a state decided by its programme shows it is not: lay them again at
        # once (measured on a 150-course 6-point star: 160 of its 1,800 states to their
        # programmes, 0.4 s each, during such pauses), unless one laid so just failed at once
        if k - self._lifted_at > CHAIN_AFTER_PROGRAMME_STATES:
            self._no_base_until = 0
        self._x[:] = x
        self._x[self.first_column[k]:] = 0.0
        self.k, self._residual_w = int(k), float(residual_w)

    def add(self) -> bool:
        """Carry the certificate to the next state (one brick more). True: the new state is
        proven to stand (``x`` is its certificate); False: the increment would pull somewhere,
        and the certificate is left as it was (of the state before)."""
        if self.k >= self.n_bricks:
            raise ValueError("every brick is already placed")
        if self._chain is None and self._chain_due():
            self._lay_chain()
        if self._chain is not None:
            if self._add_over_chain():
                return True
            self._lift_chain()  # the whole column's certificate of this state, carried anew
        for _ in range(2):
            if self._base is None and self._base_due():
                self._lay_base()
            if self._base is None:
                break
            if self._add_over_base():
                return True
            self._lift_base()  # back to the whole column's certificate of this state; once more anew
        return self._add(0) or self._repair_near_ground()

    def _add(self, floor: int) -> bool:
        """The kernel's step, down to ``floor`` (what reaches the bricks under it is added to
        ``_pending``)."""
        for fresh in (False, True):
            if fresh:
                # the splits kept are not the ones made anew: once more with every brick's anew
                self._factor_total[:] = 0.0
            residual = add_brick(self.k, self._x, self._du, self._new, self._first_vertex, self._offset_upper,
                                 self._offset_lower, self._vertex_lower, self._directions, self._rows, self.rhs,
                                 CONTINUATION_SHARE, self.reference, CONTINUATION_BLEND, CONTINUATION_DRIFT,
                                 self._factor, self._factor_total, self._weight, self._held, self._force, floor,
                                 self._pending)
            if residual >= 0:
                break
        if residual < 0:
            self.failed_brick = int(-1.0 - residual)
            return False
        self.k += 1
        self._residual_w += residual
        return True

    # ----- near the ground ------------------------------------------------------------------
    def _repair_near_ground(self) -> bool:
        """Where carrying brick by brick would pull in the bottom courses (as it does from time
        to time deep under a tall column), the new brick's weight is carried down to a floor a
        few courses above the failing brick, and the bricks under that floor are given new
        forces at once by their own programme (compressions only, the ground under them):
        False (nothing changed) where the failure is higher up or that programme has no
        solution."""
        b = self.failed_brick
        if self._layer is None or b < 0 or self._layer[b] >= GROUND_WINDOW_COURSES:
            return False
        floor = int(np.searchsorted(self._layer, self._layer[b] + GROUND_WINDOW_ABOVE))
        if floor > self.k:
            return False  # the window would hold the new brick: that is the state's own programme
        c0, c1, rows = self.first_column[floor], self.first_column[self.k + 1], self.r * floor
        above, residual = self._x[c0:c1].copy(), self._residual_w
        self._pending[:rows] = 0.0
        if not self._add(floor):
            return False
        a = self._a
        window = sp.csc_matrix((a.data[:a.indptr[c0]], a.indices[:a.indptr[c0]], a.indptr[:c0 + 1]), shape=(rows, c0))
        load = window @ self._x[:c0] + self._pending[:rows]
        self._pending[:rows] = 0.0
        ub = np.full(c0, np.inf)
        if floor not in self._ground_bands:  # the same bricks' columns each time: their band once
            self._ground_bands[floor] = band_of(window, ub)
        x = interior_point(window, np.zeros(c0), ub, load, f"compression forces of the bottom {floor} bricks",
                           allow_infeasible=True, band=self._ground_bands[floor])
        error = np.inf if x is None else float(np.abs(window @ x - load).max(initial=0.0))
        if error > RESIDUAL_TOLERANCE_W * floor:
            self.k -= 1
            self._x[c0:c1], self._residual_w = above, residual
            return False
        self._x[:c0] = x
        self._residual_w += error
        self.ground_repairs += 1
        return True

    # ----- over a chain of slabs (with friction) --------------------------------------------
    def _chain_due(self) -> bool:
        return (self.slabs_from_bricks is not None and self.k >= max(self.slabs_from_bricks, self._no_base_until)
                and self.k < self.n_bricks)

    def _lay_chain(self) -> None:
        floor = int(np.searchsorted(self._layer, self._layer[self.k - 1] - BASE_DEPTH_COURSES))
        chain = SlabChain(self._a, self.r, self.first_column, self.low_brick, self._layer, self._x, self.reference,
                          self._brick_order)
        if floor < 1 or not chain.lay(floor):
            self._no_base_until = self.k + BASE_PAUSE_STATES
            return
        self._chain, self._base_started = chain, self.k
        self._pending[:] = 0.0
        self.bases += 1

    def _add_over_chain(self) -> bool:
        """One brick more, carried down to the chain's floor, the slabs answering: False
        (nothing changed) where that would pull in a slab or above them."""
        chain = self._chain
        floor = chain.floor
        c0, c1 = self.first_column[floor], self.first_column[self.k + 1]
        above, residual = self._x[c0:c1].copy(), self._residual_w
        carried = self._add(floor)
        if carried:
            d_f = self._pending[chain.dofs].copy()
            self._pending[chain.dofs] = 0.0
            carried = chain.carry(d_f)
            if not carried:
                self.k -= 1
                self._x[c0:c1], self._residual_w = above, residual
        else:
            chain.failed_slab = -1  # above the chain
        if not carried:
            # a pull in the top courses or the top slab: their own programme, the top slab's (or
            # two's) with them. Not deeper down: the programme of a whole state and a new chain
            # answer more states then (measured on a 6-point star of 167 courses: its bottom slab
            # failed again at nearly every state, where a new chain answered 140)
            drifted = chain.relaid > TOP_WINDOW_RELAYS_PER_STATE * max(chain.carried, 1)
            if chain.failed_slab >= TOP_WINDOW_SLABS or drifted or not chain.carry_top(self.k + 1, self.rhs.ravel()):
                self._x[c0:c1] = above
                return False
            self.k += 1
            self._factor_total[floor:self.k] = 0.0  # their forces are new: so are their splits
        self.over_base += 1
        if self._layer[self.k - 1] - self._layer[floor] >= chain.courses + BASE_DEPTH_COURSES:
            # a new top slab out of the bricks carried one by one (where it cannot be laid, they
            # are carried so a while longer)
            chain.push(int(np.searchsorted(self._layer, self._layer[floor] + chain.courses)))
        return True

    def _lift_chain(self) -> None:
        self._residual_w += self._chain.write()
        if self.k - self._base_started < BASE_MIN_STATES:
            self._no_base_until = self.k + BASE_PAUSE_STATES
        if self.k - self._base_started < CHAIN_AFTER_PROGRAMME_STATES:
            self._lifted_at = self.k
        self._chain = None
        self._pending[:] = 0.0

    # ----- over a base ----------------------------------------------------------------------
    def _base_due(self) -> bool:
        return (self.base_from_bricks is not None and self.k >= max(self.base_from_bricks, self._no_base_until)
                and self.k < self.n_bricks)

    def _lay_base(self) -> None:
        top = self._layer[self.k - 1]
        floor = int(np.searchsorted(self._layer, top - BASE_DEPTH_COURSES))
        until = min(self.n_bricks, self.k + BASE_STATES)
        if floor < 1:
            self._no_base_until = self.k + BASE_PAUSE_STATES
            return
        # every base brick a brick of the states to come rests on
        lower = self.low_brick[self.first_column[floor]:self.first_column[until]]
        bricks = np.unique(lower[(lower >= 0) & (lower < floor)])
        dofs = (self.r * bricks[:, None] + np.arange(self.r)).ravel()
        base = base_response(self._a, self.r, self.first_column, self._x, floor, dofs)
        if base is None:
            self._no_base_until = self.k + BASE_PAUSE_STATES
            return
        self._base, self._base_until, self._base_started = base, until, self.k
        self._pending[:] = 0.0
        self._box, self._tight, self._clipped_w = None, None, 0.0
        self.bases += 1

    def _base_forces(self):
        """The base's forces now, negatives within round-off set to zero, and the residual they
        add (:meth:`_base_residual_w`)."""
        f = self._base.forces(self._pending[self._base.dofs])
        np.maximum(f, 0.0, out=f)  # only tight forces can be negative: counted in _clipped_w
        return f, self._base_residual_w()

    def _base_residual_w(self) -> float:
        """What the base adds to the residual: ``E``'s bound at the increments now and what
        setting its forces within round-off below zero to zero leaves."""
        base = self._base
        size = float(np.abs(self._pending[base.dofs]).max(initial=0.0))
        return base.residual_per_dof_w * size + base.column_scale * self._clipped_w

    def _add_over_base(self) -> bool:
        """One brick more, carried down to the floor, the base answering: False (nothing changed)
        where that would pull in the base or above it, or the base has answered its states."""
        base = self._base
        if self.k >= self._base_until:
            return False
        c0, c1 = self.first_column[base.floor], self.first_column[self.k + 1]
        above, d_f = self._x[c0:c1].copy(), self._pending[base.dofs].copy()
        residual = self._residual_w
        carried = self._add(base.floor)  # a failed step changes nothing
        if carried and self._base_stands():
            self.over_base += 1
            return True
        if carried:
            self.k -= 1
            self._x[c0:c1], self._pending[base.dofs], self._residual_w = above, d_f, residual
        return False

    def _base_stands(self) -> bool:
        """No base force pulls at the current increments (beyond round-off)."""
        base = self._base
        d_f = self._pending[base.dofs]
        if self._tight is None or np.any(d_f < self._box[0]) or np.any(d_f > self._box[1]):
            # twice as far as each increment has gone, and a quarter of the largest either way,
            # so the box is grown a few dozen times a base (152 times for a 5,000-brick `square`)
            margin_w = 0.25 * max(float(np.abs(d_f).max(initial=0.0)), 1.0)
            self._box = np.minimum(2.0 * d_f, -margin_w), np.maximum(2.0 * d_f, margin_w)
            tight = base.tight(*self._box)
            self._tight = base.x0[tight], np.ascontiguousarray(base.e[tight])
        x0, e = self._tight
        f = x0 + e @ d_f
        if len(f) and float(f.min()) < -ROUND_OFF_W:
            return False
        self._clipped_w = float(-f[f < 0].sum())
        return True

    def _lift_base(self) -> None:
        """The whole column's certificate of the current state, the base's part made explicit."""
        f, residual = self._base_forces()
        self._x[:self._base.n_columns] = f
        self._residual_w += residual
        if self.k - self._base_started < BASE_MIN_STATES:
            self._no_base_until = self.k + BASE_PAUSE_STATES
        self._base = None
        self._pending[:] = 0.0

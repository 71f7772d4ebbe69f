"""The base of a tall column as a chain of slabs, each answering what the one above hands it.

Carried brick by brick with friction, a column of a few hundred courses stops standing in the
carrying long before it stops standing in fact (measured on a 300-course `concave-decagon`: from
about 230 courses on, nearly every state): each brick splits its increment by itself, so a change
that sums to nothing over a course (one brick more, its neighbour less) grows on its way down,
where an elastic body would let it die out. One body for the whole base, as the vertical forces
have (:mod:`~workbench.design.stability.base_response`), spreads a change as it should, but with
friction a lightly loaded pyramid edge soon pulls (20 to 35 states), and a new factorisation of
the whole base each time costs more than the states it answers.

So the base is cut into *slabs* of :data:`SLAB_COURSES` courses. Each slab answers the
increments ``dF`` handed to its top course by the weighted least-norm solution of its own
equations (``dx = E dF``, weighted by its forces when it was laid and a little of the complete
column's spread shape, the lightest of them held where they are), and hands on ``out dF`` to
the slab under it (what the bricks under it must carry more, exactly ``-A_below E dF``); the
lowest slab rests on the ground. Where a force of a
slab would pull, it is *held* where it is and the other columns of its contact take its share
(the least change, in the slab's weights, that leaves the contact's wrench as it is: a change of
a few rows of ``E``); where that is not enough, the slab is laid anew from its forces now (its
weights follow its load, a few milliseconds); where it pulls even then, its forces are made
anew by its own compression-only programme, the slab under it taken as rigid, and what it hands
on changes with them; where it cannot carry its load so, it and the slabs above it (one, then
three) are solved at once, the load on the top one's as the chain handed it. Only where that
has no solution is the chain given up. New slabs are cut from the courses carried brick by
brick as the column grows.

Every state's forces are exact algebra up to each slab's stated residual (``E``'s, computed when
it was laid, times the increments since; what each hold's change leaves, computed; and what was
set to zero within round-off), summed over the slabs and their earlier layings. Each slab
evaluates only the forces that could have reached zero since it last evaluated them all (its
*anchor*): from there, a force moves by its row's change along the increments' last
direction, and by at most its row's ``|E| s`` per unit of the rest's largest part over its
scales ``s``.
"""

from __future__ import annotations

import numpy as np

from workbench.design.stability.base_response import (
    ROUND_OFF_W,
    base_response,
    recentred,
)
from workbench.design.stability.slab import ANCHOR_ROWS, Slab, SlabBuffers
from workbench.design.stability.slab_kernels import chain_step, commit_staged
from workbench.design.stability.window_programme import least_change

#: Courses of a slab (the lowest one takes up to half as many more rather than leave a thin one).
#: Measured on a 500-course `concave-decagon` carried three courses deep: slabs of 16 courses
#: failed at state 1,212 (its top slab, under rough increments from 17 courses carried brick by
#: brick), of 4 at state 2,255 (a slab deep down); of 8, all 5,000 states stood.
SLAB_COURSES = 8
#: A force under this share of its brick's mean force when its slab is laid is held where it is
#: (weight zero): the lightest forces are the ones that pull first, and a force that cannot move
#: need not be checked (measured, 3,000 states of a 500-course `concave-decagon`: 7.6 -> 6.1 s;
#: at 0.2 the carrying failed at state 1,203).
SLAB_LIGHT = 0.05
#: A slab's forces that would pull are held, up to this many a state and this many since it was
#: laid; then it is laid anew.
HOLDS_PER_STATE = 8
SLAB_HOLDS = 1024
#: A slab's forces are made anew by its own programme at most once in this many states (measured
#: on a 1,000-course `concave-decagon`: the bottom slabs, so solved, failed again at nearly every
#: state from 3,077 to 3,158, at 50 to 100 ms each).
RESOLVE_PAUSE = 64
#: A slab's weights: its forces when laid plus this many times the reference's shape at the size
#: of what each brick carries (the continuation's reference, the complete column's interior
#: solution), so that its answers keep near that spread shape rather than drift with its own
#: forces. Measured on a 1,000-course `concave-decagon` (10,000 states): relays 661 -> 381 and
#: no state left to its programme (2 without); 0.1 and 0.3 alike, but 0.5 left 35 states to
#: their programmes, and 1.0 20 of a 500-course one.
SLAB_BLEND = 0.2
#: The top slab, laid anew, is first moved towards the reference's shape (each brick's at the
#: size of what it carries), what rests on it and what it rests on as they were
#: (:func:`~workbench.design.stability.base_response.recentred`): in weights of its forces plus
#: this share of that shape, this much of the way to where a force would reach zero. Its forces
#: came from the courses carried brick by brick and its own map, and drift from that shape; the
#: slabs under it, handed what it hands on, drift with it. Measured on a 2,004-brick 6-point
#: star (97 such layings): slabs laid anew 602 -> 257, chains given up 7 -> 0, its states 15.0
#: and 12.8 -> 7.7 and 7.9 s on one process (A/B, alternately), 7.5 and 9.4 -> 6.8 and 7.0 s on
#: two; a 4,000-brick 5-point star of radius ratio 0.4 9.7 -> 4.8 s (513 -> 154); the 10,000-
#: brick `concave-decagon`, the 7-point star and the preset turned 8 degrees a course as before.
#: Shares of 0.001, 0.01 and 0.03 alike (262 to 269 layings anew), 0.2 none (598); a step of 0.5
#: rather than 0.9, 316. The slabs under it so moved as well, or the top slab also as it is cut:
#: no fewer (269 and 285); towards an even share of each brick's load rather than the
#: reference's shape: none.
RECENTRED_SHARE = 0.01
RECENTRED_STEP = 0.9
#: Where the top courses would make a force pull, the programme of those above the floor and of
#: the top slab is tried, then of the top two (:meth:`SlabChain.carry_top`).
TOP_WINDOW_SLABS = 2


class SlabChain:
    """The slabs under ``floor``, top first, of the compression columns ``a_force`` (r n, C) CSC
    (see :func:`~workbench.design.stability.base_response.base_response`); ``x`` (C,) is the
    continuation's certificate, whose slab columns the chain writes when a slab is laid anew or
    the chain is given up (:meth:`write`), ``low_brick`` (C,) each column's lower brick (-1: the
    ground), ``layer`` (n,) each brick's course and ``reference`` (C,) >= 0 the shape a slab's
    weights take :data:`SLAB_BLEND` of (None: none). ``brick_order`` (n,) int: the bricks in the
    order a slab's rows are taken in (:func:`~workbench.design.stability.base_response.
    base_response`; None: build order)."""

    def __init__(self, a_force, r: int, first_column, low_brick, layer, x, reference=None, brick_order=None):
        self._a, self.r, self._first_column = a_force, r, first_column
        self._low_brick, self._layer, self._x = low_brick, layer, x
        self._reference, self._brick_order = reference, brick_order
        # a slab's increments are r per brick of a course (two, where a course is not whole)
        cap = 2 * r * int(np.bincount(np.asarray(layer, np.int64)).max(initial=1))
        self._buffers = SlabBuffers(a_force.shape[1], a_force.shape[0], cap)
        self.slabs: list[Slab] = []
        self._meta: dict[str, np.ndarray] = {}
        #: Courses of a slab (:meth:`lay`), and of one cut from the top (:meth:`push`).
        self.courses = SLAB_COURSES
        #: Slabs laid anew because a force would have pulled, slabs whose forces were made anew
        #: by their own programme, and slabs laid in all.
        self.relaid = self.resolved = self.laid = 0
        #: States carried by the programme of their top courses (:meth:`carry_top`), and the slab
        #: whose force would have pulled at the last :meth:`carry` that failed.
        self.top_windows, self.failed_slab = 0, -1
        #: States carried, and the state each run of slabs (by its floor and lowest brick) was last
        #: solved at.
        self.carried = 0
        self._resolved_at: dict[tuple[int, int], int] = {}

    @property
    def floor(self) -> int:
        """The first brick above the chain."""
        return self.slabs[0].response.floor

    @property
    def dofs(self) -> np.ndarray:
        """The dofs (r brick + row) the bricks above the chain hand their increments to."""
        return self.slabs[0].response.dofs

    @property
    def residual_w(self) -> float:
        """Bound of the largest equation residual the slabs' forces leave, brick weights."""
        m = self._meta
        return float(m["fixed"].sum() + m["rate"] @ m["size"] + m["scale_w"] @ m["negative"])

    def _dofs_under(self, floor: int) -> np.ndarray:
        """Every dof under ``floor`` that a column of a brick from ``floor`` on touches."""
        lower = self._low_brick[self._first_column[floor]:]
        bricks = np.unique(lower[(lower >= 0) & (lower < floor)])
        return (self.r * bricks[:, None] + np.arange(self.r)).ravel()

    def _slab(self, lowest: int, floor: int, dofs, out_dofs=None, residual_w: float = 0.0,
              like: Slab | None = None) -> Slab | None:
        """A slab of the bricks ``lowest`` to ``floor`` from the forces in ``x`` now (in its place
        in the buffers: a slab laid anew replaces the one there, ``like``, whose contacts it
        shares)."""
        response = base_response(self._a, self.r, self._first_column, self._x, floor, dofs, lowest, out_dofs,
                                 share=0.0, light=SLAB_LIGHT, reference=self._reference, blend=SLAB_BLEND,
                                 brick_order=self._brick_order)
        if response is None:
            return None
        fc, r = self._first_column, self.r
        if like is not None:
            contacts = like.contact, like.members, like.starts, like.wrench
        else:
            upper = np.repeat(np.arange(floor - lowest), np.diff(fc[lowest:floor + 1]))
            lower = self._low_brick[fc[lowest]:fc[floor]]
            contact = np.unique(upper * (len(self._layer) + 1) + lower + 1, return_inverse=True)[1]
            members = np.argsort(contact, kind="stable")
            starts = np.searchsorted(contact[members], np.arange(contact.max(initial=-1) + 2))
            a = self._a[:, fc[lowest]:fc[floor]]
            column = np.repeat(np.arange(a.shape[1]), np.diff(a.indptr))
            on_lower = (a.indices // r != upper[column] + lowest).astype(np.int64)
            wrench = np.zeros((a.shape[1], 2, r))
            wrench[column, on_lower, a.indices % r] = a.data
            contacts = contact, members, starts, wrench
        try:
            slab = Slab(response, self._buffers, int(fc[lowest]), r * lowest, contacts, residual_w, like)
        except ValueError:
            return None
        self.laid += 1
        return slab

    def lay(self, floor: int, courses: int | None = None) -> bool:
        """Slabs of ``courses`` courses (:data:`SLAB_COURSES`) from ``floor`` down to the ground,
        from the forces in ``x`` now: False (no chain) where a slab's equations are too
        ill-conditioned."""
        courses = courses or SLAB_COURSES
        self.slabs, dofs, self.courses = [], self._dofs_under(floor), courses
        while floor > 0:
            lowest = int(np.searchsorted(self._layer, self._layer[floor - 1] + 1 - courses))
            if self._layer[lowest] < courses // 2:
                lowest = 0  # the lowest slab takes what is left rather than leave a thin one
            slab = self._slab(lowest, floor, dofs)
            if slab is None:
                self.slabs = []
                return False
            self.slabs.append(slab)
            dofs, floor = slab.response.out_dofs, lowest
        self._rebuild()
        return True

    def push(self, floor: int) -> bool:
        """A new top slab of the bricks from :attr:`floor` up to ``floor``, from their forces in
        ``x`` now: False (the chain as it was) where its equations are too ill-conditioned."""
        slab = self._slab(self.floor, floor, self._dofs_under(floor), out_dofs=self.dofs)
        if slab is None:
            return False
        self.slabs.insert(0, slab)
        size, negative = self._meta["size"], self._meta["negative"]
        self._rebuild()
        self._meta["size"][1:], self._meta["negative"][1:] = size, negative
        return True

    _META = ("c0", "e_at", "out_at", "m", "d", "vec", "d_out", "n_near", "n_extra", "reach", "tau", "fixed", "rate",
             "scale_w", "size", "negative")

    def _rebuild(self) -> None:
        """Each slab's place and numbers, in chain order, as the compiled step reads them."""
        n = len(self.slabs)
        self._meta = {name: np.zeros(n, np.int64 if name in self._META[:9] else float) for name in self._META}
        for j in range(n):
            self._sync(j)

    def _sync(self, j: int) -> None:
        """Slab ``j``'s numbers into the compiled step's (after its anchor moved, a force of it
        was held or it was laid anew)."""
        m, slab = self._meta, self.slabs[j]
        # The top slab's increments come from the courses carried brick by brick above it and
        # turn with each brick around the course: measured on a 500-course `concave-decagon`, its
        # anchor moved at 4,175 of its 4,369 states (the next slab's every 1 to 4), so it has none
        slab.set_explicit(j == 0)
        anchored = slab.anchored and slab.n_extra <= ANCHOR_ROWS
        for name, value in (("c0", slab.c0), ("e_at", slab.e_at), ("out_at", slab.out_at), ("m", len(slab.x0)),
                            ("d", len(slab.inp)), ("vec", slab.vec), ("d_out", len(slab.out)), ("n_near", slab.n_near),
                            ("n_extra", -2 if slab.explicit else slab.n_extra if anchored else -1),
                            ("reach", slab.reach), ("tau", slab.tau),
                            ("fixed", slab.residual_w), ("rate", slab.residual_per_dof_w),
                            ("scale_w", slab.response.column_scale)):
            m[name][j] = value

    def carry(self, d_f) -> bool:
        """Hand the increments ``d_f`` (at :attr:`dofs`) down the chain: True where no slab's
        force pulls (a slab's that would is held, or the slab laid anew, or its forces made anew
        by its own programme), False where one does even then (every slab's forces as they
        were: only maps may have changed)."""
        m, self.failed_slab = self._meta, -1
        return self._carry_from(0, d_f, [], (m["size"].copy(), m["negative"].copy()))

    def _carry_from(self, j: int, d_f, restores: list, before) -> bool:
        """:meth:`carry` from slab ``j`` on (the slabs above it have their increments staged);
        on failure every slab is put back as ``restores`` and ``before`` (the slabs' sizes and
        negatives) had them."""
        m, b, n = self._meta, self._buffers, len(self.slabs)
        while True:
            j, d_f = chain_step(j, d_f, m["c0"], m["e_at"], m["out_at"], m["m"], m["d"], m["vec"], m["d_out"],
                                m["n_near"], m["n_extra"], m["reach"], m["tau"], b.x0, b.e, b.out, b.inp, b.anchor,
                                b.scale, b.direction, b.staged, b.radius, b.order, b.near, b.extra, ROUND_OFF_W,
                                m["negative"], m["size"])
            if j == n:
                break
            answer = self._answer(j, d_f)  # an anchor to move, a force to hold, a slab to lay anew
            self._sync(j)
            slab = self.slabs[j]
            if answer is not None:
                slab.staged[:], m["negative"][j] = answer
                m["size"][j] = float(np.abs(answer[0]).max(initial=0.0))
                d_f = slab.out @ d_f
            else:
                d_f = self._resolve(j, d_f, restores)
                if d_f is None:
                    self.failed_slab = j
                    self._undo(restores)
                    m["size"][:], m["negative"][:] = before
                    return False
            j += 1
        commit_staged(m["vec"], m["d"], b.inp, b.staged)
        self.carried += 1
        return True

    def _resolve(self, j: int, d_f, restores: list):
        """Slab ``j``'s forces made anew for its load with ``d_f`` more, by its own
        compression-only programme, the bricks under it taken as rigid; where that has no
        solution or was made too recently (:data:`RESOLVE_PAUSE`), slab ``j`` and the one above
        it at once, then the three above it, the load on the top one's top as the chain handed
        it this state (the slabs above share the change, where slab ``j`` alone cannot carry
        what it is handed). The slabs are laid anew from those forces, and what ``j`` hands on
        changes with them.
        Returns those changes (at its ``out_dofs``), or None where no such forces exist (the
        slabs as they were). ``restores`` gets what puts each slab back as it was."""
        for first in (j, j - 1, j - 3):
            if first >= 0:
                handed = self._solve_slabs(first, j, d_f, restores)
                if handed is not None:
                    return handed
        return None

    def _solve_slabs(self, first: int, j: int, d_f, restores: list):
        """Slabs ``first`` to ``j`` made anew by their compression-only programme (see
        :meth:`_resolve`): the changes ``j`` hands on, or None."""
        window = self.slabs[first:j + 1]
        top, bottom, r = window[0].response, window[-1].response, self.r
        key = (top.floor, bottom.lowest)
        if self._resolved_at.get(key, -RESOLVE_PAUSE) > self.carried - RESOLVE_PAUSE:
            return None  # its programme's forces did not last: the state is decided another way
        self._resolved_at[key] = self.carried
        before = np.concatenate([slab.forces() for slab in reversed(window)])  # columns by upper brick
        cols, a = self._window(bottom.lowest, top.floor)
        load = a @ before
        # what the slabs carry more this state: handed to the top one (those above j have taken
        # theirs in: their staged increments)
        load[top.dofs - r * bottom.lowest] += d_f if first == j else window[0].staged - window[0].inp
        x = least_change(a, self._low_brick, self._first_column, self.r, bottom.lowest, top.floor, before, load,
                         self._brick_order)
        if x is None or not self._lay_window(first, j, x[0], x[1], restores):
            return None
        self.resolved += 1
        return -(cols[bottom.out_dofs] @ (x[0] - before))

    def carry_top(self, top: int, rhs) -> bool:
        """The state of the first ``top`` bricks where its new brick, carried brick by brick to
        :attr:`floor` and down the chain, would make a force pull: the bricks above the floor
        and the top slab (then the top :data:`TOP_WINDOW_SLABS`) given new forces at once by
        their compression-only programme, their loads their own (``rhs`` (r n,) float, each
        brick's), what rests on the slab under them changed as little as can be and that
        change carried down the rest of the chain. The forces above the floor are written into
        ``x``. False where none of these stands (every slab as it was; ``x`` above the floor
        may have changed: the caller puts it back).

        Measured on 2,000-brick stars (a 6-point one and the preset turned 8 degrees a course):
        13 and 28 of their chains given up, nearly all in their top slab, under a pattern of load
        the courses carried brick by brick hand it that a least-norm map of the slab alone
        cannot take, and each such state went to the programme of all its bricks and a new
        chain (0.2 to 0.5 s)."""
        m, fc, r, floor = self._meta, self._first_column, self.r, self.floor
        sizes = m["size"].copy(), m["negative"].copy()
        above = self._x[fc[floor]:fc[top]].copy()  # the state before's: written over below
        for j in range(min(TOP_WINDOW_SLABS, len(self.slabs))):
            bottom = self.slabs[j].response
            before = np.concatenate([slab.forces() for slab in reversed(self.slabs[:j + 1])] + [above])
            cols, a = self._window(bottom.lowest, top)
            x = least_change(a, self._low_brick, self._first_column, r, bottom.lowest, top, before,
                             np.asarray(rhs[r * bottom.lowest:r * top], float), self._brick_order)
            restores: list = []
            if x is None or not self._lay_window(0, j, x[0], x[1], restores):
                continue
            self._x[fc[floor]:fc[top]] = x[0][fc[floor] - fc[bottom.lowest]:]
            if self._carry_from(j + 1, -(cols[bottom.out_dofs] @ (x[0] - before)), restores, sizes):
                self.top_windows += 1
                return True
        return False

    def _window(self, lowest: int, top: int):
        """The columns of the bricks ``lowest`` to ``top`` - 1: on every row, and on theirs."""
        fc, r = self._first_column, self.r
        cols = self._a[:, fc[lowest]:fc[top]]
        return cols, cols[r * lowest:r * top].tocsc()

    def _lay_window(self, first: int, j: int, x, error: float, restores: list) -> bool:
        """Slabs ``first`` to ``j`` laid anew from their forces in ``x`` (from the first column
        of slab ``j``'s lowest brick on), the bottom one stating the ``error`` they leave: False
        where one cannot be (each as it was). ``restores`` gets what puts each back."""
        fc, c0 = self._first_column, self._first_column[self.slabs[j].response.lowest]
        done = []
        for i in range(j, first - 1, -1):  # the bottom slab first: it states the programme's error
            old = self.slabs[i]
            base = old.response
            saved = tuple(v.copy() for v in old.arrays())
            residual_w = self._residual_before(i) + (error if i == j else 0.0)
            lo, hi = fc[base.lowest], fc[base.floor]
            self._x[lo:hi] = x[lo - c0:hi - c0]
            slab = self._slab(base.lowest, base.floor, base.dofs, base.out_dofs, residual_w, like=old)
            if slab is None:
                self._restore(i, old, saved)
                self._undo(done)
                return False
            done.append((i, old, saved))
            self.slabs[i] = slab
            self._sync(i)
            self._meta["size"][i] = self._meta["negative"][i] = 0.0
            slab.staged[:] = 0.0
        restores.extend(done)
        return True

    def _undo(self, restores: list) -> None:
        """Every slab in ``restores`` put back as it was, the last laid first."""
        for i, old, saved in reversed(restores):
            self._restore(i, old, saved)

    def _residual_before(self, j: int) -> float:
        """What slab ``j``'s forces now leave in its equations, carried into a slab laid anew
        from them: its layings' and holds', its map's at its increments, its round-off's."""
        slab = self.slabs[j]
        return (slab.residual_w + slab.residual_per_dof_w * float(np.abs(slab.inp).max(initial=0.0))
                + slab.response.column_scale * self._meta["negative"][j])

    def _restore(self, j: int, old: Slab, saved) -> None:
        """Slab ``j`` put back as ``old`` was, its arrays ``saved``."""
        for view, value in zip(old.arrays(), saved):
            view[:] = value
        self.slabs[j] = old
        self._sync(j)

    def _answer(self, j: int, d_f):
        """Slab ``j``'s increments with ``d_f`` more and what its round-off leaves, holding its
        forces that would pull (up to :data:`HOLDS_PER_STATE` a state) and, where that is not
        enough, once more laid anew: None where it pulls even so."""
        for relaid in (False, True):
            slab = self.slabs[j]
            inp = slab.inp + d_f
            for attempt in range(HOLDS_PER_STATE + 1):
                clipped, column = slab.check(inp)
                if clipped is not None:
                    return inp, clipped
                if attempt == HOLDS_PER_STATE or slab.holds >= SLAB_HOLDS or not slab.hold(column):
                    break
            if relaid or not self._relay(j):
                return None
        return None

    def _relay(self, j: int) -> bool:
        """Slab ``j`` laid anew from its forces now (its weights follow its load); the top slab's
        moved towards the reference's shape first (:data:`RECENTRED_SHARE`)."""
        old = self.slabs[j]
        base = old.response
        c0, c1 = self._first_column[base.lowest], self._first_column[base.floor]
        residual_w = self._residual_before(j)
        self._x[c0:c1] = old.forces()
        if j == 0 and self._reference is not None:
            self._x[c0:c1], error = recentred(self._a, self.r, self._first_column, self._x, base.floor, base.lowest,
                                              self._reference, RECENTRED_SHARE, RECENTRED_STEP, self._brick_order)
            residual_w += error
        slab = self._slab(base.lowest, base.floor, base.dofs, base.out_dofs, residual_w, like=old)
        if slab is None:
            return False
        self.slabs[j] = slab
        self._sync(j)
        self._meta["size"][j] = self._meta["negative"][j] = 0.0
        self.relaid += 1
        return True

    def write(self) -> float:
        """Every slab's forces now into ``x``; returns the residual they leave (:attr:`residual_w`)."""
        for slab in self.slabs:
            base = slab.response
            self._x[self._first_column[base.lowest]:self._first_column[base.floor]] = slab.forces()
        return self.residual_w

"""The equilibrium programmes of a column and its build states, assembled once: the rigid-block
model, and the quickest exact proof of one state (:meth:`EquilibriumSystem.solve_state`).

Model (Livesley's rigid-block analysis): every brick is a rigid block under its own weight. It
rests on contact polygons (:mod:`~workbench.design.stability.contacts`) and is pushed on by the contact
forces at their vertices: a normal compression >= 0 and a friction force inside a Coulomb cone,
linearised as the 8-sided pyramid *inscribed* in the cone (its edges lie on the cone, so in the
worst direction it allows mu*cos(22.5 deg) = 0.92 mu; the model never credits more friction than
Coulomb's law). Each brick gives six equations: force and moment balance about its centre.

The programme asks for the least joint tension that makes every brick balance: a slack tension
at every vertex, minimised. It always has a solution, and the answer is both the verdict (no
tension needed: the column stands dry-stacked) and, where tension is needed, which joints need it
and how much. Mortar (``joint_tensile_mpa`` > 0) lets each joint carry tension up to strength x
contact area, lumped on its vertices in equal shares; only tension beyond that counts against the
verdict.

Units inside the programmes: forces in brick weights, lengths in brick lengths, so every
coefficient is of order one.

Four facts make the analysis fast and keep it exact:

* A solution with vertical forces only (no friction at all) is a solution for every friction
  coefficient. Its programme has three equations per brick (vertical force, the two tipping
  moments) and two columns per vertex, and proves "stands" for most states in a few
  milliseconds; only where it needs tension is the full friction programme solved.
* Contacts are sorted by their upper brick and a brick only rests on earlier bricks, so the
  programme of build state k (the first k bricks) is the leading block of the full one: one
  assembly, sliced per state.
* Any part of a structure in equilibrium is in equilibrium under the forces its contacts with
  the rest carry. So if the top few layers cannot balance even on a rigid, immovable layer under
  them, the whole column cannot: a small programme of the top layers proves "falls" (the
  stack-bond columns fail at the top, in 3 to 6 of 17 layers) long before the whole one would.
* A compression-only equilibrium is a solution with no tension: the load paths of
  :mod:`~workbench.design.stability.load_paths` give one for most build states of a standing
  column at once, from one triangular solve, and only the states they leave open need a
  programme (:mod:`~workbench.design.stability.build_states`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from workbench.design.column import Column
from workbench.design.errors import DesignError
from workbench.design.stability.contacts import GROUND, Contacts
from workbench.design.stability.course_order import stacked_courses
from workbench.design.stability.lp import interior_point, simplex
from workbench.design.stability.model import (
    FRICTION_FACES,
    GRAVITY_M_S2,
    MORTAR_COST,
    STANDS_TOLERANCE_W,
    JointModel,
)
from workbench.design.stability.references import InteriorSolutions

#: Tension at a vertex within this share of the state's total (at least one brick weight) is
#: counted as none: the interior point method stops at a relative gap of 1e-8.
TENSION_RESOLUTION = 1e-8
#: Layers of the first top-layers window (:meth:`EquilibriumSystem.top_layers_fail`).
FIRST_WINDOW_LAYERS = 3
#: Above this many rows vertical-force and window programmes are solved by the interior point
#: method too (the complete dry friction programmes always are): measured, it is as fast from
#: about 300 rows (10 against 12 ms), twice as fast at 500 and 3 to 20x from 800 on.
SIMPLEX_MAX_ROWS = 200
#: The same for the top-layers windows (dry friction programmes), which the simplex without
#: presolve solves faster further up: measured on `polynomial`'s windows of 3 and 6 layers (180
#: and 360 rows) in one run, 9 and 24 ms, against 13 and 35 ms with presolve and 17 and 36 ms by
#: the interior point method.
WINDOW_SIMPLEX_MAX_ROWS = 400


@dataclass(frozen=True)
class StateResult:
    """The equilibrium of one build state (the first ``n_bricks`` bricks).

    stands : no tension beyond the mortar's capacity is needed.
    tension_w : least total tension beyond the mortar's capacity, in brick weights.
    contact_tension_w : (C_state,) float, tension each contact carries in that solution (mortar
        and beyond), brick weights; contacts as in :class:`~workbench.design.stability.contacts.Contacts`.
    proof : "vertical forces" (a friction-free solution exists), "friction model" (the full
        programme decided), "the top m layers alone" (they need tension even on a rigid layer
        under them; ``tension_w`` is then a lower bound and the map covers those layers only), or
        "nothing under brick b".
    rows, cols : size of the programme that decided; solve_s : its wall time.
    least_tension : ``contact_tension_w`` is the least-tension solution of the whole state (with
        friction credited), so it shows where tension or mortar must go.
    """

    n_bricks: int
    stands: bool
    tension_w: float
    contact_tension_w: np.ndarray
    proof: str
    rows: int
    cols: int
    solve_s: float
    least_tension: bool = True


@dataclass(frozen=True, eq=False)
class VertexColumns:
    """The compression columns of a dry programme, by their geometry: a unit force along one of
    ``directions`` at a contact vertex, on its upper brick and, reversed, on its lower one.

    directions : (E, 3) float, the force of each column of a vertex, of unit normal part (the
        friction pyramid's edges, or vertical); vertex v's columns are ``E v`` to ``E v + E - 1``.
    rows : (r,) int, the equations kept of each brick's six (force, then moment about its centre).
    first_vertex : (n + 1,) int, brick b rests on vertices ``first_vertex[b]`` to
        ``first_vertex[b + 1] - 1``.
    lower : (V,) int, each vertex's lower brick (GROUND: none).
    offset_upper, offset_lower : (V, 3) float, the vertex from its upper and lower brick's centre,
        brick lengths (0 on the ground).
    """

    directions: np.ndarray
    rows: np.ndarray
    first_vertex: np.ndarray
    lower: np.ndarray
    offset_upper: np.ndarray
    offset_lower: np.ndarray


def _vertex_blocks(directions, r):
    """(V, K, 6) contributions of unit forces along ``directions`` (K, 3) applied at offsets
    ``r`` (V, 3) from a brick's centre: force rows then moment rows (r x F)."""
    f = np.broadcast_to(directions, (len(r), len(directions), 3))
    return np.concatenate([f, np.cross(r[:, None, :], f)], axis=2)


def _rows(friction: bool) -> np.ndarray:
    """The equations kept of a brick's six: all with friction; Fz, Mx, My without."""
    return np.arange(6) if friction else np.array([2, 3, 4])


@dataclass(frozen=True, eq=False)
class EquilibriumSystem(InteriorSolutions):
    """A column, its contacts and a joint model, with the programmes' matrices assembled once.

    The matrices are built lazily; the state of the first k bricks uses the first rows of k
    bricks and the first columns of the vertices of its contacts.
    """

    column: Column
    contacts: Contacts
    model: JointModel

    @property
    def brick_weight_n(self) -> float:
        l, w, h = (float(v) for v in self.column.brick_dims_m)
        return l * w * h * self.model.density_kg_m3 * GRAVITY_M_S2

    @cached_property
    def _geometry(self):
        """Per vertex: upper brick, lower brick (or GROUND), offsets from both centres in brick
        lengths (V, 3), and the mortar capacity in brick weights (V,)."""
        k = self.contacts
        scale = float(self.column.brick_dims_m[0])
        c = k.vertex_contact
        upper, lower = k.upper[c], k.lower[c]
        p = np.column_stack([k.vertex_xy_m, k.z_m[c]])
        r_up = (p - self.column.positions_m[upper]) / scale
        on_brick = lower != GROUND
        r_low = np.zeros_like(r_up)
        r_low[on_brick] = (p[on_brick] - self.column.positions_m[lower[on_brick]]) / scale
        per_contact = np.diff(k.first_vertex)
        cap = self.model.joint_tensile_mpa * 1e6 * k.area_m2[c] / per_contact[c] / self.brick_weight_n
        if self.model.mortar_layers is not None:
            cap = np.where(np.isin(self.column.layer[upper], self.model.mortar_layers), cap, 0.0)
        return upper, lower, r_up, r_low, cap

    @property
    def vertex_capacity_w(self) -> np.ndarray:
        """(V,) float: the tension each vertex's mortar carries, brick weights (its share of its
        joint's strength x area; 0 dry or outside the mortared layers)."""
        return self._geometry[4]

    def _directions(self, friction: bool):
        if friction:
            a = 2 * np.pi * np.arange(FRICTION_FACES) / FRICTION_FACES
            mu = self.model.friction
            gens = np.column_stack([mu * np.cos(a), mu * np.sin(a), np.ones(FRICTION_FACES)])
        else:
            gens = np.array([[0.0, 0.0, 1.0]])
        tension = [[0.0, 0.0, -1.0]] * (1 if self.model.dry else 2)  # (mortar,) beyond
        return gens, np.vstack([gens, tension])

    def _assemble(self, friction: bool):
        """The full column's equality matrix (CSC), columns vertex-major, per column its cost,
        upper bound and kind (0 contact force, 1 mortar tension, 2 tension beyond), and the
        right-hand side (rows,): each brick's weight in whole-brick weights, no moment."""
        upper, lower, r_up, r_low, cap = self._geometry
        gens, dirs = self._directions(friction)
        kinds = np.r_[np.zeros(len(gens), int), [1] * (not self.model.dry), 2]
        n_dir = len(dirs)
        rows = _rows(friction)
        n_rows = len(rows)
        v = len(upper)
        up = _vertex_blocks(dirs, r_up)[:, :, rows]
        low = -_vertex_blocks(dirs, r_low)[:, :, rows]  # the reaction on the lower brick
        low[lower == GROUND] = 0.0  # the ground takes it
        # Built column by column (no sort: 0.4 of 0.7 s at 5,000 bricks went to one): a
        # column's rows are its lower brick's, then its upper brick's (a brick rests only on
        # earlier ones), each brick's in order.
        data = np.concatenate([low, up], axis=2).ravel()
        brick_rows = np.concatenate([n_rows * lower[:, None] + np.arange(n_rows),
                                     n_rows * upper[:, None] + np.arange(n_rows)], axis=1)
        keep = data != 0
        m, n = n_rows * self.contacts.n_bricks, v * n_dir
        index = np.int32 if max(m, int(keep.sum())) < 2**31 else np.int64
        indices = np.broadcast_to(brick_rows[:, None, :], (v, n_dir, 2 * n_rows)).ravel()[keep].astype(index)
        indptr = np.r_[0, np.cumsum(keep.reshape(n, 2 * n_rows).sum(axis=1))].astype(index)
        a = sp.csc_matrix((data[keep], indices, indptr), shape=(m, n))
        a.has_sorted_indices = True
        kind = np.tile(kinds, v)
        cost = np.where(kind == 2, 1.0, np.where(kind == 1, MORTAR_COST, 0.0))
        ub = np.full(v * n_dir, np.inf)
        if not self.model.dry:
            ub[kind == 1] = np.repeat(cap, n_dir)[kind == 1]
        rhs = np.zeros((self.contacts.n_bricks, n_rows))
        rhs[:, list(rows).index(2)] = self.column.relative_mass()  # the contacts carry the brick's weight
        return a, cost, ub, kind, rhs.ravel(), n_rows, n_dir

    def vertex_columns(self, friction: bool) -> VertexColumns:
        """The geometry of the compression columns of the friction (or vertical-force)
        programme: those of :attr:`friction` (or :attr:`vertical`) of kind 0, in their order."""
        upper, lower, r_up, r_low, _ = self._geometry
        first = np.searchsorted(upper, np.arange(self.contacts.n_bricks + 1))
        return VertexColumns(self._directions(friction)[0], _rows(friction), first, lower, r_up, r_low)

    @cached_property
    def vertical(self):
        return self._assemble(friction=False)

    @cached_property
    def friction(self):
        return self._assemble(friction=True)

    @cached_property
    def stacked_bricks(self) -> np.ndarray:
        """(n,) int: the bricks course by course, each course folded flat and stacked on the one
        under it (:func:`stacked_courses`): an order of their rows that keeps a programme's
        normal equations narrow."""
        c = self.contacts
        return stacked_courses(self.column.positions_m[:, :2], self.column.layer, c.upper, c.lower)

    def row_order(self, n_bricks: int, friction: bool) -> np.ndarray:
        """(rows,) int: the rows of the state's friction (or vertical-force) programme with its
        bricks in the order of :func:`stacked_courses`, for the banded solver to try."""
        bricks = self.stacked_bricks[self.stacked_bricks < n_bricks]
        n_rows = len(_rows(friction))
        return (n_rows * bricks[:, None] + np.arange(n_rows)).ravel()

    def state_size(self, n_bricks: int, friction: bool = True) -> tuple[int, int]:
        """(rows, columns) of the state's friction (or vertical-force) programme."""
        _, n_v = self.contacts.n_in_state(n_bricks)
        n_rows, n_dir = (6, len(self._directions(True)[1])) if friction else (3, len(self._directions(False)[1]))
        return n_rows * n_bricks, n_dir * n_v

    def programme(self, n_bricks: int, friction: bool):
        """The state's friction (or vertical-force) programme: (a (rows, cols) CSC, cost, upper
        bound, kind (cols,) each, rhs (rows,), directions per vertex, vertices)."""
        a, cost, ub, kind, rhs, n_rows, n_dir = self.friction if friction else self.vertical
        _, n_v = self.contacts.n_in_state(n_bricks)
        m = n_dir * n_v
        # Columns of the state's contacts touch only rows of its bricks (lower < upper < k).
        block = sp.csc_matrix((a.data[:a.indptr[m]], a.indices[:a.indptr[m]], a.indptr[:m + 1]),
                              shape=(n_rows * n_bricks, m))
        return block, cost[:m], ub[:m], kind[:m], rhs[:n_rows * n_bricks], n_dir, n_v

    def state_result(self, n_bricks: int, x, kind, n_dir: int, n_v: int, proof: str, shape, dt: float,
                     least_tension: bool) -> StateResult:
        """The StateResult of solution ``x`` over the first ``n_v`` vertices' columns."""
        beyond = float(np.sum(x[kind == 2]))
        per_vertex = (x * (kind > 0)).reshape(n_v, n_dir).sum(axis=1)
        # An interior point solution leaves every column a little above zero: what lies within
        # its accuracy is no tension.
        per_vertex[per_vertex <= TENSION_RESOLUTION * max(1.0, beyond)] = 0.0
        c_state, _ = self.contacts.n_in_state(n_bricks)
        per_contact = np.bincount(self.contacts.vertex_contact[:n_v], weights=per_vertex, minlength=c_state)
        stands = beyond <= STANDS_TOLERANCE_W * max(n_bricks, 1)
        return StateResult(n_bricks=n_bricks, stands=stands, tension_w=beyond if not stands else 0.0,
                           contact_tension_w=per_contact, proof=proof, rows=shape[0], cols=shape[1], solve_s=dt,
                           least_tension=least_tension)

    def solve_programme(self, n_bricks: int, friction: bool) -> StateResult:
        """The state's friction (or vertical-force) programme itself, no shortcut."""
        block, cost, ub, kind, rhs, n_dir, n_v = self.programme(n_bricks, friction)
        t0 = time.perf_counter()
        # Mortar's small cost (least use among equal answers) lies below the interior point
        # method's tolerance; the simplex, exact at a vertex, honours it where it can.
        large = block.shape[0] > SIMPLEX_MAX_ROWS
        if large and not friction and n_bricks == self.contacts.n_bricks:
            x = self.column_vertical_forces
        elif friction and self.model.dry and n_bricks == self._reference_bricks:
            x = self.friction_solution  # the same programme, by the same method
        elif large or (friction and self.model.dry):
            x = interior_point(block, cost, ub, rhs, f"equilibrium programme of {n_bricks} bricks",
                               almost=lambda x: self._clearly_falls(x, kind, n_bricks),
                               order=self.row_order(n_bricks, friction))
        else:
            x = simplex(block, cost, ub, rhs, f"equilibrium programme of {n_bricks} bricks")
        return self.state_result(n_bricks, x, kind, n_dir, n_v, "friction model" if friction else "vertical forces",
                                 block.shape, time.perf_counter() - t0, least_tension=friction or self.model.dry)

    @staticmethod
    def _clearly_falls(x, kind, n_bricks: int) -> bool:
        """An almost solved programme decides only a state that needs far more tension than the
        verdict's tolerance (a thousand times): its least tension is then known to 5e-5 of
        itself, and "stands" is never taken from it."""
        return float(np.sum(x[kind == 2])) > 1e3 * STANDS_TOLERANCE_W * max(n_bricks, 1)

    def top_layers_fail(self, n_bricks: int, deepest: int | None = None) -> StateResult | None:
        """A proof that the first ``n_bricks`` bricks do not stand, from their top layers alone,
        or None. ``deepest``: windows deeper than twice this many layers are not tried (see
        :meth:`solve_state`).

        The top 3, 6, 12, ... layers of the state stand on the layer under them as if it were
        rigid and fixed: the friction programme of those bricks alone, their contacts with that
        layer acting as ground. Any tension it needs, the whole state needs too. The sizes
        double, so all of them together cost about as much as the largest. The first two depths
        are where the stack-bond presets measured fail (3 to 6 of 17 layers) and are tried up to
        half the state; deeper ones up to a quarter of it, so a column that stands pays at most
        about half its whole programme again for them (measured on a 200-course
        `concave-decagon`, windows 0.73 -> 0.32 s; a 333-course `triangle` fails in its top 48).
        """
        a, cost, ub, kind, rhs, n_rows, n_dir = self.friction
        layer = self.column.layer[:n_bricks]
        tops = np.unique(layer)[::-1]
        vertex_upper = self.contacts.upper[self.contacts.vertex_contact]
        depth = FIRST_WINDOW_LAYERS
        deepest = len(tops) if deepest is None else max(deepest, FIRST_WINDOW_LAYERS)
        while (2 * depth <= len(tops) and (depth <= 2 * FIRST_WINDOW_LAYERS or 4 * depth <= len(tops))
               and depth <= 2 * deepest):
            t0 = time.perf_counter()
            bricks = np.flatnonzero(layer >= tops[depth - 1])
            vertices = np.flatnonzero(np.isin(vertex_upper, bricks))
            cols = (n_dir * vertices[:, None] + np.arange(n_dir)).ravel()
            rows = (n_rows * bricks[:, None] + np.arange(n_rows)).ravel()
            window = a[:, cols][rows, :]
            what = f"equilibrium programme of the top {depth} layers"
            if window.shape[0] > WINDOW_SIMPLEX_MAX_ROWS:
                x_window = interior_point(window.tocsc(), cost[cols], ub[cols], rhs[rows], what)
            else:
                x_window = simplex(window.tocsc(), cost[cols], ub[cols], rhs[rows], what,
                                    presolve=False)
            # The state's own tolerance: the window's tension is a lower bound of the state's.
            if float(np.sum(x_window[kind[cols] == 2])) > STANDS_TOLERANCE_W * n_bricks:
                _, n_v = self.contacts.n_in_state(n_bricks)
                x = np.zeros(n_dir * n_v)  # the state's columns, the window's filled in
                x[cols] = x_window
                return self.state_result(n_bricks, x, kind[:len(x)], n_dir, n_v, f"the top {depth} layers alone",
                                         window.shape, time.perf_counter() - t0, least_tension=False)
            depth *= 2
        return None

    def solve_state(self, n_bricks: int, *, least_tension: bool = False) -> StateResult:
        """Equilibrium of the first ``n_bricks`` bricks, by the quickest exact proof.

        A friction-free solution decides "stands" when there is one; else the top layers alone
        may prove "falls" (:meth:`top_layers_fail`); else the friction programme decides. With
        ``least_tension`` the answer always carries the least-tension map of the whole state
        (friction credited): where tension or mortar must go.
        """
        if not 0 <= n_bricks <= self.contacts.n_bricks:
            raise DesignError(f"n_bricks must be an integer in [0, {self.contacts.n_bricks}], got {n_bricks!r}")
        if n_bricks == 0:
            return StateResult(0, True, 0.0, np.zeros(0), "no bricks", 0, 0, 0.0)
        floating = self.contacts.floating[self.contacts.floating < n_bricks]
        if len(floating):
            c_state, _ = self.contacts.n_in_state(n_bricks)
            return StateResult(n_bricks, False, float("inf"), np.zeros(c_state), f"nothing under brick {floating[0]}",
                               0, 0, 0.0)
        quick = self.solve_programme(n_bricks, friction=False)
        # Dry, a friction-free solution needs no tension at all: nothing left to map.
        if quick.stands and (self.model.dry or not least_tension):
            return quick
        if not least_tension:
            # The windows only make "falls" quick. Where the vertical forces need tension only in
            # the top few layers, deeper windows are not tried: measured, the columns that fall
            # need it in every layer (a 333-course `triangle`, which fails in its top 48, and the
            # stack-bond presets), the 200-course star column only in its top 6, and its windows
            # of 24 and 48 layers cost 0.3 s and stood.
            tension = quick.contact_tension_w > TENSION_RESOLUTION * max(quick.tension_w, 1.0)
            layer = self.column.layer
            upper = self.contacts.upper[:len(tension)][tension]
            deepest = int(layer[n_bricks - 1] - layer[upper].min() + 1) if len(upper) else None
            top = self.top_layers_fail(n_bricks, deepest)
            if top is not None:
                return top
        return self.solve_programme(n_bricks, friction=True)

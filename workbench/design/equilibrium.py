"""Rigid-block equilibrium of a column and of every build state, as linear programmes (HiGHS).

Model (Livesley's rigid-block analysis): every brick is a rigid block under its own weight. It
rests on contact polygons (:mod:`workbench.design.contacts`) and is pushed on by the contact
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
  :mod:`load_paths` give one for most build states of a standing column at once, from one
  triangular solve, and only the states they leave open need a programme.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from workbench.design.column import Column
from workbench.design.contacts import GROUND, Contacts, column_contacts
from workbench.design.errors import DesignError
from workbench.design.load_paths import LoadPaths, weights_from
from workbench.design.lp import GrowingProgramme, interior_point, simplex

#: Faces of the friction pyramid (generators on the cone's surface).
FRICTION_FACES = 8
#: A state stands when the least tension it needs is below this many brick weights per brick of
#: the state: the solver's feasibility tolerance (1e-7), not a physical allowance.
STANDS_TOLERANCE_W = 1e-6
#: Horizontal load directions tried for the load factor (every 45 degrees).
LOAD_DIRECTIONS = 8
#: Largest load factor searched (a fraction of g); beyond it the column counts as unbounded.
MAX_LOAD_FACTOR = 10.0
#: Weight of mortar tension in the objective: it is free up to its capacity, but among equal
#: answers the least mortar use is reported.
_MORTAR_COST = 1e-6
GRAVITY_M_S2 = 9.81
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
#: The load-path rules of the build-state sweep, tried in this order: each weights a brick's
#: supports by the complete column's interior vertical forces plus this share of their mean.
#: Measured: 1e-3 proves every state of `square` and `triangle` up to 1,000 bricks; the wider
#: shares prove most of `concave-decagon`'s, whose partial layers load their bricks off-centre.
LOAD_PATH_SHARES = (1e-3, 0.1, 1.0)


class AnalysisCancelled(Exception):
    """An analysis stopped early because its caller no longer wants it."""


@dataclass(frozen=True)
class JointModel:
    """How joints behave.

    friction : Coulomb coefficient mu in [0, 5] (0.6 for brick on brick).
    joint_tensile_mpa : tensile strength of the joints in MPa, in [0, 100]; 0 is dry-stacked.
    density_kg_m3 : brick density, kg/m^3, in (0, 30000] (clay brick about 1800).
    """

    friction: float = 0.6
    joint_tensile_mpa: float = 0.0
    density_kg_m3: float = 1800.0

    def __post_init__(self):
        for name, lo, hi, open_lo in (("friction", 0.0, 5.0, False), ("joint_tensile_mpa", 0.0, 100.0, False),
                                      ("density_kg_m3", 0.0, 30000.0, True)):
            v = getattr(self, name)
            ok = isinstance(v, (int, float, np.floating)) and np.isfinite(v) and (lo < v if open_lo else lo <= v) \
                and v <= hi
            if not ok:
                bracket = "(" if open_lo else "["
                raise DesignError(f"{name} must be a number in {bracket}{lo:g}, {hi:g}], got {v!r}")
            object.__setattr__(self, name, float(v))

    @property
    def dry(self) -> bool:
        return self.joint_tensile_mpa == 0.0

    def describe(self) -> str:
        joints = ("dry joints (no tension)" if self.dry
                  else f"mortar joints (tension up to {self.joint_tensile_mpa:g} MPa x contact area)")
        return (f"rigid blocks, {joints}, Coulomb friction mu = {self.friction:g} "
                f"({FRICTION_FACES}-face inscribed pyramid)")


@dataclass(frozen=True)
class StateResult:
    """The equilibrium of one build state (the first ``n_bricks`` bricks).

    stands : no tension beyond the mortar's capacity is needed.
    tension_w : least total tension beyond the mortar's capacity, in brick weights.
    contact_tension_w : (C_state,) float, tension each contact carries in that solution (mortar
        and beyond), brick weights; contacts as in :class:`~workbench.design.contacts.Contacts`.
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


@dataclass(frozen=True)
class Sweep:
    """Every build state in build order: the first that does not stand (None: none, or the sweep
    was cancelled), how many states their load paths proved and how many a programme decided,
    and the wall time in s."""

    failing: StateResult | None
    by_load_paths: int
    by_programme: int
    time_s: float


def _vertex_blocks(directions, r):
    """(V, K, 6) contributions of unit forces along ``directions`` (K, 3) applied at offsets
    ``r`` (V, 3) from a brick's centre: force rows then moment rows (r x F)."""
    f = np.broadcast_to(directions, (len(r), len(directions), 3))
    return np.concatenate([f, np.cross(r[:, None, :], f)], axis=2)


@dataclass(frozen=True, eq=False)
class EquilibriumSystem:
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
        return upper, lower, r_up, r_low, cap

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
        """The full column's equality matrix (CSC), columns vertex-major, and per column its
        cost, upper bound and kind (0 contact force, 1 mortar tension, 2 tension beyond)."""
        upper, lower, r_up, r_low, cap = self._geometry
        gens, dirs = self._directions(friction)
        kinds = np.r_[np.zeros(len(gens), int), [1] * (not self.model.dry), 2]
        n_dir = len(dirs)
        rows = np.arange(6) if friction else np.array([2, 3, 4])  # Fz, Mx, My without friction
        n_rows = len(rows)
        v = len(upper)
        col = np.broadcast_to((np.arange(v)[:, None] * n_dir + np.arange(n_dir))[:, :, None], (v, n_dir, n_rows))
        up = _vertex_blocks(dirs, r_up)[:, :, rows]
        on_brick = np.flatnonzero(lower != GROUND)
        low = -_vertex_blocks(dirs, r_low[on_brick])[:, :, rows]  # the reaction on the lower brick
        data = np.concatenate([up.ravel(), low.ravel()])
        row_idx = np.concatenate([
            np.broadcast_to(n_rows * upper[:, None, None] + np.arange(n_rows), up.shape).ravel(),
            np.broadcast_to(n_rows * lower[on_brick][:, None, None] + np.arange(n_rows), low.shape).ravel()])
        col_idx = np.concatenate([col.ravel(), col[on_brick].ravel()])
        keep = data != 0
        a = sp.csc_matrix((data[keep], (row_idx[keep], col_idx[keep])),
                          shape=(n_rows * self.contacts.n_bricks, v * n_dir))
        a.sort_indices()
        kind = np.tile(kinds, v)
        cost = np.where(kind == 2, 1.0, np.where(kind == 1, _MORTAR_COST, 0.0))
        ub = np.full(v * n_dir, np.inf)
        if not self.model.dry:
            ub[kind == 1] = np.repeat(cap, n_dir)[kind == 1]
        rhs = np.zeros(n_rows)
        rhs[list(rows).index(2)] = 1.0  # the contacts carry the brick's weight
        return a, cost, ub, kind, rhs, n_rows, n_dir

    @cached_property
    def vertical(self):
        return self._assemble(friction=False)

    @cached_property
    def friction(self):
        return self._assemble(friction=True)

    def state_size(self, n_bricks: int, friction: bool = True) -> tuple[int, int]:
        """(rows, columns) of the state's friction (or vertical-force) programme."""
        _, n_v = self.contacts.n_in_state(n_bricks)
        n_rows, n_dir = (6, len(self._directions(True)[1])) if friction else (3, len(self._directions(False)[1]))
        return n_rows * n_bricks, n_dir * n_v

    def _programme(self, n_bricks: int, friction: bool):
        a, cost, ub, kind, rhs, n_rows, n_dir = self.friction if friction else self.vertical
        _, n_v = self.contacts.n_in_state(n_bricks)
        m = n_dir * n_v
        # Columns of the state's contacts touch only rows of its bricks (lower < upper < k).
        block = sp.csc_matrix((a.data[:a.indptr[m]], a.indices[:a.indptr[m]], a.indptr[:m + 1]),
                              shape=(n_rows * n_bricks, m))
        return block, cost[:m], ub[:m], kind[:m], np.tile(rhs, n_bricks), n_dir, n_v

    def _result(self, n_bricks: int, x, kind, n_dir: int, n_v: int, proof: str, shape, dt: float,
                least_tension: bool) -> StateResult:
        """The StateResult of solution ``x`` over the first ``n_v`` vertices' columns."""
        beyond = float(np.sum(x[kind == 2]))
        per_vertex = (x * (kind > 0)).reshape(n_v, n_dir).sum(axis=1)
        c_state, _ = self.contacts.n_in_state(n_bricks)
        per_contact = np.bincount(self.contacts.vertex_contact[:n_v], weights=per_vertex, minlength=c_state)
        stands = beyond <= STANDS_TOLERANCE_W * max(n_bricks, 1)
        return StateResult(n_bricks=n_bricks, stands=stands, tension_w=beyond if not stands else 0.0,
                           contact_tension_w=per_contact, proof=proof, rows=shape[0], cols=shape[1], solve_s=dt,
                           least_tension=least_tension)

    def _solve(self, n_bricks: int, friction: bool) -> StateResult:
        block, cost, ub, kind, rhs, n_dir, n_v = self._programme(n_bricks, friction)
        t0 = time.perf_counter()
        # Mortar's small cost (least use among equal answers) lies below the interior point
        # method's tolerance; the simplex, exact at a vertex, honours it where it can.
        large = block.shape[0] > SIMPLEX_MAX_ROWS
        if large and not friction and n_bricks == self.contacts.n_bricks:
            x = self.column_vertical_forces
        else:
            solve = interior_point if large or (friction and self.model.dry) else simplex
            x = solve(block, cost, ub, rhs, f"equilibrium programme of {n_bricks} bricks")
        return self._result(n_bricks, x, kind, n_dir, n_v, "friction model" if friction else "vertical forces",
                            block.shape, time.perf_counter() - t0,
                            least_tension=friction or self.model.dry)

    def top_layers_fail(self, n_bricks: int) -> StateResult | None:
        """A proof that the first ``n_bricks`` bricks do not stand, from their top layers alone,
        or None.

        The top 3, 6, 12, ... layers of the state (up to half of them) stand on the layer under
        them as if it were rigid and fixed: the friction programme of those bricks alone, their
        contacts with that layer acting as ground. Any tension it needs, the whole state needs
        too. The sizes double, so all of them together cost about as much as the largest, and
        past half the state the whole programme costs little more; the first depth is where the
        stack-bond presets measured fail (3 to 6 of 17 layers).
        """
        a, cost, ub, kind, rhs, n_rows, n_dir = self.friction
        layer = self.column.layer[:n_bricks]
        tops = np.unique(layer)[::-1]
        vertex_upper = self.contacts.upper[self.contacts.vertex_contact]
        depth = FIRST_WINDOW_LAYERS
        while 2 * depth <= len(tops):
            t0 = time.perf_counter()
            bricks = np.flatnonzero(layer >= tops[depth - 1])
            vertices = np.flatnonzero(np.isin(vertex_upper, bricks))
            cols = (n_dir * vertices[:, None] + np.arange(n_dir)).ravel()
            rows = (n_rows * bricks[:, None] + np.arange(n_rows)).ravel()
            window = a[:, cols][rows, :]
            what = f"equilibrium programme of the top {depth} layers"
            if window.shape[0] > WINDOW_SIMPLEX_MAX_ROWS:
                x_window = interior_point(window.tocsc(), cost[cols], ub[cols], np.tile(rhs, len(bricks)), what)
            else:
                x_window = simplex(window.tocsc(), cost[cols], ub[cols], np.tile(rhs, len(bricks)), what,
                                    presolve=False)
            # The state's own tolerance: the window's tension is a lower bound of the state's.
            if float(np.sum(x_window[kind[cols] == 2])) > STANDS_TOLERANCE_W * n_bricks:
                _, n_v = self.contacts.n_in_state(n_bricks)
                x = np.zeros(n_dir * n_v)  # the state's columns, the window's filled in
                x[cols] = x_window
                return self._result(n_bricks, x, kind[:len(x)], n_dir, n_v, f"the top {depth} layers alone",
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
        quick = self._solve(n_bricks, friction=False)
        # Dry, a friction-free solution needs no tension at all: nothing left to map.
        if quick.stands and (self.model.dry or not least_tension):
            return quick
        if not least_tension:
            top = self.top_layers_fail(n_bricks)
            if top is not None:
                return top
        return self._solve(n_bricks, friction=True)

    @cached_property
    def column_vertical_forces(self) -> np.ndarray:
        """The complete column's vertical-force programme solved by the interior point method:
        (2V or 3V,) float, brick weights. An interior solution spreads the load over every
        support it can, where the simplex stops at a vertex with most forces zero: it is the
        load paths' reference, and a large column's verdict."""
        block, cost, ub, _, rhs, _, _ = self._programme(self.contacts.n_bricks, friction=False)
        return interior_point(block, cost, ub, rhs, "vertical-force programme of the column")

    def first_failing_state(self, cancelled=None) -> Sweep:
        """Every build state in build order, up to the first that does not stand.

        Most states are proven to stand by their load paths (:mod:`load_paths`): one linear rule
        per brick passes its load down, every state's forces follow from one triangular solve,
        and a state whose forces are all compressions stands. The rules are tried in the order of
        ``LOAD_PATH_SHARES``, each made the first time a state fails every rule before it.
        A state no rule proves is decided by the vertical-force programme of the complete
        column, kept in HiGHS and grown state by state, restarting from the previous basis (a
        few pivots per placement instead of a fresh solve); only where it needs tension does
        the friction programme decide, grown and warm-started the same way. ``cancelled``: a
        callable checked between states; when it returns True the sweep stops early and its
        ``failing`` is None.
        """
        t0, by_paths, by_programme = time.perf_counter(), 0, 0
        n = self.contacts.n_bricks
        first_vertex = self.contacts.first_vertex[np.searchsorted(self.contacts.upper, np.arange(n + 1))]
        vertical = friction = None
        floating = set(int(b) for b in self.contacts.floating)
        rules: list[LoadPaths] = []

        def proven(k):
            for i, share in enumerate(LOAD_PATH_SHARES):
                if i == len(rules):
                    rules.append(self._load_paths(share))
                if rules[i].stands(k):
                    return True
            return False

        def sweep(failing=None):
            return Sweep(failing, by_paths, by_programme, time.perf_counter() - t0)

        for k in range(1, n + 1):
            if cancelled is not None and cancelled():
                return sweep()
            if k - 1 in floating:
                return sweep(self.solve_state(k))
            if proven(k):
                by_paths += 1
                continue
            by_programme += 1
            vertical = vertical or GrowingProgramme(self.vertical, first_vertex)
            # The objective bounds the tension beyond the mortar from above (mortar costs a little).
            if vertical.solve(k) <= STANDS_TOLERANCE_W * k:
                continue
            friction = friction or GrowingProgramme(self.friction, first_vertex)
            t1 = time.perf_counter()
            friction.solve(k)
            kind, n_dir = friction.kind, friction.n_dir
            n_v = int(first_vertex[k])
            r = self._result(k, friction.solution(k), kind[:n_dir * n_v], n_dir, n_v, "friction model",
                             (friction.n_rows * k, n_dir * n_v), time.perf_counter() - t1, least_tension=True)
            if not r.stands:
                return sweep(r)
        return sweep()

    @cached_property
    def _reference_forces(self) -> np.ndarray:
        """(V,) float: the load paths' reference, the interior vertical forces of the complete
        column, or of the bricks before the first with nothing under it (later bricks 0)."""
        n = int(self.contacts.floating[0]) if len(self.contacts.floating) else self.contacts.n_bricks
        if n == self.contacts.n_bricks:
            x = self.column_vertical_forces
        else:
            block, cost, ub, _, rhs, _, _ = self._programme(n, friction=False)
            x = interior_point(block, cost, ub, rhs, f"vertical-force programme of {n} bricks")
        kind = self.vertical[3]  # per column: 0 contact force, 1 mortar, 2 beyond
        out = np.zeros(self.contacts.n_vertices)
        compression = x[kind[:len(x)] == 0]
        out[:len(compression)] = compression
        return out

    def _load_paths(self, share: float) -> LoadPaths:
        """The load-path rule weighted by the reference forces plus ``share`` of each brick's
        mean."""
        a, _, _, kind, rhs, _, _ = self.vertical
        vertex_upper = self.contacts.upper[self.contacts.vertex_contact]
        weights = weights_from(self._reference_forces, vertex_upper, share)
        return LoadPaths(a[:, kind == 0], vertex_upper, rhs, weights, tension_tolerance_w=STANDS_TOLERANCE_W)

    def load_factor(self, n_bricks: int | None = None, directions: int = LOAD_DIRECTIONS, cancelled=None):
        """Largest horizontal load, as a fraction of each brick's weight, that the state resists
        in each of ``directions`` evenly spaced directions (world frame, from +x towards +y).

        Returns (factors (directions,) float, wall time s): 0 where the state does not even
        stand under gravity alone, :data:`MAX_LOAD_FACTOR` where it resists more than that.
        The load acts at every brick's centre, like the weight: tilting the column by
        atan(factor) loads it the same way (exactly so for dry joints).
        """
        n = self.contacts.n_bricks if n_bricks is None else n_bricks
        block, cost, ub, kind, rhs, n_dir, n_v = self._programme(n, friction=True)
        used = np.flatnonzero(kind < 2)  # no tension beyond the mortar's capacity
        a_used = block[:, used]
        # One load-factor variable per brick, chained equal: a single variable would be a dense
        # column, which makes the interior-point normal equations dense (measured 2x slower).
        bricks = np.arange(n)
        chain = sp.csc_matrix((np.r_[np.ones(n - 1), -np.ones(n - 1)], (np.r_[bricks[:-1], bricks[:-1]],
                              np.r_[bricks[:-1], bricks[1:]])), shape=(max(n - 1, 0), n))
        c = np.r_[np.where(kind[used] == 1, _MORTAR_COST, 0.0), -1.0, np.zeros(n - 1)]
        upper = np.r_[ub[used], np.full(n, MAX_LOAD_FACTOR)]
        b = np.r_[rhs, np.zeros(n - 1)]
        out = np.zeros(directions)
        t0 = time.perf_counter()
        for i, ang in enumerate(2 * np.pi * np.arange(directions) / directions):
            if cancelled is not None and cancelled():
                raise AnalysisCancelled()
            load = sp.csc_matrix((np.r_[np.full(n, np.cos(ang)), np.full(n, np.sin(ang))],
                                  (np.r_[6 * bricks, 6 * bricks + 1], np.r_[bricks, bricks])), shape=(6 * n, n))
            a = sp.vstack([sp.hstack([a_used, load]), sp.hstack([sp.csc_matrix((n - 1, len(used))), chain])],
                          format="csc")
            # Interior point: the simplex needs about ten times the rows in pivots here (measured 4x slower).
            x = interior_point(a, c, upper, b, f"load factor of {n} bricks", allow_infeasible=True)
            out[i] = 0.0 if x is None else max(float(x[len(used)]), 0.0)
        return out, time.perf_counter() - t0


# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Joint:
    """A joint that carries tension: ``upper`` resting on ``lower`` (-1: the ground)."""

    upper: int
    lower: int
    tension_n: float
    area_m2: float


@dataclass(frozen=True)
class EquilibriumReport:
    """What :func:`analyse_equilibrium` found. Brick ids are build-order indices.

    stands : the complete column is in equilibrium under ``model``; ``proof`` says what decided.
    tension_n : least total tension beyond any mortar that the complete column needs, N.
    joints : joints carrying tension in that least-tension solution, largest first: where mortar
        or adhesive must go (with mortar: where it works).
    brick_tension_n : (N,) float, tension in each brick's bottom joints in that solution, N.
    states_checked : build states analysed, in build order (0: the sweep did not run);
        ``states_by_load_paths`` of them proven to stand by their load paths, the rest decided
        by a programme.
    first_failing_state : bricks in the first build state that is not in equilibrium (None:
        every state checked stands); its last brick ``failing_brick`` in ``failing_layer``, the
        tension that state needs ``failing_tension_n`` and where ``failing_joints``.
    load_factor : worst horizontal load factor of the complete column over ``LOAD_DIRECTIONS``
        directions, a fraction of g (None: not computed, or the column does not stand);
        ``load_direction_deg`` the worst direction, world frame.
    timings_s, sizes : wall times (s) and programme sizes (rows, columns), by name.
    """

    model: JointModel
    n_bricks: int
    n_layers: int
    brick_weight_n: float
    stands: bool
    tension_n: float
    proof: str
    joints: tuple[Joint, ...]
    brick_tension_n: np.ndarray
    states_checked: int = 0
    states_by_load_paths: int = 0
    first_failing_state: int | None = None
    failing_brick: int | None = None
    failing_layer: int | None = None
    failing_tension_n: float | None = None
    failing_joints: tuple[Joint, ...] = ()
    load_factor: float | None = None
    load_direction_deg: float | None = None
    timings_s: dict = field(default_factory=dict)
    sizes: dict = field(default_factory=dict)

    @property
    def swept(self) -> bool:
        return self.states_checked > 0

    @property
    def buildable(self) -> bool | None:
        """Every build state stands (None: the sweep did not run)."""
        return (self.first_failing_state is None) if self.swept else None

    @property
    def verdict(self) -> bool:
        """Stands: every build state when they were checked, else the complete column."""
        return bool(self.buildable) if self.swept else self.stands

    @property
    def tilt_deg(self) -> float | None:
        """Tilt of the whole column at which it fails: atan(load factor)."""
        return None if self.load_factor is None else float(np.degrees(np.arctan(self.load_factor)))

    @property
    def tension_brick_weights(self) -> float:
        return self.tension_n / self.brick_weight_n

    @property
    def standing_layers(self) -> int | None:
        """Complete layers that stand before the first failing state (None: not checked)."""
        if not self.swept:
            return None
        return self.n_layers if self.first_failing_state is None else self.failing_layer

    def summary(self) -> dict:
        """JSON-ready figures."""
        def num(v, nd=4):
            return None if v is None or not np.isfinite(v) else round(float(v), nd)

        def joints(js):
            return [{"upper": j.upper, "lower": j.lower, "tension_n": round(j.tension_n, 3),
                     "area_m2": round(j.area_m2, 6)} for j in js[:50]]
        return {
            "model": self.model.describe(),
            "friction": self.model.friction,
            "joint_tensile_mpa": self.model.joint_tensile_mpa,
            "stands": self.verdict,
            "complete_column_stands": self.stands,
            "decided_by": self.proof,
            "tension_n": num(self.tension_n, 2),
            "tension_brick_weights": num(self.tension_brick_weights, 2),
            "joints_in_tension": len(self.joints),
            "joints": joints(self.joints),
            "states_checked": self.states_checked,
            "states_by_load_paths": self.states_by_load_paths,
            "every_state_stands": self.buildable,
            "first_failing_state_bricks": self.first_failing_state,
            "failing_brick": self.failing_brick,
            "failing_layer": self.failing_layer,
            "failing_state_tension_n": num(self.failing_tension_n, 2),
            "failing_state_joints": joints(self.failing_joints),
            "standing_layers": self.standing_layers,
            "load_factor": num(self.load_factor),
            "load_direction_deg": num(self.load_direction_deg, 1),
            "tilt_deg": num(self.tilt_deg, 2),
            "brick_weight_n": round(self.brick_weight_n, 4),
            "timings_s": {k: round(v, 4) for k, v in self.timings_s.items()},
            "sizes": {k: list(v) for k, v in self.sizes.items()},
        }


def _joints(contacts: Contacts, contact_tension_w, weight_n) -> tuple[Joint, ...]:
    idx = np.flatnonzero(contact_tension_w > STANDS_TOLERANCE_W)
    idx = idx[np.argsort(-contact_tension_w[idx], kind="stable")]
    return tuple(Joint(int(contacts.upper[c]), int(contacts.lower[c]), float(contact_tension_w[c] * weight_n),
                       float(contacts.area_m2[c])) for c in idx)


def analyse_equilibrium(
    column: Column,
    model: JointModel | None = None,
    *,
    build_states: bool = True,
    margins: bool = True,
    contacts: Contacts | None = None,
    cancelled=None,
) -> EquilibriumReport:
    """Equilibrium of ``column`` under ``model`` (dry, mu = 0.6 by default).

    Always: the verdict and least-tension map of the complete column. ``build_states``: every
    build state in build order, up to the first that does not stand. ``margins``: the horizontal
    load factor of the complete column, when it stands. ``cancelled``: a callable checked between
    programmes of the sweep and the load factor; when it returns True, :class:`AnalysisCancelled`
    is raised (the designer drops analyses that a newer slider value has made stale).
    """
    model = model or JointModel()
    t0 = time.perf_counter()
    contacts = contacts if contacts is not None else column_contacts(column)
    system = EquilibriumSystem(column, contacts, model)
    n = len(column)
    weight = system.brick_weight_n
    timings = {"contacts": time.perf_counter() - t0}
    sizes = {"vertical_forces": system.state_size(n, friction=False), "friction": system.state_size(n, friction=True)}
    out = dict(model=model, n_bricks=n, n_layers=column.n_layers, brick_weight_n=weight)
    # The complete column first, by the quickest exact proof: its verdict lands in milliseconds.
    column_result = system.solve_state(n)
    timings["column_verdict"] = time.perf_counter() - t0
    if build_states and n:
        sweep = system.first_failing_state(cancelled)
        failing = sweep.failing
        timings["build_states"] = sweep.time_s
        if cancelled is not None and cancelled():
            raise AnalysisCancelled()
        out["states_checked"] = failing.n_bricks if failing else n
        out["states_by_load_paths"] = sweep.by_load_paths
        if failing is not None:
            b = failing.n_bricks - 1
            out.update(first_failing_state=failing.n_bricks, failing_brick=b, failing_layer=int(column.layer[b]),
                       failing_tension_n=failing.tension_w * weight,
                       failing_joints=_joints(contacts, failing.contact_tension_w, weight))
    # Where mortar must go: the least-tension map, unless the verdict's programme gave it.
    final = column_result
    if not column_result.least_tension:
        t1 = time.perf_counter()
        final = system.solve_state(n, least_tension=True)
        timings["tension_map"] = time.perf_counter() - t1
    brick_tension = np.bincount(contacts.upper[:len(final.contact_tension_w)], weights=final.contact_tension_w,
                                minlength=n) * weight
    brick_tension.setflags(write=False)
    out.update(stands=final.stands, tension_n=final.tension_w * weight, proof=column_result.proof,
               joints=_joints(contacts, final.contact_tension_w, weight), brick_tension_n=brick_tension)
    if margins and final.stands and n:
        factors, dt = system.load_factor(cancelled=cancelled)
        timings["load_factor"] = dt
        worst = int(np.argmin(factors))
        out.update(load_factor=float(factors[worst]), load_direction_deg=360.0 * worst / len(factors))
    return EquilibriumReport(**out, timings_s=timings, sizes=sizes)

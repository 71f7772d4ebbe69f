"""The base of a tall column under what the top hands it: one linear map per stretch of states.

Carrying each new brick's weight down brick by brick (:mod:`~workbench.design.stability.continuation`)
costs a pass over every brick under it, and its rounding-free but local splits amplify a change in
how the load is shared as it goes down (measured on a 625-course `square`: one brick's weight on
top asked 10 brick weights more of a brick 186 courses down, whose supports could not give it).
Under a *floor* some courses below the top, the bricks of the *base* answer instead as one body:
the increments ``dF`` the bricks above hand across the floor (an r-vector per base brick they rest
on) are carried by the weighted least-norm solution of the base's own equations,

    dx = E dF,   E = W A^T (A W A^T)^-1 P,   W = x0 + BASE_SHARE * mean(x0 of the brick),

(``A``: the base's equations in its columns, ``x0``: its certificate when the floor was laid,
``P``: the columns of the identity at the bricks the floor's dofs belong to). Weighted by the forces
already there, like an elastic body whose springs are as stiff as they are loaded, it spreads a
change over the whole base rather than passing it on brick by brick, and a support that carries
nothing is left (nearly) alone. Every state's base forces are then ``x0 + E dF``: exact
equations up to ``E``'s residual, which is computed once (``A E - P``) and stated with it, and a
proof only where every force is >= 0. That check is cheap: within a box of increments (each
``dF`` between bounds that grow as it does), a force whose margin ``x0`` covers the least ``E dF``
over the box cannot pull, so only the others (the *tight* forces) are evaluated state by state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

#: Each base force's weight: its force plus this share of its brick's mean, so a support that
#: carries nothing takes (almost) no share of a change. Measured on a 100-course `concave-decagon`
#: with friction: the complete column's reference shape in the weights (as the continuation has)
#: made supports carrying 1e-6 brick weights pull 2e-3 at the first state.
BASE_SHARE = 1e-6
#: Largest residual of ``A E - P`` (brick weights per unit of ``dF``) a base is used with.
BASE_RESIDUAL_W = 1e-9
#: The ridge, relative to the largest, added to the diagonal of :func:`recentred`'s equations.
RECENTRE_RIDGE = 1e-12
#: A base force this far below zero counts as round-off: set to zero, its size counted in the
#: residual; anything more and the state is not proven over this base.
ROUND_OFF_W = 1e-12


@dataclass(frozen=True, eq=False)
class BaseResponse:
    """The response of the bricks under ``floor`` to the increments handed across it.

    floor : the first brick above the base; the base's columns are the first ``n_columns``.
    dofs : (d,) int, the base equations (r * brick + row) the bricks above rest on.
    x0 : (n_columns,) float >= 0, the base's certificate when the floor was laid.
    e : (n_columns, d) float, ``E`` of the module docstring.
    residual_per_dof_w : the largest row sum of ``|A E - P|``: the base's residual is at most this
        times ``max |dF|``.
    column_scale : the largest entry of ``A``: a force set to zero from ``-v`` leaves at most
        ``v`` times this in an equation.
    lowest : the base's first brick (0: it rests on the ground; otherwise a *slab* of a chain,
        :mod:`~workbench.design.stability.slab_chain`, resting on the bricks under it too); its
        columns are ``first_column[lowest]`` up to ``first_column[floor]``.
    out_dofs : (d_out,) int, the dofs (r brick + row) of the bricks under ``lowest`` it rests on.
    weights : (n_columns,) float >= 0, ``W``.
    out : (d_out, d) float, what the increments hand on to ``out_dofs`` (what those bricks must
        carry more: ``-A_below E``); (0, d) for a base on the ground.
    """

    floor: int
    dofs: np.ndarray
    x0: np.ndarray
    e: np.ndarray
    residual_per_dof_w: float
    column_scale: float
    lowest: int = 0
    out_dofs: np.ndarray | None = None
    out: np.ndarray | None = None
    weights: np.ndarray | None = None

    @property
    def n_columns(self) -> int:
        return len(self.x0)

    def tight(self, low_w, high_w) -> np.ndarray:
        """The base columns that could pull while every ``dF`` lies in the box ``low_w`` <= dF
        <= ``high_w`` (d,) each, which holds 0: those whose margin does not cover the least
        ``E`` dF over the box."""
        from workbench.design.stability.slab_kernels import tight_columns

        # a force whose map is zero (a weight of zero: held where it is) cannot change
        return np.flatnonzero(tight_columns(self.x0, np.ascontiguousarray(self.e), np.asarray(low_w, float),
                                            np.asarray(high_w, float)))

    def forces(self, d_f) -> np.ndarray:
        """The base's forces (n_columns,) for the increments ``d_f`` (d,), negatives as they are."""
        return self.x0 + self.e @ d_f


def _shape_at_load(reference, x, brick, n_bricks: int) -> np.ndarray:
    """The forces ``reference`` (m,) >= 0 of some bricks' columns, each brick's scaled so that
    they sum to what its forces ``x`` (m,) sum to (``brick`` (m,) int: each column's brick, 0 to
    ``n_bricks`` - 1); 0 for a brick the reference does not load."""
    ref = np.asarray(reference, float)
    ref_sum = np.bincount(brick, weights=ref, minlength=n_bricks)
    size = np.divide(np.bincount(brick, weights=x, minlength=n_bricks), ref_sum, out=np.zeros_like(ref_sum),
                     where=ref_sum > 0)
    return size[brick] * ref


def base_response(a_force, rows_per_brick: int, first_column, x, floor: int, dofs, lowest: int = 0,
                  out_dofs=None, share: float = BASE_SHARE, light: float = 0.0, reference=None,
                  blend: float = 0.0, brick_order=None) -> BaseResponse | None:
    """The base under ``floor`` of the programme's compression columns ``a_force`` (r n, C) CSC
    (columns sorted by upper brick, ``first_column`` (n + 1,) the first of each brick's), with its
    certificate ``x`` (C,) >= 0 of the current state, answering the increments at ``dofs``; None
    where its equations are too ill-conditioned for the residual bound (supports on a line).
    With ``lowest`` > 0, the bricks from ``lowest`` up to ``floor`` only (a slab), handing on to
    the ``out_dofs`` under them (None: every dof of a brick its columns rest on). Weights: each
    force plus ``share`` of its brick's mean force, plus ``blend`` times ``reference`` (C,) >= 0
    at the size of what its brick carries (each brick's reference forces scaled to the sum of
    its forces); a force under ``light`` times its brick's mean gets none (it stays where it
    is). ``brick_order`` (n,) int: the column's bricks course by course in an order that keeps
    ``A W A^T`` narrow (:func:`~workbench.design.stability.course_order.stacked_courses`), in
    which the base's rows are taken (None: build order). Measured on a 6-point star's slabs of 8
    courses: half-width 143 -> 83 rows."""
    from workbench.design.stability.normal_equations import band_cholesky, band_solve
    from workbench.design.stability.slab_kernels import weighted_normal_band, weighted_response

    r = rows_per_brick
    c0, c1 = int(first_column[lowest]), int(first_column[floor])
    # A column touches its upper brick's rows and its lower brick's: in the base or under it.
    s0, s1 = int(a_force.indptr[c0]), int(a_force.indptr[c1])  # its columns, without scipy's slicing
    cols = sp.csc_matrix((a_force.data[s0:s1], a_force.indices[s0:s1], a_force.indptr[c0:c1 + 1] - s0),
                         shape=(a_force.shape[0], c1 - c0))
    first_row = r * lowest
    place = None  # each base row's place in the band (None: its own)
    if brick_order is not None:
        bricks = np.asarray(brick_order)
        bricks = bricks[(bricks >= lowest) & (bricks < floor)] - lowest
        place = np.empty(r * (floor - lowest), np.int64)
        place[(r * bricks[:, None] + np.arange(r)).ravel()] = np.arange(len(place))
        rows = cols.indices.copy()  # of the same type: the compiled kernels' own
        inside = rows >= first_row
        rows[inside] = first_row + place[rows[inside] - first_row]
        cols = sp.csc_matrix((cols.data, rows, cols.indptr), shape=cols.shape)
    cols.sort_indices()
    x0 = np.asarray(x[c0:c1], float).copy()
    per_brick = np.diff(first_column[lowest:floor + 1])
    brick = np.repeat(np.arange(floor - lowest), per_brick)
    mean = np.bincount(brick, weights=x0, minlength=floor - lowest) / np.maximum(per_brick, 1)
    w = x0 + share * mean[brick]  # a column of weight zero stays where it is
    if reference is not None and blend > 0.0:
        w = w + blend * _shape_at_load(reference[c0:c1], x0, brick, floor - lowest)
    w[x0 < light * mean[brick]] = 0.0
    # A W A^T is banded (a column's rows are its two bricks', a course or so apart): its band
    # Cholesky factor and solve cost a third of a sparse LU's (measured, a 6-point star's slabs)
    n_rows = r * (floor - lowest)
    band = weighted_normal_band(cols.indptr, cols.indices, cols.data, first_row, n_rows, w).T
    if not band_cholesky(band):  # singular: a brick whose loaded supports span too little
        return None
    dofs = np.asarray(dofs, np.int64)
    p_rows = dofs - first_row if place is None else place[dofs - first_row]
    p = np.zeros((n_rows, len(dofs)))
    p[p_rows, np.arange(len(dofs))] = 1.0
    # the increments' rows are the top course's, last in either order: the forward substitution
    # starts at the first of them
    y = np.ascontiguousarray(band_solve(band, p, first=int(p_rows.min(initial=n_rows))))
    below = cols.indices[cols.indices < first_row]
    touched = np.unique(below)
    if out_dofs is None:
        out_dofs = (r * np.unique(touched // r)[:, None] + np.arange(r)).ravel()
    out_dofs = np.asarray(out_dofs, np.int64)
    if not np.isin(touched, out_dofs).all():
        raise ValueError("out_dofs must hold every row under the slab that its columns touch")
    out_map = np.full(max(first_row, 1), -1, np.int64)
    out_map[out_dofs] = np.arange(len(out_dofs))
    e = np.empty((c1 - c0, len(dofs)))
    left = np.zeros_like(p)
    out = np.zeros((len(out_dofs), len(dofs)))
    weighted_response(cols.indptr, cols.indices, cols.data, first_row, y, w, p_rows, out_map, e, left, out)
    residual = float(np.abs(left).sum(axis=1).max(initial=0.0))
    if not np.isfinite(residual) or residual > BASE_RESIDUAL_W:
        return None
    column_scale = float(np.abs(cols.data[cols.indices >= first_row]).max(initial=0.0))
    return BaseResponse(floor, dofs, x0, e, residual, column_scale, lowest, out_dofs, out, w)


def recentred(a_force, rows_per_brick: int, first_column, x, floor: int, lowest: int, reference, share: float,
              step: float, brick_order=None) -> tuple[np.ndarray, float]:
    """The forces ``x[first_column[lowest]:first_column[floor]]`` of the bricks ``lowest`` to
    ``floor`` - 1 (a slab, :mod:`~workbench.design.stability.slab_chain`), moved towards the
    shape of ``reference`` (C,) >= 0 at the size of what each brick carries, every equation
    their columns touch left as it is: their bricks' and those of the bricks under them (what
    rests on the bricks around them, above and below, does not change).

    The move is the part of ``t - x`` (``t``: that shape) that leaves those equations alone, in
    the weights ``x + share t`` (a force's change as large as its force, where it has one), taken
    ``step`` of the way to where the first force would reach zero, or all the way where none
    would. Returns (the forces (m,) >= 0, the largest change of an equation they leave, brick
    weights); ``x``'s own (and 0) where their equations are singular in those weights or that
    change is over :data:`BASE_RESIDUAL_W`. ``brick_order``: as :func:`base_response`'s.

    Why: laid anew from its forces, a slab's weights are those forces; a force that its map had
    brought near zero stays near zero, and the slab's next map shares a change among the rest
    (measured: :data:`~workbench.design.stability.slab_chain.RECENTRED_SHARE`)."""
    from workbench.design.stability.normal_equations import band_cholesky, band_solve
    from workbench.design.stability.slab_kernels import weighted_normal_band

    r = rows_per_brick
    c0, c1 = int(first_column[lowest]), int(first_column[floor])
    s0, s1 = int(a_force.indptr[c0]), int(a_force.indptr[c1])
    indptr, data = a_force.indptr[c0:c1 + 1] - s0, a_force.data[s0:s1]
    # the equations they touch, in the band: those under the slab, then its own (its bricks in
    # ``brick_order``, where given)
    touched = np.zeros(r * floor, bool)
    touched[a_force.indices[s0:s1]] = True
    bricks = np.arange(floor) if brick_order is None else np.asarray(brick_order)
    rows_of = r * bricks[bricks < floor][:, None] + np.arange(r)
    rows_of = rows_of[touched[rows_of].any(axis=1)].ravel()
    under, own = rows_of[rows_of < r * lowest], rows_of[rows_of >= r * lowest]
    under = under[touched[under]]  # a brick under it may be touched on some of its rows only
    n_rows = len(under) + len(own)
    row_of = np.full(r * floor, -1, a_force.indices.dtype)
    row_of[under] = np.arange(len(under))
    row_of[own] = len(under) + np.arange(len(own))
    rows = row_of[a_force.indices[s0:s1]]
    column = np.repeat(np.arange(c1 - c0), np.diff(indptr))
    inside = rows >= 0
    rows_in, column_in, data_in = rows[inside], column[inside], data[inside]
    x0 = np.asarray(x[c0:c1], float)
    brick = np.repeat(np.arange(floor - lowest), np.diff(first_column[lowest:floor + 1]))
    target = _shape_at_load(reference[c0:c1], x0, brick, floor - lowest)
    w = x0 + share * target
    band = weighted_normal_band(indptr, rows, data, 0, n_rows, w).T
    # With the bricks under the slab in them, these equations are singular: the slab and those
    # bricks moved as one rigid body do no work on its forces. A move is in the span of the
    # others, so a ridge this small changes it only by round-off (its change is measured below).
    band[0] += RECENTRE_RIDGE * float(band[0].max(initial=0.0))
    if not band_cholesky(band):
        return x0.copy(), 0.0

    def a_times(v):
        return np.bincount(rows_in, weights=data_in * v[column_in], minlength=n_rows)

    def projected(v):  # v less its weighted least-norm part that changes an equation
        return v - w * np.bincount(column_in, weights=data_in * band_solve(band, a_times(v))[rows_in],
                                   minlength=c1 - c0)

    delta = projected(target - x0)
    delta = projected(delta)  # once more: what the ridge's round-off left (1e-10 -> 1e-15)
    falling = delta < 0.0
    alpha = min(1.0, step * float(np.min(x0[falling] / -delta[falling], initial=np.inf)))
    moved = np.maximum(x0 + alpha * delta, 0.0)
    change = float(np.abs(a_times(moved - x0)).max(initial=0.0))
    return (moved, change) if np.isfinite(change) and change <= BASE_RESIDUAL_W else (x0.copy(), 0.0)

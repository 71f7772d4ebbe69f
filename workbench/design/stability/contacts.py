"""Contact polygons of a column: every brick on the bricks under it, layer 0 on the ground.

Bricks lie flat, so every contact is a horizontal convex polygon: the intersection of a brick's
footprint with the footprint of a brick of the layer below (from the vectorised convex clipping
of :func:`workbench.design.geometry.clip_convex_quads`), or a layer-0 footprint on the ground.
Bricks of one layer do not lean on each other here: side contacts are neglected, which can only
understate what the column carries.

Contacts are sorted by their upper brick, and a lower brick always comes earlier in the build
order than the brick resting on it, so the contacts of the build state "the first k bricks" are a
prefix of the arrays (:meth:`Contacts.n_in_state`).

Two forms: :class:`ContactPieces`, the pieces as clipped (what the support shares and the
centre-of-mass screen read), and :class:`Contacts`, the same with the ground contacts added and
repeated vertices merged (what the equilibrium programmes read), made from the pieces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from workbench.design.column import Column
from workbench.design.geometry import clip_convex_quads

#: Contact pieces smaller than this (m^2) are edges or points touching: they carry nothing.
MIN_CONTACT_AREA_M2 = 1e-12
#: Consecutive polygon vertices closer than this (m) are one vertex (clipping repeats a vertex
#: that lies on a clipping edge).
VERTEX_MERGE_M = 1e-9
#: The ground, as the lower body of a contact.
GROUND = -1


def layer_lifted_points(column: Column, layer_offset: int = 0):
    """(N, 3) points: xy plus the layer scaled far beyond any brick pair's reach, and that reach.

    A k-d tree over these finds pairs within one layer (offset 0) or, with the lower column
    lifted by one layer (offset 1), pairs of a brick and a brick of the layer below.
    """
    l = max(float(column.brick_dims_m[0]), float(column.lengths_m.max(initial=0.0)))
    reach = float(np.hypot(l, column.brick_dims_m[1]))
    p = np.empty((len(column), 3))
    p[:, :2] = column.positions_m[:, :2]
    p[:, 2] = (column.layer + layer_offset) * (4.0 * reach)
    return p, reach


@dataclass(frozen=True, eq=False)
class ContactPieces:
    """The contacts between bricks as clipped, before :class:`Contacts` flattens them, and the
    footprints they were clipped from (the centre-of-mass screen's hulls and the support shares
    are computed from these).

    footprints_xy : (N, 4, 2) float, every brick's footprint corners, world frame.
    Per piece (m of them, sorted by upper brick, stable: within one upper brick, by lower brick):
    ``upper``, ``lower`` (m,) int; ``vertices_xy_m`` (m, 8, 2) float, the first ``count`` (m,) int
    of them real; ``area_m2`` (m,) float. Only nonempty intersections are pieces.
    """

    footprints_xy: np.ndarray
    upper: np.ndarray
    lower: np.ndarray
    vertices_xy_m: np.ndarray
    count: np.ndarray
    area_m2: np.ndarray


def contact_pieces(column: Column) -> ContactPieces:
    """Intersections of every brick (layer >= 1) with the bricks of the layer below."""
    corners = column.footprints_xy()
    if len(column) == 0:
        return ContactPieces(corners, np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 8, 2)),
                             np.zeros(0, np.int64), np.zeros(0))
    pts, reach = layer_lifted_points(column)
    below, _ = layer_lifted_points(column, layer_offset=1)
    # A brick of layer k-1 lifted by one layer sits where layer k's bricks are.
    sdm = cKDTree(pts).sparse_distance_matrix(cKDTree(below), reach * (1 + 1e-9), output_type="ndarray")
    upper, lower = sdm["i"].astype(np.int64), sdm["j"].astype(np.int64)
    vertices, count, area = clip_convex_quads(corners[upper], corners[lower])
    keep = np.flatnonzero(area > MIN_CONTACT_AREA_M2)
    keep = keep[np.lexsort((lower[keep], upper[keep]))]
    out = ContactPieces(corners, upper[keep], lower[keep], vertices[keep], count[keep], area[keep])
    for a in (out.footprints_xy, out.upper, out.lower, out.vertices_xy_m, out.count, out.area_m2):
        a.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Contacts:
    """Every contact polygon of a column, and their vertices flattened.

    Per contact (C of them, sorted by upper brick): ``upper`` (C,) int, the brick resting on it;
    ``lower`` (C,) int, the brick under it or :data:`GROUND`; ``area_m2`` (C,) float; ``z_m`` (C,)
    float, the height of the contact plane; ``first_vertex`` (C + 1,) int, the vertices of contact
    c are ``slice(first_vertex[c], first_vertex[c + 1])``.
    Per vertex (V of them, grouped by contact, counter-clockwise): ``vertex_xy_m`` (V, 2) float,
    world frame; ``vertex_contact`` (V,) int.
    ``n_bricks``: bricks of the column; ``floating`` (F,) int, bricks of layer >= 1 with no contact
    below (they have nothing to stand on).
    """

    n_bricks: int
    upper: np.ndarray
    lower: np.ndarray
    area_m2: np.ndarray
    z_m: np.ndarray
    first_vertex: np.ndarray
    vertex_xy_m: np.ndarray
    vertex_contact: np.ndarray
    floating: np.ndarray

    def __len__(self) -> int:
        return len(self.upper)

    @property
    def n_vertices(self) -> int:
        return len(self.vertex_contact)

    def n_in_state(self, n_bricks: int) -> tuple[int, int]:
        """(contacts, vertices) that belong to the build state of the first ``n_bricks`` bricks."""
        c = int(np.searchsorted(self.upper, n_bricks, side="left"))
        return c, int(self.first_vertex[c])


def column_contacts(column: Column, pieces: ContactPieces | None = None) -> Contacts:
    """The contact polygons of ``column`` (see :class:`Contacts`), from its ``pieces``
    (:func:`contact_pieces` of ``column`` when None)."""
    n = len(column)
    pieces = contact_pieces(column) if pieces is None else pieces
    corners = pieces.footprints_xy
    h = float(column.brick_dims_m[2])
    upper, lower, vertices, count, area = pieces.upper, pieces.lower, pieces.vertices_xy_m, pieces.count, pieces.area_m2
    ground = np.flatnonzero(column.layer == 0)
    # Layer 0 stands on its whole footprint. Ground contacts go in front of the pieces of their
    # own brick; both lists are sorted by brick and every ground brick precedes layer 1.
    g_vertices = np.concatenate([corners[ground], np.repeat(corners[ground][:, -1:], 4, axis=1)], axis=1)
    upper = np.concatenate([ground, upper])
    lower = np.concatenate([np.full(len(ground), GROUND), lower])
    vertices = np.concatenate([g_vertices, vertices]) if len(ground) else vertices
    count = np.concatenate([np.full(len(ground), 4), count])
    area = np.concatenate([column.lengths_m[ground] * float(column.brick_dims_m[1]), area])
    z = column.positions_m[upper, 2] - h / 2  # every contact is the upper brick's bottom face

    # Drop repeated vertices: a vertex equal to the next real one (cyclically) adds a column to
    # the programme and nothing to the polygon.
    slots = np.arange(vertices.shape[1])
    real = slots[None, :] < count[:, None]
    nxt = np.where(slots[None, :] + 1 < count[:, None], slots[None, :] + 1, 0)
    step = np.take_along_axis(vertices, nxt[..., None], axis=1) - vertices
    distinct = real & (np.hypot(step[..., 0], step[..., 1]) > VERTEX_MERGE_M)
    per_contact = distinct.sum(axis=1)
    first = np.concatenate([[0], np.cumsum(per_contact)]).astype(np.int64)
    vertex_xy = vertices[distinct]
    vertex_contact = np.repeat(np.arange(len(upper)), per_contact)

    has_support = np.zeros(n, bool)
    has_support[upper] = True
    floating = np.flatnonzero(~has_support & (column.layer > 0))
    out = Contacts(
        n_bricks=n, upper=upper.astype(np.int64), lower=lower.astype(np.int64), area_m2=area.astype(float),
        z_m=np.asarray(z, float), first_vertex=first, vertex_xy_m=vertex_xy, vertex_contact=vertex_contact,
        floating=floating,
    )
    for a in (out.upper, out.lower, out.area_m2, out.z_m, out.first_vertex, out.vertex_xy_m, out.vertex_contact,
              out.floating):
        a.setflags(write=False)
    return out

"""A column as a COMPAS assembly (``compas_assembly``), written with COMPAS' own JSON, and back.

One block per brick: a box mesh at the brick's pose, its ``brick_id``, ``course`` (the layer) and
``index`` as block attributes, with the pose exactly (``position_m``, ``yaw_rad``, and
``yaw_deg`` and ``dims_m`` as the pose CSV writes them). The ground is a fixed support block (``is_support``), a slab under the
first course. Every contact the equilibrium analysis uses is an interface on the edge (lower,
upper): its polygon's corners, a frame whose z axis points up into the upper block (the
direction ``compas_cra`` reads as the push on the edge's second block), and its area. So
``compas_cra``'s ``rbe_solve`` and ``cra_solve`` run on the file as it is (docs/export.md).

Graph nodes are the brick ids, the ground node is :data:`GROUND_NODE`. The assembly's
attributes name the writer (``"workbench": version``) and hold the design's JSON when the column
was generated from one; :func:`read_assembly_design` gives it back, :func:`from_compas` the
column itself, its poses exact (from the block attributes, checked against the block meshes).
"""

from __future__ import annotations

from pathlib import Path

import compas
import numpy as np
from compas.geometry import Box, Frame
from compas_assembly.datastructures import Assembly, Block, Interface

from workbench.design.column import Column
from workbench.design.errors import DesignError, check_path, check_type
from workbench.io.atomic import atomic_write
from workbench.io.input_file import read_input_text

#: The graph node of the ground block (brick ids are 0..N-1).
GROUND_NODE = -1
#: A block whose mesh centre is farther than this from its recorded position was moved in COMPAS:
#: its pose is then read from the mesh (metres; the mesh is the pose to within round-off).
MOVED_M = 1e-9
#: The ground slab reaches this far beyond the first course's footprint, metres.
GROUND_MARGIN_M = 0.05


def _box_block(centre_m, yaw_rad: float, dims_m):
    """A ``compas_assembly`` Block: the closed box ``dims_m`` (l, w, h) turned ``yaw_rad`` about +z
    around ``centre_m``."""
    c, s = float(np.cos(yaw_rad)), float(np.sin(yaw_rad))
    frame = Frame([float(v) for v in centre_m], [c, s, 0.0], [-s, c, 0.0])
    return Block.from_shape(Box(float(dims_m[0]), float(dims_m[1]), float(dims_m[2]), frame=frame))


def column_assembly(column: Column, contacts=None):
    """The column as a ``compas_assembly.datastructures.Assembly`` (see the module docstring).
    ``contacts``: the column's :class:`~workbench.design.stability.contacts.Contacts` when the
    caller has them (computed otherwise)."""
    import workbench
    from workbench.design.stability.contacts import GROUND, column_contacts

    check_type("column", column, Column, "a Column, e.g. generate_column(design)")
    if len(column) == 0:
        raise ValueError("column has no bricks to export")
    contacts = column_contacts(column) if contacts is None else contacts
    name = column.design.name if column.design is not None else "column"
    assembly = Assembly(name=name, workbench=workbench.__version__, units="m",
                        design=None if column.design is None else column.design.to_dict())
    blocks = {}
    yaw_deg = np.degrees(column.yaw_rad)
    for i, (p, yaw, dims) in enumerate(zip(column.positions_m, column.yaw_rad, column.dims_m())):
        block = _box_block(p, yaw, dims)
        block.attributes.update(brick_id=i, course=int(column.layer[i]), index=int(column.index[i]),
                                position_m=[float(v) for v in p], yaw_deg=float(yaw_deg[i]), yaw_rad=float(yaw),
                                dims_m=[float(v) for v in dims])
        blocks[i] = block
        assembly.add_block(block, node=i)
    ground_xy = column.footprints_xy()[column.layer == 0].reshape(-1, 2)
    lo, hi = ground_xy.min(axis=0) - GROUND_MARGIN_M, ground_xy.max(axis=0) + GROUND_MARGIN_M
    h = float(column.brick_dims_m[2])
    base_z = float(column.positions_m[column.layer == 0, 2].min()) - h / 2
    ground = _box_block([*(0.5 * (lo + hi)), base_z - h / 2], 0.0, [*(hi - lo), h])
    ground.attributes.update(ground=True)
    assembly.add_block(ground, node=GROUND_NODE, is_support=True)
    first = contacts.first_vertex
    for c in range(len(contacts.upper)):
        xy = contacts.vertex_xy_m[first[c]:first[c + 1]]
        z = float(contacts.z_m[c])
        points = [[float(x), float(y), z] for x, y in xy]
        centre = [float(v) for v in xy.mean(axis=0)] + [z]
        lower = GROUND_NODE if contacts.lower[c] == GROUND else int(contacts.lower[c])
        interface = Interface(size=float(contacts.area_m2[c]), points=points,
                              frame=Frame(centre, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]))
        upper = int(contacts.upper[c])
        lower_block = ground if lower == GROUND_NODE else blocks[lower]
        assembly.add_block_block_interfaces(lower_block, blocks[upper], [interface])
    return assembly


def write_assembly_json(column: Column, path) -> Path:
    """Write the column as a COMPAS assembly JSON file (``compas.json_dumps``), atomically."""
    check_path("path", path, "a file path ending in .json")
    return atomic_write(path, compas.json_dumps(column_assembly(column)) + "\n")


def _load(path):
    text = read_input_text(path, "COMPAS assembly file", "a UTF-8 JSON file written by compas.json_dump")
    try:
        assembly = compas.json_loads(text)
    except Exception as exc:  # COMPAS raises what its decoder meets: name it, in one line
        raise DesignError(f"{Path(path).name}: not a COMPAS JSON file ({type(exc).__name__}: {exc})") from None
    if not isinstance(assembly, Assembly):
        raise DesignError(f"{Path(path).name}: holds a {type(assembly).__name__}, not a compas_assembly Assembly")
    return assembly


def _pose_from_mesh(block):
    """(centre (3,), yaw rad, dims (3,)) of a box block from its mesh: the vertices' centre, and
    its two horizontal edge directions, the longer one the brick's long axis."""
    xyz = np.array([block.vertex_coordinates(v) for v in block.vertices()], dtype=float)
    centre = xyz.mean(axis=0)
    rel = xyz - centre
    z = np.ptp(xyz[:, 2])
    # The box's horizontal axes: the directions of its vertices from the centre, in the plane.
    flat = rel[:, :2]
    _, _, vt = np.linalg.svd(flat, full_matrices=False)
    u = vt[0]
    along = flat @ u
    across = flat @ np.array([-u[1], u[0]])
    length, width = np.ptp(along), np.ptp(across)
    yaw = float(np.arctan2(u[1], u[0]))
    return centre, yaw, np.array([length, width, z])


def from_compas(path) -> Column:
    """The column of a COMPAS assembly file written by :func:`write_assembly_json` (and perhaps
    edited in COMPAS): a brick per block that is not a support, in brick-id order. A block's pose
    is its recorded one (exact) where its mesh is still there, else the mesh's (its centre and
    long axis). ``Column.design`` is the recorded design when no block was moved."""
    from workbench.design.geometry import wrap_half_turn_rad
    from workbench.design.spec import ColumnDesign

    check_path("path", path, "a COMPAS assembly JSON file")
    assembly = _load(path)
    rows, moved = [], 0
    for node in assembly.graph.nodes():
        if assembly.graph.node_attribute(node, "is_support"):
            continue
        block = assembly.graph.node_attribute(node, "block")
        attrs = block.attributes
        missing = [k for k in ("brick_id", "course", "index") if k not in attrs]
        if missing:
            raise DesignError(f"{Path(path).name}: block {node!r} has no {', '.join(missing)} attribute "
                              "(the workbench writes brick_id, course and index on every block)")
        centre, yaw, dims = _pose_from_mesh(block)
        if {"position_m", "yaw_rad", "dims_m"} <= set(attrs) and np.linalg.norm(
                centre - np.asarray(attrs["position_m"], float)) <= MOVED_M:
            centre, yaw, dims = (np.asarray(attrs["position_m"], float), attrs["yaw_rad"],
                                 np.asarray(attrs["dims_m"], float))
        else:
            moved += 1
        rows.append((int(attrs["brick_id"]), int(attrs["course"]), int(attrs["index"]), centre, float(yaw), dims))
    if not rows:
        raise DesignError(f"{Path(path).name}: the assembly has no blocks but its supports")
    rows.sort(key=lambda r: r[0])
    ids = [r[0] for r in rows]
    if ids != list(range(len(rows))):
        raise DesignError(f"{Path(path).name}: brick ids must be 0..{len(rows) - 1}, one block each")
    dims = np.array([r[5] for r in rows])
    whole = dims[int(np.argmax(dims[:, 0]))]
    design = assembly.attributes.get("design")
    column = Column(positions_m=np.array([r[3] for r in rows]),
                    yaw_rad=wrap_half_turn_rad(np.array([r[4] for r in rows])),
                    layer=np.array([r[1] for r in rows]), index=np.array([r[2] for r in rows]),
                    brick_dims_m=whole, lengths_m=dims[:, 0],
                    design=ColumnDesign.from_dict(design) if design and not moved else None)
    return column


def read_assembly_design(path):
    """The design recorded in a COMPAS assembly file, checked against its blocks: the design's
    column has every brick where the file has it (DesignError when the file holds no design or
    its blocks were moved: read those with :func:`from_compas`)."""
    from workbench.design.column import generate_column

    column = from_compas(path)
    if column.design is None:
        raise DesignError(f"{Path(path).name}: the assembly records no design, or its blocks were moved in COMPAS; "
                          "read its bricks with workbench.io.assembly_json.from_compas")
    again = generate_column(column.design)
    if len(again) != len(column) or not np.array_equal(again.positions_m, column.positions_m) or \
            not np.array_equal(again.yaw_rad, column.yaw_rad):
        raise DesignError(f"{Path(path).name}: its bricks are not where its design puts them; "
                          "read them with workbench.io.assembly_json.from_compas")
    return column.design

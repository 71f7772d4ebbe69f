"""The column for 3D clients: GLB and OBJ with one object per brick, STL, Rhino .3dm and IFC.

``export_mesh(column, path)`` picks the format from the suffix (:data:`MESH_FORMATS`); what each
format holds and how each client shows it is written down in ``docs/export.md``.

- **GLB** (trimesh's scene graph): Y-up as the glTF specification requires, world (x, y, z) ->
  glTF (x, z, -y). A root node named after the design, one node per layer (``L05``), one node
  per brick (``L05_B042``, :mod:`workbench.io.brick_labels`) with ``extras`` brick_id, layer,
  index, yaw_deg. Each course has one box mesh with its colour, instanced by all its bricks; the
  course meshes share one set of vertex and index data (trimesh writes identical buffers once).
- **OBJ**: one ``o`` object per brick with the same names, z-up world metres, per-vertex colours.
- **STL**: one solid of all bricks (the format has no objects), z-up world metres.
- **.3dm** and **.ifc**: :mod:`workbench.io.rhino` and :mod:`workbench.io.ifc`.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from workbench.design.column import Column
from workbench.io.atomic import atomic_write
from workbench.io.brick_labels import brick_attributes, brick_names, course_names, layer_names

MESH_FORMATS = ("glb", "obj", "stl", "3dm", "ifc")

#: World (z up) -> glTF (y up): a rotation of -90 degrees about x, (x, y, z) -> (x, z, -y).
Z_UP_TO_Y_UP = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)

# Unit box: 8 corners (x, y, z in {-1/2, 1/2}) and 12 outward-facing triangles.
_BOX_CORNERS = np.array(
    [[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)], dtype=float
)
_BOX_FACES = np.array(
    [
        [0, 1, 3], [0, 3, 2],  # -x
        [4, 6, 7], [4, 7, 5],  # +x
        [0, 4, 5], [0, 5, 1],  # -y
        [2, 3, 7], [2, 7, 6],  # +y
        [0, 2, 6], [0, 6, 4],  # -z
        [1, 5, 7], [1, 7, 3],  # +z
    ],
    dtype=np.int64,
)


class ExportFormatError(ValueError):
    """The export path's suffix names no format we write, or its writer library is missing."""


def layer_colors_rgba(layer, n_layers: int) -> np.ndarray:
    """(N, 4) uint8: a warm brick ramp from the bottom layer to the top one."""
    t = np.asarray(layer, dtype=float) / max(n_layers - 1, 1)
    low, high = np.array([150.0, 62.0, 38.0]), np.array([232.0, 170.0, 95.0])
    rgb = low[None, :] * (1 - t[:, None]) + high[None, :] * t[:, None]
    return np.concatenate([rgb, np.full((len(t), 1), 255.0)], axis=1).astype(np.uint8)


def column_box_arrays(column: Column):
    """Vertices (8N, 3) float metres, world frame, and faces (12N, 3) int of every brick."""
    n = len(column)
    local = _BOX_CORNERS * np.asarray(column.brick_dims_m)[None, :]
    c, s = np.cos(column.yaw_rad)[:, None], np.sin(column.yaw_rad)[:, None]
    v = np.empty((n, 8, 3))
    v[..., 0] = c * local[None, :, 0] - s * local[None, :, 1]
    v[..., 1] = s * local[None, :, 0] + c * local[None, :, 1]
    v[..., 2] = local[None, :, 2]
    v += column.positions_m[:, None, :]
    faces = _BOX_FACES[None, :, :] + 8 * np.arange(n)[:, None, None]
    return v.reshape(-1, 3), faces.reshape(-1, 3)


def column_mesh(column: Column, colors_rgba=None):
    """One ``trimesh.Trimesh`` of every brick, faces coloured by layer (or by ``colors_rgba``)."""
    import trimesh

    vertices, faces = column_box_arrays(column)
    if colors_rgba is None:
        colors_rgba = layer_colors_rgba(column.layer, column.n_layers)
    face_colors = np.repeat(np.asarray(colors_rgba, dtype=np.uint8), 12, axis=0)
    return trimesh.Trimesh(vertices=vertices, faces=faces, face_colors=face_colors, process=False)


def brick_transforms(column: Column) -> np.ndarray:
    """(N, 4, 4) float: each brick's pose, brick frame -> world frame (z up, metres).

    The brick frame has its origin at the brick centre, x along the long axis, z up.
    """
    n = len(column)
    c, s = np.cos(column.yaw_rad), np.sin(column.yaw_rad)
    t = np.zeros((n, 4, 4))
    t[:, 0, 0], t[:, 0, 1], t[:, 1, 0], t[:, 1, 1] = c, -s, s, c
    t[:, 2, 2] = t[:, 3, 3] = 1.0
    t[:, :3, 3] = column.positions_m
    return t


def srgb_to_linear_rgba(rgba) -> np.ndarray:
    """(N, 4) uint8 sRGB colours -> (N, 4) uint8 linear ones (IEC 61966-2-1); alpha unchanged.

    glTF's ``baseColorFactor`` is linear: a viewer turns it back into sRGB for the screen, so the
    ramp is linearised for the file to look like the workbench's view (not washed out).
    """
    c = np.asarray(rgba, dtype=float) / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    lin[..., 3] = c[..., 3]
    return np.round(lin * 255.0).astype(np.uint8)


def _gltf_brick_box(column: Column):
    """One brick as a ``Trimesh`` in glTF coordinates of the brick frame (x long, +Y up).

    Unwelded (three vertices per triangle), so that every vertex normal written is its face's
    normal and viewers shade a brick flat instead of rounding its edges.
    """
    import trimesh

    corners = (_BOX_CORNERS * np.asarray(column.brick_dims_m)[None, :]) @ Z_UP_TO_Y_UP[:3, :3].T
    box = trimesh.Trimesh(vertices=corners, faces=_BOX_FACES, process=False)
    box.unmerge_vertices()
    return box


def gltf_scene(column: Column):
    """The column as a glTF-ready ``trimesh.Scene``: root node -> a node per layer -> a node per brick.

    Y-up: node matrices and mesh vertices are in glTF coordinates (x, z, -y) of the world's
    (x, y, z). A brick node's matrix is ``F @ pose @ F.T`` (F = :data:`Z_UP_TO_Y_UP`): a turn by
    the brick's yaw about +Y and the brick centre. Every brick of layer k instances the mesh
    ``brick_L..`` of its course, whose PBR material ``Course ..`` has the layer colour.
    """
    import trimesh
    from trimesh.visual import TextureVisuals
    from trimesh.visual.material import PBRMaterial

    scene = trimesh.Scene()
    root = column.design.name if column.design is not None else "column"
    if root == scene.graph.base_frame or re.fullmatch(r"L\d+(_B\d+)?", root):
        root += "_column"  # node names must be unique: never a layer's, a brick's or trimesh's root
    l, w, h = (float(x) for x in column.brick_dims_m)
    scene.graph.update(
        frame_to=root, frame_from=scene.graph.base_frame, matrix=np.eye(4),
        metadata={"n_bricks": len(column), "n_layers": column.n_layers, "brick_dims_m": [l, w, h]},
    )
    layer_nodes = layer_names(column)
    geom_names = [f"brick_{name}" for name in layer_nodes]
    colours = srgb_to_linear_rgba(layer_colors_rgba(np.arange(column.n_layers), column.n_layers))
    for geom_name, layer_node, course, rgba in zip(geom_names, layer_nodes, course_names(column), colours):
        mesh = _gltf_brick_box(column)
        # Fired clay: not metallic, rough.
        mesh.visual = TextureVisuals(material=PBRMaterial(
            name=course, baseColorFactor=rgba, metallicFactor=0.0, roughnessFactor=0.9))
        # Identical boxes: trimesh writes their vertex and index data once, shared by all meshes.
        scene.geometry[geom_name] = mesh
        scene.graph.update(frame_to=layer_node, frame_from=root, matrix=np.eye(4))
    matrices = Z_UP_TO_Y_UP[None, :, :] @ brick_transforms(column) @ Z_UP_TO_Y_UP.T[None, :, :]
    for name, attrs, matrix in zip(brick_names(column), brick_attributes(column), matrices):
        k = attrs["layer"]
        scene.graph.update(frame_to=name, frame_from=layer_nodes[k], matrix=matrix,
                           geometry=geom_names[k], metadata=attrs)
    return scene


def obj_scene(column: Column):
    """The column as an OBJ-ready ``trimesh.Scene``: one geometry per brick, named like the glTF
    nodes, in z-up world metres (vertices baked: OBJ has no instancing), vertex colours by course.

    trimesh's OBJ writer names each ``o`` object after its geometry, hence one geometry a brick.
    """
    import trimesh

    vertices, _ = column_box_arrays(column)
    colours = layer_colors_rgba(column.layer, column.n_layers)
    scene = trimesh.Scene()
    for i, name in enumerate(brick_names(column)):
        # Vertex colours, not face colours: trimesh converts face colours per object on export,
        # which took 5 of 9 s for 10,000 bricks.
        mesh = trimesh.Trimesh(vertices=vertices[8 * i: 8 * i + 8], faces=_BOX_FACES,
                               vertex_colors=np.broadcast_to(colours[i], (8, 4)), process=False)
        scene.add_geometry(mesh, geom_name=name, node_name=name)
    return scene


def _write_glb(column: Column, path: Path) -> Path:
    return atomic_write(path, gltf_scene(column).export(file_type="glb", include_normals=True))


def _write_obj(column: Column, path: Path) -> Path:
    from trimesh.exchange.obj import export_obj

    # Vertex colours ride on the ``v`` lines; no .mtl side file, so the OBJ is one file.
    return atomic_write(path, export_obj(obj_scene(column), include_color=True, include_texture=False))


def _write_stl(column: Column, path: Path) -> Path:
    return atomic_write(path, column_mesh(column).export(file_type="stl"))


def _write_3dm(column: Column, path: Path) -> Path:
    try:
        from workbench.io.rhino import write_3dm
    except ImportError as exc:
        raise ExportFormatError(f"{path.name}: writing .3dm needs rhino3dm ({exc}); "
                                "pip install rhino3dm, or the project's [all] extra") from None
    return write_3dm(column, path)


def _write_ifc(column: Column, path: Path) -> Path:
    try:
        from workbench.io.ifc import write_ifc
    except ImportError as exc:
        raise ExportFormatError(f"{path.name}: writing .ifc needs ifcopenshell ({exc}); "
                                "pip install ifcopenshell, or the project's [all] extra") from None
    return write_ifc(column, path)


_WRITERS = {"glb": _write_glb, "obj": _write_obj, "stl": _write_stl, "3dm": _write_3dm, "ifc": _write_ifc}


def mesh_format(path) -> str:
    """The export format of ``path`` from its suffix (``"glb"``, ...), or :class:`ExportFormatError`."""
    fmt = Path(path).suffix.lower().lstrip(".")
    if fmt not in MESH_FORMATS:
        allowed = ", ".join("." + f for f in MESH_FORMATS)
        raise ExportFormatError(f"mesh path must end in one of {allowed}, got {Path(path).name!r}")
    return fmt


def export_mesh(column: Column, path) -> Path:
    """Write the column atomically; the format follows the suffix (.glb .obj .stl .3dm .ifc)."""
    path = Path(path)
    fmt = mesh_format(path)
    if len(column) == 0:
        raise ValueError("column has no bricks to export")
    return _WRITERS[fmt](column, path)

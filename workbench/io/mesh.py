"""The column for mesh clients through trimesh: GLB and OBJ with one object per brick, and STL.

The writers are registered in :mod:`workbench.io.exports` (``export_mesh`` picks one by the
path's suffix); what each format holds and how each client shows it is in ``docs/export.md``.

- **GLB** (trimesh's scene graph): Y-up as the glTF specification requires, world (x, y, z) ->
  glTF (x, z, -y). A root node named after the design, one node per layer (``L05``), one node
  per brick (``L05_B042``, :mod:`workbench.io.brick_labels`) with ``extras`` brick_id, layer,
  index, yaw_deg. Each course has one box mesh with its colour, instanced by all its bricks; the
  course meshes share one set of vertex and index data (trimesh writes identical buffers once).
- **OBJ**: one ``o`` object per brick with the same names, z-up world metres, per-vertex colours.
- **STL**: one solid of all bricks (the format has no objects), z-up world metres.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from workbench.design.column import Column
from workbench.io.atomic import atomic_write
from workbench.io.brick_geometry import (
    BOX_FACES, UNIT_BOX_CORNERS, brick_transforms, column_box_arrays, layer_colors_rgba,
)
from workbench.io.brick_labels import brick_attributes, brick_names, course_names, layer_names

__all__ = ["Z_UP_TO_Y_UP", "column_mesh", "gltf_scene", "obj_scene", "srgb_to_linear_rgba", "write_glb", "write_obj",
           "write_stl"]

#: World (z up) -> glTF (y up): a rotation of -90 degrees about x, (x, y, z) -> (x, z, -y).
Z_UP_TO_Y_UP = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)


def column_mesh(column: Column, colors_rgba=None):
    """One ``trimesh.Trimesh`` of every brick, faces coloured by layer (or by ``colors_rgba``)."""
    import trimesh

    vertices, faces = column_box_arrays(column)
    if colors_rgba is None:
        colors_rgba = layer_colors_rgba(column.layer, column.n_layers)
    face_colors = np.repeat(np.asarray(colors_rgba, dtype=np.uint8), 12, axis=0)
    return trimesh.Trimesh(vertices=vertices, faces=faces, face_colors=face_colors, process=False)


def srgb_to_linear_rgba(rgba) -> np.ndarray:
    """(N, 4) uint8 sRGB colours -> (N, 4) uint8 linear ones (IEC 61966-2-1); alpha unchanged.

    glTF's ``baseColorFactor`` is linear: a viewer turns it back into sRGB for the screen, so the
    ramp is linearised for the file to look like the workbench's view (not washed out).
    """
    c = np.asarray(rgba, dtype=float) / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    lin[..., 3] = c[..., 3]
    return np.round(lin * 255.0).astype(np.uint8)


def _gltf_brick_box(dims_m):
    """One brick of size ``dims_m`` (3,) as a ``Trimesh`` in glTF coordinates of the brick frame
    (x long, +Y up).

    Unwelded (three vertices per triangle), so that every vertex normal written is its face's
    normal and viewers shade a brick flat instead of rounding its edges.
    """
    import trimesh

    corners = (UNIT_BOX_CORNERS * np.asarray(dims_m, dtype=float)[None, :]) @ Z_UP_TO_Y_UP[:3, :3].T
    box = trimesh.Trimesh(vertices=corners, faces=BOX_FACES, process=False)
    box.unmerge_vertices()
    return box


def gltf_scene(column: Column):
    """The column as a glTF-ready ``trimesh.Scene``: root node -> a node per layer -> a node per brick.

    Y-up: node matrices and mesh vertices are in glTF coordinates (x, z, -y) of the world's
    (x, y, z). A brick node's matrix is ``F @ pose @ F.T`` (F = :data:`Z_UP_TO_Y_UP`): a turn by
    the brick's yaw about +Y and the brick centre. Every brick of layer k instances the mesh
    ``brick_L..`` of its course (a shorter brick, a running bond's half brick, ``brick_L.._47.5mm``),
    whose PBR material ``Course ..`` has the layer colour.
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
    colours = srgb_to_linear_rgba(layer_colors_rgba(np.arange(column.n_layers), column.n_layers))
    # One mesh a course and brick size: brick_L03 (whole bricks), brick_L03_47.5mm (shorter ones).
    lengths = np.round(column.lengths_m, 9)
    whole = float(np.round(column.brick_dims_m[0], 9))
    geom_of = {}
    for k, (layer_node, course, rgba) in enumerate(zip(layer_nodes, course_names(column), colours)):
        scene.graph.update(frame_to=layer_node, frame_from=root, matrix=np.eye(4))
        for length in np.unique(lengths[column.layer == k])[::-1].tolist():
            name = f"brick_{layer_node}" if length == whole else f"brick_{layer_node}_{1e3 * length:g}mm"
            mesh = _gltf_brick_box((length, w, h))
            # Fired clay: not metallic, rough.
            mesh.visual = TextureVisuals(material=PBRMaterial(
                name=course, baseColorFactor=rgba, metallicFactor=0.0, roughnessFactor=0.9))
            # Identical boxes: trimesh writes their vertex and index data once, shared by all meshes.
            scene.geometry[name] = mesh
            geom_of[k, length] = name
    matrices = Z_UP_TO_Y_UP[None, :, :] @ brick_transforms(column) @ Z_UP_TO_Y_UP.T[None, :, :]
    for name, attrs, matrix, length in zip(brick_names(column), brick_attributes(column), matrices, lengths.tolist()):
        k = attrs["layer"]
        scene.graph.update(frame_to=name, frame_from=layer_nodes[k], matrix=matrix,
                           geometry=geom_of[k, length], metadata=attrs)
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
        mesh = trimesh.Trimesh(vertices=vertices[8 * i: 8 * i + 8], faces=BOX_FACES,
                               vertex_colors=np.broadcast_to(colours[i], (8, 4)), process=False)
        scene.add_geometry(mesh, geom_name=name, node_name=name)
    return scene


def write_glb(column: Column, path) -> Path:
    """The column as GLB (glTF 2.0 binary), atomically."""
    return atomic_write(path, gltf_scene(column).export(file_type="glb", include_normals=True))


def write_obj(column: Column, path) -> Path:
    """The column as Wavefront OBJ, one file, atomically."""
    from trimesh.exchange.obj import export_obj

    # Vertex colours ride on the ``v`` lines; no .mtl side file, so the OBJ is one file.
    return atomic_write(path, export_obj(obj_scene(column), include_color=True, include_texture=False))


def write_stl(column: Column, path) -> Path:
    """The column as one binary STL solid, atomically."""
    return atomic_write(path, column_mesh(column).export(file_type="stl"))

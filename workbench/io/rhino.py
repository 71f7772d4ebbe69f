"""The column as a Rhino model (.3dm) through McNeel's rhino3dm: what Rhino/Grasshopper users open.

Model units metres, z up, the world frame of the pose CSV. One Rhino layer per course
(``Course 05``, coloured with :func:`~workbench.io.brick_geometry.layer_colors_rgba`, with a
render material of the same name and colour). Each brick is a closed box, a capped
:class:`rhino3dm.Extrusion` (Rhino's own light-weight solid: about 1 KB a brick where a Brep box
takes 13 KB), on its course's layer, named like the glTF nodes (``L05_B042``), with user text
``brick_id``, ``layer``, ``index`` and ``yaw_deg`` (the CSV's values; see
:mod:`workbench.io.brick_labels`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rhino3dm

import workbench
from workbench.design.column import Column
from workbench.io.atomic import atomic_path
from workbench.io.exports import library_write_failed
from workbench.io.brick_labels import brick_attributes, brick_names, course_names
from workbench.io.brick_geometry import brick_transforms, layer_colors_rgba

__all__ = ["RHINO_FILE_VERSION", "column_3dm", "write_3dm"]

#: The .3dm version written: 7, which Rhino 7 and every later Rhino opens (rhino3dm 8 would
#: default to 8). Extrusions, layers and user text all exist in version 7.
RHINO_FILE_VERSION = 7


def _rhino_transform(matrix: np.ndarray) -> rhino3dm.Transform:
    """A ``rhino3dm.Transform`` holding the 4x4 ``matrix`` (row-major, column vectors)."""
    xf = rhino3dm.Transform(1.0)
    for r in range(4):
        for c in range(4):
            setattr(xf, f"M{r}{c}", float(matrix[r, c]))
    return xf


def _brick_solid(dims_m, pose: np.ndarray) -> rhino3dm.Extrusion:
    """A capped box extrusion of size ``dims_m`` centred on the brick frame, moved by ``pose``.

    The box is made axis-aligned about the origin and the finished solid is transformed:
    ``rhino3dm.Box.Transform`` would instead return the axis-aligned box *around* the turned
    one (a larger volume), so the geometry is turned, never the Box.
    """
    l, w, h = (float(x) / 2 for x in dims_m)
    box = rhino3dm.Box(rhino3dm.BoundingBox(-l, -w, -h, l, w, h))
    solid = rhino3dm.Extrusion.CreateBoxExtrusion(box, True)
    if solid is None or not solid.Transform(_rhino_transform(pose)):
        raise ValueError(f"rhino3dm could not make a {2 * l} x {2 * w} x {2 * h} m box")
    return solid


def column_3dm(column: Column) -> rhino3dm.File3dm:
    """The column as a ``rhino3dm.File3dm`` (in memory; :func:`write_3dm` writes it)."""
    model = rhino3dm.File3dm()
    model.ApplicationName = f"spiral brick column workbench {workbench.__version__}"
    model.Settings.ModelUnitSystem = rhino3dm.UnitSystem.Meters
    # Tolerances in model units: 0.1 mm is far below a brick joint and what Rhino uses for mm work.
    model.Settings.ModelAbsoluteTolerance = 1e-4
    layer_index = []
    for name, rgba in zip(course_names(column),
                          layer_colors_rgba(np.arange(column.n_layers), column.n_layers)):
        colour = tuple(int(x) for x in rgba)
        # Shaded views draw the layer colour, rendered views the layer's render material: both
        # carry the course colour so the column looks the same in either.
        material = rhino3dm.Material()
        material.Name = name
        material.DiffuseColor = colour
        layer = rhino3dm.Layer()
        layer.Name = name
        layer.Color = colour
        layer.RenderMaterialIndex = model.Materials.Add(material)
        layer_index.append(model.Layers.Add(layer))
    poses = brick_transforms(column)
    for name, attrs, pose, dims in zip(brick_names(column), brick_attributes(column), poses, column.dims_m()):
        oa = rhino3dm.ObjectAttributes()
        oa.Name = name
        oa.LayerIndex = layer_index[attrs["layer"]]
        for key, value in attrs.items():
            # repr: the shortest text that reads back as the same float (as the pose CSV).
            oa.SetUserString(key, repr(value))
        model.Objects.AddExtrusion(_brick_solid(dims, pose), oa)
    return model


def write_3dm(column: Column, path) -> Path:
    """Write the column as a .3dm atomically (rhino3dm writes to a file name: a temp file, renamed)."""
    model = column_3dm(column)
    with atomic_path(path) as tmp:
        if not model.Write(str(tmp), RHINO_FILE_VERSION):
            raise library_write_failed("rhino3dm", tmp)
    return Path(path)

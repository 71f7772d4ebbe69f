"""The column as IFC4 through ifcopenshell, so it can be placed in a BIM model (Revit, ArchiCAD, Bonsai).

Structure (docs/export.md): IfcProject -> IfcSite -> IfcBuilding -> IfcBuildingStorey, which
contains one IfcElementAssembly (the column, ObjectType ``spiral brick column``) that aggregates
one IfcBuildingElementPart per brick. Every part is typed by one IfcBuildingElementPartType whose
representation map holds the brick solid (an IfcExtrudedAreaSolid of an IfcRectangleProfileDef,
length along x, width along y, extruded the brick height centred on the brick frame), so the
solid is written once and each brick maps it; the type carries the IfcMaterial ``Brick``
(category ``brick``, a brick-red surface style). Each part's IfcLocalPlacement is the brick's
pose of the pose CSV: origin at the brick centre, x along the long axis, z up; metres and
radians. Each part has the property set ``Workbench_Brick`` with brick_id, layer, index
(IfcInteger) and yaw_deg (IfcReal, degrees as in the CSV), its Name is the glTF node name
(``L05_B042``) and its Tag the brick_id.
"""

from __future__ import annotations

import hashlib
import uuid
from pathlib import Path

import ifcopenshell
import ifcopenshell.api.aggregate
import ifcopenshell.api.context
import ifcopenshell.api.geometry
import ifcopenshell.api.material
import ifcopenshell.api.project
import ifcopenshell.api.root
import ifcopenshell.api.spatial
import ifcopenshell.api.style
import ifcopenshell.api.type
import ifcopenshell.api.unit
import ifcopenshell.guid
import numpy as np
from ifcopenshell.util.shape_builder import ShapeBuilder

import workbench
from workbench.design.column import Column
from workbench.io.atomic import atomic_path
from workbench.io.exports import library_write_failed
from workbench.io.brick_labels import brick_attributes, brick_names
from workbench.io.brick_geometry import brick_transforms, layer_colors_rgba

__all__ = ["BRICK_PSET", "column_ifc", "write_ifc"]

#: The per-brick property set. Not ``Pset_...``: that prefix is reserved for buildingSMART's sets.
BRICK_PSET = "Workbench_Brick"

_GUID_NAMESPACE = uuid.UUID("5b0c3a52-8f0e-4f55-9d1e-2f6f1e0c7a41")


def _stable_global_ids(f: ifcopenshell.file, column: Column) -> None:
    """Replace every GlobalId by one derived from the bricks' poses and the entity's file order.

    ifcopenshell draws ids at random; derived ones make a second export of the same column carry
    the same ids (a BIM model linking the file updates the column in place, and the export is
    reproducible like everything else here), while a different column never shares an id.
    """
    h = hashlib.sha256()
    for a in (column.positions_m, column.yaw_rad, column.layer, column.index, column.brick_dims_m):
        h.update(a.tobytes())
    if not column.whole:  # a column of whole bricks keeps the ids it always had
        h.update(column.lengths_m.tobytes())
    key = h.hexdigest()
    for n, entity in enumerate(sorted(f.by_type("IfcRoot"), key=lambda e: e.id())):
        entity.GlobalId = ifcopenshell.guid.compress(uuid.uuid5(_GUID_NAMESPACE, f"{key}/{n}").hex)


def _spatial_tree(f: ifcopenshell.file, name: str):
    """Project (metres, radians), site, building and storey at the origin; returns (body context, storey)."""
    project = ifcopenshell.api.root.create_entity(f, ifc_class="IfcProject", name=name)
    units = [ifcopenshell.api.unit.add_si_unit(f, unit_type=t)
             for t in ("LENGTHUNIT", "AREAUNIT", "VOLUMEUNIT", "PLANEANGLEUNIT")]
    ifcopenshell.api.unit.assign_unit(f, units=units)
    model = ifcopenshell.api.context.add_context(f, context_type="Model")
    body = ifcopenshell.api.context.add_context(
        f, context_type="Model", context_identifier="Body", target_view="MODEL_VIEW", parent=model)
    parent = project
    for ifc_class, label in (("IfcSite", "Site"), ("IfcBuilding", "Building"), ("IfcBuildingStorey", "Storey")):
        element = ifcopenshell.api.root.create_entity(f, ifc_class=ifc_class, name=label)
        ifcopenshell.api.aggregate.assign_object(f, products=[element], relating_object=parent)
        ifcopenshell.api.geometry.edit_object_placement(f, product=element)
        parent = element
    return body, parent


def _brick_material(f: ifcopenshell.file, body):
    """The Brick material, with its colour: the mid colour of the export's layer ramp (BIM tools
    colour by material, not by course)."""
    brick = ifcopenshell.api.material.add_material(f, name="Brick", category="brick")
    r, g, b, _ = layer_colors_rgba(np.array([1]), 3)[0] / 255.0
    style = ifcopenshell.api.style.add_style(f, name="Brick")
    ifcopenshell.api.style.add_surface_style(
        f, style=style, ifc_class="IfcSurfaceStyleShading",
        attributes={"SurfaceColour": {"Name": None, "Red": float(r), "Green": float(g), "Blue": float(b)}})
    ifcopenshell.api.style.assign_material_style(f, material=brick, style=style, context=body)
    return brick


def _brick_type(f: ifcopenshell.file, body, dims_m, material):
    """A brick part type: one solid in a representation map, of ``material``."""
    l, w, h = (float(x) for x in dims_m)
    brick_type = ifcopenshell.api.root.create_entity(
        f, ifc_class="IfcBuildingElementPartType", name=f"brick {l:g} x {w:g} x {h:g} m",
        predefined_type="USERDEFINED")
    brick_type.ElementType = "brick"  # a USERDEFINED type must say what it is
    profile = f.createIfcRectangleProfileDef("AREA", "brick", None, l, w)
    builder = ShapeBuilder(f)
    # Extruded from -h/2 so that the part's placement is the brick centre, as in the pose CSV.
    solid = builder.extrude(profile, magnitude=h, position=(0.0, 0.0, -h / 2))
    ifcopenshell.api.geometry.assign_representation(
        f, product=brick_type, representation=builder.get_representation(body, [solid]))
    ifcopenshell.api.material.assign_material(f, products=[brick_type], material=material)
    return brick_type


def _placement(f: ifcopenshell.file, pose: np.ndarray, relative_to):
    """An IfcLocalPlacement of ``pose`` (4x4, rotation about z and translation, metres)."""
    axes = f.createIfcAxis2Placement3D(
        f.createIfcCartesianPoint(pose[:3, 3].tolist()),
        f.createIfcDirection((0.0, 0.0, 1.0)),
        f.createIfcDirection(pose[:3, 0].tolist()),
    )
    return f.createIfcLocalPlacement(relative_to, axes)


def _brick_pset(f: ifcopenshell.file, owner_history, part, attrs: dict):
    props = [
        f.createIfcPropertySingleValue(key, None, f.createIfcInteger(value) if isinstance(value, int)
                                       else f.createIfcReal(value), None)
        for key, value in attrs.items()
    ]
    pset = f.createIfcPropertySet(ifcopenshell.guid.new(), owner_history, BRICK_PSET, None, props)
    f.createIfcRelDefinesByProperties(ifcopenshell.guid.new(), owner_history, None, None, [part], pset)


def column_ifc(column: Column) -> ifcopenshell.file:
    """The column as an IFC4 ``ifcopenshell.file`` (in memory; :func:`write_ifc` writes it)."""
    name = column.design.name if column.design is not None else "column"
    f = ifcopenshell.api.project.create_file(version="IFC4")
    body, storey = _spatial_tree(f, name)
    assembly = ifcopenshell.api.root.create_entity(
        f, ifc_class="IfcElementAssembly", name=name, predefined_type="USERDEFINED")
    assembly.ObjectType = "spiral brick column"
    assembly.AssemblyPlace = "SITE"  # laid in place by the robot, not prefabricated
    ifcopenshell.api.spatial.assign_container(f, products=[assembly], relating_structure=storey)
    ifcopenshell.api.geometry.edit_object_placement(f, product=assembly)
    # One part type a brick size (whole bricks, a running bond's half bricks).
    sizes = [dims for dims, _ in column.sizes()]
    material = _brick_material(f, body)
    types = [_brick_type(f, body, dims, material) for dims in sizes]
    size_of = np.searchsorted(-np.array([d[0] for d in sizes]), -np.round(column.lengths_m, 9))

    # The api's per-object calls (placement, aggregation, type mapping) recompute placements and
    # cost milliseconds a brick (34 s for 10,000 bricks); the parts' placements, property sets,
    # aggregation and mapped representations are therefore created here as plain entities, the
    # same ones the api would write, and only the typing relationship goes through the api.
    history = assembly.OwnerHistory
    rep_maps = [t.RepresentationMaps[0] for t in types]
    identity = f.createIfcCartesianTransformationOperator3D(None, None, f.createIfcCartesianPoint((0.0, 0.0, 0.0)))
    parts = []
    for brick_name, attrs, pose, size in zip(brick_names(column), brick_attributes(column), brick_transforms(column),
                                             size_of.tolist()):
        part = f.createIfcBuildingElementPart(ifcopenshell.guid.new(), history, brick_name)
        part.Tag = str(attrs["brick_id"])
        part.ObjectPlacement = _placement(f, pose, assembly.ObjectPlacement)
        shape = f.createIfcShapeRepresentation(body, "Body", "MappedRepresentation",
                                               [f.createIfcMappedItem(rep_maps[size], identity)])
        part.Representation = f.createIfcProductDefinitionShape(None, None, [shape])
        _brick_pset(f, history, part, attrs)
        parts.append(part)
    f.createIfcRelAggregates(ifcopenshell.guid.new(), history, None, None, assembly, parts)
    for size, brick_type in enumerate(types):
        typed = [part for part, s in zip(parts, size_of.tolist()) if s == size]
        ifcopenshell.api.type.assign_type(f, related_objects=typed, relating_type=brick_type,
                                          should_map_representations=False)
    _stable_global_ids(f, column)
    f.header.file_name.originating_system = f"spiral brick column workbench {workbench.__version__}"
    return f


def write_ifc(column: Column, path) -> Path:
    """Write the column as IFC4 (STEP physical file) atomically: a temp file, renamed."""
    f = column_ifc(column)
    f.header.file_name.name = Path(path).name  # the header names the file, not its temporary
    with atomic_path(path) as tmp:
        try:
            f.write(str(tmp))
        except RuntimeError as exc:  # ifcopenshell's C++ error, a full disk among them
            raise library_write_failed("ifcopenshell", tmp, str(exc).splitlines()[0] if str(exc) else "") from None
    return Path(path)

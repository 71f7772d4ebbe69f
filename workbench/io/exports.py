"""The column's 3D, CAD and BIM export formats, in one registry.

Each :class:`ExportFormat` names its file suffix, its writer, the designer panel's button label
and tooltip and, for a writer that needs an optional package, that package and what installs it.
``workbench design --mesh FILE`` (its help and its suffix check), the designer panel's 3D buttons
and :func:`export_mesh` all read :data:`EXPORT_FORMATS`, in its order. A new format is a writer
module (``write(column, path) -> Path``, atomic, :mod:`workbench.io.atomic`) and one
:func:`register_export` line below. What each format holds: ``docs/export.md``.

Writers are imported on first use, so the CLI and the panel list every format without loading
trimesh, rhino3dm or ifcopenshell.
"""

from __future__ import annotations

import importlib
import re
from dataclasses import dataclass
from pathlib import Path

from workbench.design.errors import check_path

__all__ = ["EXPORT_FORMATS", "ExportFormat", "ExportFormatError", "export_format", "export_mesh", "register_export",
           "suffix_list"]


class ExportFormatError(ValueError):
    """The export path's suffix names no registered format, or its writer's library is missing."""


@dataclass(frozen=True)
class ExportFormat:
    """One export format.

    suffix: the file suffix without its dot, lower case (``"glb"``); writer: ``"module:function"``
    of ``write(column, path) -> Path``; label, tooltip: the designer panel's button; client: what
    the CLI's ``--mesh`` help names beside the suffix (``"Rhino"``: ".3dm (Rhino)"), or nothing;
    requires: the optional package the writer's module imports (None: a core dependency);
    install: how to get it, said when it is missing; file_suffix: what the designer's files of
    this format end in (default ``.<suffix>``; the COMPAS assembly's ``.compas.json`` keeps clear
    of the design JSON).
    """

    suffix: str
    writer: str
    label: str
    tooltip: str
    client: str = ""
    requires: str | None = None
    install: str = ""
    file_suffix: str = ""

    def __post_init__(self):
        if not self.file_suffix:
            object.__setattr__(self, "file_suffix", f".{self.suffix}")

    def write(self, column, path) -> Path:
        """Write ``column`` to ``path`` with this format's writer."""
        module, _, function = self.writer.partition(":")
        try:
            write = getattr(importlib.import_module(module), function)
        except ImportError as exc:
            if self.requires is None:
                raise
            raise ExportFormatError(f"{Path(path).name}: writing .{self.suffix} needs {self.requires} ({exc}); "
                                    f"{self.install}") from None
        return write(column, path)


#: The registered formats by suffix, in the order the CLI lists them and the panel shows them.
EXPORT_FORMATS: dict[str, ExportFormat] = {}


def register_export(fmt: ExportFormat) -> ExportFormat:
    """Add ``fmt`` to :data:`EXPORT_FORMATS`; a suffix already taken or malformed is refused."""
    if not re.fullmatch(r"[a-z0-9]+", fmt.suffix):
        raise ValueError(f"export suffix must be lower-case letters and digits without the dot, got {fmt.suffix!r}")
    if not re.fullmatch(r"[\w.]+:\w+", fmt.writer):
        raise ValueError(f"export writer must be 'module:function', got {fmt.writer!r}")
    if fmt.suffix in EXPORT_FORMATS:
        raise ValueError(f"export suffix .{fmt.suffix} is taken by {EXPORT_FORMATS[fmt.suffix].writer}")
    EXPORT_FORMATS[fmt.suffix] = fmt
    return fmt


def library_write_failed(library: str, tmp, reason: str = "") -> OSError:
    """The error of a writer library that failed without saying why (rhino3dm returns False,
    ifcopenshell raises a bare RuntimeError): the likely reason, the space left, named."""
    import errno
    import os

    folder = Path(tmp).parent
    try:
        st = os.statvfs(folder)
        free = st.f_bavail * st.f_frsize
    except OSError:
        free = None
    if free is not None and free < 1_000_000:
        return OSError(errno.ENOSPC, f"{library} could not write it: the disk holding {str(folder)!r} is full "
                                     f"({free:,} bytes free)")
    return OSError(errno.EIO, f"{library} could not write it" + (f": {reason}" if reason else ""))


def suffix_list() -> str:
    """The registered suffixes as text: ``".glb, .obj, .stl, .3dm, .ifc"``."""
    return ", ".join("." + suffix for suffix in EXPORT_FORMATS)


def export_format(path) -> ExportFormat:
    """The export format of ``path`` by its suffix (any case), or :class:`ExportFormatError`."""
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in EXPORT_FORMATS:
        raise ExportFormatError(f"mesh path must end in one of {suffix_list()}, got {Path(path).name!r}")
    return EXPORT_FORMATS[suffix]


def export_mesh(column, path) -> Path:
    """Write the column atomically in the format its suffix names (:data:`EXPORT_FORMATS`)."""
    check_path("path", path, "a file path ending in one of " + suffix_list())
    path = Path(path)
    fmt = export_format(path)
    if len(column) == 0:
        raise ValueError("column has no bricks to export")
    return fmt.write(column, path)


_EXTRA = "or the project's [all] extra"
register_export(ExportFormat("glb", "workbench.io.mesh:write_glb", "GLB",
                             "glTF binary, Y-up: Blender, three.js, any glTF viewer; a node per brick"))
register_export(ExportFormat("obj", "workbench.io.mesh:write_obj", "OBJ",
                             "Wavefront OBJ, z-up metres: an object per brick"))
register_export(ExportFormat("stl", "workbench.io.mesh:write_stl", "STL",
                             "STL, z-up metres: one solid (the format has no objects)"))
register_export(ExportFormat("3dm", "workbench.io.rhino:write_3dm", "3dm",
                             "Rhino 7+ model: a layer per course, a closed box per brick with user text",
                             client="Rhino", requires="rhino3dm", install=f"pip install rhino3dm, {_EXTRA}"))
register_export(ExportFormat("ifc", "workbench.io.ifc:write_ifc", "IFC",
                             "IFC4 for BIM (Revit, ArchiCAD, Bonsai): an assembly of brick parts",
                             client="IFC4", requires="ifcopenshell", install=f"pip install ifcopenshell, {_EXTRA}"))
register_export(ExportFormat("json", "workbench.io.assembly_json:write_assembly_json", "COMPAS",
                             "COMPAS assembly (compas_assembly JSON): a block per brick, the ground a support, the "
                             "contacts as interfaces, for compas_cra and compas_fab",
                             client="COMPAS", requires="compas_assembly",
                             install=f"pip install compas_assembly, {_EXTRA}", file_suffix=".compas.json"))

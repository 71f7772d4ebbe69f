"""Files in and out, all written atomically: brick-pose CSV, design JSON, the column for 3D,
CAD and BIM tools (GLB, OBJ, STL, Rhino .3dm, IFC4; docs/export.md) and simulation run folders."""

from workbench.io.atomic import atomic_write
from workbench.io.design_json import read_design_json, write_design_json
from workbench.io.exports import EXPORT_FORMATS, export_mesh
from workbench.io.poses_csv import (
    POSE_COLUMNS, CsvFormatError, PoseTable, pose_table, read_poses_csv, write_poses_csv,
)

__all__ = [
    "EXPORT_FORMATS", "POSE_COLUMNS", "CsvFormatError", "PoseTable", "atomic_write", "export_mesh",
    "pose_table", "read_design_json", "read_poses_csv", "write_design_json", "write_poses_csv",
]

"""Files in and out: brick-pose CSV, design JSON and column meshes, all written atomically."""

from workbench.io.atomic import atomic_write
from workbench.io.design_json import read_design_json, write_design_json
from workbench.io.poses_csv import (
    POSE_COLUMNS, CsvFormatError, PoseTable, pose_table, read_poses_csv, write_poses_csv,
)

__all__ = [
    "POSE_COLUMNS", "CsvFormatError", "PoseTable", "atomic_write", "pose_table", "read_design_json",
    "read_poses_csv", "write_design_json", "write_poses_csv",
]

"""Motion planning without a simulator: joint limits, Cartesian paths, time parameterisation,
grasp choice, build order and the pre-flight approach sweep. Pure numpy (plus
ruckig/toppra/shapely/scipy); no PyBullet here."""

from .cartesian import CartesianPath, blend_mask, concatenate, distance_to_line_m, straight_line, tool_quaternions_xyzw
from .grasp import (
    PANDA_FINGERS,
    BuildOrder,
    FingerGeometry,
    build_order,
    choose_tool_yaws,
    tool_yaw_options,
    finger_footprints,
    panda_wrist_angle_rad,
    wrap_half_turn_rad,
)
from .limits import PANDA_LIMITS, JointLimits, min_time_s, path_min_time_s, rest_to_rest_time_s
from .sweep import (
    BELT_ID,
    GROUND_ID,
    PANDA_GRIPPER,
    PHASES,
    Blocked,
    GripperModel,
    SweepReport,
    approach_sweep,
    box_clearance_m,
    tool_boxes_to_world,
)
from .timing import JointTrajectory, along_path, hold, limit_violation, point_to_point

__all__ = [
    "CartesianPath",
    "blend_mask",
    "concatenate",
    "distance_to_line_m",
    "straight_line",
    "tool_quaternions_xyzw",
    "PANDA_FINGERS",
    "BuildOrder",
    "FingerGeometry",
    "build_order",
    "choose_tool_yaws",
    "tool_yaw_options",
    "finger_footprints",
    "panda_wrist_angle_rad",
    "wrap_half_turn_rad",
    "PANDA_LIMITS",
    "JointLimits",
    "min_time_s",
    "path_min_time_s",
    "rest_to_rest_time_s",
    "BELT_ID",
    "GROUND_ID",
    "PANDA_GRIPPER",
    "PHASES",
    "Blocked",
    "GripperModel",
    "SweepReport",
    "approach_sweep",
    "box_clearance_m",
    "tool_boxes_to_world",
    "JointTrajectory",
    "along_path",
    "hold",
    "limit_violation",
    "point_to_point",
]

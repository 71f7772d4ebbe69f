"""Motion planning without a simulator: joint limits, Cartesian paths, time parameterisation,
the arm and gripper models, grasp choice, build order, the pick-and-place cycle and the
pre-flight approach sweep. Pure numpy (plus ruckig/toppra/shapely/scipy); no PyBullet here.
No module but an arm's own (``sim.arms`` lists them) holds that arm's numbers."""

from .arm_model import ArmModel, ReachEnvelope
from .cartesian import CartesianPath, blend_mask, concatenate, distance_to_line_m, straight_line, tool_quaternions_xyzw
from .cycle import KEYFRAMES, MOVES, CycleKeyframes, CycleSettings, Move, PickStation, cycle_keyframes
from .grasp import (
    BuildOrder,
    build_order,
    choose_tool_yaws,
    tool_yaw_options,
    finger_footprints,
)
from .gripper import FingerGeometry, GripperModel
from .limits import JointLimits, min_time_s, path_min_time_s, rest_to_rest_time_s
from .sweep import approach_sweep
from .sweep_report import BELT_ID, GROUND_ID, PHASES, Blocked, SweepReport
from .timing import JointTrajectory, along_path, hold, limit_violation, point_to_point
from .zbox import box_clearance_m, tool_boxes_to_world

__all__ = [
    "ArmModel",
    "ReachEnvelope",
    "CartesianPath",
    "blend_mask",
    "concatenate",
    "distance_to_line_m",
    "straight_line",
    "tool_quaternions_xyzw",
    "KEYFRAMES",
    "MOVES",
    "CycleKeyframes",
    "CycleSettings",
    "Move",
    "PickStation",
    "cycle_keyframes",
    "BuildOrder",
    "FingerGeometry",
    "GripperModel",
    "build_order",
    "choose_tool_yaws",
    "tool_yaw_options",
    "finger_footprints",
    "JointLimits",
    "min_time_s",
    "path_min_time_s",
    "rest_to_rest_time_s",
    "BELT_ID",
    "GROUND_ID",
    "PHASES",
    "Blocked",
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

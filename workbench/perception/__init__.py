"""Brick pose from a depth image: pinhole back-projection, raised-region filter, MLESAC plane fit,
convex hull and minimum-area rectangle by rotating calipers, sub-pixel side refinement.

The entry point is :func:`estimate_brick_pose`; :mod:`.synthetic` renders analytic depth images
with sensor noise for tests and benchmarks. Only numpy and scipy are needed; Open3D is imported
lazily by the optional functions that use it.
"""

from .errors import PerceptionError
from .estimator import BrickPoseEstimate, StageTimes, estimate_brick_pose

__all__ = ["PerceptionError", "BrickPoseEstimate", "StageTimes", "estimate_brick_pose"]

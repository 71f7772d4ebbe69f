"""From a depth frame to a brick pose: the one place the simulator calls perception.

``estimate_pose`` wraps ``workbench.perception.estimate_brick_pose``; swapping the estimator
(or using ground truth, ``truth_pose``) changes nothing else in the simulator.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from workbench.design.geometry import wrap_half_turn_rad, yaw_from_quaternion_xyzw

__all__ = ["PoseEstimate", "estimate_pose", "truth_pose"]


@dataclass(frozen=True)
class PoseEstimate:
    """Brick centre (3,) in the world, long-axis yaw in (-pi/2, pi/2], and the wall seconds the
    estimate took (depth image to pose, rendering excluded)."""

    position_m: np.ndarray
    yaw_rad: float
    time_s: float


def estimate_pose(frame, brick_dims_m, roi=None, method: str = "mlesac", seed: int = 0) -> PoseEstimate:
    """Estimate the pose of the brick in a ``camera.DepthFrame``, looking only inside ``roi``
    (row_start, row_stop, col_start, col_stop) when given; raises ValueError (the estimator's
    PerceptionError) when no brick can be seen."""
    from workbench.perception import estimate_brick_pose

    start = time.perf_counter()
    estimate = estimate_brick_pose(
        frame.depth_m, frame.K, frame.cam2world, brick_dims_m, roi=roi, method=method, seed=seed
    )
    elapsed = time.perf_counter() - start
    return PoseEstimate(np.asarray(estimate.position_m, dtype=float), float(np.deg2rad(estimate.yaw_deg)), elapsed)


def truth_pose(world, body: int) -> PoseEstimate:
    """The brick's true pose, for runs that bypass perception."""
    position, quaternion = world.pose(body)
    return PoseEstimate(position, float(wrap_half_turn_rad(yaw_from_quaternion_xyzw(quaternion))), 0.0)

"""From a depth frame to a brick pose: the one place the simulator calls perception.

``estimate_pose`` wraps ``workbench.perception.estimate_brick_pose``; swapping the estimator
(or using ground truth, ``truth_pose``) changes nothing else in the simulator. ``PickSensor``
takes the frames: it watches the pick station after every physics step and, once a brick has
stopped there and the arm is clear of the camera's view, estimates its pose (a failed
estimate is retried with a new frame 50 ms later).
"""

from __future__ import annotations

import time
import math
from dataclasses import dataclass

import numpy as np

from workbench.design.geometry import wrap_half_turn_rad, yaw_from_quaternion_xyzw

__all__ = ["PoseEstimate", "Sensed", "PickSensor", "estimate_pose", "truth_pose"]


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


@dataclass
class Sensed:
    """What the sensor made of a brick on the belt: its body, true pose, estimate (None when
    every frame failed, with the last error), render and estimation seconds, frames taken."""

    body: int
    truth: PoseEstimate
    estimate: PoseEstimate | None = None
    render_s: float = 0.0
    estimate_s: float = math.nan
    frames: int = 0
    error: str = ""


class PickSensor:
    """The camera at the pick station, triggered by the belt's stop sensor.

    pose_source: "perception" (depth frames and the estimator) or "truth" (the simulator's pose);
    retries: new frames after a failed estimate; clearance_m: a frame is taken only while the
    tool is this far (horizontally) from the pick station, so the arm is never in view;
    holding(): whether the hand holds a brick (the belt's brick is not sensed then);
    blank_frame(): fault injection, whether the next frame comes out blank.
    """

    def __init__(self, cell, pose_source: str, retries: int, clearance_m: float, holding, blank_frame, seed: int = 0):
        if pose_source not in ("perception", "truth"):
            raise ValueError(f"pose_source must be 'perception' or 'truth', got {pose_source!r}")
        self.cell = cell
        self.pose_source = pose_source
        self.retries = retries
        self.clearance_m = clearance_m
        self._holding = holding
        self._blank_frame = blank_frame
        self.seed = seed
        self._pending: Sensed | None = None  # sensed while the arm was away
        self._sensed_serial = 0
        self._warm = False

    def on_step(self):
        conveyor = self.cell.conveyor
        if (conveyor.riding is not None and conveyor.stopped and conveyor.serial != self._sensed_serial
                and not self._holding()):
            tcp, _ = self.cell.arm.tcp_pose()
            if np.linalg.norm(tcp[:2] - self.cell.look_xyz_m[:2]) > self.clearance_m:
                self._sensed_serial = conveyor.serial
                self._pending = self.sense(conveyor.riding)

    def take(self) -> Sensed | None:
        """The brick sensed since the last call, if any."""
        sensed, self._pending = self._pending, None
        return sensed

    def sense(self, body: int) -> Sensed:
        """Capture frames until the pose is estimated or the retries run out."""
        cell = self.cell
        out = Sensed(body, truth_pose(cell.world, body))
        for _ in range(1 + self.retries):
            out.frames += 1
            if self.pose_source == "truth":
                out.estimate, out.estimate_s = out.truth, 0.0
                return out
            frame = cell.camera.capture(blank=self._blank_frame(), window_px=cell.roi)
            out.render_s += frame.render_time_s
            if not self._warm:
                # the first call pays imports and caches; keep that out of the per-brick time
                try:
                    estimate_pose(frame, cell.dims_m, seed=self.seed)
                except ValueError:
                    pass
                self._warm = True
            try:
                estimate = estimate_pose(frame, cell.dims_m, seed=self.seed)
            except ValueError as error:
                out.error = str(error)
                cell.step(int(round(0.05 / cell.world.dt_s)))  # a new frame after 50 ms
                continue
            out.estimate, out.estimate_s = estimate, estimate.time_s
            return out
        return out

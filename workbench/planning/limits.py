"""Joint limits of the Franka Emika Panda and the motion times they imply.

The numbers are Franka's published datasheet values ("Robot and interface specifications"), the
ones a real controller enforces; the pybullet_data URDF carries slightly wider position limits,
which we do not use.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["JointLimits", "PANDA_LIMITS", "rest_to_rest_time_s", "min_time_s", "path_min_time_s"]


def _frozen(values) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits, each an (n,) array: position (rad), velocity (rad/s),
    acceleration (rad/s^2) and jerk (rad/s^3)."""

    q_min_rad: np.ndarray
    q_max_rad: np.ndarray
    v_max_rad_s: np.ndarray
    a_max_rad_s2: np.ndarray
    j_max_rad_s3: np.ndarray = field(default=None)

    def __post_init__(self):
        for name in ("q_min_rad", "q_max_rad", "v_max_rad_s", "a_max_rad_s2", "j_max_rad_s3"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _frozen(value))
        n = self.q_min_rad.shape[0]
        for name in ("q_max_rad", "v_max_rad_s", "a_max_rad_s2"):
            if getattr(self, name).shape != (n,):
                raise ValueError(f"{name} must have shape ({n},)")
        if np.any(self.q_max_rad <= self.q_min_rad):
            raise ValueError("q_max_rad must exceed q_min_rad")
        if np.any(self.v_max_rad_s <= 0) or np.any(self.a_max_rad_s2 <= 0):
            raise ValueError("velocity and acceleration limits must be positive")

    @property
    def dof(self) -> int:
        return int(self.q_min_rad.shape[0])

    def scaled(self, velocity_scale: float = 1.0, acceleration_scale: float = 1.0) -> "JointLimits":
        """The same limits with velocity, acceleration (and jerk) scaled down, for margins."""
        return JointLimits(
            self.q_min_rad,
            self.q_max_rad,
            self.v_max_rad_s * velocity_scale,
            self.a_max_rad_s2 * acceleration_scale,
            None if self.j_max_rad_s3 is None else self.j_max_rad_s3 * acceleration_scale,
        )

    def within_position(self, q_rad: np.ndarray, margin_rad: float = 0.0) -> np.ndarray:
        """(..., n) joint vectors -> (...) bool, True where every joint is inside its range."""
        q = np.asarray(q_rad, dtype=float)
        return np.all((q >= self.q_min_rad + margin_rad) & (q <= self.q_max_rad - margin_rad), axis=-1)


PANDA_LIMITS = JointLimits(
    q_min_rad=[-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973],
    q_max_rad=[2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973],
    v_max_rad_s=[2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100],
    a_max_rad_s2=[15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0],
    j_max_rad_s3=[7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0],
)


def rest_to_rest_time_s(distance_rad: np.ndarray, v_max: np.ndarray, a_max: np.ndarray) -> np.ndarray:
    """Shortest time to move each joint by |distance| starting and ending at rest, under a
    velocity and an acceleration limit (bang-bang, or trapezoid when v_max is reached).

    Shapes broadcast; returns seconds with the broadcast shape.
    """
    d = np.abs(np.asarray(distance_rad, dtype=float))
    v = np.asarray(v_max, dtype=float)
    a = np.asarray(a_max, dtype=float)
    triangular = d <= v * v / a
    return np.where(triangular, 2.0 * np.sqrt(d / a), d / v + v / a)


def min_time_s(q_start_rad: np.ndarray, q_end_rad: np.ndarray, limits: JointLimits = PANDA_LIMITS) -> float:
    """Lower bound on the duration of any rest-to-rest motion between two (n,) configurations.

    Each joint must cover at least its own displacement, so no path, however clever, beats the
    slowest joint's bang-bang time. Jerk limits only lengthen this.
    """
    d = np.asarray(q_end_rad, dtype=float) - np.asarray(q_start_rad, dtype=float)
    return float(np.max(rest_to_rest_time_s(d, limits.v_max_rad_s, limits.a_max_rad_s2)))


def path_min_time_s(
    q_path_rad: np.ndarray, limits: JointLimits = PANDA_LIMITS, tolerance_rad: float = 1e-4
) -> float:
    """Lower bound on the duration of any rest-to-rest traversal of a joint path.

    q_path_rad: (N, n) waypoints. Where a joint reverses, its velocity is zero, so every monotone
    piece of every joint is itself a rest-to-rest move; the bound is the largest, over joints, of
    the sum of those pieces' bang-bang times. Reversals smaller than ``tolerance_rad`` (IK noise)
    are merged away so they do not inflate the bound.
    """
    q = np.asarray(q_path_rad, dtype=float)
    if q.ndim != 2 or q.shape[1] != limits.dof:
        raise ValueError(f"q_path_rad must have shape (N, {limits.dof})")
    if q.shape[0] < 2:
        return 0.0
    worst = 0.0
    for j in range(limits.dof):
        pieces = _monotone_pieces(q[:, j], tolerance_rad)
        t = float(np.sum(rest_to_rest_time_s(pieces, limits.v_max_rad_s[j], limits.a_max_rad_s2[j])))
        worst = max(worst, t)
    return worst


def _monotone_pieces(x: np.ndarray, tolerance: float) -> np.ndarray:
    """Displacements of the monotone runs of a 1-D sequence, ignoring wiggles below tolerance."""
    pieces = []
    anchor = x[0]
    extreme = x[0]
    direction = 0
    for value in x[1:]:
        if direction == 0:
            if abs(value - anchor) > tolerance:
                direction = 1 if value > anchor else -1
                extreme = value
        elif (value - extreme) * direction > 0:
            extreme = value
        elif abs(value - extreme) > tolerance:
            pieces.append(extreme - anchor)
            anchor, extreme, direction = extreme, value, -direction
    pieces.append(extreme - anchor)
    return np.abs(np.asarray(pieces, dtype=float))

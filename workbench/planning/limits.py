"""Joint limits of an arm and the motion times they imply.

An arm's own numbers live with its model, in that arm's own module (``sim.arms`` lists the
arms); this module holds what any set of limits does.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["JointLimits", "rest_to_rest_time_s", "min_time_s", "path_min_time_s"]


def _frozen(values) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class JointLimits:
    """Per-joint limits, each an (n,) array: position (rad), velocity (rad/s),
    acceleration (rad/s^2) and jerk (rad/s^3). Equal (and hashed) by value, so that the
    models and cells holding them compare as data."""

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

    def __eq__(self, other) -> bool:
        return isinstance(other, JointLimits) and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(tuple(None if v is None else tuple(v) for v in self.to_dict().values()))

    def to_dict(self) -> dict:
        """JSON-ready: every limit as a list (the jerk limit None when absent)."""
        return {name: None if getattr(self, name) is None else [float(v) for v in getattr(self, name)]
                for name in _LIMIT_FIELDS}

    @classmethod
    def from_dict(cls, data) -> "JointLimits":
        """The limits ``to_dict`` wrote; an unknown or missing key is an error naming it."""
        if not isinstance(data, dict):
            raise ValueError(f"joint limits must be a mapping of {', '.join(_LIMIT_FIELDS)}, got {type(data).__name__}")
        unknown = sorted(set(data) - set(_LIMIT_FIELDS))
        if unknown:
            raise ValueError(f"unknown joint limit field(s) {unknown}; known: {list(_LIMIT_FIELDS)}")
        missing = [name for name in _LIMIT_FIELDS[:4] if name not in data]
        if missing:
            raise ValueError(f"joint limits need {missing}")
        return cls(**data)


_LIMIT_FIELDS = ("q_min_rad", "q_max_rad", "v_max_rad_s", "a_max_rad_s2", "j_max_rad_s3")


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


def min_time_s(q_start_rad: np.ndarray, q_end_rad: np.ndarray, limits: JointLimits) -> float:
    """Lower bound on the duration of any rest-to-rest motion between two (n,) configurations.

    Each joint must cover at least its own displacement, so no path, however clever, beats the
    slowest joint's bang-bang time. Jerk limits only lengthen this.
    """
    d = np.asarray(q_end_rad, dtype=float) - np.asarray(q_start_rad, dtype=float)
    return float(np.max(rest_to_rest_time_s(d, limits.v_max_rad_s, limits.a_max_rad_s2)))


def path_min_time_s(
    q_path_rad: np.ndarray, limits: JointLimits, tolerance_rad: float = 1e-4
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

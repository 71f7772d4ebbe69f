"""Time parameterisation of joint motions within the arm's limits.

Two cases, two tools: a free point-to-point joint move goes through ruckig (time-optimal,
jerk-limited, rest to rest); a joint path that must follow given waypoints (the image of a
Cartesian line) goes through toppra (time-optimal along the path, velocity and acceleration
limited). Both come back as a ``JointTrajectory`` sampled on the simulator's time step, carrying
the lower bound on its duration implied by the limits so reports can show the two side by side.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from .limits import JointLimits, min_time_s, path_min_time_s

__all__ = ["JointTrajectory", "point_to_point", "along_path", "hold", "limit_violation"]



@dataclass(frozen=True)
class JointTrajectory:
    """A joint trajectory sampled at a fixed step.

    t_s: (M,) times from 0 to duration_s; q_rad, qd_rad_s, qdd_rad_s2: (M, n).
    lower_bound_s: the shortest duration any motion through the same path could have under the
    limits (see ``limits.min_time_s`` and ``limits.path_min_time_s``).
    """

    t_s: np.ndarray
    q_rad: np.ndarray
    qd_rad_s: np.ndarray
    qdd_rad_s2: np.ndarray
    lower_bound_s: float

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    @property
    def q_start_rad(self) -> np.ndarray:
        return self.q_rad[0]

    @property
    def q_end_rad(self) -> np.ndarray:
        return self.q_rad[-1]

    def __len__(self) -> int:
        return int(self.t_s.shape[0])


def _sample_times(duration_s: float, dt_s: float) -> np.ndarray:
    n = int(np.ceil(duration_s / dt_s - 1e-9))
    t = np.arange(n + 1) * dt_s
    t[-1] = duration_s
    return t


def hold(q_rad, duration_s: float, dt_s: float) -> JointTrajectory:
    """Stand still at q for a duration (e.g. while the fingers close)."""
    q = np.asarray(q_rad, dtype=float)
    t = _sample_times(max(duration_s, 0.0), dt_s)
    qs = np.repeat(q[None, :], len(t), axis=0)
    return JointTrajectory(t, qs, np.zeros_like(qs), np.zeros_like(qs), 0.0)


def point_to_point(
    q_start_rad, q_end_rad, dt_s: float, limits: JointLimits, use_jerk: bool = True
) -> JointTrajectory:
    """Time-optimal rest-to-rest joint move (ruckig), all joints synchronised to finish together."""
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    q0 = np.asarray(q_start_rad, dtype=float)
    q1 = np.asarray(q_end_rad, dtype=float)
    n = limits.dof
    inp = InputParameter(n)
    inp.current_position = q0.tolist()
    inp.current_velocity = [0.0] * n
    inp.current_acceleration = [0.0] * n
    inp.target_position = q1.tolist()
    inp.target_velocity = [0.0] * n
    inp.target_acceleration = [0.0] * n
    inp.max_velocity = limits.v_max_rad_s.tolist()
    inp.max_acceleration = limits.a_max_rad_s2.tolist()
    if use_jerk and limits.j_max_rad_s3 is not None:
        inp.max_jerk = limits.j_max_rad_s3.tolist()
    else:
        inp.max_jerk = [float("inf")] * n
    trajectory = Trajectory(n)
    result = Ruckig(n).calculate(inp, trajectory)
    if result not in (Result.Working, Result.Finished):
        raise RuntimeError(f"ruckig failed: {result}")
    t = _sample_times(trajectory.duration, dt_s)
    q = np.empty((len(t), n))
    qd = np.empty_like(q)
    qdd = np.empty_like(q)
    for i, ti in enumerate(t):
        q[i], qd[i], qdd[i] = trajectory.at_time(float(ti))
    q[-1] = q1
    return JointTrajectory(t, q, qd, qdd, min_time_s(q0, q1, limits))


def along_path(q_path_rad, dt_s: float, limits: JointLimits, coupled=None) -> JointTrajectory:
    """Time-optimal rest-to-rest traversal of a joint path (toppra).

    q_path_rad: (N, n) waypoints, e.g. IK solutions of a densely sampled Cartesian line. The
    geometric path is the cubic spline through them, parameterised by chord length so that dense
    samples of a straight tool line give a path that stays on it.
    coupled: optional (values (N, k), v_max (k,), a_max (k,)): quantities known at the
    waypoints (the tool's yaw, say) whose rates are limited too; they are splined over the same
    parameter and constrained like extra joints.
    """
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    logging.getLogger("toppra").setLevel(logging.WARNING)
    q_path = np.asarray(q_path_rad, dtype=float)
    n = limits.dof
    if q_path.ndim != 2 or q_path.shape[1] != n:
        raise ValueError(f"q_path_rad must have shape (N, {n})")
    v, a = limits.v_max_rad_s, limits.a_max_rad_s2
    if coupled is not None:
        values, v_extra, a_extra = (np.asarray(x, dtype=float) for x in coupled)
        values = values.reshape(len(q_path), -1)
        if not (v_extra.shape == a_extra.shape == values.shape[1:] and np.all(v_extra > 0) and np.all(a_extra > 0)):
            raise ValueError("coupled must be (values (N, k), v_max (k,), a_max (k,)) with positive limits")
        q_path = np.hstack([q_path, values])
        v, a = np.concatenate([v, v_extra]), np.concatenate([a, a_extra])
    # drop repeated waypoints: the spline needs a strictly increasing parameter
    keep = np.concatenate([[True], np.linalg.norm(np.diff(q_path[:, :n], axis=0), axis=1) > 1e-9])
    q_path = q_path[keep]
    if len(q_path) < 2:
        return hold(q_path[0, :n], 0.0, dt_s)
    chord = np.linalg.norm(np.diff(q_path[:, :n], axis=0), axis=1)
    ss = np.concatenate([[0.0], np.cumsum(chord)])
    if len(q_path) == 2:
        # a spline through two points is a line; toppra's spline needs at least three
        q_path = np.vstack([q_path[0], q_path.mean(axis=0), q_path[1]])
        ss = np.array([0.0, ss[1] / 2.0, ss[1]])
    path = ta.SplineInterpolator(ss, q_path)
    # toppra enforces the limits on its grid; between grid points the sampled motion can exceed
    # them by a fraction of a percent. It plans against the limits themselves and the samples are
    # then slowed uniformly by just what the worst of them needs (``_stretch``): the fixed 3 %
    # margin planned before cost every motion 1.5 to 3 % for an overshoot a fraction of that.
    constraints = [
        constraint.JointVelocityConstraint(np.stack([-v, v], axis=1)),
        constraint.JointAccelerationConstraint(np.stack([-a, a], axis=1)),
    ]
    n_grid = int(np.clip(16 * len(q_path), 200, 1600))
    instance = algo.TOPPRA(
        constraints, path, gridpoints=np.linspace(0.0, ss[-1], n_grid), parametrizer="ParametrizeConstAccel"
    )
    trajectory = instance.compute_trajectory(0.0, 0.0)
    if trajectory is None:
        raise RuntimeError("toppra found no feasible parameterisation")
    duration = float(trajectory.duration)
    # the same path with every rate divided by k: velocities by k, accelerations by k^2. The
    # samples of the slowed motion fall elsewhere on the path, so k grows until they fit too.
    k = 1.0
    for _ in range(20):
        t = _sample_times(k * duration, dt_s)
        tau = np.minimum(t / k, duration)
        qd, qdd = trajectory(tau, 1) / k, trajectory(tau, 2) / k ** 2
        grow = _stretch(qd, qdd, v, a)
        if grow <= 1.0:
            break
        k *= grow
    else:
        raise RuntimeError("toppra's motion could not be brought within the limits")
    q, qd, qdd = trajectory(tau)[:, :n], qd[:, :n], qdd[:, :n]
    qd[0] = 0.0
    qd[-1] = 0.0
    return JointTrajectory(t, q, qd, qdd, path_min_time_s(q_path[:, :n], limits))


#: the step ``_stretch`` adds beyond what the worst sample needs, so a few rounds settle it (0.1 %)
_STRETCH_SLACK = 1e-3


def _stretch(qd, qdd, v_max, a_max) -> float:
    """The uniform time scale (>= 1) that brings sampled velocities qd and accelerations qdd
    (M, k) within v_max and a_max (k,): a motion slowed by k has its velocities divided by k and
    its accelerations by k^2."""
    v_ratio = float(np.max(np.abs(qd) / v_max)) if len(qd) else 0.0
    a_ratio = float(np.max(np.abs(qdd) / a_max)) if len(qdd) else 0.0
    if v_ratio <= 1.0 and a_ratio <= 1.0:
        return 1.0
    return max(1.0, v_ratio, np.sqrt(a_ratio)) * (1 + _STRETCH_SLACK)


def limit_violation(trajectory: JointTrajectory, limits: JointLimits) -> dict:
    """Largest ratio of |velocity| and |acceleration| to their limits, and worst position excess
    (rad, 0 when inside); a ratio above 1 is a violation."""
    q = trajectory.q_rad
    return {
        "velocity_ratio": float(np.max(np.abs(trajectory.qd_rad_s) / limits.v_max_rad_s)),
        "acceleration_ratio": float(np.max(np.abs(trajectory.qdd_rad_s2) / limits.a_max_rad_s2)),
        "position_excess_rad": float(
            max(0.0, np.max(limits.q_min_rad - q), np.max(q - limits.q_max_rad))
        ),
    }

"""The compiled loop of :func:`workbench.planning.kinematics.solve_ik` (numba, cached).

Every waypoint of every motion is solved by IK, a few thousand solves per 17-layer build; in
numpy each Newton step paid for a dozen small array operations (about 0.5 ms a solve, a third
of a simulated build's CPU time). The same steps compiled take a few microseconds each. The
maths is ``solve_ik``'s docstring; tests hold the kernel to its tolerance and to FK.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _frames(fixed, q, frames, tip):
    """Root-frame transform of every joint frame after its rotation (n, 4, 4) and of the tip."""
    n = q.shape[0]
    local = np.empty((4, 4))
    for k in range(n):
        c, s = np.cos(q[k]), np.sin(q[k])
        for i in range(4):
            local[i, 0] = c * fixed[k, i, 0] + s * fixed[k, i, 1]
            local[i, 1] = c * fixed[k, i, 1] - s * fixed[k, i, 0]
            local[i, 2] = fixed[k, i, 2]
            local[i, 3] = fixed[k, i, 3]
        if k == 0:
            frames[0] = local
        else:
            frames[k] = frames[k - 1] @ local
    tip[:, :] = frames[n - 1] @ fixed[n]


@njit(cache=True, nogil=True)
def rotation_vector(R):
    """Axis * angle (3,) of a 3x3 rotation matrix (angles below pi); compiled, so that the IK's
    Newton steps and the Python callers share one home."""
    cos = min(max((R[0, 0] + R[1, 1] + R[2, 2] - 1.0) / 2.0, -1.0), 1.0)
    angle = np.arccos(cos)
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    sin = np.sin(angle)
    if sin < 1e-9:
        return axis / 2.0
    return axis * (angle / (2.0 * sin))


@njit(cache=True, nogil=True)
def solve_ik_kernel(fixed, target_base, R_target, q_seed, lo, hi, rest, tolerance_m, tolerance_rad, max_iterations):
    """Damped Newton from q_seed in the base frame; returns (q, converged, error_m, error_rad)."""
    n = q_seed.shape[0]
    q = q_seed.copy()
    half_range = (hi - lo) / 2.0
    frames = np.empty((n, 4, 4))
    tip = np.empty((4, 4))
    J = np.empty((6, n))
    e = np.empty(6)
    error_m = np.inf
    error_rad = np.inf
    for _ in range(max_iterations):
        _frames(fixed, q, frames, tip)
        for k in range(n):
            ax, ay, az = frames[k, 0, 2], frames[k, 1, 2], frames[k, 2, 2]
            rx, ry, rz = tip[0, 3] - frames[k, 0, 3], tip[1, 3] - frames[k, 1, 3], tip[2, 3] - frames[k, 2, 3]
            J[0, k] = ay * rz - az * ry
            J[1, k] = az * rx - ax * rz
            J[2, k] = ax * ry - ay * rx
            J[3, k] = ax
            J[4, k] = ay
            J[5, k] = az
        dp = target_base - tip[:3, 3]
        dr = rotation_vector(R_target @ np.ascontiguousarray(tip[:3, :3].T))
        error_m = np.sqrt(np.sum(dp * dp))
        error_rad = np.sqrt(np.sum(dr * dr))
        if error_m < tolerance_m and error_rad < tolerance_rad:
            return q, True, error_m, error_rad
        e[:3] = dp
        e[3:] = dr
        damping = min(max(10.0 * error_m * error_m, 1e-6), 1e-2)
        JJt = J @ J.T + damping * np.eye(6)
        step = J.T @ np.linalg.solve(JJt, e)
        if error_m > 1e-3:
            pull = -0.05 * ((q - rest) / half_range) ** 3 * half_range
            step = step + pull - J.T @ np.linalg.solve(JJt, J @ pull)
        scale = min(1.0, 0.2 / max(np.max(np.abs(step)), 1e-12))
        q = np.minimum(np.maximum(q + step * scale, lo), hi)
    return q, False, error_m, error_rad

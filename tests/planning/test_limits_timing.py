import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.planning import (
    along_path,
    limit_violation,
    min_time_s,
    path_min_time_s,
    point_to_point,
    rest_to_rest_time_s,
)
from workbench.planning.panda import PANDA_LIMITS

DT = 1.0 / 240.0
HOME = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])


def test_published_panda_limits():
    assert np.allclose(PANDA_LIMITS.v_max_rad_s, [2.175] * 4 + [2.61] * 3)
    assert np.allclose(PANDA_LIMITS.a_max_rad_s2, [15, 7.5, 10, 12.5, 15, 20, 20])
    assert PANDA_LIMITS.within_position(HOME)


def test_rest_to_rest_time_triangle_and_trapezoid():
    # triangle: d = a t^2 / 4
    assert rest_to_rest_time_s(0.1, 10.0, 10.0) == pytest.approx(2 * np.sqrt(0.01))
    # trapezoid: d / v + v / a
    assert rest_to_rest_time_s(10.0, 2.0, 10.0) == pytest.approx(5.0 + 0.2)


def random_configuration(rng):
    lo, hi = PANDA_LIMITS.q_min_rad + 0.1, PANDA_LIMITS.q_max_rad - 0.1
    return lo + rng.random(7) * (hi - lo)


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 10_000))
def test_point_to_point_respects_limits_and_bound(seed):
    rng = np.random.default_rng(seed)
    q0, q1 = random_configuration(rng), random_configuration(rng)
    trajectory = point_to_point(q0, q1, DT, PANDA_LIMITS)
    violation = limit_violation(trajectory, PANDA_LIMITS)
    assert violation["velocity_ratio"] <= 1 + 1e-6
    assert violation["acceleration_ratio"] <= 1 + 1e-6
    assert violation["position_excess_rad"] == 0.0
    assert np.allclose(trajectory.q_rad[0], q0) and np.allclose(trajectory.q_rad[-1], q1)
    assert trajectory.duration_s >= trajectory.lower_bound_s - 1e-9
    assert trajectory.lower_bound_s == pytest.approx(min_time_s(q0, q1, PANDA_LIMITS))
    # the jerk limit only adds a little to the bang-bang bound
    assert trajectory.duration_s <= 1.2 * trajectory.lower_bound_s + 0.05


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 10_000))
def test_along_path_respects_limits_and_follows_waypoints(seed):
    rng = np.random.default_rng(seed)
    q0, q1 = random_configuration(rng), random_configuration(rng)
    s = np.linspace(0, 1, 40)[:, None]
    # a curved path through the joint space
    path = q0 + s * (q1 - q0) + 0.1 * np.sin(np.pi * s) * rng.standard_normal(7)
    trajectory = along_path(path, DT, PANDA_LIMITS)
    violation = limit_violation(trajectory, PANDA_LIMITS)
    assert violation["velocity_ratio"] <= 1.0
    assert violation["acceleration_ratio"] <= 1.0
    assert np.allclose(trajectory.q_rad[0], path[0], atol=1e-6)
    assert np.allclose(trajectory.q_rad[-1], path[-1], atol=1e-6)
    assert trajectory.duration_s >= trajectory.lower_bound_s - 1e-9
    # every sample lies near the piecewise-linear waypoint path
    gaps = np.min(np.linalg.norm(trajectory.q_rad[:, None, :] - path[None, :, :], axis=2), axis=1)
    step = np.max(np.linalg.norm(np.diff(path, axis=0), axis=1))
    assert np.max(gaps) <= step
    # sampled velocity agrees with the sampled positions
    velocity_fd = np.diff(trajectory.q_rad, axis=0) / np.diff(trajectory.t_s)[:, None]
    assert np.max(np.abs(velocity_fd)) <= np.max(PANDA_LIMITS.v_max_rad_s) * 1.01


def test_path_bound_counts_reversals():
    there = np.linspace(HOME, HOME + 0.5, 20)
    back = there[::-1]
    out_and_back = np.vstack([there, back[1:]])
    assert path_min_time_s(out_and_back, PANDA_LIMITS) == pytest.approx(2 * min_time_s(HOME, HOME + 0.5, PANDA_LIMITS))
    # wiggles below the tolerance do not count
    noisy = there + 1e-6 * np.random.default_rng(0).standard_normal(there.shape)
    assert path_min_time_s(noisy, PANDA_LIMITS) == pytest.approx(min_time_s(HOME, HOME + 0.5, PANDA_LIMITS), rel=1e-3)


@pytest.mark.parametrize("a_yaw", [2.0, 6.0])
def test_along_path_limits_a_coupled_quantity(a_yaw):
    """A quantity splined along the path (here a stand-in for the hand's yaw, q1 - q7) keeps
    its acceleration limit, the joints keep theirs, and the motion is slower than unconstrained."""
    q = np.linspace(HOME, HOME + np.array([1.2, 0.2, 0.1, 0.2, 0.1, 0.1, -1.0]), 25)
    yaw = q[:, 0] - q[:, 6]
    free = along_path(q, DT, PANDA_LIMITS)
    held = along_path(q, DT, PANDA_LIMITS, coupled=(yaw, [100.0], [a_yaw]))
    assert held.t_s[-1] > free.t_s[-1]
    assert np.allclose(held.q_rad[0], q[0]) and np.allclose(held.q_rad[-1], q[-1], atol=1e-6)
    yaw_t = held.q_rad[:, 0] - held.q_rad[:, 6]
    yaw_acc = np.diff(yaw_t, 2) / DT**2
    assert np.max(np.abs(yaw_acc)) < a_yaw * 1.02
    violation = limit_violation(held, PANDA_LIMITS)
    assert violation["velocity_ratio"] <= 1.0 and violation["acceleration_ratio"] <= 1.0
    assert held.lower_bound_s == pytest.approx(free.lower_bound_s)


def test_along_path_rejects_bad_coupled_limits():
    q = np.linspace(HOME, HOME + 0.3, 5)
    with pytest.raises(ValueError, match="coupled must be"):
        along_path(q, DT, PANDA_LIMITS, coupled=(q[:, 0], [1.0], [0.0]))
    with pytest.raises(ValueError, match="coupled must be"):
        along_path(q, DT, PANDA_LIMITS, coupled=(q[:, :2], [1.0], [1.0]))


def test_a_single_straight_move_is_timed_at_its_bound():
    """toppra plans against the limits themselves (no fixed margin) and the samples are only
    slowed by what their worst one needs: a joint path with one monotone move per joint takes
    within 1 % of the bang-bang bound, and never exceeds a limit."""
    from workbench.planning.ur5 import UR5_LIMITS

    home = np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])
    for delta in ([1.0, 0.3, -0.4, 0.2, 0.0, 0.5], [0.1, 0.05, 0.0, 0.0, 0.0, -0.1]):
        q = np.linspace(home, home + np.array(delta), 30)
        trajectory = along_path(q, DT, UR5_LIMITS)
        violation = limit_violation(trajectory, UR5_LIMITS)
        assert violation["velocity_ratio"] <= 1.0 and violation["acceleration_ratio"] <= 1.0
        assert trajectory.lower_bound_s <= trajectory.duration_s <= 1.01 * trajectory.lower_bound_s + DT


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 10_000))
def test_a_sharply_bent_path_stays_within_the_limits(seed):
    """Where the spline bends hard (a corner between two legs, as the cycle's blends leave it)
    toppra's grid lets the samples overshoot between grid points; the stretch takes them back."""
    rng = np.random.default_rng(seed)
    q0 = random_configuration(rng)
    corner = q0 + 0.6 * rng.standard_normal(7)
    q1 = corner + 0.6 * rng.standard_normal(7)
    path = np.vstack([np.linspace(q0, corner, 15), np.linspace(corner, q1, 15)[1:]])
    trajectory = along_path(path, DT, PANDA_LIMITS)
    violation = limit_violation(trajectory, PANDA_LIMITS)
    assert violation["velocity_ratio"] <= 1.0
    assert violation["acceleration_ratio"] <= 1.0
    assert np.allclose(trajectory.q_rad[-1], path[-1], atol=1e-6)

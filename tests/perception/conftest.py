"""Shared helpers for the perception tests: analytic scenes and pose errors."""

import numpy as np
import pytest

from workbench.design.geometry import wrap_half_turn_deg
from workbench.perception.synthetic import apply_noise, random_brick_scene


def pose_errors(estimate, scene):
    """(position error m, |yaw error| deg) of an estimate against the scene's truth."""
    pos = float(np.linalg.norm(estimate.position_m - scene.position_m))
    yaw = abs(float(wrap_half_turn_deg(estimate.yaw_deg - scene.yaw_deg)))
    return pos, yaw


def noisy_scene(seed, width=640, height=480, noise=None, **kwargs):
    scene = random_brick_scene(seed, width, height, **kwargs)
    depth = scene.depth_m if noise is None else apply_noise(scene.depth_m, noise, seed + 10_000)
    return scene, depth


@pytest.fixture
def rng():
    return np.random.default_rng(1234)

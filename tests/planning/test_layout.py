import numpy as np
import pytest

from workbench.design import generate_column, preset
from workbench.planning import blend_mask, straight_line
from workbench.planning.layout import Mount, plan_layout, robot2world_xy
from workbench.planning.panda import PANDA_TOP_DOWN_REACH

PRESETS = ["parallel", "orthogonal", "triangle", "square", "concave-decagon", "polynomial"]


@pytest.mark.parametrize("name", PRESETS)
def test_every_preset_fits_inside_the_reach_envelope(name):
    column = generate_column(preset(name, layers=17))
    layout = _default_layout(column.positions_m)
    assert layout.reach_margin_m > 0
    base = np.array(layout.robot_base_xy_m)
    r = np.linalg.norm(column.positions_m[:, :2] - base, axis=1)
    z_rel = column.positions_m[:, 2] - layout.robot_base_z_m
    lo, hi = PANDA_TOP_DOWN_REACH.bounds(z_rel)
    assert np.all((r > lo) & (r < hi))
    # the pick station stays clear of the column's footprint
    centre = column.positions_m[:, :2].mean(axis=0)
    radius = np.max(np.linalg.norm(column.positions_m[:, :2] - centre, axis=1)) + 0.056
    assert np.linalg.norm(np.array(layout.pick_xy_m) - centre) > radius + 0.07


def _default_layout(positions_m, mount=Mount()):
    """The default cell's placement: the belt 0.6 m long ending at the pick station."""
    return plan_layout(positions_m, PANDA_TOP_DOWN_REACH, mount, (-0.30, -0.45), (0.30, -0.45), 0.10,
                       tcp_above_centre_m=0.004, approach_m=0.10)


def test_a_fixed_mount_keeps_its_base_and_reports_its_margin():
    column = generate_column(preset("square", layers=2))
    planned = _default_layout(column.positions_m)
    fixed = _default_layout(column.positions_m, Mount(base_xy_m=planned.robot_base_xy_m,
                                                      base_yaw_rad=planned.robot_yaw_rad))
    assert fixed == planned
    far = _default_layout(column.positions_m + [1.0, 0.0, 0.0], Mount(base_xy_m=planned.robot_base_xy_m,
                                                                      base_yaw_rad=planned.robot_yaw_rad))
    assert far.robot_base_xy_m == planned.robot_base_xy_m and far.reach_margin_m < 0


def test_robot2world_xy_rotates_then_shifts():
    assert np.allclose(robot2world_xy((1.0, 2.0), np.pi / 2, [1.0, 0.0]), [1.0, 3.0])


def test_blend_mask_drops_points_near_corners_only():
    a = straight_line([0, 0, 0], [0, 0, 0.25], max_step_m=0.01)
    b = straight_line([0, 0, 0.25], [0.3, 0, 0.25], max_step_m=0.01)
    points = np.vstack([a.positions_m, b.positions_m[1:]])
    keep = blend_mask(points, [[0, 0, 0.25]], 0.03)
    assert keep[0] and keep[-1]
    dropped = points[~keep]
    assert len(dropped) == 5  # the corner and two samples on each side
    assert np.all(np.linalg.norm(dropped - [0, 0, 0.25], axis=1) < 0.03)


def test_blend_mask_rounds_further_along_the_move_leaving_a_corner():
    """A corner can be rounded further along the move that leaves it (the UR5's lift corner,
    along the carry line) than along the one that reaches it (the lift off the belt)."""
    a = straight_line([0, 0, 0], [0, 0, 0.25], max_step_m=0.01)
    b = straight_line([0, 0, 0.25], [0.3, 0, 0.25], max_step_m=0.01)
    points = np.vstack([a.positions_m, b.positions_m[1:]])
    corner = len(a.positions_m) - 1
    keep = blend_mask(points, [[0, 0, 0.25]], 0.03, after_radius_m=0.095, corner_index=[corner])
    assert keep[0] and keep[-1]
    before, after = points[:corner + 1][~keep[:corner + 1]], points[corner + 1:][~keep[corner + 1:]]
    assert len(before) == 3 and np.all(0.25 - before[:, 2] < 0.03)  # the corner and two below it
    assert len(after) == 9 and np.all(after[:, 0] < 0.10)
    # past the next corner the leaving radius no longer applies
    c = straight_line([0.3, 0, 0.25], [0.3, 0, 0.15], max_step_m=0.01)
    points = np.vstack([points, c.positions_m[1:]])
    keep = blend_mask(points, [[0, 0, 0.25], [0.3, 0, 0.25]], [0.03, 0.0], after_radius_m=[0.5, 0.0],
                      corner_index=[corner, len(points) - len(c.positions_m)])
    assert np.all(keep[len(points) - len(c.positions_m) + 1:])

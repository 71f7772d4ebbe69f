import numpy as np

from workbench.design import generate_column, preset
from workbench.viz.scene import BRICKS, FLAGGED_RGB, ColumnScene, column_scene_arrays, grid_segments


def test_scene_arrays_one_box_per_brick_coloured_by_layer_with_flags_in_red():
    c = generate_column(preset("triangle", layers=4))
    v, f, rgb = column_scene_arrays(c, flagged=[3, 10])
    assert v.shape == (8 * len(c), 3) and f.shape == (12 * len(c), 3) and rgb.shape == v.shape
    assert v.dtype == np.float32 and f.dtype == np.uint32
    assert f.max() == len(v) - 1
    per_brick = rgb.reshape(len(c), 8, 3)
    assert np.all(per_brick == per_brick[:, :1])  # one colour per box
    assert np.allclose(per_brick[3, 0], FLAGGED_RGB) and np.allclose(per_brick[10, 0], FLAGGED_RGB)
    assert not np.allclose(per_brick[0, 0], per_brick[-1, 0])  # bottom and top layers differ
    # Box corners sit at the brick's half extents around its centre.
    corners = v.reshape(len(c), 8, 3)
    assert np.allclose(corners.mean(axis=1), c.positions_m, atol=1e-6)
    assert np.allclose(corners[:, :, 2].min(axis=1), c.positions_m[:, 2] - 0.0125, atol=1e-6)


def test_show_column_replaces_one_object_in_place(fake_vis):
    scene = ColumnScene(fake_vis).setup()
    scene.show_column(generate_column(preset("square", layers=2)))
    scene.show_column(generate_column(preset("square", layers=5)))
    sent = fake_vis.objects(BRICKS)
    assert len(sent) == 2
    assert sent[-1].vertices.shape == (8 * 8 * 5, 3)
    assert scene.n_bricks_shown == 40


def test_ground_grid_spacing():
    seg = grid_segments(0.5, 0.1)
    assert seg.shape[0] == 3 and np.all(seg[2] == 0)
    assert np.unique(np.round(seg[0], 6)).size == 11

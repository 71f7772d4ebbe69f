"""A Column refuses, at construction and by field name, what the checks and exporters cannot use."""

import numpy as np
import pytest

from workbench.design import DesignError, generate_column, preset
from workbench.design.column import Column


def _one(**change):
    fields = dict(positions_m=[[0.0, 0.0, 0.0125]], yaw_rad=[0.0], layer=[0], index=[0], brick_dims_m=[0.1, 0.05, 0.025])
    fields.update(change)
    return Column(**fields)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"positions_m": [[np.nan, 0.0, 0.0]]}, r"^Column.positions_m must be finite, brick 0 has \[nan, 0.0, 0.0\]$"),
        ({"positions_m": [[0.0, np.inf, 0.0]]}, r"^Column.positions_m must be finite"),
        ({"yaw_rad": [np.nan]}, r"^Column.yaw_rad must be finite"),
        ({"layer": [-1]}, r"^Column.layer must be >= 0, brick 0 has -1$"),
        ({"index": [-3]}, r"^Column.index must be >= 0"),
        ({"layer": [1.5]}, r"^Column.layer must hold integers"),
        ({"layer": ["one"]}, r"^Column.layer must hold finite integers$"),
        ({"brick_dims_m": [0.0, 0.05, 0.025]}, r"^Column.brick_dims_m must be three finite lengths > 0"),
        ({"brick_dims_m": [0.1, np.nan, 0.025]}, r"^Column.brick_dims_m must be three finite lengths > 0"),
        ({"positions_m": [[0.0, 0.0]]}, r"^Column.positions_m must have shape \(1, 3\)"),
        ({"brick_dims_m": "brick"}, r"^Column.brick_dims_m must hold finite numbers"),
        ({"lengths_m": [-0.05]}, r"^Column.lengths_m must be finite lengths > 0, brick 0 has -0.05$"),
        ({"lengths_m": [0.05, 0.05]}, r"^Column.lengths_m must have shape \(1,\)"),
    ],
)
def test_bad_columns_are_refused_naming_the_field(change, message):
    with pytest.raises(DesignError, match=message):
        _one(**change)


def test_layers_must_not_go_down_and_good_columns_pass():
    c = generate_column(preset("square", layers=3))
    Column(c.positions_m, c.yaw_rad, c.layer, c.index, c.brick_dims_m)
    with pytest.raises(DesignError, match=r"^Column.layer must not decrease .* brick 9 has 0$"):
        Column(c.positions_m, c.yaw_rad, np.r_[c.layer[:9], 0, c.layer[10:]], c.index, c.brick_dims_m)
    assert len(Column(np.zeros((0, 3)), [], [], [], [0.1, 0.05, 0.025])) == 0

"""Small test columns built brick by brick, shared by the stability tests."""

from types import SimpleNamespace

import numpy as np
import pytest

from workbench.design import Column

L, W, H = 0.10, 0.05, 0.025


def _column(xy, yaw, layer):
    """A column of L x W x H bricks at ``xy`` (n, 2), turned ``yaw`` (n,), in ``layer`` (n,)."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    layer = np.asarray(layer, int)
    index = np.zeros(len(layer), int)
    for k in np.unique(layer):
        index[layer == k] = np.arange(np.sum(layer == k))
    return Column(positions_m=np.column_stack([xy, (layer + 0.5) * H]), yaw_rad=np.asarray(yaw, float),
                  layer=layer, index=index, brick_dims_m=np.array([L, W, H]))


def _stack(offsets_x):
    """A tower of one brick per layer; brick k at x = offsets_x[k]."""
    n = len(offsets_x)
    return _column(np.column_stack([offsets_x, np.zeros(n)]), np.zeros(n), np.arange(n))


@pytest.fixture(scope="session")
def tower():
    """``tower.column(xy, yaw, layer)`` and ``tower.stack(offsets_x)``: columns of L x W x H
    bricks (``tower.dims``)."""
    return SimpleNamespace(column=_column, stack=_stack, dims=(L, W, H))


def _friction_error(system, cont) -> float:
    """The largest imbalance of the continuation ``cont``'s current friction certificate in the
    assembled friction programme of ``system`` (which the kernels do not read), brick weights,
    after checking that every force is a compression and the bricks not yet placed carry none."""
    a, _, _, kind, rhs, r, _ = system.friction
    k, x = cont.k, cont.x
    assert x.min() >= 0 and np.all(x[cont.column_upper >= k] == 0)
    return float(np.abs(a[:r * k][:, kind == 0] @ x - rhs[:r * k]).max())


@pytest.fixture(scope="session")
def friction_error():
    """``friction_error(system, cont)``: see :func:`_friction_error`."""
    return _friction_error

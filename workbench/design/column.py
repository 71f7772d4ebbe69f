"""The generated column: every brick's pose in build order, as a struct of numpy arrays."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from workbench.design.errors import DesignError, check_type
from workbench.design.families import family
from workbench.design.geometry import rectangle_corners_xy, rotate_xy, wrap_half_turn_rad, yaw_to_quaternion_xyzw
from workbench.design.spec import ColumnDesign, check_total_bricks


def _readonly(name, a, dtype):
    kind = "integers" if dtype is np.int64 else "numbers"
    try:
        raw = np.asarray(a)
        out = np.ascontiguousarray(raw, dtype=dtype)
    except (TypeError, ValueError, OverflowError):
        raise DesignError(f"Column.{name} must hold finite {kind}") from None
    if dtype is np.int64 and raw.dtype.kind not in "iub" and raw.size and not np.array_equal(out, raw):
        raise DesignError(f"Column.{name} must hold integers, got a non-integer value")  # 1.5 is not layer 1
    out.setflags(write=False)
    return out


def _first_bad(name, bad, values, rule):
    rows = np.flatnonzero(bad.any(axis=tuple(range(1, bad.ndim))) if bad.ndim > 1 else bad)
    if len(rows):
        i = int(rows[0])
        raise DesignError(f"Column.{name} {rule}, brick {i} has {values[i].tolist()!r}")


@dataclass(frozen=True, eq=False)
class Column:
    """Bricks in build order (layer by layer, then along the layer).

    positions_m : (N, 3) float, brick centres, metres, world frame (z = h/2 + k*h).
    yaw_rad : (N,) float, long-axis heading about +z, in (-pi/2, pi/2].
    layer : (N,) int, layer k of each brick. index : (N,) int, position within its layer.
    brick_dims_m : (3,) float, (length, width, height) of the whole brick.
    design : the design it was generated from, or None for poses read from a file or a build.
    lengths_m : (N,) float, each brick's length, metres (None: every brick whole). A running bond
        closes the ends of its runs with half bricks, shorter than ``brick_dims_m[0]``; width and
        height are the whole brick's.
    """

    positions_m: np.ndarray
    yaw_rad: np.ndarray
    layer: np.ndarray
    index: np.ndarray
    brick_dims_m: np.ndarray
    design: Optional[ColumnDesign] = None
    lengths_m: Optional[np.ndarray] = None

    def __post_init__(self):
        n = len(self.yaw_rad)
        if self.lengths_m is None:  # every brick whole (bad brick_dims_m are named below)
            try:
                whole = float(np.asarray(self.brick_dims_m, dtype=float).reshape(-1)[0])
            except (TypeError, ValueError, IndexError):
                whole = np.nan
            object.__setattr__(self, "lengths_m", np.full(n, whole))
        for name, value, dtype, shape in (
            ("positions_m", self.positions_m, float, (n, 3)),
            ("yaw_rad", self.yaw_rad, float, (n,)),
            ("layer", self.layer, np.int64, (n,)),
            ("index", self.index, np.int64, (n,)),
            ("brick_dims_m", self.brick_dims_m, float, (3,)),
            ("lengths_m", self.lengths_m, float, (n,)),
        ):
            arr = _readonly(name, value, dtype)
            if arr.shape != shape:
                raise DesignError(f"Column.{name} must have shape {shape}, got {arr.shape}")
            object.__setattr__(self, name, arr)
        # Validated here, once, so that the checks, exporters and simulator never meet a NaN
        # position or a negative layer deep inside a KD-tree or a physics step.
        _first_bad("positions_m", ~np.isfinite(self.positions_m), self.positions_m, "must be finite")
        _first_bad("yaw_rad", ~np.isfinite(self.yaw_rad), self.yaw_rad, "must be finite")
        _first_bad("layer", self.layer < 0, self.layer, "must be >= 0")
        _first_bad("index", self.index < 0, self.index, "must be >= 0")
        if n > 1:
            _first_bad("layer", np.concatenate([[False], self.layer[1:] < self.layer[:-1]]), self.layer,
                       "must not decrease (bricks are in build order, layer by layer)")
        dims = self.brick_dims_m
        if not (np.all(np.isfinite(dims)) and np.all(dims > 0)):
            raise DesignError(f"Column.brick_dims_m must be three finite lengths > 0, got {dims.tolist()!r}")
        _first_bad("lengths_m", ~(np.isfinite(self.lengths_m) & (self.lengths_m > 0)), self.lengths_m,
                   "must be finite lengths > 0")

    def __len__(self) -> int:
        return len(self.yaw_rad)

    @property
    def n_layers(self) -> int:
        return int(self.layer.max()) + 1 if len(self) else 0

    def quaternions_xyzw(self) -> np.ndarray:
        """(N, 4) float, scalar-last, rotation about +z by yaw."""
        return yaw_to_quaternion_xyzw(self.yaw_rad)

    def footprints_xy(self) -> np.ndarray:
        """(N, 4, 2) float, metres, world frame: each brick's footprint corners (CCW)."""
        return rectangle_corners_xy(self.positions_m[:, :2], self.yaw_rad, self.lengths_m, self.brick_dims_m[1])

    def dims_m(self) -> np.ndarray:
        """(N, 3) float, metres: each brick's (length, width, height)."""
        out = np.repeat(self.brick_dims_m[None, :], len(self), axis=0)
        out[:, 0] = self.lengths_m
        return out

    def relative_mass(self) -> np.ndarray:
        """(N,) float: each brick's mass in whole bricks (a half brick about 0.5)."""
        return self.lengths_m / self.brick_dims_m[0]

    @property
    def whole(self) -> bool:
        """Every brick is a whole brick (``brick_dims_m``)."""
        return bool(np.all(self.lengths_m == self.brick_dims_m[0]))

    def sizes(self) -> list[tuple[tuple[float, float, float], int]]:
        """The brick sizes it is built of, ``[((length, width, height) metres, count), ...]``,
        longest first."""
        lengths, counts = np.unique(np.round(self.lengths_m, 9), return_counts=True)  # one size, computed twice
        w, h = (float(v) for v in self.brick_dims_m[1:])
        return [((float(l), w, h), int(c)) for l, c in zip(lengths[::-1], counts[::-1])]

    def layer_bounds(self) -> np.ndarray:
        """(n_layers + 1,) int: bricks of layer k are ``slice(b[k], b[k + 1])`` (build order)."""
        return np.searchsorted(self.layer, np.arange(self.n_layers + 1), side="left")


def layer_zero(design: ColumnDesign):
    """The family's layer 0 centred on its centroid: (centres (n, 2), yaw (n,))."""
    centres, yaw = family(design.family).layer(design)
    # The layer turns about its centroid: the mean brick centre, i.e. the layer's centre of mass.
    return centres - centres.mean(axis=0), yaw


def courses(design: ColumnDesign):
    """The layouts the courses repeat, in order, each centred on layer 0's centroid: one (stack
    bond) or two (running bond: even courses, odd courses). A list of (centres (n, 2), yaw (n,),
    lengths (n,) metres): the odd courses of a running bond close their runs with half bricks."""
    own = family(design.family)
    centres, yaw = own.layer(design)
    # Every course turns about layer 0's centroid (its centre of mass), the odd ones too.
    centroid = centres.mean(axis=0)
    out = [(centres - centroid, yaw, np.full(len(yaw), float(design.brick_length_m)))]
    if design.bond == "running":
        odd, odd_yaw, lengths = own.running_layer(design)
        lengths = np.full(len(odd_yaw), float(design.brick_length_m)) if lengths is None else lengths
        out.append((odd - centroid, odd_yaw, lengths))
    return out


def generate_column(design: ColumnDesign) -> Column:
    """All bricks of ``design``: layer k is its course layout (layer 0's, or with a running bond
    the shifted one on odd k) turned by k*phi about the axis, raised k*h."""
    check_type("design", design, ColumnDesign, "a ColumnDesign, e.g. preset('square') or ColumnDesign.from_json(text)")
    layouts = courses(design)
    layers = design.layers
    per = np.array([len(layouts[k % len(layouts)][1]) for k in range(min(layers, len(layouts)))])
    # The design checked the count of every family that knows it before its layout; the others
    # are known only now.
    check_total_bricks(layers, int(per.max()), family(design.family).counted_as)
    k_all = np.arange(layers)
    turn_all = np.deg2rad(design.phi_deg) * k_all + np.deg2rad(design.base_yaw_deg)
    parts = []
    for i, (centres, yaw0, lengths) in enumerate(layouts):
        k = k_all[i::len(layouts)]
        turn = turn_all[k]
        pos = np.empty((len(k), len(yaw0), 3))
        pos[..., :2] = rotate_xy(centres[None, :, :], turn[:, None]) + np.asarray(design.base_xy_m, dtype=float)
        pos[..., 2] = (0.5 + k[:, None]) * design.brick_height_m
        parts.append((np.repeat(k, len(yaw0)), pos.reshape(-1, 3),
                      wrap_half_turn_rad(yaw0[None, :] + turn[:, None]).reshape(-1),
                      np.tile(np.arange(len(yaw0)), len(k)), np.tile(lengths, len(k))))
    layer = np.concatenate([p[0] for p in parts])
    order = np.argsort(layer, kind="stable")  # build order: layer by layer, each in its layout's order
    return Column(
        positions_m=np.concatenate([p[1] for p in parts])[order],
        yaw_rad=np.concatenate([p[2] for p in parts])[order],
        layer=layer[order],
        index=np.concatenate([p[3] for p in parts])[order],
        brick_dims_m=np.array(design.brick_dims_m),
        design=design,
        lengths_m=np.concatenate([p[4] for p in parts])[order],
    )

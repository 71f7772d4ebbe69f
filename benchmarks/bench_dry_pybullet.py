"""How far PyBullet's dry stacks agree with the equilibrium verdict (issue 12).

    python benchmarks/bench_dry_pybullet.py                 # the six presets, 17 layers
    python benchmarks/bench_dry_pybullet.py --seconds 1.0 --iterations 50 150

For each preset: the 17-layer column and, where the equilibrium analysis finds a build state
that falls, that state and the one before it. Each state is dropped into PyBullet as it stands
designed (every brick dynamic, no robot, no sleeping) and run for ``--seconds``; a state fell
when a brick moved more than 3 mm. Printed: the equilibrium verdict, PyBullet's largest move
and verdict at each solver iteration count, and whether they agree. The equilibrium analysis,
not PyBullet, is the workbench's verdict: this says how much a dry PyBullet build can be
trusted to show it.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

PRESET_NAMES = ["parallel", "orthogonal", "triangle", "square", "concave-decagon", "polynomial"]
FELL_M = 0.003


def drop(column, seconds: float, iterations: int) -> float:
    """Largest displacement (m) of any brick after ``seconds`` of a dry PyBullet stack."""
    from workbench.sim.physics import BrickMaterial, PhysicsSettings
    from workbench.sim.world import SimWorld

    settings = PhysicsSettings(solver_iterations=iterations, sleeping=False)
    material = BrickMaterial(dims_m=tuple(map(float, column.brick_dims_m)))
    with SimWorld(settings, material) as world:
        bodies = [world.spawn_brick(p, y) for p, y in zip(column.positions_m, column.yaw_rad)]
        world.step(int(round(seconds / world.dt_s)))
        moved = [np.linalg.norm(world.pose(b)[0] - p) for b, p in zip(bodies, column.positions_m)]
    return float(np.max(moved))


def states_of(name: str, layers: int):
    """(label, column, equilibrium says it stands) for the states of a preset to drop."""
    from workbench.design import Column, generate_column, preset
    from workbench.design.stability import StabilityAnalysis

    column = generate_column(preset(name, layers=layers))
    report = StabilityAnalysis(column).report(load_factor=False)
    out = [(f"{layers} layers", column, report.stands)]
    k = getattr(report, "first_failing_state", None)
    if k:
        for n, stands in ((k - 1, True), (k, False)):
            sub = Column(column.positions_m[:n], column.yaw_rad[:n], column.layer[:n], column.index[:n],
                         column.brick_dims_m)
            out.append((f"first {n} bricks", sub, stands))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--layers", type=int, default=17)
    parser.add_argument("--presets", nargs="+", default=PRESET_NAMES, choices=PRESET_NAMES)
    parser.add_argument("--seconds", type=float, default=0.5)
    parser.add_argument("--iterations", type=int, nargs="+", default=[50, 150])
    args = parser.parse_args(argv)
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

    header = ["preset", "state", "bricks", "equilibrium"] + [f"moved@{i} (mm)" for i in args.iterations] + ["agree"]
    print(" | ".join(header))
    agreements = []
    for name in args.presets:
        for label, column, stands in states_of(name, args.layers):
            t0 = time.perf_counter()
            moves = [drop(column, args.seconds, i) for i in args.iterations]
            agree = [(m <= FELL_M) == stands for m in moves]
            agreements.append(agree)
            print(" | ".join([name, label, str(len(column)), "stands" if stands else "falls"]
                             + [f"{1e3 * m:.2f}" for m in moves]
                             + ["/".join("yes" if a else "NO" for a in agree)]), flush=True)
            print(f"  ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    total = np.array(agreements)
    for k, i in enumerate(args.iterations):
        print(f"{i} iterations: PyBullet agrees with the equilibrium verdict on {int(total[:, k].sum())} "
              f"of {len(total)} states ({args.seconds} s, fell = a brick moved more than {FELL_M * 1e3:.0f} mm)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

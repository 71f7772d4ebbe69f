"""Compile (or load) the project's numba kernels, perception's, the planner's IK and the
stability sweep's continued load paths:
``python -m workbench.warmup``.

numba compiles the kernels on their first use, about 15 s on this project's 2-core machine,
and caches the machine code in ``__pycache__``, where later processes load it in a fraction of
a second. The set-up script runs this once, so that the first estimate in a notebook or a
simulation does not wait for the compiler.
"""

from __future__ import annotations

import time


def warm_up() -> float:
    """Run one estimate on a synthetic image (every kernel, both side models) and one IK solve
    of each kind (the planner's compiled loop, the UR5's closed form), and carry a certificate
    through the states of a small column without and with friction; seconds taken."""
    import numpy as np

    from workbench.planning.kinematics import SerialChain, solve_ik
    from workbench.planning.limits import JointLimits

    from workbench.perception.estimator import estimate_brick_pose
    from workbench.perception.synthetic import DepthNoise, apply_noise, random_brick_scene

    t0 = time.perf_counter()
    scene = random_brick_scene(0, 640, 480)
    depth = apply_noise(scene.depth_m, DepthNoise(sigma_m=0.001, dropout_fraction=0.01), 1)
    estimate_brick_pose(depth, scene.K, scene.cam2world, scene.brick_dims_m)
    # a 7-joint chain of unit links: any target it reaches compiles the kernel
    fixed = np.repeat(np.eye(4)[None], 8, axis=0)
    fixed[1:, 2, 3] = 0.1
    chain = SerialChain(fixed, tuple(f"j{i}" for i in range(7)))
    tip = chain.fk(np.full(7, 0.3))
    limits = JointLimits(np.full(7, -3.0), np.full(7, 3.0), np.ones(7), np.ones(7))
    solve_ik(chain, np.eye(4), tip[:3, 3], tip[:3, :3], np.full(7, 0.2), limits, np.zeros(7))
    # and the UR5's closed form
    from workbench.planning.ur5 import UR5_DH_A_M, UR5_DH_D_M, UR5_HOME_RAD
    from workbench.planning.ur_ik import dh_fk, nearest_solution

    d, a, home = np.array(UR5_DH_D_M), np.array(UR5_DH_A_M), np.array(UR5_HOME_RAD)
    nearest_solution(dh_fk(home, d, a), d, a, home, np.full(6, -2 * np.pi), np.full(6, 2 * np.pi), -1)
    # the stability sweep's continuation, both programmes
    from workbench.design import generate_column, preset
    from workbench.design.stability import StabilityAnalysis
    from workbench.design.stability.build_states import continued_load_paths

    system = StabilityAnalysis(generate_column(preset("square", layers=2)))._system
    for friction in (False, True):
        continued_load_paths(system, friction).add()
    _warm_slab_chain()
    return time.perf_counter() - t0


def _warm_slab_chain() -> None:
    """A tall column's chain of slabs (its kernels took 15 s to compile on their first use): laid
    under a 12-course star column carried with friction, carried twice (the top slab evaluated,
    the next anchored and checked from its anchor), both checked from Python, and a force
    held."""
    import numpy as np

    from workbench.design import generate_column, preset
    from workbench.design.stability import StabilityAnalysis
    from workbench.design.stability.build_states import continued_load_paths
    from workbench.design.stability.slab_chain import SlabChain

    column = generate_column(preset("concave-decagon", layers=12))
    system = StabilityAnalysis(column)._system
    cont = continued_load_paths(system, True)
    while cont.k < len(column) and cont.add():
        pass
    chain = SlabChain(cont._a, cont.r, cont.first_column, cont.low_brick, column.layer, cont.x.copy(), cont.reference,
                      system.stacked_bricks)
    if chain.lay(int(np.searchsorted(column.layer, 10)), 3):
        for _ in range(2):
            chain.carry(np.zeros(len(chain.dofs)))
        for slab in chain.slabs[:2]:  # checked from Python too, as where a force must be held
            slab.check(slab.inp)
        chain.slabs[1].check(chain.slabs[1].inp + 1.0)  # beyond its anchor's reach: it moves
        slab = chain.slabs[-1]
        slab.hold(int(np.argmin(np.where(slab.held, np.inf, slab.forces()))))


if __name__ == "__main__":
    print(f"numba kernels ready ({warm_up():.1f} s)")

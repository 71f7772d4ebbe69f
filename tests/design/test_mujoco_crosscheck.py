"""The equilibrium verdict against a second physics engine: MuJoCo drops the same bricks.

Every brick a free box, ground plane, timestep 2.5e-4 s, elliptic friction cones, mu 0.6, a 1 ms
contact time constant. A build state that is not in equilibrium shows within half a second of
simulated time (its bricks move by centimetres); one that is moves by hundredths of a millimetre
(contact softness). The state "the first k bricks" is simulated by dropping exactly those bricks.
"""

import time

import numpy as np
import pytest

from workbench.design import generate_column, preset
from workbench.design.stability import JointModel
from workbench.design.stability.contacts import column_contacts
from workbench.design.stability.programmes import EquilibriumSystem

mujoco = pytest.importorskip("mujoco")

#: A brick that moved this far has fallen (standing stacks settle by well under 0.1 mm).
FELL_M = 0.003
TIMESTEP_S = 2.5e-4
MU = 0.6


def _mjcf(column, n_bricks: int, density_kg_m3: float = 1800.0) -> str:
    q = column.quaternions_xyzw()[:n_bricks]
    bodies = "\n".join(
        f'<body pos="{p[0]:.9g} {p[1]:.9g} {p[2]:.9g}" quat="{qi[3]:.9g} {qi[0]:.9g} {qi[1]:.9g} {qi[2]:.9g}">'
        f'<freejoint/><geom type="box" size="{l / 2:.9g} {w / 2:.9g} {h / 2:.9g}" density="{density_kg_m3:g}"/></body>'
        for p, qi, (l, w, h) in zip(column.positions_m[:n_bricks], q, column.dims_m()[:n_bricks]))
    return f"""<mujoco>
  <option timestep="{TIMESTEP_S}" cone="elliptic" gravity="0 0 -9.81"/>
  <default><geom friction="{MU} 0.005 0.0001" solref="0.001 1" condim="3"/></default>
  <worldbody><geom type="plane" size="5 5 0.1"/>{bodies}</worldbody>
</mujoco>"""


def dry_drop(column, n_bricks: int, duration_s: float = 0.5) -> tuple[bool, float, float]:
    """(fell, largest brick displacement m, wall time s) of the first ``n_bricks`` released at rest."""
    t0 = time.perf_counter()
    model = mujoco.MjModel.from_xml_string(_mjcf(column, n_bricks))
    data = mujoco.MjData(model)
    start = data.qpos.reshape(n_bricks, 7)[:, :3].copy()
    moved = 0.0
    chunk = 200
    for _ in range(int(round(duration_s / TIMESTEP_S)) // chunk):
        mujoco.mj_step(model, data, nstep=chunk)
        moved = float(np.max(np.linalg.norm(data.qpos.reshape(n_bricks, 7)[:, :3] - start, axis=1)))
        if moved > 3 * FELL_M:  # clearly down: no need to watch it fall
            break
    return moved > FELL_M, moved, time.perf_counter() - t0


def equilibrium_stands(column, n_bricks: int) -> bool:
    system = EquilibriumSystem(column, column_contacts(column), JointModel(friction=MU))
    return system.solve_state(n_bricks).stands


#: (preset, layers, bricks released, the verdict measured by both): the first failing build
#: states of the three that fall and the state just before each.
NEAR_THE_EDGE = [
    ("parallel", 5, 32, True), ("parallel", 5, 33, False),
    ("orthogonal", 4, 27, True), ("orthogonal", 4, 28, False),
    ("polynomial", 7, 60, True), ("polynomial", 7, 61, False),
]
#: The running bond (half bricks closing the runs) at 17 layers, as measured by both: parallel
#: and the star stand complete; orthogonal first falls at brick 59.
RUNNING_BOND = [("parallel", 152, True), ("orthogonal", 58, True), ("orthogonal", 59, False),
                ("concave-decagon", 250, True)]
PRESETS_17 = [("parallel", False), ("orthogonal", False), ("polynomial", False),
              ("triangle", True), ("square", True), ("concave-decagon", True)]


def test_small_cross_check_the_parallel_pile_that_tips():
    """Fast suite: 4 layers of the parallel preset stand, the first brick of the 5th tips a pile."""
    c = generate_column(preset("parallel", layers=5))
    for k, stands in ((32, True), (33, False)):
        assert equilibrium_stands(c, k) is stands
        fell, moved, _ = dry_drop(c, k, duration_s=0.3)
        assert fell is (not stands), f"{k} bricks: moved {1e3 * moved:.2f} mm"


def test_small_cross_check_a_half_brick_weighs_half():
    """Fast suite: a brick overhanging its support by 2 cm is held by a whole brick on its inner
    end and not by a half brick there (tests/design/test_bond.py has the analytic answer)."""
    from workbench.design import Column

    for counterweight_m, stands in ((0.1, True), (0.045, False)):
        c = Column(positions_m=[[0.0, 0, 0.0125], [0.07, 0, 0.0375], [0.025, 0, 0.0625]], yaw_rad=np.zeros(3),
                   layer=[0, 1, 2], index=[0, 0, 0], brick_dims_m=[0.1, 0.05, 0.025],
                   lengths_m=[0.1, 0.1, counterweight_m])
        assert equilibrium_stands(c, 3) is stands
        fell, moved, _ = dry_drop(c, 3, duration_s=0.3)
        assert fell is (not stands), f"counterweight {counterweight_m} m: moved {1e3 * moved:.2f} mm"


@pytest.mark.slow
@pytest.mark.parametrize("name, layers, k, stands", NEAR_THE_EDGE)
def test_cross_check_near_the_layer_count_where_it_starts_to_fall(name, layers, k, stands):
    c = generate_column(preset(name, layers=layers))
    assert equilibrium_stands(c, k) is stands
    fell, moved, _ = dry_drop(c, k)
    assert fell is (not stands), f"{name} {k} bricks: moved {1e3 * moved:.2f} mm"


@pytest.mark.slow
@pytest.mark.parametrize("name, stands", PRESETS_17)
def test_cross_check_the_six_presets_at_17_layers(name, stands):
    c = generate_column(preset(name))
    assert equilibrium_stands(c, len(c)) is stands
    fell, moved, _ = dry_drop(c, len(c))
    assert fell is (not stands), f"{name}: moved {1e3 * moved:.2f} mm"


@pytest.mark.slow
@pytest.mark.parametrize("name, k, stands", RUNNING_BOND)
def test_cross_check_the_running_bond_with_its_half_bricks(name, k, stands):
    c = generate_column(preset(name, bond="running"))
    assert equilibrium_stands(c, k) is stands
    fell, moved, _ = dry_drop(c, k)
    assert fell is (not stands), f"{name} running, {k} bricks: moved {1e3 * moved:.2f} mm"

"""The COMPAS assembly: written with COMPAS' own JSON, read back with its poses exact, and its
contacts the ones compas_cra needs; compas_cra's verdicts against ours (a third opinion)."""

import contextlib
import io
import json

import numpy as np
import pytest

compas = pytest.importorskip("compas")
pytest.importorskip("compas_assembly")

from compas.geometry import Translation  # noqa: E402

from workbench.design import DesignError, generate_column, preset  # noqa: E402
from workbench.design.column import Column  # noqa: E402
from workbench.design.stability import JointModel, StabilityAnalysis  # noqa: E402
from workbench.design.stability.contacts import column_contacts  # noqa: E402
from workbench.io import read_design_json  # noqa: E402
from workbench.io.assembly_json import GROUND_NODE, column_assembly, from_compas, write_assembly_json  # noqa: E402
from workbench.io.exports import export_mesh  # noqa: E402

MU = 0.6
DENSITY_N_M3 = 1800.0 * 9.81  # compas_cra's weight is volume x density: in newtons


def _same_bricks(a: Column, b: Column) -> bool:
    return all(np.array_equal(x, y) for x, y in ((a.positions_m, b.positions_m), (a.yaw_rad, b.yaw_rad),
                                                 (a.layer, b.layer), (a.index, b.index), (a.lengths_m, b.lengths_m),
                                                 (a.brick_dims_m, b.brick_dims_m)))


@pytest.mark.parametrize("design", [preset("square", layers=3), preset("parallel", layers=3, bond="running"),
                                    preset("polynomial", layers=2)])
def test_the_round_trip_keeps_every_pose_exact_and_the_design(design, tmp_path):
    column = generate_column(design)
    path = write_assembly_json(column, tmp_path / "a.json")
    back = from_compas(path)
    assert _same_bricks(back, column) and back.design == design
    assert read_design_json(path) == design  # --design accepts the assembly


def test_it_is_compas_json_with_a_block_a_brick_the_ground_a_support_and_the_contacts(tmp_path):
    from compas_assembly.datastructures import Assembly

    column = generate_column(preset("parallel", layers=3, bond="running"))
    contacts = column_contacts(column)
    assembly = compas.json_load(str(write_assembly_json(column, tmp_path / "a.json")))
    assert isinstance(assembly, Assembly) and assembly.graph.number_of_nodes() == len(column) + 1
    assert assembly.graph.node_attribute(GROUND_NODE, "is_support")
    for i in (0, 8, len(column) - 1):
        block = assembly.graph.node_attribute(i, "block")
        attrs = block.attributes
        assert (attrs["brick_id"], attrs["course"], attrs["index"]) == (i, column.layer[i], column.index[i])
        assert block.volume() == pytest.approx(float(np.prod(column.dims_m()[i])), rel=1e-9)
        assert np.allclose(block.center(), column.positions_m[i], atol=1e-12)
    interfaces = [itf for e in assembly.graph.edges() for itf in assembly.graph.edge_attribute(e, "interfaces")]
    assert len(interfaces) == len(contacts.upper)
    assert sum(itf.size for itf in interfaces) == pytest.approx(float(contacts.area_m2.sum()), rel=1e-12)
    assert all(np.allclose(itf.frame.zaxis, [0, 0, 1]) for itf in interfaces)  # pushing up into the upper block
    for u, v in assembly.graph.edges():  # (lower, upper): the edge's second block rests on its first
        assert u == GROUND_NODE or column.layer[u] < column.layer[v]


def test_a_block_moved_in_compas_is_read_where_it_is_and_the_design_no_longer_claimed(tmp_path):
    column = generate_column(preset("square", layers=2))
    assembly = column_assembly(column)
    assembly.graph.node_attribute(5, "block").transform(Translation.from_vector([0.01, 0.0, 0.0]))
    path = tmp_path / "moved.json"
    compas.json_dump(assembly, str(path))
    back = from_compas(path)
    assert back.design is None and np.allclose(back.positions_m[5], column.positions_m[5] + [0.01, 0, 0], atol=1e-12)
    assert np.isclose(np.mod(back.yaw_rad[5] - column.yaw_rad[5], np.pi), 0.0, atol=1e-9) or \
        np.isclose(np.mod(back.yaw_rad[5] - column.yaw_rad[5], np.pi), np.pi, atol=1e-9)
    assert np.allclose(back.lengths_m, column.lengths_m) and np.array_equal(back.positions_m[:5], column.positions_m[:5])
    with pytest.raises(DesignError, match="moved in COMPAS"):
        read_design_json(path)


def test_what_is_not_a_workbench_assembly_is_named(tmp_path):
    from compas.geometry import Point

    point = tmp_path / "point.json"
    compas.json_dump(Point(1, 2, 3), str(point))
    with pytest.raises(DesignError, match="point.json: holds a Point, not a compas_assembly Assembly"):
        from_compas(point)
    assembly = column_assembly(generate_column(preset("square", layers=1)))
    del assembly.graph.node_attribute(3, "block").attributes["course"]
    bare = tmp_path / "bare.json"
    compas.json_dump(assembly, str(bare))
    with pytest.raises(DesignError, match="block 3 has no course attribute"):
        from_compas(bare)
    garbled = tmp_path / "garbled.json"
    garbled.write_text(json.dumps({"dtype": "compas_assembly.datastructures/Assembly", "data": 3}))
    with pytest.raises(DesignError, match="garbled.json: not a COMPAS JSON file"):
        from_compas(garbled)


def test_the_export_registry_and_the_command_line_write_it(tmp_path, capsys):
    from workbench.cli import main

    column = generate_column(preset("triangle", layers=2))
    assert _same_bricks(from_compas(export_mesh(column, tmp_path / "t.json")), column)
    rc = main(["design", "triangle", "--set", "layers=2", "--out", str(tmp_path / "t.csv"),
               "--compas", str(tmp_path / "t.compas.json")])
    assert rc == 0 and "t.compas.json" in capsys.readouterr().out
    assert _same_bricks(from_compas(tmp_path / "t.compas.json"), column)


# ----- compas_cra's verdicts against ours ------------------------------------------------------
cra = pytest.importorskip("compas_cra.equilibrium")

#: compas_cra's RBE is a penalty programme (tension weighted 1e6 in a sum of squares, solved by
#: IPOPT): a column that stands keeps a residue of tension of its solver's tolerance, measured up
#: to 2.6e-4 N on `polynomial` 7 layers' state 60 (0.12e-5 brick weights a brick). It stands by
#: RBE below this many brick weights a brick.
RBE_TOLERANCE_W = 1e-5


def _prefix(column: Column, n: int) -> Column:
    return Column(column.positions_m[:n], column.yaw_rad[:n], column.layer[:n], column.index[:n], column.brick_dims_m,
                  lengths_m=column.lengths_m[:n])


def rbe_tension_n(column: Column, mu: float) -> float:
    assembly = column_assembly(column)
    with contextlib.redirect_stdout(io.StringIO()):  # compas_cra prints its matrices' shapes
        cra.rbe_solve(assembly, mu=mu, density=DENSITY_N_M3)
    return sum(f["c_nn"] for e in assembly.graph.edges() for itf in assembly.graph.edge_attribute(e, "interfaces")
               for f in itf.forces)


def cra_solves(column: Column) -> bool:
    """compas_cra's CRA (no tension, small displacements): stricter than rigid-block equilibrium,
    so where it solves, the column stands."""
    with contextlib.redirect_stdout(io.StringIO()):
        try:
            cra.cra_solve(column_assembly(column), mu=MU, density=DENSITY_N_M3)
        except ValueError:  # "solve failed: infeasible"
            return False
    return True


def _cross_check(column: Column):
    """Ours against RBE with its square friction pyramid |fu|, |fv| <= m fn two ways: inscribed in
    the Coulomb cone (m = mu / sqrt 2: never more friction than Coulomb, less than our octagon, so
    it needs at least our least tension) and circumscribed (m = mu: more friction than Coulomb, so
    whatever stands by ours stands by it). Returns (ours, strict, loose) verdicts."""
    analysis = StabilityAnalysis(column, JointModel(friction=MU))
    ours = analysis.tension_map()
    least_n = ours.tension_w * analysis.brick_weight_n
    tolerance_n = RBE_TOLERANCE_W * analysis.brick_weight_n * len(column)
    strict, loose = rbe_tension_n(column, MU / np.sqrt(2.0)), rbe_tension_n(column, MU)
    assert strict >= least_n * (1 - 1e-6) - tolerance_n, f"strict RBE {strict:.4g} N below our least {least_n:.4g} N"
    if ours.stands:
        assert loose <= tolerance_n, f"loose RBE needs {loose:.3g} N where ours stands"
    if strict <= tolerance_n:
        assert ours.stands
    return ours.stands, strict <= tolerance_n, loose <= tolerance_n


@pytest.mark.parametrize("k, stands", [(32, True), (33, False)])
def test_small_cross_check_rbe_agrees_on_the_parallel_pile_that_tips(k, stands):
    """Fast suite: 4 layers of `parallel` stand, the first brick of the 5th tips a pile (MuJoCo
    agrees, tests/design/test_mujoco_crosscheck.py)."""
    assert _cross_check(_prefix(generate_column(preset("parallel", layers=5)), k)) == (stands,) * 3


#: (preset, layers, bricks, verdicts ours/strict RBE/loose RBE): five presets (RBE does not
#: converge on `polynomial` at 17 layers: IPOPT's iteration limit, after 80 s) and the states either
#: side of where the three that fall start to fall, as in the MuJoCo cross-check.
CASES = [("parallel", 17, None, (False,) * 3), ("orthogonal", 17, None, (False,) * 3),
         ("triangle", 17, None, (True,) * 3), ("square", 17, None, (True,) * 3),
         ("concave-decagon", 17, None, (True,) * 3),
         ("orthogonal", 4, 27, (True,) * 3), ("orthogonal", 4, 28, (False,) * 3),
         ("polynomial", 7, 60, (True,) * 3),
         # Where friction decides: the square pyramid around the cone credits up to sqrt(2) mu and
         # needs only 1.6e-3 N (against our 0.39 N), just above its solver's tolerance (1.3e-3 N);
         # all say it falls, as MuJoCo's Coulomb cone does: the loose model nearly stands, wrongly.
         ("polynomial", 7, 61, (False,) * 3)]


@pytest.mark.slow
@pytest.mark.parametrize("name, layers, k, verdicts", CASES)
def test_cross_check_rbe_on_the_presets_and_near_their_limits(name, layers, k, verdicts):
    column = generate_column(preset(name, layers=layers))
    assert _cross_check(column if k is None else _prefix(column, k)) == verdicts


@pytest.mark.slow
@pytest.mark.parametrize("name, layers, stands", [("parallel", 4, True), ("square", 4, True), ("triangle", 4, True),
                                                  ("parallel", 5, False)])
def test_cross_check_cra_where_it_solves_the_column_stands(name, layers, stands):
    column = generate_column(preset(name, layers=layers))
    assert StabilityAnalysis(column, JointModel(friction=MU)).column_verdict().stands is stands
    assert cra_solves(column) is stands  # stricter: it finds no equilibrium for the one that falls

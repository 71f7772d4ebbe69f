"""The horizontal load factor: sliding against tipping, friction as what resists sideways."""

import math

import pytest

from workbench.design.stability import JointModel, StabilityAnalysis
from workbench.design.stability.contacts import column_contacts
from workbench.design.stability.load_factor import LOAD_DIRECTIONS, LOAD_FACTOR_FEASIBILITY, LOAD_FACTOR_GAP, load_factors
from workbench.design.stability.programmes import EquilibriumSystem

L, W, H = 0.10, 0.05, 0.025


def _factor(column, model):
    return StabilityAnalysis(column, model).report()


def _known(exact):
    """The load factor's programmes stop at a gap of LOAD_FACTOR_GAP (relative to 1 + the
    factor), from below: the factor found is a load the column carries (a feasible point, its
    equations to LOAD_FACTOR_FEASIBILITY), at most that much short of the largest."""
    low, high = exact - LOAD_FACTOR_GAP * (1 + exact), exact + 10 * LOAD_FACTOR_FEASIBILITY
    return pytest.approx((low + high) / 2, abs=(high - low) / 2)


def test_sliding_versus_tipping_under_a_horizontal_load(tower):
    one = tower.column([[0.0, 0.0]], [0.0], [0])
    # mu 0.6: it slides first; the loads of the 8 directions lie along the pyramid's edges, so
    # the inscribed pyramid allows all of mu.
    r = _factor(one, JointModel(friction=0.6))
    assert r.load_factor == _known(0.6)
    assert r.tilt_deg == pytest.approx(math.degrees(math.atan(r.load_factor)), abs=1e-9)  # the same load
    assert r.tilt_deg == pytest.approx(math.degrees(math.atan(0.6)), abs=0.01)
    # mu 3: it tips first, about a long edge (lever w/2 against height h/2): w/h = 2, sideways.
    r = _factor(one, JointModel(friction=3.0))
    assert r.load_factor == _known(W / H)
    assert r.load_direction_deg in (90.0, 270.0)
    # A brick on a brick turned 45 degrees: same sliding limit at mu 0.6 (friction at the joint).
    two = tower.column([[0.0, 0.0], [0.0, 0.0]], [0.0, math.pi / 4], [0, 1])
    assert _factor(two, JointModel(friction=0.6)).load_factor == _known(0.6)


def test_friction_free_stack_stands_and_friction_is_what_resists_sideways(tower):
    r = StabilityAnalysis(tower.stack([0.0, 0.01, 0.02]), JointModel(friction=0.0)).report(build_states=False)
    assert r.stands and r.proof == "vertical forces"
    assert r.load_factor == pytest.approx(0.0, abs=1e-7)


def test_every_direction_has_its_factor(tower):
    c = tower.column([[0.0, 0.0]], [0.0], [0])
    f = load_factors(EquilibriumSystem(c, column_contacts(c), JointModel(friction=3.0)))
    assert f.factors.shape == (LOAD_DIRECTIONS,) and not f.factors.flags.writeable
    assert f.factors[0] == _known(3.0)  # along its length it slides first (tipping: l/h = 4)
    assert f.worst == _known(W / H) and f.worst_direction_deg == 90.0


@pytest.mark.parametrize("name, gap_m, period", [("square", 0.03, 2), ("parallel", 0.0, 4)])
def test_a_symmetric_column_computes_a_share_of_the_directions_and_the_same_factors(monkeypatch, name, gap_m, period):
    import numpy as np

    from workbench.design import generate_column, preset
    from workbench.design.stability import StabilityAnalysis
    from workbench.design.stability import load_factor as module

    column = generate_column(preset(name, layers=5, gap_m=gap_m))
    assert module.symmetry_period(column) == period
    calls = []
    factor_in = module._factor_in
    monkeypatch.setattr(module, "_factor_in", lambda *a: calls.append(1) or factor_in(*a))
    with_twins = StabilityAnalysis(column).load_factor().factors
    assert len(calls) == period
    monkeypatch.setattr(module, "symmetry_period", lambda *a, **k: None)
    every_direction = StabilityAnalysis(column).load_factor().factors
    assert len(calls) == period + 8
    assert np.allclose(with_twins, every_direction, atol=1e-6)


def test_which_columns_map_onto_themselves_turned():
    from workbench.design import generate_column, preset
    from workbench.design.stability.load_factor import turn_symmetric

    square, parallel = generate_column(preset("square")), generate_column(preset("parallel"))
    assert turn_symmetric(square, 4) and turn_symmetric(square, 2)
    assert turn_symmetric(parallel, 2) and not turn_symmetric(parallel, 4)
    for name in ("triangle", "concave-decagon"):
        assert not turn_symmetric(generate_column(preset(name)), 2)
    # the 5-point star maps onto itself turned a fifth of a turn, which no 45-degree load does
    assert turn_symmetric(generate_column(preset("concave-decagon")), 5)


def test_a_brick_moved_off_its_twin_breaks_the_symmetry():

    from workbench.design import Column, generate_column, preset
    from workbench.design.stability.load_factor import turn_symmetric

    c = generate_column(preset("parallel", layers=3))
    pos = c.positions_m.copy()
    pos[5, 0] += 1e-4
    moved = Column(positions_m=pos, yaw_rad=c.yaw_rad, layer=c.layer, index=c.index, brick_dims_m=c.brick_dims_m)
    assert turn_symmetric(c) and not turn_symmetric(moved)


def _star_system(layers=10):
    from workbench.design import generate_column, preset

    c = generate_column(preset("concave-decagon", layers=layers))
    return EquilibriumSystem(c, column_contacts(c), JointModel())


def test_directions_solved_side_by_side_are_the_ones_solved_in_turn():
    import numpy as np

    s = _star_system()
    one = load_factors(s, workers=1).factors
    assert np.isfinite(one).all() and np.ptp(one) > 1e-4  # no symmetry maps these directions onto each other
    assert np.array_equal(load_factors(s, workers=2).factors, one)  # bit for bit: one BLAS thread each
    assert np.array_equal(load_factors(s, workers=3, which=[5, 1]).factors[[5, 1]], one[[5, 1]])
    assert np.isnan(np.delete(load_factors(s, workers=3, which=[5, 1]).factors, [5, 1])).all()


@pytest.fixture
def started(monkeypatch):
    """The directions whose programme has started, one entry each."""
    from workbench.design.stability import load_factor as module

    out = []
    factor_in = module._factor_in
    monkeypatch.setattr(module, "_factor_in", lambda *a: out.append(1) or factor_in(*a))
    return out


@pytest.mark.parametrize("workers", [1, 2])
def test_a_search_for_a_margin_starts_no_direction_after_one_below_it(started, workers):
    import numpy as np

    s = _star_system()
    f = load_factors(s, stop_below=10.0, workers=workers)  # every direction is below 10 g
    assert len(started) == workers and np.sum(np.isfinite(f.factors)) == workers
    assert f.worst < 10.0


@pytest.mark.parametrize("workers", [1, 2])
def test_a_cancelled_load_factor_raises_and_starts_nothing_more(started, workers):
    from workbench.design.stability.model import AnalysisCancelled

    s = _star_system()
    checks = []  # asked before each direction starts: cancelled at the second

    def cancelled():
        checks.append(1)
        return len(checks) >= 2

    with pytest.raises(AnalysisCancelled):
        load_factors(s, cancelled=cancelled, workers=workers)
    assert len(started) == 1 and len(checks) == 2


def test_the_threads_are_the_cores_unless_the_environment_says_fewer(monkeypatch):
    from workbench.design.stability.load_factor import parallel_workers

    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    cores = parallel_workers()
    assert cores >= 1
    monkeypatch.setenv("OMP_NUM_THREADS", "1")  # as Dask tells its workers
    assert parallel_workers() == 1
    monkeypatch.setenv("OMP_NUM_THREADS", "1000")
    assert parallel_workers() == cores
    monkeypatch.setenv("OMP_NUM_THREADS", "many")
    assert parallel_workers() == cores

"""The solvers: two independent ones reach the same least tension."""

import numpy as np
import pytest

from workbench.design import generate_column, preset
from workbench.design.stability import JointModel
from workbench.design.stability.banded_interior_point import banded_interior_point
from workbench.design.stability.contacts import column_contacts
from workbench.design.stability.lp import interior_point, simplex
from workbench.design.stability.programmes import EquilibriumSystem


@pytest.mark.parametrize("name, layers", [("parallel", 17), ("polynomial", 9), ("concave-decagon", 6)])
def test_two_solvers_reach_the_same_least_tension(name, layers):
    # The interior point method (what the friction programmes use) against HiGHS's dual simplex
    # (an independent solver and algorithm) on the same programme.
    c = generate_column(preset(name, layers=layers))
    s = EquilibriumSystem(c, column_contacts(c), JointModel())
    block, cost, ub, kind, rhs, _, _ = s.programme(len(c), friction=True)
    interior = interior_point(block, cost, ub, rhs, name)
    vertex = simplex(block, cost, ub, rhs, name)
    assert cost @ interior == pytest.approx(cost @ vertex, rel=1e-6, abs=1e-7)
    for x in (interior, vertex):  # both are solutions: every brick balances
        assert np.abs(block @ x - rhs).max() < 1e-6


@pytest.fixture(scope="module")
def polynomial_2000():
    c = generate_column(preset("polynomial", layers=200))
    return EquilibriumSystem(c, column_contacts(c), JointModel())


def test_the_banded_method_solves_a_2000_brick_friction_programme_to_the_simplex_answer(polynomial_2000):
    # The dual simplex took 102 s to find 343,461.33 brick weights; Clarabel only almost
    # solved it (to 5e-5).
    s = polynomial_2000
    block, cost, ub, kind, rhs, _, _ = s.programme(s.contacts.n_bricks, friction=True)
    r = banded_interior_point(block, cost, ub, rhs)
    assert r is not None and r.primal_residual <= 1e-8 and r.gap <= 1e-8
    assert cost @ r.x == pytest.approx(343461.33, rel=1e-7)
    assert np.all(r.x >= 0) and np.abs(block @ r.x - rhs).max() < 1e-6


def test_an_almost_solved_programme_decides_only_a_state_that_clearly_falls(monkeypatch, polynomial_2000):
    # The 200-course `polynomial` (2,000 bricks, falling), Clarabel alone: it only almost
    # solves its friction programme. Its least tension is then taken, without the dual simplex
    # (which took 102 s and found 343,461.33 brick weights), to 5e-5 of itself.
    import workbench.design.stability.lp as lp

    def no_simplex(*args, **kwargs):
        raise AssertionError("the dual simplex was asked")

    s = polynomial_2000
    monkeypatch.setattr(lp, "simplex", no_simplex)
    monkeypatch.setattr(lp, "banded_interior_point", lambda *args, **kwargs: None)
    r = s.solve_programme(s.contacts.n_bricks, friction=True)
    assert not r.stands and r.tension_w == pytest.approx(343461.33, rel=5e-5)
    # the same answer is refused where it would decide a state that stands, or only just falls
    block, cost, ub, kind, rhs, _, _ = s.programme(s.contacts.n_bricks, friction=True)
    with pytest.raises(AssertionError, match="the dual simplex was asked"):
        lp.interior_point(block, cost, ub, rhs, "test", almost=lambda x: False)


def test_an_almost_solved_banded_answer_is_taken_only_where_the_caller_says_it_decides(monkeypatch):
    # A stalled banded answer (within 5e-5, not solved) goes to Clarabel unless ``almost`` says
    # its accuracy decides the question.
    import workbench.design.stability.lp as lp
    from workbench.design.stability.banded_interior_point import InteriorPointResult

    c = generate_column(preset("parallel", layers=5))
    s = EquilibriumSystem(c, column_contacts(c), JointModel())
    block, cost, ub, kind, rhs, _, _ = s.programme(len(c), friction=True)
    marker = np.full(block.shape[1], 7.0)
    stalled = InteriorPointResult(marker, np.zeros(block.shape[0]), 40, 1e-9, 1e-9, 2e-5, solved=False)
    monkeypatch.setattr(lp, "banded_interior_point", lambda *args, **kwargs: stalled)
    assert lp.interior_point(block, cost, ub, rhs, "test", almost=lambda x: True) is marker
    exact = lp.interior_point(block, cost, ub, rhs, "test")  # Clarabel's, solved
    assert exact is not marker and cost @ exact == pytest.approx(cost @ simplex(block, cost, ub, rhs, "t"), rel=1e-6)
    assert lp.interior_point(block, cost, ub, rhs, "test", almost=lambda x: False) is not marker

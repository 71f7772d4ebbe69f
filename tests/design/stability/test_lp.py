"""The solvers: two independent ones reach the same least tension."""

import numpy as np
import pytest

from workbench.design import generate_column, preset
from workbench.design.stability import JointModel
from workbench.design.stability.contacts import column_contacts
from workbench.design.stability.lp import interior_point, simplex
from workbench.design.stability.programmes import EquilibriumSystem


@pytest.mark.parametrize("name, layers", [("parallel", 17), ("polynomial", 9), ("concave-decagon", 6)])
def test_two_solvers_reach_the_same_least_tension(name, layers):
    # Clarabel's interior point method (what the friction programmes use) against HiGHS's dual
    # simplex (an independent solver and algorithm) on the same programme.
    c = generate_column(preset(name, layers=layers))
    s = EquilibriumSystem(c, column_contacts(c), JointModel())
    block, cost, ub, kind, rhs, _, _ = s.programme(len(c), friction=True)
    interior = interior_point(block, cost, ub, rhs, name)
    vertex = simplex(block, cost, ub, rhs, name)
    assert cost @ interior == pytest.approx(cost @ vertex, rel=1e-6, abs=1e-7)
    for x in (interior, vertex):  # both are solutions: every brick balances
        assert np.abs(block @ x - rhs).max() < 1e-6


def test_an_almost_solved_programme_decides_only_a_state_that_clearly_falls(monkeypatch):
    # The 200-course `polynomial` (2,000 bricks, falling): Clarabel only almost solves its
    # friction programme. Its least tension is then taken, without the dual simplex (which
    # took 102 s and found 343,461.33 brick weights), to 5e-5 of itself.
    import workbench.design.stability.lp as lp

    def no_simplex(*args, **kwargs):
        raise AssertionError("the dual simplex was asked")

    c = generate_column(preset("polynomial", layers=200))
    s = EquilibriumSystem(c, column_contacts(c), JointModel())
    monkeypatch.setattr(lp, "simplex", no_simplex)
    r = s.solve_programme(len(c), friction=True)
    assert not r.stands and r.tension_w == pytest.approx(343461.33, rel=5e-5)
    # the same answer is refused where it would decide a state that stands, or only just falls
    block, cost, ub, kind, rhs, _, _ = s.programme(len(c), friction=True)
    with pytest.raises(AssertionError, match="the dual simplex was asked"):
        lp.interior_point(block, cost, ub, rhs, "test", almost=lambda x: False)

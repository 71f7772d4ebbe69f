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

"""Full 17-layer builds: slow (minutes each); run with ``pytest -m slow``."""

import pytest

from workbench.design import generate_column, preset
from workbench.sim.run import simulate


@pytest.mark.slow
@pytest.mark.parametrize("name", ["square", "triangle"])
def test_full_build_meets_the_accuracy_targets(name):
    column = generate_column(preset(name, layers=17))
    result = simulate(column, seed=0, progress=False)
    s = result.summary
    assert s["success_rate"] == 1.0, s["reasons"]
    m = s["metrics"]
    assert m["position_error_m"]["median"] < 1e-3 and m["position_error_m"]["max"] < 3e-3
    assert m["yaw_error_deg"]["median"] < 0.1 and m["yaw_error_deg"]["max"] < 0.5
    assert m["trajectory_time_s"]["median"] < 3.0
    # as placed, no brick sits more than 1 mm low (the stack does not sink)
    assert min(r.position_error_z_m for r in result.records) > -1e-3
    assert m["drift_m"]["max"] < 1e-3
    assert not any(e.startswith("column disturbed") for e in s["events"])
    assert result.preflight.ok

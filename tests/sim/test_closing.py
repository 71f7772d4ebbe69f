"""When the fingers set off to close on the brick at the pick (``sim.task``, ``sim.cell``)."""

from workbench.sim.cell import closing_lead_s
from workbench.sim.task import closing_step


def test_fingers_touch_the_brick_the_settle_hold_after_the_arm_stops():
    # the RG2's 6 mm at 63.5 mm/s: 94.5 ms; they set off 64.5 ms before the descent ends
    assert abs(closing_lead_s(0.0945, 0.03) - 0.0645) < 1e-12
    # fingers quicker than the settle close once the arm is still
    assert closing_lead_s(0.02, 0.03) == 0.0


def test_closing_step_counts_back_from_the_last_set_point():
    dt = 1 / 240
    # 101 set-points: the last reached after 100 steps; 15 steps (62.5 ms) before it
    assert closing_step(101, 0.0625, dt) == 85
    assert closing_step(101, 0.0, dt) == 100  # at the last set-point: after the motion
    assert closing_step(5, 1.0, dt) == 1  # a motion shorter than the lead: from its first step

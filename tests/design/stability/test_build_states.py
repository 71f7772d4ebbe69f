"""The build-state sweep: against every state solved afresh, and how its states are proven."""

import pytest

from workbench.design import generate_column, preset
from workbench.design.stability import AnalysisCancelled, JointModel, StabilityAnalysis
from workbench.design.stability.build_states import sweep_build_states
from workbench.design.stability.contacts import column_contacts
from workbench.design.stability.programmes import EquilibriumSystem


@pytest.mark.parametrize("name, layers", [("parallel", 6), ("polynomial", 8), ("square", 6), ("concave-decagon", 5),
                                          ("triangle", 28)])
def test_sweep_agrees_with_solving_every_state_afresh(name, layers):
    c = generate_column(preset(name, layers=layers))
    s = EquilibriumSystem(c, column_contacts(c), JointModel())
    sweep = sweep_build_states(s)
    failing = sweep.failing
    # Every state up to the first failing one is proven, by its load paths or a programme.
    assert sweep.by_load_paths + sweep.by_programme == (failing.n_bricks if failing else len(c))
    fresh = next((k for k in range(1, len(c) + 1) if not s.solve_state(k).stands), None)
    assert (failing.n_bricks if failing else None) == fresh
    if failing is not None:  # the warm-started programme reaches the same optimum as a fresh one
        exact = s.solve_state(fresh, least_tension=True)
        assert failing.least_tension and failing.tension_w == pytest.approx(exact.tension_w, rel=1e-6)


def test_sweep_of_a_standing_column_is_proven_by_its_load_paths():
    r = StabilityAnalysis(generate_column(preset("square", layers=17))).report(load_factor=False)
    assert r.buildable and r.states_checked == r.states_by_load_paths == 136
    assert r.summary()["states_by_load_paths"] == 136


def test_a_sweep_stops_between_states_when_cancelled():
    c = generate_column(preset("parallel", layers=6))
    s = EquilibriumSystem(c, column_contacts(c), JointModel())
    asked = []
    with pytest.raises(AnalysisCancelled):
        sweep_build_states(s, cancelled=lambda: asked.append(1) or len(asked) > 5)
    assert len(asked) == 6  # once per state, up to the sixth


def _turned_star_sweep(monkeypatch, **changes):
    """A 5-point star turned 8 degrees a course, 40 courses: its vertical-force carrying fails 10
    to 25 courses down, one or two states after every restart from a state's programme. Its
    system, its sweep (``changes``: constants of the sweep changed) and the states its
    programmes decided, with whether by friction."""
    import workbench.design.stability.build_states as bs

    for name, value in changes.items():
        monkeypatch.setattr(bs, name, value)
    c = generate_column(preset("concave-decagon", layers=40, phi_deg=8.0))
    s = EquilibriumSystem(c, column_contacts(c), JointModel())
    calls = []
    decide = bs._by_interior_point

    def spy(system, k, with_friction, *args):
        calls.append((k, with_friction))
        return decide(system, k, with_friction, *args)

    monkeypatch.setattr(bs, "_by_interior_point", spy)
    sweep = sweep_build_states(s)
    assert sweep.failing is None and sweep.by_load_paths + sweep.by_programme == len(c)
    return s, sweep, calls


def test_a_vertical_certificate_that_does_not_carry_hands_over_to_friction(monkeypatch):
    from workbench.design.stability import build_states as bs

    s, sweep, calls = _turned_star_sweep(monkeypatch)
    # where the vertical forces' carrying first fails deep down, friction carries on from that
    # state's own friction programme, and from each state its carrying leaves after (before:
    # every state from the 172nd on by its programme, 198 in all)
    assert calls and calls[0][0] >= bs.HANDOVER_FROM_BRICKS and all(f for _, f in calls)
    assert len(calls) <= 8 and sweep.by_programme <= 10
    for k in (calls[0][0] + 1, s.contacts.n_bricks):  # carried with friction: they stand, as fresh solves say
        assert s.solve_state(k).stands


def test_a_vertical_certificate_restarted_that_does_not_carry_hands_over_to_friction(monkeypatch):
    from workbench.design.stability import build_states as bs

    # without the handover under 300 bricks: restarted once with vertical forces from the first
    # state its programme decides, failing again within a few states, it goes on with friction
    _, sweep, calls = _turned_star_sweep(monkeypatch, HANDOVER_FROM_BRICKS=10**9)
    assert calls[0] == (bs.INTERIOR_FROM_BRICKS, False)
    assert calls[1][0] - calls[0][0] <= bs.VERTICAL_RESTART_STATES and all(f for _, f in calls[1:])
    assert len(calls) <= 8 and sweep.by_programme < 150


def test_a_tall_column_that_falls_early_solves_only_the_programmes_of_the_states_it_reaches():
    # The triangle falls at state 163 whatever its height; its friction continuation, started
    # near there, takes its reference from the first 1,000 bricks, not the column's 1,800
    c = generate_column(preset("triangle", layers=300))
    analysis = StabilityAnalysis(c, JointModel())
    sweep, s = analysis.build_states(), analysis._system
    assert analysis.column_verdict().proof.startswith("the top")
    assert "friction_solution" not in s.__dict__ and "friction_reference" not in s.__dict__
    fresh = EquilibriumSystem(c, column_contacts(c), JointModel())
    k = sweep.failing.n_bricks
    assert not fresh.solve_state(k).stands and fresh.solve_state(k - 1).stands


def test_a_friction_reference_of_the_first_states_grows_as_the_states_reach_it(monkeypatch):
    asked = []
    reference_of = EquilibriumSystem.friction_reference_of

    def spy(self, n_bricks):
        out = reference_of(self, n_bricks)
        asked.append((n_bricks, out[1]))
        return out

    monkeypatch.setattr(EquilibriumSystem, "friction_reference_of", spy)
    # the 8-degree star hands over to friction at its first deep failure (over 100 bricks): its
    # reference from twice as many bricks, then four times, then the whole column's 400
    s, sweep, calls = _turned_star_sweep(monkeypatch, REFERENCE_FROM_BRICKS=10, REFERENCE_GROWTH=2)
    first = calls[0][0]
    assert asked[0] == (2 * first, 2 * first)
    assert [held for _, held in asked] == sorted(set(held for _, held in asked)) and asked[-1][1] == len(s.column)
    assert all(b == 2 * a for (_, a), (b, _) in zip(asked, asked[1:]))
    for k in (2 * first + 1, len(s.column)):  # carried on with the grown reference: they stand, as fresh solves say
        assert s.solve_state(k).stands

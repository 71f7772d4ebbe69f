"""program.script from records alone (no simulator): the motions cut at their keyframes, the
hand's calls where it opened or closed, the timing, and a failed attempt's short motion."""

import numpy as np

from workbench.io.urscript import SERVO_RATE_HZ, parse_urscript, urscript_program

DT = 1.0 / 240.0


def _segment(brick, attempt, name, t0, qs, width):
    return [(brick, attempt, name, t0 + i * DT, np.asarray(q, float), width) for i, q in enumerate(qs)], \
        t0 + len(qs) * DT


def _line(a, b, n):
    return [np.full(6, a + (b - a) * k / (n - 1)) for k in range(n)]


def test_a_program_from_records_cuts_motions_at_keyframes_and_calls_the_hand():
    # a toy arm whose TCP x is its first joint angle: keyframes are points on that line
    rows, t = [], 0.0
    for part, (name, qs, width) in enumerate([
        ("wait", [np.zeros(6)] * 48, 0.11),
        ("pick", _line(0.0, 1.0, 60) + _line(1.0, 0.8, 30), 0.062),  # to align (1.0), down to grasp (0.8)
        ("grasp", [np.full(6, 0.8)] * 30, 0.0),
        ("carry", _line(0.8, 1.0, 20) + _line(1.0, 2.0, 60) + _line(2.0, 1.9, 20), 0.0),  # lift, above, place
        ("release", [np.full(6, 1.9)] * 20, 0.062),
        ("retreat", _line(1.9, 2.0, 20) + _line(2.0, 0.0, 60), 0.062),  # retreat, then the ready pose
    ]):
        seg, t = _segment(7, 1, name, t, qs, width)
        rows += seg
    # a failed second attempt: its pick cut short after one set-point
    seg, t = _segment(8, 1, "pick", t, [np.zeros(6)], 0.062)
    rows += seg
    keys = {7: {name: np.array([x, 0.0, 0.0]) for name, x in
                (("align", 1.0), ("grasp", 0.8), ("lift", 1.0), ("above", 2.0), ("place", 1.9), ("retreat", 2.0))},
            8: {name: np.array([5.0, 0.0, 0.0]) for name in ("align", "grasp")}}
    base = np.eye(4)
    base[:3, 3] = (0.1, 0.2, 0.3)
    text = urscript_program(rows, keys, base, np.eye(4), lambda q: np.array([q[0], 0.0, 0.0]), 40.0)
    program = parse_urscript(text)
    assert np.allclose(program["base2world"], [0.1, 0.2, 0.3, 0, 0, 0, 1])
    servo = [(b, k, q, dt) for b, k, kind, q, dt in program["steps"] if kind == "servoj"]
    labels = list(dict.fromkeys(k for b, k, *_ in servo if b == 7))
    assert labels == ["align", "grasp", "lift", "above", "place", "retreat"]
    # each keyframe's motion ends at its keyframe (the cut is where the TCP passes nearest)
    for name, x in (("align", 1.0), ("grasp", 0.8), ("above", 2.0), ("place", 1.9)):
        assert abs([q for b, k, q, _ in servo if b == 7 and k == name][-1][0] - x) < 0.02
    # the controller's 8 ms from a 240 Hz log: every other set-point, never further apart
    steps = np.array([dt for *_, dt in servo])
    assert np.all(steps > 0) and np.all(steps <= 1.0 / SERVO_RATE_HZ + DT + 1e-9)
    assert np.mean(np.isclose(steps, 2 * DT, rtol=0, atol=1e-6)) > 0.9
    grips = [k for b, k, kind, *_ in program["steps"] if kind == "grip"]
    assert grips == ["110.0", "62.0", "0.0", "62.0"]  # open, to the brick, squeeze, release
    total = sum(dt for *_, kind, _, dt in program["steps"] if kind in ("servoj", "sleep"))
    assert abs(total - (rows[-1][3] - rows[0][3])) < 0.02
    assert "# brick 7: waiting for the brick on the belt" in text and "# brick 7: back to the ready pose" in text
    assert "# brick 8 align" in text  # the failed attempt's one set-point, labelled, no error


def test_a_hand_that_closes_while_the_arm_moves_grips_in_a_thread_started_at_that_set_point():
    pick, t = _segment(3, 1, "pick", 0.0, _line(0.0, 1.0, 40) + _line(1.0, 0.8, 40), 0.062)
    pick = [r if i < 64 else (*r[:5], 0.0) for i, r in enumerate(pick)]  # the fingers set off 16 steps early
    grasp, t = _segment(3, 1, "grasp", t, [np.full(6, 0.8)] * 12, 0.0)
    carry, t = _segment(3, 1, "carry", t, _line(0.8, 1.0, 20), 0.0)
    keys = {3: {"align": np.array([1.0, 0, 0]), "grasp": np.array([0.8, 0, 0]), "lift": np.array([1.0, 0, 0])}}
    text = urscript_program(pick + grasp + carry, keys, np.eye(4), np.eye(4), lambda q: np.array([q[0], 0, 0]), 40.0)
    lines = [s.strip() for s in text.splitlines()]
    start, join = lines.index("gripping = run grip_while_moving()"), lines.index("join gripping")
    assert lines[start - 1] == "grip_width_mm = 0.0" and start < join
    # the thread starts among the grasp motion's set-points, at the one where the hand set off,
    # and is joined before the grasp hold: the motion goes on while the fingers close
    assert lines.index("# brick 3 grasp") < start and lines[start + 1].startswith("servoj(")
    assert lines.index("# brick 3: closing the hand") == join + 1
    program = parse_urscript(text)
    steps = program["steps"]
    grip = next(i for i, s in enumerate(steps) if s[2] == "grip" and s[1] == "0.0")
    before = [s for s in steps[:grip] if s[2] == "servoj"]
    assert abs(sum(dt for *_, dt in before) - pick[64][3]) < 2 * DT  # at the simulated time
    assert np.allclose(before[-1][3], pick[63][4], atol=1e-9) or np.allclose(before[-1][3], pick[64][4], atol=1e-9)
    # the thread's own call is not a step, only its start
    assert [s[1] for s in steps if s[2] == "grip"] == ["62.0", "0.0"]
    total = sum(dt for *_, kind, _, dt in steps if kind in ("servoj", "sleep"))
    assert abs(total - (carry[-1][3] - pick[0][3])) < 0.02

"""``program.script``: the build as URScript, the program a Universal Robots controller runs
(Universal Robots' "The URScript Programming Language" manual, CB series).

What it holds, top to bottom:

- a header: ``# base2world x y z qx qy qz qw``, the controller's base frame (the DH base,
  in which its poses are written) in the world frame (metres, quaternion scalar-last), and the
  tool centre point;
- ``def build_column():`` with ``set_tcp(p[...])`` (the TCP the planner used, in the flange
  frame), the gripper's function, a ``movej`` to the first set-point (at URScript's default
  joint speed and acceleration, within the arm's limits) and then, per brick and attempt,
  before each keyframe's motion a comment ``# brick <id> <keyframe>`` (the keyframe names of
  ``waypoints.csv``), the motion as timed joint set-points ``servoj(q, t=...)`` (the planner's,
  timed within the joint limits; 125 Hz, the CB controller's rate), the gripper's calls where
  the simulation opened or closed the hand (where it set off while the arm moved, as it closes
  during the last of the pick's descent, the call runs in a URScript ``thread`` started at that
  set-point and joined before the next segment), and ``sleep`` where the arm held still;
- the call ``build_column()``.

The gripper: the program calls ``rg2_grip(width_mm, force_n)``, defined at the top. Its body
calls ``RG2(target_width, target_force, payload, set_payload, depth_compensation, slave)``,
the function the OnRobot RG2 URCap installs on the controller (check its signature against
the URCap version installed); another gripper's driver goes in that one place.

Pure text from the run's records: the trajectory log's rows, the keyframes, the base and the
TCP. :func:`parse_urscript` reads a program back (the tests check it against the simulation).
"""

from __future__ import annotations

import re

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ["SERVO_RATE_HZ", "urscript_program", "parse_urscript", "KEYFRAMES_OF_SEGMENT"]

#: The CB controller's servo rate: ``servoj`` set-points every 8 ms.
SERVO_RATE_HZ = 125.0
#: The keyframes each moving segment of the cycle passes, in order: the motion before the
#: first is commented with it, and so on (the last of ``retreat`` is the ready pose).
KEYFRAMES_OF_SEGMENT = {"pick": ("align", "grasp"), "carry": ("lift", "above", "place"),
                        "retreat": ("retreat", None), "recover": (None,)}
#: The comments of what is not a keyframe's motion.
_HOLDS = {"wait": "waiting for the brick on the belt", "settle": "holding still", "grasp": "closing the hand",
          "release": "opening the hand", "retreat": "back to the ready pose", "recover": "backing off after a fault",
          "protective_stop": "protective stop"}
#: servoj's smoothing: look ahead 0.1 s, gain 300 (URScript's defaults).
SERVOJ_TAIL = "lookahead_time=0.1, gain=300"


def _vector(values, digits: int = 6) -> str:
    return "[" + ", ".join(f"{float(v):.{digits}f}" for v in values) + "]"


def _split_by_keyframes(rows, tcp_xyz, keys: dict, names) -> list[tuple[str | None, list]]:
    """The rows of one moving segment cut where the TCP comes nearest each keyframe but the
    last (in order): [(keyframe name, rows)]."""
    out, start = [], 0
    for name, nxt in zip(names, names[1:]):
        point = keys.get(name)
        if point is None or start >= len(rows):  # a failed attempt's plan, or a motion cut short
            break
        gaps = np.linalg.norm(tcp_xyz[start:] - point, axis=1)
        end = start + int(np.argmin(gaps)) + 1
        out.append((name, rows[start:end]))
        start = end
    out.append((names[len(out)], rows[start:]))
    return out


def urscript_program(rows, keyframes: dict, base2world, tcp_from_flange, tcp_of, gripper_force_n: float,
                     arm_name: str = "ur5", hold_s: float = 0.05) -> str:
    """The program of a build.

    rows: the trajectory log's rows ``(brick_id, attempt, segment, t_s, q (6,), gripper_width_m)``
    at every physics step; keyframes: ``{brick_id: {keyframe: (3,) world metres}}`` of the
    placed bricks; base2world: (4, 4) the controller's base frame in the world; tcp_from_flange:
    (4, 4) the TCP in the flange frame; tcp_of(q): (3,) world position of the TCP at joint
    angles q (to cut the motions at their keyframes); gripper_force_n: the squeeze; hold_s: a
    stretch of set-points that do not move for longer than this becomes a ``sleep``.
    """
    base2world = np.asarray(base2world, dtype=float)
    xyz = base2world[:3, 3]
    quat = Rotation.from_matrix(base2world[:3, :3]).as_quat()  # scalar-last
    tcp_vec = Rotation.from_matrix(np.asarray(tcp_from_flange)[:3, :3]).as_rotvec()
    tcp = (*np.asarray(tcp_from_flange)[:3, 3], *tcp_vec)
    lines = [
        f"# program.script: the column's build for a {arm_name.upper()} (URScript, Universal Robots CB series)",
        "# written by the spiral brick column workbench from the simulated build; joint angles in rad, t in s",
        f"# base2world {' '.join(f'{v:.6f}' for v in (*xyz, *quat))}",
        f"# tcp (flange frame) x y z rx ry rz: {' '.join(f'{v:.6f}' for v in tcp)}",
        "def build_column():",
        f"  set_tcp(p{_vector(tcp)})",
        "  # the gripper: the OnRobot RG2 URCap's RG2(target_width mm, target_force N, payload kg, set_payload,",
        "  # depth_compensation, slave); it returns when the fingers have stopped",
        "  def rg2_grip(width_mm, force_n):",
        "    RG2(width_mm, force_n, 0.0, False, False, False)",
        "  end",
        "  # the hand closing while the arm moves on (as simulated): the same call in a thread, which",
        "  # takes no arguments, so the width and force are set just before it runs",
        "  global grip_width_mm = 0.0",
        f"  global grip_force_n = {gripper_force_n:.0f}",
        "  thread grip_while_moving():",
        "    rg2_grip(grip_width_mm, grip_force_n)",
        "    return False",
        "  end",
    ]
    if not rows:
        return "\n".join([*lines, "end", "build_column()", ""])
    lines.append(f"  movej({_vector(rows[0][4])}, a=1.4, v=1.05)  # to the start, at URScript's default speed")
    period = 1.0 / SERVO_RATE_HZ
    width = float(rows[0][5])
    lines.append(f"  rg2_grip({1e3 * width:.1f}, {gripper_force_n:.0f})")
    # group the rows by (brick, attempt, segment), in order
    groups, key = [], None
    for row in rows:
        k = row[:3]
        if k != key:
            groups.append((k, []))
            key = k
        groups[-1][1].append(row)
    last_t = float(rows[0][3])
    moving_grip = False  # a grip runs in its thread, to be joined before the next segment
    for (brick_id, attempt, segment), seg_rows in groups:
        if moving_grip:
            lines.append("  join gripping")
            moving_grip = False
        if float(seg_rows[0][5]) != width:  # the hand opened or closed at this segment's start
            width = float(seg_rows[0][5])
            lines.append(f"  rg2_grip({1e3 * width:.1f}, {gripper_force_n:.0f})")
        names = KEYFRAMES_OF_SEGMENT.get(segment)
        keys = keyframes.get(int(brick_id), {})
        if names is None:  # wait, settle, grasp, release: holding still (or the fingers alone)
            parts = [(None, seg_rows)]
        else:
            tcp_xyz = np.array([tcp_of(r[4]) for r in seg_rows])
            parts = _split_by_keyframes(seg_rows, tcp_xyz, keys, names)
        again = f" (attempt {attempt})" if attempt > 1 else ""
        for name, part in parts:
            if name is not None:  # the motion to a keyframe of waypoints.csv
                lines.append(f"  # brick {brick_id} {name}{again}")
            else:  # holding still, the hand working, or back to the ready pose
                lines.append(f"  # brick {brick_id}: {_HOLDS.get(segment, segment)}{again}")
            # the hand set off while the arm moved (the pick's last stretch): each change in a thread
            while (change := next((i for i, r in enumerate(part) if float(r[5]) != width), None)) is not None:
                last_t = _motion(lines, part[:change], last_t, period, hold_s) if change else last_t
                width = float(part[change][5])
                if moving_grip:
                    lines.append("  join gripping")
                lines += [f"  grip_width_mm = {1e3 * width:.1f}", "  gripping = run grip_while_moving()"]
                part, moving_grip = part[change:], True
            last_t = _motion(lines, part, last_t, period, hold_s)
    if moving_grip:
        lines.append("  join gripping")
    return "\n".join([*lines, "end", "build_column()", ""])


def _motion(lines: list, rows, last_t: float, period: float, hold_s: float) -> float:
    """servoj set-points of ``rows`` at about ``period`` apart (each with its own time step), a
    long stretch without motion as one ``sleep``; returns the time of the last one written."""
    i = 0
    while i < len(rows):
        t, q = float(rows[i][3]), np.asarray(rows[i][4], dtype=float)
        j = i
        while j + 1 < len(rows) and np.array_equal(np.asarray(rows[j + 1][4], dtype=float), q):
            j += 1
        still_s = float(rows[j][3]) - t
        if still_s > hold_s:
            if t - last_t > 1e-9:
                lines.append(f"  servoj({_vector(q)}, t={t - last_t:.6f}, {SERVOJ_TAIL})")
            lines.append(f"  sleep({still_s:.6f})")
            last_t = float(rows[j][3])
            i = j + 1
            continue
        if t - last_t >= period - 1e-9 or i == len(rows) - 1:
            lines.append(f"  servoj({_vector(q)}, t={t - last_t:.6f}, {SERVOJ_TAIL})")
            last_t = t
        i += 1
    return last_t


_SERVOJ = re.compile(r"servoj\(\[([^\]]*)\],\s*t=([0-9.eE+-]+)")
_SLEEP = re.compile(r"sleep\(([0-9.eE+-]+)\)")
_COMMENT = re.compile(r"#\s*brick\s+(\d+)\s+(\w+)")
_GRIP = re.compile(r"rg2_grip\(([0-9.]+),")
_GRIP_WIDTH = re.compile(r"grip_width_mm = ([0-9.]+)$")


def parse_urscript(text: str) -> dict:
    """A program read back: ``base2world`` (7,) of its header, ``tcp`` (6,) of ``set_tcp``,
    ``steps``: [(brick id, label, kind, q (6,) or None, seconds)] in program order, kind
    ``servoj``, ``sleep`` or ``grip`` (q None; seconds 0; the width in mm as label; a grip run
    in its thread while the arm moves is one too, where its thread starts)."""
    out = {"base2world": None, "tcp": None, "steps": []}
    brick, label, moving_width = None, None, None
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("# base2world"):
            out["base2world"] = np.array([float(v) for v in s.split()[2:]])
        elif s.startswith("set_tcp(p["):
            out["tcp"] = np.array([float(v) for v in s[len("set_tcp(p["):s.index("]")].split(",")])
        elif (m := _COMMENT.match(s)) is not None:
            brick, label = int(m.group(1)), m.group(2)
        elif (m := _SERVOJ.search(s)) is not None:
            out["steps"].append((brick, label, "servoj", np.array([float(v) for v in m.group(1).split(",")]),
                                 float(m.group(2))))
        elif (m := _SLEEP.search(s)) is not None:
            out["steps"].append((brick, label, "sleep", None, float(m.group(1))))
        elif (m := _GRIP.match(s)) is not None:
            out["steps"].append((brick, m.group(1), "grip", None, 0.0))
        elif (m := _GRIP_WIDTH.match(s)) is not None:
            moving_width = m.group(1)
        elif s.startswith("gripping = run grip_while_moving()"):
            out["steps"].append((brick, moving_width, "grip", None, 0.0))
    return out

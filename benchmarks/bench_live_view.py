"""Live view cost: the same simulated build with and without the live meshcat view.

Prints wall time of both runs, the ratio (target: under 2x), how much of the live run the view
itself took, and the recording's size. Same design, seed and settings in both runs.

    python benchmarks/bench_live_view.py [--preset square] [--bricks 6]
"""

from __future__ import annotations

import argparse
import tempfile
import time

from workbench.design import PRESETS, preset
from workbench.notebook import simulate_live


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="square", choices=sorted(PRESETS))
    ap.add_argument("--bricks", type=int, default=6)
    args = ap.parse_args(argv)
    design = preset(args.preset, layers=2)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        plain = simulate_live(design, out_dir=f"{tmp}/plain", live=False, max_bricks=args.bricks)
        t_plain = time.perf_counter() - t0
        t0 = time.perf_counter()
        live = simulate_live(design, out_dir=f"{tmp}/live", live=True, max_bricks=args.bricks)
        t_live = time.perf_counter() - t0
    s = live.result.summary
    print(f"{args.preset}, {args.bricks} bricks: simulated {s['sim_time_s']:.1f} s")
    print(f"  without view  {t_plain:6.1f} s wall   real-time factor {plain.result.summary['real_time_factor']:.1f}x")
    print(f"  live view     {t_live:6.1f} s wall   real-time factor {s['real_time_factor']:.1f}x")
    print(f"  slowdown      {t_live / t_plain:6.2f}x (target < 2x); view sends {live.view.live_sends}, "
          f"{live.view.send_time_s:.2f} s; recording {len(live.view.frames)} frames")


if __name__ == "__main__":
    main()

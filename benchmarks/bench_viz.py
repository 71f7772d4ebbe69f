"""Designer preview benchmark: slider change to meshcat scene updated.

For every preset at 17 layers and at 60 (the sliders' tallest, analysed completely in the
background while the sliders move: issue 26), and for a 10,000-brick column, moves the phi
slider of a :class:`DesignerPanel` wired to a real loopback meshcat server and prints medians of
(a) geometry + send: generate the column, build the merged mesh, send it (what the view waits for),
(b) the panel's whole refresh, which also runs the design checks and updates the summary.
Targets (issue 3): (a) under 100 ms for the presets, under 1 s for 10,000 bricks.

    python benchmarks/bench_viz.py [--repeat N]
"""

from __future__ import annotations

import argparse
import statistics
import time

from workbench.design import PRESETS, generate_column, preset
from workbench.viz.panel import DesignerPanel
from workbench.viz.scene import ColumnScene
from workbench.viz.server import MeshcatServer


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=10)
    args = ap.parse_args(argv)
    cases = [(name, PRESETS[name]) for name in PRESETS]
    cases += [(f"{name}, 60 courses", preset(name, layers=60)) for name in PRESETS]
    cases.append(("square B=5, 500 layers", preset("square", bricks_per_side=5, layers=500)))
    with MeshcatServer() as server:
        scene = ColumnScene(server.visualizer()).setup()
        print(f"{'design':<26} {'bricks':>7} {'geometry+send':>14} {'panel refresh':>14}")
        for label, design in cases:
            panel = DesignerPanel(scene, design)
            send, refresh = [], []
            for i in range(args.repeat):
                phi = design.phi_deg + 0.5 * (i + 1)
                t0 = time.perf_counter()
                scene.show_column(generate_column(design.replace(phi_deg=phi)))
                send.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                panel.controls["phi_deg"].value = phi + 0.25
                refresh.append(time.perf_counter() - t0)
            n = len(panel.column)
            print(f"{label:<26} {n:>7} {1e3 * statistics.median(send):>11.1f} ms {1e3 * statistics.median(refresh):>11.1f} ms")


if __name__ == "__main__":
    main()

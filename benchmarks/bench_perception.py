"""Benchmark: brick pose from a depth image, ours against an Open3D baseline, same images.

For each resolution (640x480 at the paper's fx = 618.62 px, 320x240 at half) and each noise
level, random brick poses are rendered analytically (exact ray/box intersection, camera 0.5 to
0.7 m above the belt looking straight down), noise is applied, and both estimators run on the
same depth image:

- ``ours``: :func:`workbench.perception.estimate_brick_pose` (MLESAC, rotating calipers);
- ``ours-outline``: the same with ``refine="outline"`` (a least-squares fit of the sides to the
  outermost pixels instead of the depth-profile fit: faster, less accurate);
- ``open3d``: the same raised-region filter and back-projection, then Open3D
  ``segment_plane`` (RANSAC, threshold max(1 mm, 2.5 sigma) given the true sigma, 1000
  iterations) and ``get_minimal_oriented_bounding_box`` of the plane inliers; centre = box
  centre moved down half a brick height along the plane normal, yaw = the longest box axis.

Prints position error (3-D, mm) and yaw error (deg) as median / p95 / max and wall time per
brick (ms) as median / p99 (and the CPU-time median), failures (a refused image counts as a
failure, never as an error), the median of each of our stages, and a check of the issue's
targets. ``--quick`` runs 20 poses for a smoke test.

Run with ``nice`` on a shared machine; the load average is printed because time depends on it.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

# Open3D's OpenMP workers otherwise spin after each call and steal the next call's CPU.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from workbench.perception import PerceptionError, estimate_brick_pose  # noqa: E402
from workbench.design.geometry import wrap_half_turn_deg  # noqa: E402
from workbench.perception.camera import pixel_rays_cam  # noqa: E402
from workbench.perception.filters import raised_component  # noqa: E402
from workbench.perception.synthetic import DepthNoise, apply_noise, random_brick_scene  # noqa: E402

NOISE_LEVELS = {
    "1mm+1%drop": DepthNoise(sigma_m=0.001, dropout_fraction=0.01),
    "3mm+5%drop+flying": DepthNoise(sigma_m=0.003, dropout_fraction=0.05, flying_fraction=0.5),
    "5mm+10%drop+flying+1mm-quant": DepthNoise(sigma_m=0.005, dropout_fraction=0.10,
                                                quantisation_m=0.001, flying_fraction=0.5),
}
RESOLUTIONS = ((640, 480), (320, 240))


def open3d_baseline(depth_m, K, cam2world, brick_dims_m, sigma_m, seed=0):
    """Open3D plane segmentation + minimal oriented bounding box on the raised region.

    Returns ``(position_m (3,), yaw_deg, None)`` (no stage times); raises PerceptionError like
    ours when the filter finds nothing.
    """
    import open3d as o3d

    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    region = raised_component(depth_m, K, cam2world, brick_dims_m)
    R, o = cam2world[:3, :3], cam2world[:3, 3]
    points = o + (pixel_rays_cam(region.rows, region.cols, K) @ R.T) * region.depth_m[:, None]
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    o3d.utility.random.seed(int(seed))
    plane, idx = pcd.segment_plane(distance_threshold=max(0.001, 2.5 * sigma_m), ransac_n=3,
                                   num_iterations=1000)
    if len(idx) < 10:
        raise PerceptionError("open3d: too few plane inliers")
    obb = pcd.select_by_index(idx).get_minimal_oriented_bounding_box()
    n = np.asarray(plane[:3], dtype=float)
    n /= np.linalg.norm(n)
    if n[2] < 0:
        n = -n
    axes = np.asarray(obb.R)
    axis = axes[:, int(np.argmax(np.asarray(obb.extent)))]
    yaw = float(wrap_half_turn_deg(np.degrees(np.arctan2(axis[1], axis[0]))))
    return np.asarray(obb.center) - 0.5 * brick_dims_m[2] * n, yaw, None


def ours(depth_m, K, cam2world, brick_dims_m, sigma_m, seed=0):
    """Returns ``(position_m, yaw_deg, stage times)``, the times a StageTimes."""
    est = estimate_brick_pose(depth_m, K, cam2world, brick_dims_m, seed=seed)
    return est.position_m, est.yaw_deg, est.times


def ours_outline(depth_m, K, cam2world, brick_dims_m, sigma_m, seed=0):
    est = estimate_brick_pose(depth_m, K, cam2world, brick_dims_m, refine="outline", seed=seed)
    return est.position_m, est.yaw_deg, est.times


ESTIMATORS = {"ours": ours, "ours-outline": ours_outline, "open3d": open3d_baseline}
STAGES = ("filter_s", "backproject_s", "plane_fit_s", "rectangle_s", "total_s")


def run(n_poses: int, seed: int):
    """Every estimator on every (resolution, noise level, pose) image; one row per combination."""
    results = {}
    for width, height in RESOLUTIONS:
        for i in range(n_poses):
            # one image at a time: 200 poses x 3 levels of 640x480 float64 would hold 1.5 GB
            s = random_brick_scene(seed + i, width, height)
            for level, noise in NOISE_LEVELS.items():
                depth = apply_noise(s.depth_m, noise, seed + 7919 * (i + 1))
                for name, fn in ESTIMATORS.items():
                    rec = results.setdefault((f"{width}x{height}", level, name),
                                             dict(pos=[], yaw=[], t=[], cpu=[], stages=[], fails=0))
                    if i == 0:  # warm-up (imports, caches), not measured
                        try:
                            fn(depth, s.K, s.cam2world, s.brick_dims_m, noise.sigma_m)
                        except PerceptionError:
                            pass
                    t, c = time.perf_counter(), time.process_time()
                    try:
                        p, y, stages = fn(depth, s.K, s.cam2world, s.brick_dims_m, noise.sigma_m,
                                          seed=i)
                    except PerceptionError:
                        rec["fails"] += 1
                        continue
                    finally:
                        rec["t"].append(time.perf_counter() - t)
                        rec["cpu"].append(time.process_time() - c)
                    rec["pos"].append(np.linalg.norm(p - s.position_m))
                    rec["yaw"].append(abs(float(wrap_half_turn_deg(y - s.yaw_deg))))
                    if stages is not None:
                        rec["stages"].append([getattr(stages, f) for f in STAGES])
    return [dict(res=res, noise=level, method=name, n=n_poses, fails=r["fails"],
                 pos_mm=np.array(r["pos"]) * 1e3, yaw_deg=np.array(r["yaw"]),
                 t_ms=np.array(r["t"]) * 1e3, cpu_ms=np.array(r["cpu"]) * 1e3,
                 stages_ms=np.array(r["stages"]).reshape(-1, len(STAGES)) * 1e3)
            for (res, level, name), r in results.items()]


def _stats(a, qs):
    return [float(np.percentile(a, q)) if len(a) else float("nan") for q in qs]


def print_table(rows, file=sys.stdout):
    head = ("| resolution | noise | method | fails | pos med | pos p95 | pos max | yaw med | yaw p95 "
            "| yaw max | t med | t p99 | cpu med |")
    print(head, file=file)
    print("|---" * (head.count("|") - 1) + "|", file=file)
    for r in rows:
        pm, p95, pmax = _stats(r["pos_mm"], (50, 95, 100))
        ym, y95, ymax = _stats(r["yaw_deg"], (50, 95, 100))
        tm, t99 = _stats(r["t_ms"], (50, 99))
        (cm,) = _stats(r["cpu_ms"], (50,))
        print(f"| {r['res']} | {r['noise']} | {r['method']} | {r['fails']}/{r['n']} | {pm:.3f} | "
              f"{p95:.3f} | {pmax:.3f} | {ym:.3f} | {y95:.3f} | {ymax:.3f} | {tm:.2f} | {t99:.2f} | {cm:.2f} |",
              file=file)
    print("\n(position error: 3-D distance of the brick centre, mm; yaw error: deg; t: wall ms "
          "per brick, filter included for both; cpu: process CPU ms, all threads)", file=file)


def print_stages(rows, file=sys.stdout):
    """Median wall ms of each of our stages (``BrickPoseEstimate.times``)."""
    names = [f.removesuffix("_s") for f in STAGES]
    print("| resolution | noise | method | " + " | ".join(names) + " |", file=file)
    print("|---" * (len(names) + 3) + "|", file=file)
    for r in rows:
        if len(r["stages_ms"]):
            med = np.median(r["stages_ms"], axis=0)
            print(f"| {r['res']} | {r['noise']} | {r['method']} | "
                  + " | ".join(f"{m:.2f}" for m in med) + " |", file=file)
    print("\n(stage medians, wall ms, from the estimate's own timers: validation is in filter, "
          "and each median is taken on its own, so they need not add up to total)", file=file)


def check_targets(rows):
    def get(res, noise, method):
        return next(r for r in rows if r["res"] == res and r["noise"] == noise and r["method"] == method)

    checks = []
    lo = get("640x480", "1mm+1%drop", "ours")
    hi = get("640x480", "3mm+5%drop+flying", "ours")
    checks += [
        ("1mm: position median < 0.3 mm", np.median(lo["pos_mm"]) < 0.3),
        ("1mm: position p95 < 1 mm", np.percentile(lo["pos_mm"], 95) < 1.0),
        ("1mm: yaw median < 0.1 deg", np.median(lo["yaw_deg"]) < 0.1),
        ("1mm: yaw p95 < 0.3 deg", np.percentile(lo["yaw_deg"], 95) < 0.3),
        ("3mm+flying: position median < 1 mm", np.median(hi["pos_mm"]) < 1.0),
        ("3mm+flying: yaw median < 0.3 deg", np.median(hi["yaw_deg"]) < 0.3),
        ("640x480 time median < 5 ms (every noise level)",
         all(np.median(r["t_ms"]) < 5.0 for r in rows if r["res"] == "640x480" and r["method"] == "ours")),
        ("no failures (ours, first two noise levels)",
         all(r["fails"] == 0 for r in rows if r["method"] == "ours" and not r["noise"].startswith("5mm"))),
    ]
    for res in (f"{w}x{h}" for w, h in RESOLUTIONS):
        for noise in NOISE_LEVELS:
            a, b = get(res, noise, "ours"), get(res, noise, "open3d")
            checks.append((f"{res} {noise}: at least as accurate as open3d (median pos and yaw)",
                           np.median(a["pos_mm"]) <= np.median(b["pos_mm"])
                           and np.median(a["yaw_deg"]) <= np.median(b["yaw_deg"])))
            checks.append((f"{res} {noise}: faster than open3d (median)",
                           np.median(a["t_ms"]) < np.median(b["t_ms"])))
    return checks


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--poses", type=int, default=200, help="random poses per resolution (default 200)")
    ap.add_argument("--quick", action="store_true", help="20 poses: a smoke test")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    n = 20 if args.quick else args.poses
    if n < 1:
        ap.error("--poses must be >= 1")
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    rows = run(n, args.seed)
    print(f"# perception benchmark: {n} poses x {len(RESOLUTIONS)} resolutions x "
          f"{len(NOISE_LEVELS)} noise levels, seed {args.seed}")
    print(f"# load average before {load0[0]:.2f}, after {os.getloadavg()[0]:.2f} "
          f"({os.cpu_count()} cores); {time.perf_counter() - t0:.0f} s in all\n")
    print_table(rows)
    print("\n# stages (ours)\n")
    print_stages(rows)
    print("\n# targets (issue 4)")
    checks = check_targets(rows)
    for text, ok in checks:
        print(f"- [{'x' if ok else ' '}] {text}")
    return 0 if all(ok for _, ok in checks) else 1


if __name__ == "__main__":
    sys.exit(main())

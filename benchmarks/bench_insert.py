"""LiDAR cloud insertion into the dynamic model: ESS's parallel insertion against OctoMap's
own insertPointCloud, on the same clouds, in one run; the two maps must be equal.

The clouds are a mission's: the simulated OS0 (config.lidar) in the sample hall at 0.1 m,
every 0.5 m along a mission's trajectory (bench_nbs's mission folder when there is one, else
a drive from the start along +x), thinned to the model's voxels as the NBS phase thins them.
Both maps get every cloud in order (OctoMap's with lazy_eval, as the mission inserts); the
figure is the median time per cloud over the mission's clouds after the first few.

    python benchmarks/bench_insert.py [--clouds N] [--json PATH] [--hall WORLD_DIR]
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from common import DEFAULT_HALL, ROOT, ensure_sample_hall, write_json

TARGET_S = 0.05  # issue 12: a cloud in at most 50 ms on 2 cores
SPACING_M = 0.5  # the mission's nbs.lidar_spacing_m


def route(hall_start, trajectory: Path, n: int) -> np.ndarray:
    """(n, 3) poses (x, y, yaw) SPACING_M apart along the trajectory (or from the start)."""
    if trajectory.is_file():
        with open(trajectory) as f:
            rows = np.array([[float(r["x"]), float(r["y"]), float(r["yaw"])]
                             for r in csv.DictReader(f)])
        poses, travelled = [rows[0]], 0.0
        for a, b in zip(rows[:-1], rows[1:], strict=False):
            travelled += float(np.hypot(*(b[:2] - a[:2])))
            if travelled >= SPACING_M:
                poses.append(b)
                travelled = 0.0
            if len(poses) == n:
                break
        return np.array(poses)
    x0, y0 = hall_start
    return np.array([[x0 + SPACING_M * i, y0, 0.0] for i in range(n)])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clouds", type=int, default=120)
    parser.add_argument("--json", type=Path)
    parser.add_argument("--hall", type=Path, default=DEFAULT_HALL)
    args = parser.parse_args()
    if args.clouds < 10:
        parser.error("--clouds must be at least 10")

    from ess.config import load_config
    from ess.maps import OccupancyMap
    from ess.pointcloud import downsample
    from ess.sim.ground_truth import GroundTruth
    from ess.sim.lidar import LidarModel

    truth = GroundTruth.load(ensure_sample_hall(args.hall))
    config = load_config()
    lidar = LidarModel(config.lidar)
    rng = np.random.default_rng(0)
    poses = route(truth.start_xy, ROOT / "build" / "bench" / "mission" / "trajectory.csv",
                  args.clouds)
    clouds = []
    for pose in poses:
        scan = lidar.scan(truth, pose, rng)
        clouds.append((downsample(scan.points, truth.resolution), scan.origin))
    ess_map, octomap = OccupancyMap(truth.resolution), OccupancyMap(truth.resolution)
    max_range = config.lidar.max_range_m
    t_ess, t_oct = [], []
    for points, origin in clouds:
        t0 = time.perf_counter()
        ess_map.insert_point_cloud_parallel(points, origin, max_range)
        t1 = time.perf_counter()
        octomap.insert_point_cloud(points, origin, max_range, lazy=True)
        t2 = time.perf_counter()
        t_ess.append(t1 - t0)
        t_oct.append(t2 - t1)
    ess_map.update_inner()
    octomap.update_inner()
    same = (np.array_equal(np.sort(ess_map.occupied_centers(), axis=0),
                           np.sort(octomap.occupied_centers(), axis=0))
            and len(ess_map.free_centers()) == len(octomap.free_centers()))
    skip = min(5, len(clouds) // 4)  # the first clouds build the map up from nothing
    ess_s, oct_s = statistics.median(t_ess[skip:]), statistics.median(t_oct[skip:])
    points = int(np.median([len(p) for p, _ in clouds]))
    result = {
        "clouds": len(clouds), "threads": os.cpu_count(), "points_median": points,
        "ess_median_s": round(ess_s, 4), "octomap_median_s": round(oct_s, 4),
        "ess_max_s": round(max(t_ess[skip:]), 4), "speedup": round(oct_s / ess_s, 2),
        "target_s": TARGET_S, "maps_equal": bool(same),
    }
    print(f"{len(clouds)} clouds of ~{points:,} points (after thinning): ESS "
          f"{ess_s * 1000:.0f} ms median ({os.cpu_count()} threads), OctoMap insertPointCloud "
          f"{oct_s * 1000:.0f} ms: {oct_s / ess_s:.1f}x; target {TARGET_S * 1000:.0f} ms: "
          f"{'met' if ess_s <= TARGET_S else 'NOT met'}; maps equal: {same}")
    write_json(args.json, {"insertion": result})
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())

"""Rays per second: OctoMap's castRay against the DenseGrid traversal, in one run.

Rays start at random free voxels and go in uniform random directions up to 30 m (the TLS
range used in planning), passing through unknown space (ignore_unknown, as when casting in a
prior model that holds occupied voxels only). Both implementations cast the same rays; the
hits must be identical.

    python benchmarks/bench_raycast.py [--rays N] [--json PATH] [--hall WORLD_DIR]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
from common import DEFAULT_HALL, ROOT, ensure_sample_hall, write_json
from ess.maps import DenseGrid, OccupancyMap

DATA = ROOT.parent / "shared" / "data" / "real" / "octomap"
MAX_RANGE = 30.0


def random_rays(origins_pool: np.ndarray, n: int, rng: np.random.Generator):
    origins = origins_pool[rng.integers(len(origins_pool), size=n)]
    directions = rng.normal(size=(n, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return origins, directions


def rate(cast, origins, directions, threads: int, repeats: int = 3) -> tuple[float, tuple]:
    best, result = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = cast(origins, directions, MAX_RANGE, True, threads)
        best = min(best, time.perf_counter() - t0)
    return len(directions) / best, result


def bench_map(name: str, occupancy: OccupancyMap, free_points: np.ndarray, n: int) -> dict:
    rng = np.random.default_rng(7)
    origins, directions = random_rays(free_points, n, rng)
    t0 = time.perf_counter()
    grid = DenseGrid.from_map(occupancy)
    snapshot_s = time.perf_counter() - t0
    threads = os.cpu_count() or 1
    oct_1, (hit_o, end_o) = rate(occupancy.cast_rays, origins, directions, 1)
    den_1, (hit_d, end_d) = rate(grid.cast_rays, origins, directions, 1)
    oct_n, _ = rate(occupancy.cast_rays, origins, directions, threads)
    den_n, _ = rate(grid.cast_rays, origins, directions, threads)
    both = hit_o & hit_d
    mismatch = (hit_o != hit_d) | (both & (np.abs(end_o - end_d).max(axis=1) > 1e-6))
    return {
        "rays": n,
        "threads": threads,
        "grid_dims": list(grid.dims),
        "snapshot_s": round(snapshot_s, 3),
        "hits": int(hit_o.sum()),
        "castray_rays_per_s": round(oct_1),
        "dense_rays_per_s": round(den_1),
        "castray_rays_per_s_all_threads": round(oct_n),
        "dense_rays_per_s_all_threads": round(den_n),
        "ratio_single_thread": round(den_1 / oct_1, 2),
        "ratio_all_threads": round(den_n / oct_n, 2),
        "hit_mismatch_fraction": float(mismatch.mean()),
    }


def load_geb079():
    path = DATA / "geb079.bt"
    if not path.is_file():
        return None
    occupancy = OccupancyMap.read(path)
    return occupancy, occupancy.free_centers()


def load_hall(world_dir: Path):
    ensure_sample_hall(world_dir)
    occupancy = OccupancyMap.read(world_dir / "model.bt")
    truth = np.load(world_dir / "truth.npz")
    labels, res = truth["labels"], float(truth["resolution"])
    free = np.argwhere(labels == 0)
    # Free voxels between 0.5 m and 2 m above the floor: where scanners stand.
    z = truth["origin"][2] + (free[:, 2] + 0.5) * res
    free = free[(z > 0.5) & (z < 2.0)]
    return occupancy, truth["origin"] + (free + 0.5) * res


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rays", type=int, default=200_000)
    parser.add_argument("--json", type=Path)
    parser.add_argument("--hall", type=Path, default=DEFAULT_HALL)
    args = parser.parse_args()

    results = {}
    for name, loader in (("geb079", load_geb079), ("factory_hall", lambda: load_hall(args.hall))):
        loaded = loader()
        if loaded is None:
            print(f"{name}: data absent, skipped", file=sys.stderr)
            continue
        results[name] = r = bench_map(name, *loaded, args.rays)
        print(f"{name:14s} castRay {r['castray_rays_per_s']:>10,} rays/s  dense "
              f"{r['dense_rays_per_s']:>11,} rays/s  "
              f"ratio 1 thread {r['ratio_single_thread']:5.1f}x"
              f"  {r['threads']} threads {r['ratio_all_threads']:5.1f}x  "
              f"mismatch {r['hit_mismatch_fraction']:.2e}")
    write_json(args.json, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The reverse TLS scan on a world folder: the wait before the first scan and the time per
scan, against the numpy path it replaced, measured in the same run.

    python benchmarks/bench_tls.py [--hall WORLD_DIR] [--scans N] [--json PATH]

At the thesis' density give a world built with `ess world build ... --density 10000` (the
sample hall: 8·10^7 reference points, a few minutes to build). Figures:
- first_scan_s: GroundTruth.load and the first scan, with the world's reference_index.npz
  (its derived data read, reference.ply memory-mapped); first_scan_computed_s: the same with
  the index ignored, everything computed at the first scan as before the index existed;
- scan_median_s: later scans through the core; numpy_scan_median_s: the numpy formula the
  core replaced, on the same world and positions (its output is checked equal, point for
  point); keys_s / numpy_keys_s: the packed voxel keys of one scan's points.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from common import DEFAULT_HALL, ensure_sample_hall, write_json


def reverse_numpy(model, world, o, rng):
    """TlsModel._reverse before the core did it (as tests/python/test_tls_select.py keeps it)."""
    from ess.planning.visibility import tls_visibility
    from ess.sim.lidar import measure

    cfg = model.config
    nadir = 90.0 + cfg.v_min_deg if cfg.v_min_deg > -90.0 else 0.0
    visible = tls_visibility(world.dense, o[None], world.voxel_centres, cfg.min_range_m,
                             cfg.max_range_m, nadir, progress=False)[0]
    seen = np.zeros(len(world.voxel_centres) + 1, bool)
    seen[visible] = True
    sel = np.flatnonzero(seen[world.reference_voxels])
    d = world.reference_points[sel].astype(np.float64) - o
    r = np.linalg.norm(d, axis=1)
    el = np.degrees(np.arcsin(np.clip(d[:, 2] / np.maximum(r, 1e-12), -1.0, 1.0)))
    ok = ((r >= cfg.min_range_m) & (r <= cfg.max_range_m)
          & (el >= cfg.v_min_deg) & (el <= cfg.v_max_deg))
    sel, d, r = sel[ok], d[ok], r[ok]
    keep = rng.random(len(r)) < model.density_at(r) / world.reference_density
    sel, d, r = sel[keep], d[keep], r[keep]
    points, kept = measure(o, d / r[:, None], r, cfg, rng)
    return points, world.reference_ids[sel[kept]].astype(np.int32)


def positions(world, n: int) -> list[tuple[float, float]]:
    """The start and n - 1 seeded free cells of the 2D grid (where a robot could stand)."""
    from ess.planning.grid2d import FREE

    cells = np.argwhere(world.grid.data == FREE)[:, ::-1]  # (row, col) -> (x, y) cells
    rng = np.random.default_rng(0)
    xy = world.grid.cell_to_world(cells[rng.choice(len(cells), n - 1, replace=False)])
    out = [world.start_xy] + [tuple(map(float, p)) for p in xy]
    return out[:n]


def first_scan(hall: Path, model, sp, use_index: bool) -> float:
    from ess.sim import GroundTruth

    t0 = time.perf_counter()
    world = GroundTruth.load(hall)
    if not use_index:
        world.__dict__["_index"] = None  # as before the index: everything computed here
    model.scan(world, sp, np.random.default_rng(0))
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hall", type=Path, default=DEFAULT_HALL)
    parser.add_argument("--scans", type=int, default=4)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    from ess.config import load_config
    from ess.keys import coord_to_key, pack_keys, pack_point_keys
    from ess.sim import GroundTruth, TlsModel
    from ess.sim.reference_index import INDEX_NAME

    hall = ensure_sample_hall(args.hall)
    if not (hall / INDEX_NAME).is_file():
        sys.exit(f"{hall} has no {INDEX_NAME}: run `ess world index {hall}` first")
    model = TlsModel(load_config().tls)
    world = GroundTruth.load(hall)
    sps = positions(world, args.scans + 1)
    res: dict = {"hall": str(hall), "reference_points": len(world.reference_points)}
    res["first_scan_s"] = round(first_scan(hall, model, sps[0], True), 2)
    res["first_scan_computed_s"] = round(first_scan(hall, model, sps[0], False), 2)
    core, numpy_, keys, numpy_keys, n_points = [], [], [], [], []
    model.scan(world, sps[0])  # the first scan's loading is not a scan's time
    for k, sp in enumerate(sps[1:]):
        o = model.origin(world, sp)
        t0 = time.perf_counter()
        scan = model.scan(world, sp, np.random.default_rng(k))
        core.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        points, ids = reverse_numpy(model, world, o, np.random.default_rng(k))
        numpy_.append(time.perf_counter() - t0)
        if not (np.array_equal(points, scan.points) and np.array_equal(ids, scan.object_ids)):
            sys.exit(f"the core's scan from {sp} differs from the numpy formula's")
        t0 = time.perf_counter()
        a = np.unique(pack_point_keys(scan.points, world.resolution))
        keys.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        b = np.unique(pack_keys(coord_to_key(scan.points, world.resolution)))
        numpy_keys.append(time.perf_counter() - t0)
        assert np.array_equal(a, b)
        n_points.append(len(points))
    res.update({
        "scan_points_median": int(statistics.median(n_points)),
        "scan_median_s": round(statistics.median(core), 3),
        "numpy_scan_median_s": round(statistics.median(numpy_), 3),
        "keys_s": round(statistics.median(keys), 3),
        "numpy_keys_s": round(statistics.median(numpy_keys), 3),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)})
    for name, value in res.items():
        print(f"{name:24s} {value}")
    print(f"first scan: {res['first_scan_computed_s'] / res['first_scan_s']:.1f}x faster with "
          f"the index; a scan: {res['numpy_scan_median_s'] / res['scan_median_s']:.1f}x faster "
          f"than numpy; keys: {res['numpy_keys_s'] / max(res['keys_s'], 1e-9):.1f}x")
    write_json(args.json, res)


if __name__ == "__main__":
    main()

"""The §3.6.2 kernels at hall scale on generated data: nearest distances of reference points to
a gathered cloud, and per-object ICP of every object, with their accuracy.

    python benchmarks/bench_evaluation.py [--objects 250] [--target 27e6] [--queries 3e6]
                                          [--threads 0] [--json PATH]

The hall: `objects` cabinets (1.2 x 0.6 x 0.8 m) on a grid 3 m apart on a floor; the gathered
cloud is `target` random points on the floor and the cabinets' sides and tops, each cabinet
displaced by up to 0.2 m and 3° of yaw (a third of them not at all); the reference is an
independent sampling of the cabinets at their twin poses.
"""

from __future__ import annotations

import argparse
import math
import resource
import sys
import time
from pathlib import Path

import numpy as np
from common import write_json

SIZE = np.array([1.2, 0.6, 0.8])
SPACING = 3.0


def box_surface(n: int, rng: np.random.Generator) -> np.ndarray:
    """n uniform random points on the sides and top of a box [0, SIZE] (float32)."""
    ex, ey, ez = np.diag(SIZE)
    faces = [(np.zeros(3), ex, ez), (ey, ex, ez), (np.zeros(3), ey, ez), (ex, ey, ez),
             (ez, ex, ey)]
    area = np.array([np.linalg.norm(a) * np.linalg.norm(b) for _, a, b in faces])
    face = rng.choice(len(faces), n, p=area / area.sum())
    corner, a, b = (np.array([f[i] for f in faces])[face] for i in range(3))
    u, v = rng.random((2, n, 1))
    return (corner + u * a + v * b).astype(np.float32)


def hall(objects: int, target: int, ref_per_object: int, rng: np.random.Generator):
    cols = math.ceil(math.sqrt(objects * 2.5))
    ij = np.array([(k % cols, k // cols) for k in range(objects)])
    corners = np.column_stack([ij * SPACING + 1.0, np.zeros(objects)])
    origins = corners + [SIZE[0] / 2, SIZE[1] / 2, 0.0]
    # Displacements: two thirds of the objects moved by up to 0.2 m and 3° of yaw.
    moved = rng.random(objects) < 2 / 3
    t = np.where(moved[:, None], rng.uniform(-0.2, 0.2, (objects, 3)) * [1, 1, 0], 0.0)
    yaw = np.where(moved, np.radians(rng.uniform(-3, 3, objects)), 0.0)
    extent = corners.max(0)[:2] + SIZE[:2] + 1.0
    on_objects = target // 2
    per_object = on_objects // objects
    floor = rng.random((target - per_object * objects, 2), dtype=np.float32) * extent
    parts = [np.column_stack([floor, np.zeros(len(floor), np.float32)])]
    source = []
    for k in range(objects):
        c, s = math.cos(yaw[k]), math.sin(yaw[k])
        rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], np.float32)
        seen = box_surface(per_object, rng) + (corners[k] - origins[k]).astype(np.float32)
        parts.append(seen @ rot.T + (origins[k] + t[k]).astype(np.float32))
        source.append(box_surface(ref_per_object, rng) + corners[k].astype(np.float32))
    return (np.concatenate(source), np.arange(objects + 1) * ref_per_object, origins,
            np.concatenate(parts), t, yaw)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, default=250)
    ap.add_argument("--target", type=float, default=27e6)
    ap.add_argument("--queries", type=float, default=3e6)
    ap.add_argument("--ref-per-object", type=int, default=12000)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    from ess.evaluation.registration import align_objects, nearest_distances, pose_errors

    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    source, offsets, origins, target, t, yaw = hall(args.objects, int(args.target),
                                                    args.ref_per_object, rng)
    queries = source[rng.choice(len(source), min(int(args.queries), len(source)), replace=False)]
    if len(queries) < int(args.queries):  # more queries than reference points: floor too
        extra = target[rng.choice(len(target), int(args.queries) - len(queries))]
        queries = np.concatenate([queries, extra + rng.normal(0, 0.01, extra.shape)
                                  .astype(np.float32)])
    print(f"generated {len(target):,} target, {len(source):,} reference points "
          f"in {time.perf_counter() - t0:.1f} s", file=sys.stderr)

    res = {"objects": args.objects, "target_points": len(target), "queries": len(queries)}
    # The tree alone (one query) and the whole call: their difference is the query time.
    c0, w0 = time.process_time(), time.perf_counter()
    nearest_distances(queries[:1], target, args.threads)
    res["nearest_build_s"] = time.perf_counter() - w0
    res["nearest_build_cpu_s"] = time.process_time() - c0
    c0, w0 = time.process_time(), time.perf_counter()
    d = nearest_distances(queries, target, args.threads)
    res["nearest_total_s"] = time.perf_counter() - w0
    res["nearest_total_cpu_s"] = time.process_time() - c0
    res["nearest_query_s"] = res["nearest_total_s"] - res["nearest_build_s"]
    res["nearest_median_m"] = float(np.median(d))

    c0, w0 = time.process_time(), time.perf_counter()
    al = align_objects(source, offsets, origins, target, threads=args.threads)
    res["align_s"] = time.perf_counter() - w0
    res["align_cpu_s"] = time.process_time() - c0
    err = pose_errors(al.transforms)
    dpos = np.linalg.norm(err[:, :3] - t, axis=1)
    dyaw = np.degrees(np.abs(err[:, 5] - yaw))
    res["converged"] = int(al.converged.sum())
    res["within_2mm_0.1deg"] = int(np.sum((dpos < 0.002) & (dyaw < 0.1)))
    res["max_position_error_m"] = float(dpos.max())
    res["max_yaw_error_deg"] = float(dyaw.max())
    res["median_crop_points"] = int(np.median(al.target_points))
    res["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    for k, v in res.items():
        print(f"{k:>22}: {v:.4g}" if isinstance(v, float) else f"{k:>22}: {v}")
    write_json(args.json, res)


if __name__ == "__main__":
    main()

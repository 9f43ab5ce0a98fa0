"""`ess evaluate` of a 40-SP mission on the sample hall (issue 10: under 2 minutes on 2 cores),
then again scored after 25, 30, 35 and 40 scans as Table 4.7 does (four ICP passes: reported,
no target), with two references in the same run: the density's nearest-neighbour search (the
core's PCL kd-tree against scipy's cKDTree on all cores) and the per-object ICP on all cores
against one thread.

    python benchmarks/bench_evaluate.py [--json PATH] [--mission DIR --truth WORLD]

Without --mission it runs (once, cached in build/bench/) the demo's mission: the sample hall
at 400 points/m², 15 PK + 25 NBS scans, seed 0.
"""

from __future__ import annotations

import argparse
import resource
import shutil
import sys
import time
from pathlib import Path

from common import ROOT, write_json

CACHE = ROOT / "build" / "bench"
TARGET_S = 120.0


def demo_mission() -> tuple[Path, Path]:
    from ess.cli import DEMO_DENSITY
    from ess.config import load_config
    from ess.journal import read_journal
    from ess.sim.simulate import simulate
    from ess.world.build import build_world

    hall, mission = CACHE / "factory_hall_400", CACHE / "mission_40"
    if not (hall / "reference.ply").is_file():
        print(f"building the sample hall into {hall} ...", file=sys.stderr)
        build_world(ROOT / "config" / "worlds" / "factory_hall.csv", hall, density=DEMO_DENSITY)
    done = (mission / "mission.png").is_file() and sum(
        e["event"] == "scan" for e in read_journal(mission / "journal.jsonl")) == 40
    if not done:
        print(f"running the 40-SP mission into {mission} (~10 min) ...", file=sys.stderr)
        shutil.rmtree(mission, ignore_errors=True)
        simulate(hall, mission, load_config(overrides={"planner.sps": 15, "nbs.max_sps": 40}),
                 None, seed=0)
    return hall, mission


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--json", type=Path)
    parser.add_argument("--mission", type=Path)
    parser.add_argument("--truth", type=Path)
    args = parser.parse_args()
    import numpy as np
    from ess.config import load_config
    from ess.evaluation.evaluate import evaluate_mission
    from ess.evaluation.gathered import load_gathered
    from ess.evaluation.objects import read_objects
    from ess.evaluation.pose_error import object_pose_errors
    from ess.evaluation.registration import nearest_distances
    from ess.world.reference import read_ply
    from scipy.spatial import cKDTree

    truth, mission = ((args.truth, args.mission) if args.mission else demo_mission())
    cfg = load_config()
    t0 = time.perf_counter()
    result = evaluate_mission(mission, truth, out_dir=CACHE / "evaluation_40", config=cfg)
    total = time.perf_counter() - t0
    t0 = time.perf_counter()
    evaluate_mission(mission, truth, after=[25, 30, 35, 40], out_dir=CACHE / "evaluation_after",
                     config=cfg)
    total_after = time.perf_counter() - t0

    gathered = load_gathered(mission)
    ref, ids = read_ply(truth / "reference.ply")
    t0 = time.perf_counter()
    ours = nearest_distances(ref, gathered.points)
    t_ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    theirs, _ = cKDTree(gathered.points).query(ref, workers=-1)
    t_scipy = time.perf_counter() - t0
    agree = float(np.max(np.abs(ours - theirs)))
    objs = read_objects(truth)
    times = {}
    for threads in (0, 1):
        t0 = time.perf_counter()
        object_pose_errors(objs, ref, ids, gathered.points, cfg.evaluation, threads=threads)
        times[threads] = time.perf_counter() - t0
    figures = {
        "evaluate_s": round(total, 1), "target_s": TARGET_S,
        "evaluate_after_25_30_35_40_s": round(total_after, 1),
        "gathered_points": len(gathered.points), "reference_points": len(ref),
        "objects": len(objs), "evaluable": result["objects"]["evaluable"],
        "density_core_s": round(t_ours, 2), "density_scipy_s": round(t_scipy, 2),
        "density_speedup": round(t_scipy / t_ours, 2), "density_max_diff_m": agree,
        "icp_all_cores_s": round(times[0], 1), "icp_one_thread_s": round(times[1], 1),
        "icp_speedup": round(times[1] / times[0], 2),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
    }
    print(f"ess evaluate, 40-SP mission ({figures['gathered_points']:,} gathered points, "
          f"{figures['reference_points']:,} reference points, {len(objs)} objects): "
          f"{total:.1f} s (target < {TARGET_S:.0f} s: "
          f"{'met' if total < TARGET_S else 'NOT met'})")
    print(f"  with --after 25,30,35,40 (four ICP passes): {total_after:.1f} s")
    print(f"  density kd-tree: core {t_ours:.2f} s vs scipy cKDTree {t_scipy:.2f} s "
          f"(x{figures['density_speedup']}), max difference {agree:.2e} m")
    print(f"  ICP of all objects: all cores {times[0]:.1f} s vs 1 thread {times[1]:.1f} s "
          f"(x{figures['icp_speedup']})")
    print(f"  peak memory {figures['peak_rss_mb']:.0f} MB")
    write_json(args.json, figures)


if __name__ == "__main__":
    main()

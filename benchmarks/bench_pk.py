"""The PK phase on the sample hall at 0.1 m: wall time, candidates, peak memory, and the
ratio of the dense traversal against OctoMap's castRay for the same plan, in one run.

Variants: 'tls' (3D, the TLS reverse visibility of §3.3.3), 'forward' (3D rays at 1°), '2d'
(§3.3.2 visited cells). Each runs in its own process so that its peak RSS is its own.

    python benchmarks/bench_pk.py [--json PATH] [--hall WORLD_DIR] [--variants tls,2d]
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

from common import DEFAULT_HALL, ensure_sample_hall, write_json

VARIANTS = {"tls": {"planner.dims": 3, "planner.visibility": "tls"},
            "forward": {"planner.dims": 3, "planner.visibility": "forward"},
            "2d": {"planner.dims": 2, "planner.visibility": "2d"}}


def run_one(hall: Path, variant: str, traversal: str) -> dict:
    """One plan in this process: its wall time, candidates and peak RSS."""
    from ess.config import load_config
    from ess.planning.pk import run_pk
    from ess.planning.prior import load_prior

    config = load_config(overrides={**VARIANTS[variant], "planner.traversal": traversal})
    t0 = time.perf_counter()
    prior = load_prior(hall, z_band=tuple(config.planner.z_band))
    result = run_pk(prior, config, prior.start_xy, progress=False)
    wall = time.perf_counter() - t0
    return {"wall_s": round(wall, 2), "candidates": result.plan.parameters["candidates"],
            "coverage": round(result.plan.coverage, 4),
            "sps": [(sp.x, sp.y) for sp in result.plan.scanning_positions],
            "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)}


def in_child(hall: Path, variant: str, traversal: str) -> dict:
    out = subprocess.run([sys.executable, __file__, "--child", variant, traversal,
                          "--hall", str(hall)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path)
    parser.add_argument("--hall", type=Path, default=DEFAULT_HALL)
    parser.add_argument("--variants", default="tls,forward,2d")
    parser.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(run_one(args.hall, *args.child)))
        return 0
    ensure_sample_hall(args.hall)
    results = {}
    for variant in args.variants.split(","):
        dense = in_child(args.hall, variant, "dense")
        entry = {"wall_s": dense["wall_s"], "candidates": dense["candidates"],
                 "coverage": dense["coverage"], "peak_rss_mb": dense["peak_rss_mb"],
                 "castray_wall_s": None, "ratio_vs_castray": None}
        if variant == "tls":  # the only variant whose rays castRay can cast the same way
            ref = in_child(args.hall, variant, "castray")
            entry["castray_wall_s"] = ref["wall_s"]
            entry["ratio_vs_castray"] = round(ref["wall_s"] / dense["wall_s"], 2)
            entry["same_plan_as_castray"] = ref["sps"] == dense["sps"]
        results[variant] = entry
        ratio = (f"castRay {entry['castray_wall_s']:.1f} s, ratio {entry['ratio_vs_castray']:.1f}x"
                 if entry["castray_wall_s"] else "castRay n/a")
        print(f"{variant:8s} {entry['wall_s']:7.1f} s  {entry['candidates']} SPCs  coverage "
              f"{entry['coverage']:.3f}  peak {entry['peak_rss_mb']:.0f} MB  {ratio}")
    write_json(args.json, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())

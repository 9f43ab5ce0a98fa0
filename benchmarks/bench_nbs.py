"""A whole mission on the sample hall at 0.1 m (15 PK + 25 NBS SPs): the next-SP decision
time, one static-model update, the mission's wall time and peak memory.

    python benchmarks/bench_nbs.py [--json PATH] [--hall WORLD_DIR]
"""

from __future__ import annotations

import argparse
import resource
import shutil
import statistics
import sys
import time

from common import DEFAULT_HALL, ROOT, ensure_sample_hall, write_json


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json")
    parser.add_argument("--hall", default=str(DEFAULT_HALL))
    parser.add_argument("--pk-sps", type=int, default=15)
    parser.add_argument("--sps", type=int, default=40)
    args = parser.parse_args()
    from pathlib import Path

    from ess.cli import simulate
    from ess.config import load_config
    from ess.sim.journal import read_journal

    hall = ensure_sample_hall(Path(args.hall))
    out = ROOT / "build" / "bench" / "mission"
    shutil.rmtree(out, ignore_errors=True)
    config = load_config(overrides={"planner.sps": args.pk_sps, "nbs.max_sps": args.sps})
    t0 = time.perf_counter()
    reason = simulate(hall, out, config, None, seed=0, use_pk=args.pk_sps > 0, progress=False)
    wall = time.perf_counter() - t0
    events = read_journal(out / "journal.jsonl")
    decisions = [e["compute_s"] for e in events if e["event"] == "decision"]
    updates = [e["compute_s"] for e in events if e["event"] == "static_update"]
    scans = sum(e["event"] == "scan" for e in events)
    result = {
        "scans": scans, "stop_reason": reason,
        "decision_median_s": round(statistics.median(decisions), 3) if decisions else None,
        "decision_max_s": round(max(decisions), 3) if decisions else None,
        "static_update_median_s": round(statistics.median(updates), 3) if updates else None,
        "mission_wall_s": round(wall, 1),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
    }
    print(f"{scans} scans ({reason}): decision median {result['decision_median_s']} s, "
          f"static update median {result['static_update_median_s']} s, mission "
          f"{wall:.0f} s, peak {result['peak_rss_mb']:.0f} MB")
    write_json(Path(args.json) if args.json else None, {"factory_hall": result})
    return 0


if __name__ == "__main__":
    sys.exit(main())

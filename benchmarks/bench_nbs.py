"""A whole mission on the sample hall at 0.1 m (15 PK + 25 NBS SPs): the next-SP decision
time, one static-model update, the mission's wall time, peak memory and the final scores.
Two rows: the hall with 100 reference points/m² (built once into build/bench), and with the
thesis' 1 point/cm² (10,000/m², built once too: several minutes, 1.3 GB), whose targets are
10 minutes and 4 GB. Each mission runs in a process of its own, so that its peak memory is
its own.

    python benchmarks/bench_nbs.py [--json PATH] [--hall WORLD_DIR] [--baseline CHECKOUT]
                                   [--thesis-hall WORLD_DIR | --no-thesis]

--baseline CHECKOUT: an older checkout of ESS with its own `make install` done (e.g.
`git worktree add ../ess-before REV && make -C ../ess-before install`); its bench_nbs.py runs
the same first-row mission on the same hall before this one, and the ratios are printed.
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import DEFAULT_HALL, ROOT, ensure_sample_hall, write_json

THESIS_DENSITY = 10_000.0  # reference points per m²: 1 per cm², the thesis' (§A)
THESIS_HALL = ROOT / "build" / "bench" / "factory_hall_10k"
THESIS_TARGETS = {"mission_wall_s": 600.0, "peak_rss_mb": 4096.0}

FIGURES = ("decision_median_s", "static_update_median_s", "mission_wall_s", "wall_per_cloud_s",
           "peak_rss_mb")


def clouds_of(journal: Path) -> int | None:
    """LiDAR clouds the mission took (its journal's stop line)."""
    stops = [line for line in journal.read_text().splitlines() if '"event": "stop"' in line]
    return json.loads(stops[-1]).get("clouds") if stops else None


def mission(hall: Path, out: Path, pk_sps: int, sps: int) -> dict:
    from ess.config import load_config
    from ess.evaluation.coverage import read_rows
    from ess.journal import read_journal
    from ess.sim.simulate import simulate

    shutil.rmtree(out, ignore_errors=True)
    config = load_config(overrides={"planner.sps": pk_sps, "nbs.max_sps": sps})
    t0 = time.perf_counter()
    reason = simulate(hall, out, config, None, seed=0, use_pk=pk_sps > 0, progress=False)
    wall = time.perf_counter() - t0
    events = read_journal(out / "journal.jsonl")
    decisions = [e["compute_s"] for e in events if e["event"] == "decision"]
    updates = [e["compute_s"] for e in events if e["event"] == "static_update"]
    last = read_rows(out / "coverage.csv")[-1]
    clouds = clouds_of(out / "journal.jsonl")
    return {
        "scans": sum(e["event"] == "scan" for e in events), "stop_reason": reason,
        "decision_median_s": round(statistics.median(decisions), 3) if decisions else None,
        "decision_max_s": round(max(decisions), 3) if decisions else None,
        "static_update_median_s": round(statistics.median(updates), 3) if updates else None,
        "mission_wall_s": round(wall, 1), "clouds": clouds,
        "wall_per_cloud_s": round(wall / clouds, 4) if clouds else None,
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "S_tls": round(last.S_tls, 4), "SM_tls": round(last.SM_tls, 4),
    }


def baseline(checkout: Path, hall: Path, pk_sps: int, sps: int) -> dict:
    """The same mission with the older checkout's own benchmark and package."""
    python = checkout / ".venv" / "bin" / "python"
    if not python.is_file():
        sys.exit(f"bench_nbs: {python} missing: run `make install` in {checkout} first")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "baseline.json"
        subprocess.run([str(python), str(checkout / "benchmarks" / "bench_nbs.py"), "--json",
                        str(out), "--hall", str(hall), "--pk-sps", str(pk_sps), "--sps",
                        str(sps)], check=True, cwd=checkout)
        result = json.loads(out.read_text())["factory_hall"]
    folder = checkout / "build" / "bench" / "mission"
    if "S_tls" not in result:  # older benchmarks did not report these: their mission folder
        row = (folder / "coverage.csv").read_text().splitlines()[-1].split(",")
        result["S_tls"], result["SM_tls"] = round(float(row[5]), 4), round(float(row[6]), 4)
    if "clouds" not in result:
        result["clouds"] = clouds_of(folder / "journal.jsonl")
        result["wall_per_cloud_s"] = round(result["mission_wall_s"] / result["clouds"], 4)
    return result


def own_process(hall: Path, out: Path, pk_sps: int, sps: int) -> dict:
    """mission() in a fresh process of this script (its peak memory is the mission's)."""
    with tempfile.TemporaryDirectory() as tmp:
        result = Path(tmp) / "row.json"
        subprocess.run([sys.executable, __file__, "--one", str(out), "--json", str(result),
                        "--hall", str(hall), "--pk-sps", str(pk_sps), "--sps", str(sps)],
                       check=True)
        return json.loads(result.read_text())["factory_hall"]


def ensure_thesis_hall(world_dir: Path) -> Path:
    if not (world_dir / "model.bt").is_file():
        from ess.world.build import build_world

        print(f"building the sample hall at {THESIS_DENSITY:g} points/m² into {world_dir} "
              "(once; several minutes) ...", file=sys.stderr)
        build_world(ROOT / "config" / "worlds" / "factory_hall.csv", world_dir,
                    density=THESIS_DENSITY)
    return world_dir


def summary(name: str, r: dict) -> str:
    return (f"{name}: {r['scans']} scans ({r['stop_reason']}): decision median "
            f"{r['decision_median_s']} s, static update median {r['static_update_median_s']} s, "
            f"mission {r['mission_wall_s']:.0f} s ({r['clouds']} LiDAR clouds), "
            f"peak {r['peak_rss_mb']:.0f} MB, TLS S = {r['S_tls']:.3f}, S_M = {r['SM_tls']:.3f}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json")
    parser.add_argument("--hall", default=str(DEFAULT_HALL))
    parser.add_argument("--pk-sps", type=int, default=15)
    parser.add_argument("--sps", type=int, default=40)
    parser.add_argument("--baseline", type=Path, metavar="CHECKOUT")
    parser.add_argument("--thesis-hall", type=Path, default=THESIS_HALL)
    parser.add_argument("--no-thesis", action="store_true", help="the first row only")
    parser.add_argument("--one", type=Path, help=argparse.SUPPRESS)  # a row's own process
    args = parser.parse_args()

    if args.one:
        result = mission(Path(args.hall), args.one, args.pk_sps, args.sps)
        write_json(Path(args.json), {"factory_hall": result})
        return 0
    hall = ensure_sample_hall(Path(args.hall)).resolve()
    old = baseline(args.baseline.resolve(), hall, args.pk_sps, args.sps) if args.baseline else None
    result = own_process(hall, ROOT / "build" / "bench" / "mission", args.pk_sps, args.sps)
    print(summary("100 points/m²", result))
    report = {"factory_hall": result}
    if old is not None:
        ratios = {k: round(result[k] / old[k], 3) for k in FIGURES if old.get(k)}
        report["baseline"], report["ratio_new_over_baseline"] = old, ratios
        print(f"baseline ({args.baseline}): " + ", ".join(
            f"{k} {old.get(k)}" for k in (*FIGURES, "clouds", "S_tls", "SM_tls")))
        print("new / baseline: " + ", ".join(f"{k} {v:.2f}" for k, v in ratios.items()))
        for k in ("S_tls", "SM_tls"):
            if k in old:
                print(f"  {k}: {result[k]:.3f} now, {old[k]:.3f} before "
                      f"(difference {result[k] - old[k]:+.3f})")
    if not args.no_thesis:
        thesis_hall = ensure_thesis_hall(args.thesis_hall).resolve()
        thesis = own_process(thesis_hall, ROOT / "build" / "bench" / "mission_10k", args.pk_sps,
                             args.sps)
        print(summary(f"{THESIS_DENSITY:,.0f} points/m²", thesis))
        print("  against the targets: " + ", ".join(
            f"{k} {thesis[k]:.0f} of {v:.0f} ({thesis[k] / v:.2f})"
            for k, v in THESIS_TARGETS.items()))
        report["thesis_density"] = {**thesis, "density": THESIS_DENSITY,
                                    "targets": THESIS_TARGETS}
    write_json(Path(args.json) if args.json else None, report)
    return 0


if __name__ == "__main__":
    sys.exit(main())

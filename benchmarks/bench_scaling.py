"""How a mission's cost grows with the world's voxel count and reference density.

One short simulated mission of the same shape on worlds of growing voxel count (the sample
hall at 0.1 m and 0.05 m, the 15 × 12 m cell at 2 cm) and reference density (100 and 400
points/m²; with --thesis 10,000). Per row: the world's occupied voxels, the mission's known
voxels and dense snapshot size, the reference points, the mission's wall time and time per
SP, the median next-SP decision and static-model update, LiDAR clouds, peak memory and the
final TLS scores. The worlds are built once into build/bench/scaling/; each mission runs in
a process of its own, so that its peak memory (ru_maxrss) is its own.

    python benchmarks/bench_scaling.py [--json PATH] [--pk-sps N] [--sps N]
                                       [--rows NAME,...] [--thesis [--hall10k WORLD_DIR]]

--sps is the total SP count (PK plan + NBS), as nbs.max_sps. Rows are measured one after the
other (never two missions at once); --json is rewritten after each row, so a long run that is
stopped keeps the rows it finished.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from bench_nbs import mission
from common import ROOT, write_json

SCALING = ROOT / "build" / "bench" / "scaling"
WORLDS = ROOT / "config" / "worlds"


@dataclass(frozen=True)
class Row:
    name: str
    layout: Path
    resolution: float
    density: float  # reference points per m²


ROWS = (
    Row("hall_0.1m_100", WORLDS / "factory_hall.csv", 0.1, 100.0),
    Row("hall_0.1m_400", WORLDS / "factory_hall.csv", 0.1, 400.0),
    Row("cell_0.02m_400", WORLDS / "factory_cell.csv", 0.02, 400.0),
    Row("hall_0.05m_400", WORLDS / "factory_hall.csv", 0.05, 400.0),
)
THESIS_ROW = Row("hall_0.1m_10000", WORLDS / "factory_hall.csv", 0.1, 10_000.0)


def world_complete(world_dir: Path) -> bool:
    """A finished build (build_world writes its folder atomically; these are the files the
    mission reads)."""
    return all((world_dir / f).is_file() for f in ("model.bt", "truth.npz", "reference.ply",
                                                     "objects.csv"))


def ensure_world(row: Row, world_dir: Path) -> tuple[Path, float | None]:
    """The row's world folder (built once); the build's wall time when built now."""
    if world_complete(world_dir):
        return world_dir, None
    from ess.world.build import build_world

    print(f"building {row.layout.name} at {row.resolution} m, {row.density:g} points/m² into "
          f"{world_dir} ...", file=sys.stderr)
    shutil.rmtree(world_dir, ignore_errors=True)
    report = build_world(row.layout, world_dir, resolution=row.resolution, density=row.density)
    return world_dir, report["timings_s"]["total"]


def ply_points(path: Path) -> int:
    """The vertex count from a PLY header (without reading the points)."""
    with path.open("rb") as f:
        for raw in f:
            line = raw.decode("ascii", "replace").strip()
            m = re.fullmatch(r"element vertex (\d+)", line)
            if m:
                return int(m.group(1))
            if line == "end_header":
                break
    raise ValueError(f"{path}: no 'element vertex' line in the PLY header")


def world_sizes(world_dir: Path, mission_dir: Path) -> dict:
    """The world's occupied voxels and reference points; the mission's dynamic model: its
    leaves, its known voxels and the dense snapshot over its known box (as the planner takes
    it). Measured here, in the parent, so that the mission's peak memory is not touched."""
    from ess.maps import DenseGrid, OccupancyMap

    model = OccupancyMap.read(world_dir / "model.bt")
    dynamic = OccupancyMap.read(mission_dir / "dynamic.bt")
    grid = DenseGrid.from_map(dynamic, clearance=False)
    dims = grid.dims
    return {
        "occupied_voxels": int(len(model.occupied_centers())),
        "reference_points": ply_points(world_dir / "reference.ply"),
        "dynamic_leaves": dynamic.num_leaf_nodes(),
        "known_voxels": int(grid.count(0) + grid.count(1)),
        "dense_voxels": int(dims[0] * dims[1] * dims[2]), "dense_dims": list(dims),
    }


def stage_totals(mission_dir: Path, wall_s: float) -> dict:
    """Where the mission's wall time went: the journal's decision and static-update compute
    times summed; the PK plan's time from file times (plan/plan.yaml is written when the
    plan is done, the mission's last file when it ends: an estimate to about a second); the
    rest is the drive itself (LiDAR clouds into the dynamic model, TLS scans, scores, files).
    """
    from ess.journal import read_journal

    events = read_journal(mission_dir / "journal.jsonl")
    decisions = sum(e["compute_s"] for e in events if e["event"] == "decision")
    updates = sum(e["compute_s"] for e in events if e["event"] == "static_update")
    end = max(p.stat().st_mtime for p in mission_dir.iterdir() if p.is_file())
    plan = mission_dir / "plan" / "plan.yaml"
    pk = wall_s - (end - plan.stat().st_mtime) if plan.is_file() else 0.0
    rest = wall_s - decisions - updates - pk
    return {"decision_total_s": round(decisions, 1), "static_update_total_s": round(updates, 1),
            "pk_plan_s": round(max(pk, 0.0), 1), "rest_s": round(rest, 1)}


def own_process(world: Path, out: Path, pk_sps: int, sps: int) -> dict:
    """bench_nbs.mission() in a fresh process of this script; its error message if refused."""
    with tempfile.TemporaryDirectory() as tmp:
        result = Path(tmp) / "row.json"
        proc = subprocess.run([sys.executable, __file__, "--one", str(out), "--json",
                               str(result), "--world", str(world), "--pk-sps", str(pk_sps),
                               "--sps", str(sps)], stderr=subprocess.PIPE, text=True)
        if proc.returncode != 0:
            lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
            status = (f"killed by signal {-proc.returncode}" if proc.returncode < 0
                      else f"exit status {proc.returncode}")
            return {"error": lines[-1] if lines and proc.returncode > 0 else status}
        return json.loads(result.read_text())


def measure(row: Row, world_dir: Path, pk_sps: int, sps: int) -> dict:
    result: dict = {"layout": row.layout.name, "resolution_m": row.resolution,
                    "density": row.density, "world": str(world_dir)}
    try:
        world, build_s = ensure_world(row, world_dir)
    except Exception as err:  # a refused build is a result of this benchmark, reported as such
        return {**result, "error": f"build: {type(err).__name__}: {err}"}
    result["build_s"] = build_s
    out = SCALING / "missions" / row.name
    r = own_process(world, out, pk_sps, sps)
    if "error" in r:
        return {**result, "error": f"mission: {r['error']}"}
    result.update(r)
    result.update(world_sizes(world, out))
    result.update(stage_totals(out, r["mission_wall_s"]))
    result["wall_per_sp_s"] = round(r["mission_wall_s"] / r["scans"], 1) if r["scans"] else None
    return result


HEADER = ("row", "occupied", "known", "dense", "ref. points", "SPs", "wall s", "s/SP",
          "decision s", "static upd. s", "clouds", "peak MB", "S", "S_M")


def table_line(name: str, r: dict) -> tuple:
    if "error" in r:
        return (name, r["error"])
    return (name, f"{r['occupied_voxels']:,}", f"{r['known_voxels']:,}", f"{r['dense_voxels']:,}",
            f"{r['reference_points']:,}", r["scans"], f"{r['mission_wall_s']:.0f}",
            f"{r['wall_per_sp_s']}", r["decision_median_s"], r["static_update_median_s"],
            r["clouds"], f"{r['peak_rss_mb']:.0f}", f"{r['S_tls']:.3f}", f"{r['SM_tls']:.3f}")


def print_table(report: dict) -> None:
    """The rows as a Markdown table (as docs/cost_growth.md shows it)."""
    print("| " + " | ".join(HEADER) + " |")
    print("|" + "---|" * len(HEADER))
    for name, r in report["rows"].items():
        print("| " + " | ".join(str(c) for c in table_line(name, r)) + " |")


def main() -> int:
    names = [r.name for r in ROWS]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path)
    parser.add_argument("--pk-sps", type=int, default=10, help="PK plan SPs (planner.sps)")
    parser.add_argument("--sps", type=int, default=15, help="all SPs, PK + NBS (nbs.max_sps)")
    parser.add_argument("--rows", default=",".join(names),
                        help=f"comma-separated, of {', '.join(names)}")
    parser.add_argument("--thesis", action="store_true",
                        help=f"and the hall at 0.1 m with {THESIS_ROW.density:,.0f} points/m²")
    parser.add_argument("--hall10k", type=Path, metavar="WORLD_DIR",
                        help="a built thesis-density hall to reuse (with --thesis)")
    parser.add_argument("--table-from", type=Path, metavar="JSON",
                        help="print the table of an earlier run's --json and stop")
    parser.add_argument("--world", type=Path, help=argparse.SUPPRESS)  # a row's own process
    parser.add_argument("--one", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if not 0 < args.pk_sps <= args.sps:
        parser.error(f"need 0 < --pk-sps <= --sps, got {args.pk_sps} and {args.sps}")
    chosen = [n.strip() for n in args.rows.split(",") if n.strip()]
    unknown = [n for n in chosen if n not in names]
    if unknown or not chosen:
        parser.error(f"--rows: unknown row(s) {', '.join(unknown) or '(none given)'}; "
                     f"choose from {', '.join(names)}")
    if args.hall10k is not None and not args.thesis:
        parser.error("--hall10k needs --thesis")
    if args.hall10k is not None and not world_complete(args.hall10k):
        parser.error(f"--hall10k {args.hall10k}: not a complete world folder")

    if args.table_from is not None:
        try:
            print_table(json.loads(args.table_from.read_text()))
        except (OSError, ValueError, KeyError, TypeError) as err:
            parser.error(f"--table-from {args.table_from}: not a bench_scaling result ({err})")
        return 0
    if args.one:
        result = mission(args.world, args.one, args.pk_sps, args.sps)
        write_json(args.json, result)
        return 0
    rows = [(r, SCALING / r.name) for r in ROWS if r.name in chosen]
    if args.thesis:
        rows.append((THESIS_ROW, args.hall10k or SCALING / THESIS_ROW.name))
    report = {"pk_sps": args.pk_sps, "sps": args.sps,
              "date_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()), "rows": {}}
    for row, world_dir in rows:
        report["rows"][row.name] = measure(row, world_dir.resolve(), args.pk_sps, args.sps)
        print(" | ".join(str(c) for c in table_line(row.name, report["rows"][row.name])),
              flush=True)
        write_json(args.json, report)
    print()
    print_table(report)
    return 0


if __name__ == "__main__":
    sys.exit(main())

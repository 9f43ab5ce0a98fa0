"""`ess` command line: one subcommand per stage of the data flow (see DESIGN.md)."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from ess import __version__
from ess.errors import InputError
from ess.evaluation import commands as evaluation_commands
from ess.memory import keep_freed_memory
from ess.ros import commands as ros_commands
from ess.study import commands as study_commands

# Reference cloud density of the demo hall: 400 points/m² (one per 5 × 5 cm) keeps the folder
# near 50 MB; `ess world build --density 10000` gives the thesis' 1 point/cm².
DEMO_DENSITY = 400.0


def _version() -> str:
    from ess import _core

    return f"ess {__version__} (OctoMap {_core.octomap_version}, PCL {_core.pcl_version})"


def _positive(value: str) -> float:
    try:
        number = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got '{value}'") from None
    if not number > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {value}")
    return number


def _fraction(value: str) -> float:
    number = float(value)
    if not 0.0 <= number <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a ratio in [0, 1], got {value}")
    return number


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ess", description="Exploration by Static Scans")
    parser.add_argument("--version", action="version", version=_version())
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", required=True)

    world = sub.add_parser("world", help="digital twin: build, disturb, import").add_subparsers(
        dest="world_command", required=True)
    build = world.add_parser("build", help="layout file -> world folder")
    build.add_argument("layout", type=Path)
    build.add_argument("-o", "--output", type=Path, required=True)
    build.add_argument("--resolution", type=_positive, help="voxel size in m (default: layout's)")
    build.add_argument("--density", type=_positive,
                       help="reference cloud points per m² (default 10000 = 1 point/cm²)")
    build.add_argument("--seed", type=int, default=0)

    index = world.add_parser("index", help="(re)write a world folder's reference_index.npz")
    index.add_argument("folder", type=Path)

    disturb = world.add_parser("disturb", help="seeded copy of a layout with shifted objects")
    disturb.add_argument("layout", type=Path)
    disturb.add_argument("-o", "--output", type=Path, required=True)
    disturb.add_argument("--version", dest="model_version", choices=["small", "medium", "big"],
                         help="Table 4.3 model version: 1/3 by N(0, 0.01), 2/3 by N(0, 0.25), "
                              "all by N(0, 1) (instead of --ratio/--sigma)")
    disturb.add_argument("--ratio", type=_fraction, help="share of objects shifted (default 0)")
    disturb.add_argument("--sigma", type=float, help="shift std deviation in m (default 0)")
    disturb.add_argument("--movable", choices=["equipment", "all"], default="equipment",
                         help="objects the ratio counts: equipment (default; fences, cable "
                              "channels, pedestals are building structure and stay) or all "
                              "(every object, as the thesis' ratio); a machine's pedestal "
                              "always moves with it")
    disturb.add_argument("--seed", type=int, default=0)
    disturb.add_argument("--shift", action="append", default=[], metavar="NAME:DX:DY[:DYAW]",
                         help="explicit shift of one object (m, m, degrees); repeatable")
    disturb.add_argument("--thesis-shifts", type=int, default=0, metavar="N",
                         help="also shift N random objects by ±0.1–0.2 m as in §4.1.2")

    imp = world.add_parser("import-sdf", help="Gazebo SDF world -> layout + templates (+ build)")
    imp.add_argument("world", type=Path)
    imp.add_argument("-o", "--output", type=Path, required=True)
    imp.add_argument("--resolution", type=_positive, default=0.1)
    imp.add_argument("--density", type=_positive, default=400.0)
    imp.add_argument("--no-build", action="store_true", help="write layout and templates only")

    plan = sub.add_parser("plan", help="prior model -> scan plan (the PK phase, §3.3)")
    plan.add_argument("prior", type=Path,
                      help="world folder, .bt/.ot map, or map_server YAML of a 2D map")
    plan.add_argument("-o", "--output", type=Path, required=True)
    plan.add_argument("--start", type=float, nargs=2, metavar=("X", "Y"),
                      help="robot start in the map frame (default: the world's start)")
    plan.add_argument("--config", type=Path, help="YAML with planner/robot/tls/lidar sections")
    plan.add_argument("--pk-sps", type=int, help="PK scanning positions to plan (per part)")
    plan.add_argument("--first", choices=["start", "best"])
    plan.add_argument("--dims", type=int, choices=[2, 3])
    plan.add_argument("--parts", type=int, help="model division into K parts (§3.4.7)")
    plan.add_argument("--seed", type=int)
    plan.add_argument("--floor-z", type=float, help="floor height (default: detected)")
    plan.add_argument("--traversal", choices=["dense", "castray"])
    plan.add_argument("--visibility", choices=["auto", "2d", "tls", "forward"])
    plan.add_argument("--order", choices=["improved", "greedy"],
                      help="SP order driven: improved (default) or the thesis' greedy one")

    sim = sub.add_parser("simulate", help="a whole mission (PK then NBS) in the simulator")
    sim.add_argument("truth", type=Path, nargs="?",
                     help="built world folder: the hall as it really is")
    sim.add_argument("-o", "--output", type=Path, help="mission folder (new)")
    sim.add_argument("--resume", type=Path, metavar="MISSION_DIR",
                     help="go on with a killed mission from its last scan (nothing else given)")
    sim.add_argument("--prior", type=Path, help="prior for the PK phase (default: the truth)")
    sim.add_argument("--pk-sps", type=int, help="PK scanning positions (0: no prior)")
    sim.add_argument("--max-sps", type=int,
                     help="scanning positions of the whole mission, PK ones included")
    sim.add_argument("--config", type=Path)
    sim.add_argument("--joy-script", type=Path, metavar="FILE",
                     help="timed game-pad events of a scripted operator (YAML, see README)")
    sim.add_argument("--planner", choices=("ess", "frontier"),
                     help="ess: PK + NBS static scans; frontier: the LiDAR-only frontier "
                          "baseline of §4.1 (default: mission.planner of the config)")
    sim.add_argument("--seed", type=int, help="random seed (default 0)")
    sim.add_argument("--cloud-format", choices=("laz", "ply"),
                     help="format of tls/lidar/gathered clouds (default: output.format)")
    sim.add_argument("--full-points", action="store_true", default=None,
                     help="keep every TLS point (output.tls_voxel_m 0: no thinning)")

    info = sub.add_parser("map", help="OctoMap files").add_subparsers(dest="map_command",
                                                                      required=True)
    info_cmd = info.add_parser("info", help="resolution, size and voxel counts of a .bt/.ot map")
    info_cmd.add_argument("map", type=Path)
    project = info.add_parser("project", help="2D projection of a 3D map as a map_server map")
    project.add_argument("map", type=Path, help="world folder or .bt/.ot map")
    project.add_argument("-o", "--output", type=Path, required=True, help="NAME.yaml")
    project.add_argument("--floor-z", type=float, help="floor height (default: detected)")

    ros_commands.add_parsers(sub, _positive)
    evaluation_commands.add_parsers(sub)
    study_commands.add_parsers(sub)

    demo = sub.add_parser("demo", help="build the bundled sample hall and run a whole mission "
                                       "in it (15 PK + 25 NBS scans)")
    demo.add_argument("-o", "--output", type=Path, default=Path("demo"))
    return parser


def _explicit_shifts(specs: list[str]):
    from ess.world.disturb import ExplicitShift

    shifts = []
    for spec in specs:
        parts = spec.split(":")
        try:
            if len(parts) not in (3, 4):
                raise ValueError
            values = [float(p) for p in parts[1:]] + [0.0] * (4 - len(parts))
        except ValueError:
            raise InputError(f"expected NAME:DX:DY[:DYAW], got '{spec}'", field="--shift") from None
        shifts.append(ExplicitShift(parts[0], *values))
    return shifts


def _cmd_world_build(args) -> None:
    from ess.world.build import build_world

    report = build_world(args.layout, args.output, resolution=args.resolution,
                         density=args.density, seed=args.seed, progress=True)
    _print_report(args.output, report)


def _cmd_world_index(args) -> None:
    import time

    from ess.sim.reference_index import write_reference_index

    folder = args.folder
    missing = [n for n in ("model.bt", "reference.ply") if not (folder / n).is_file()]
    if missing:
        raise InputError(f"not a world folder (missing {', '.join(missing)})", path=folder)
    t0 = time.perf_counter()
    path = write_reference_index(folder)
    print(f"{path}: {path.stat().st_size / 1e6:,.1f} MB ({time.perf_counter() - t0:.1f} s)")


def _cmd_world_disturb(args) -> None:
    import numpy as np

    from ess.world import disturb as d
    from ess.world.layout import load_layout, save_layout

    ratio, sigma = args.ratio, args.sigma
    if args.model_version is not None:
        if ratio is not None or sigma is not None:
            raise InputError("--version sets ratio and sigma (Table 4.3): give it or "
                             "--ratio/--sigma, not both", field="--version")
        ratio, sigma = d.THESIS_VERSIONS[args.model_version]
    layout = load_layout(args.layout)
    rng = np.random.default_rng(args.seed)
    explicit = _explicit_shifts(args.shift)
    if args.thesis_shifts:
        explicit += d.explicit_shifts_like_thesis(layout, rng, count=args.thesis_shifts)
    moved = d.disturb_layout(layout, ratio or 0.0, sigma or 0.0, rng, explicit=explicit,
                             movable=args.movable)
    truth = d.shifts_path(args.output)
    save_layout(moved, args.output)
    d.save_shifts(moved, truth)
    n = sum(p != q for p, q in zip(moved.objects, layout.objects))
    eligible = len(d.movable_indices(layout, args.movable))
    print(f"{args.output}: {n} of {len(moved.objects)} objects moved (rule '{args.movable}': "
          f"{d.shift_count(ratio or 0.0, eligible)} of {eligible} drawn, the rest carried along "
          f"or explicit; seed {args.seed}); ground truth {truth}")


def _cmd_world_import_sdf(args) -> None:
    from ess.world.build import build_world
    from ess.world.sdf_import import import_sdf

    layout_path = import_sdf(args.world, args.output, resolution=args.resolution)
    print(f"layout: {layout_path}")
    if not args.no_build:
        world_dir = args.output / "world"
        report = build_world(layout_path, world_dir, density=args.density, progress=True)
        _print_report(world_dir, report)


def _plan_overrides(args) -> dict:
    names = {"pk_sps": "sps", "first": "first", "dims": "dims", "parts": "parts", "seed": "seed",
             "floor_z": "floor_z", "traversal": "traversal", "visibility": "visibility",
             "order": "order"}
    return {f"planner.{key}": getattr(args, attr) for attr, key in names.items()
            if getattr(args, attr) is not None}


def _cmd_plan(args) -> None:
    from ess.config import load_config
    from ess.planning.report import summary_table

    config = load_config(args.config, _plan_overrides(args))
    from ess.planning.run_plan import run_plan

    result = run_plan(args.prior, args.output, config, start=args.start)
    params = result.plan.parameters
    print(f"prior {params['prior']} ({params['prior_kind']}, floor at z = "
          f"{params['floor_z']:.2f} m), {params['candidates']} candidates, "
          f"visibility {params['visibility']}")
    print(summary_table(result.plan))
    for note in result.plan.notes:
        print(f"note: {note}")
    print(f"plan: {args.output}/plan.yaml, plan.csv, plan.png "
          f"({result.timings_s['total']:.1f} s)")


def _cmd_simulate(args) -> None:
    from ess.config import load_config
    from ess.sim.simulate import resume, simulate

    if args.resume is not None:
        given = [f for f, v in (("TRUTH", args.truth), ("-o", args.output),
                                ("--prior", args.prior), ("--pk-sps", args.pk_sps),
                                ("--max-sps", args.max_sps), ("--config", args.config),
                                ("--joy-script", args.joy_script), ("--planner", args.planner),
                                ("--seed", args.seed), ("--cloud-format", args.cloud_format),
                                ("--full-points", args.full_points)) if v is not None]
        if given:
            raise InputError(f"--resume goes on with the mission as it was started: "
                             f"give no {', '.join(given)}", field="--resume")
        reason = resume(args.resume)
        print(f"mission stopped: {reason}")
        print(f"mission folder: {args.resume} (journal.jsonl, coverage.png, static.bt, "
              "the gathered clouds, ...)")
        return
    if args.truth is None or args.output is None:
        raise InputError("give the truth world and -o MISSION_DIR (or --resume MISSION_DIR)",
                         field="simulate")
    overrides = {"nbs.max_sps": args.max_sps,
                 "mission.planner": args.planner, "output.format": args.cloud_format,
                 "output.tls_voxel_m": 0.0 if args.full_points else None}
    pk_sps = args.pk_sps
    if pk_sps is not None and pk_sps < 0:
        raise InputError(f"expected 0 or more, got {pk_sps}", field="--pk-sps")
    if pk_sps:
        overrides["planner.sps"] = pk_sps
    seed = 0 if args.seed is None else args.seed
    overrides["planner.seed"] = seed
    config = load_config(args.config, overrides)
    reason = simulate(args.truth, args.output, config, args.prior, seed,
                      use_pk=pk_sps != 0, joy_script=args.joy_script)
    print(f"mission stopped: {reason}")
    frontier = config.mission.planner == "frontier"
    fmt = config.output.format
    data = f"gathered.{fmt}, lidar.{fmt}" if frontier else f"static.bt, tls.{fmt}"
    print(f"mission folder: {args.output} (journal.jsonl, coverage.png, {data}, ...)")


def _cmd_map_info(args) -> None:
    from ess.maps import FREE, OCCUPIED, DenseGrid, OccupancyMap

    occupancy = OccupancyMap.read(args.map)
    lo, hi = occupancy.bounds()
    grid = DenseGrid.from_map(occupancy, padding=0)
    print(f"{args.map}: resolution {occupancy.resolution:g} m, "
          f"{occupancy.num_leaf_nodes():,} leaves")
    print("  bounds: [{:.2f}, {:.2f}, {:.2f}] .. [{:.2f}, {:.2f}, {:.2f}] m".format(*lo, *hi))
    print(f"  voxels: {grid.count(OCCUPIED):,} occupied, {grid.count(FREE):,} free, "
          f"grid {grid.dims}")


def _cmd_map_project(args) -> None:
    from ess.config import load_config
    from ess.planning.map_export import save_map_server
    from ess.planning.prior import load_prior

    band = tuple(load_config().planner.z_band)
    prior = load_prior(args.map, floor_z=args.floor_z, z_band=band)
    path = save_map_server(prior.grid, args.output)
    print(f"{path}: {prior.grid.width} x {prior.grid.height} cells at {prior.resolution:g} m, "
          f"z {prior.floor_z + band[0]:.2f}..{prior.floor_z + band[1]:.2f} m")


def _cmd_demo(args) -> None:
    """Builds the sample hall (cached), then runs a whole mission in it: 15 PK + 25 NBS SPs."""
    import hashlib
    import shutil

    from ess.config import load_config
    from ess.evaluation.coverage import read_rows
    from ess.resources import config_path
    from ess.sim.simulate import simulate
    from ess.world.build import build_world

    sample_hall = config_path("worlds", "factory_hall.csv")
    hall, stamp = args.output / "hall", args.output / "hall.stamp"
    # The cache is valid for this layout, density and package version.
    digest = hashlib.sha256(sample_hall.read_bytes()).hexdigest()[:16]
    key = f"{digest} {DEMO_DENSITY} {__version__}"
    if (hall / "model.bt").is_file() and stamp.is_file() and stamp.read_text() == key:
        print(f"sample hall already built: {hall}")
    else:
        report = build_world(sample_hall, hall, density=DEMO_DENSITY, progress=True)
        stamp.write_text(key)
        _print_report(hall, report)
    mission = args.output / "mission"
    if mission.exists():  # the demo's own output of an earlier run
        print(f"replacing the earlier demo mission in {mission}")
        shutil.rmtree(mission)
    config = load_config(overrides={"planner.sps": 15, "nbs.max_sps": 40})
    reason = simulate(hall, mission, config, None, seed=0)
    rows = read_rows(mission / "coverage.csv")
    last = rows[-1]
    print(f"mission stopped: {reason}")
    print(f"  {last.scan} scans in {last.t_s / 3600:.1f} h of robot time; similarity of the "
          f"TLS data S = {last.S_tls:.3f}, S_M = {last.SM_tls:.3f}; of the static model "
          f"S = {last.S_static:.3f}")
    print(f"look at: {mission / 'mission.png'} (where it went), {mission / 'coverage.png'} "
          f"(similarity after each scan), {mission / 'plan' / 'plan.png'} (the PK plan), "
          f"{mission / 'journal.jsonl'}")


def _print_report(out: Path, report: dict) -> None:
    counts, truth = report["counts"], report["counts"]["truth"]
    print(f"world folder: {out}  ({report['timings_s']['total']:.1f} s)")
    print(f"  {counts['objects']} objects of {len(counts['kinds'])} kinds, "
          f"{counts['faces']:,} faces, {counts['surface_area_m2']:,.0f} m² of surface")
    print(f"  reference.ply: {counts['reference_points']:,} points at {report['density']:g} /m²")
    print(f"  model.bt: {counts['model_voxels']:,} occupied voxels at {report['resolution']:g} m")
    print(f"  truth.npz: {truth['occupied']:,} occupied, {truth['free']:,} free, "
          f"{truth['interior']:,} interior voxels")
    files = sorted(f for f in report["sizes_bytes"] if "/" not in f)
    print(f"  files: {', '.join(files)}, meshes/")


COMMANDS = {
    ("world", "build"): _cmd_world_build,
    ("world", "index"): _cmd_world_index,
    ("world", "disturb"): _cmd_world_disturb,
    ("world", "import-sdf"): _cmd_world_import_sdf,
    ("plan", None): _cmd_plan,
    ("simulate", None): _cmd_simulate,
    ("map", "info"): _cmd_map_info,
    ("map", "project"): _cmd_map_project,
    ("demo", None): _cmd_demo,
    **ros_commands.COMMANDS,
    **evaluation_commands.COMMANDS,
    **study_commands.COMMANDS,
}


def main(argv: list[str] | None = None) -> int:
    keep_freed_memory()  # before the first big array: see ess.memory
    parser = _parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    sub = getattr(args, "world_command", None) or getattr(args, "map_command", None)
    command = COMMANDS[(args.command, sub)]
    try:
        command(args)
    except InputError as err:
        print(f"ess: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ess: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())

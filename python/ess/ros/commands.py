"""The ROS 2 subcommands of `ess`: robot, sim-robot, replay (parsing and one call each).
Importing this module imports no rclpy: `ess --help` works without ROS."""

from __future__ import annotations

from pathlib import Path


def add_parsers(sub, positive) -> None:
    robot = sub.add_parser("robot", help="run a mission on the robot through ROS 2 and Nav2")
    robot.add_argument("--prior", type=Path,
                       help="digital twin: world folder, .bt/.ot map or map_server YAML")
    robot.add_argument("-o", "--output", type=Path, help="mission folder (new)")
    robot.add_argument("--resume", type=Path, metavar="MISSION_DIR",
                       help="go on with a mission that was killed, from its last scan (its "
                            "prior and config; give no --prior, -o, --config, --*-sps, --seed)")
    robot.add_argument("--config", type=Path, help="YAML with config sections (ros: topics)")
    robot.add_argument("--pk-sps", type=int, help="PK scanning positions (0: no plan)")
    robot.add_argument("--max-sps", type=int, help="scanning positions of the whole mission")
    robot.add_argument("--seed", type=int, help="random seed of the NBS sampling (default 0)")
    robot.add_argument("--sim-time", action="store_true",
                       help="use /clock (ess sim-robot, a Gazebo or a bag player)")
    robot.add_argument("--wait", type=positive, default=60.0, metavar="S",
                       help="seconds to wait for the first pose (default 60)")
    robot.add_argument("--record", type=Path, metavar="BAG",
                       help="also record LiDAR, pose, joy, state and journal into a rosbag2")
    robot.add_argument("--storage", choices=["mcap", "sqlite3"], default="mcap",
                       help="rosbag2 storage of --record (default mcap)")

    sim = sub.add_parser("sim-robot", help="the simulator as a ROS 2 robot (Husky + Nav2 + "
                                           "Ouster) for ess robot")
    sim.add_argument("world", type=Path, help="built world folder: the hall as it really is")
    sim.add_argument("--config", type=Path)
    sim.add_argument("--speed", type=positive, default=1.0,
                     help="simulated seconds per wall second (default 1)")
    sim.add_argument("--seed", type=int, default=0)
    sim.add_argument("--joy-script", type=Path, metavar="FILE",
                     help="timed game-pad events of a scripted operator (YAML)")
    sim.add_argument("--record", type=Path, metavar="BAG",
                     help="record LiDAR, pose, joy and the node's state and journal (rosbag2)")
    sim.add_argument("--storage", choices=["mcap", "sqlite3"], default="mcap",
                     help="rosbag2 storage of --record (default mcap)")
    sim.add_argument("--until-stop", action="store_true",
                     help="exit when the mission's journal says it stopped")
    sim.add_argument("--duration", type=positive, metavar="S", help="exit after S wall seconds")
    sim.add_argument("--blocker", nargs=3, type=float, action="append", default=[],
                     metavar=("X", "Y", "R"),
                     help="a disc the navigation does not see but the robot cannot pass "
                          "(repeatable): Nav2 aborts the goal in front of it")
    sim.add_argument("--lidar-layout", choices=["xyz", "ouster"], default="xyz",
                     help="PointCloud2 point layout (ouster: the Ouster driver's 48-byte points)")

    replay = sub.add_parser("replay", help="rebuild the dynamic model from a rosbag2 and re-run "
                                           "the NBS decisions")
    replay.add_argument("bag", type=Path, help="rosbag2 folder (MCAP or sqlite3)")
    replay.add_argument("-o", "--output", type=Path, required=True, help="output folder (new)")
    replay.add_argument("--config", type=Path,
                        help="config with the ros topics (default: the bag's own)")


def _cmd_robot(args) -> None:
    from ess.config import load_config
    from ess.errors import InputError
    from ess.ros.robot import run_robot

    if args.resume is not None:
        given = [f for f, v in (("--prior", args.prior), ("-o", args.output),
                                ("--config", args.config), ("--pk-sps", args.pk_sps),
                                ("--max-sps", args.max_sps), ("--seed", args.seed))
                 if v is not None]
        if given:
            raise InputError("--resume goes on with the mission as it was started: give no "
                             f"{', '.join(given)}", field="--resume")
        reason = run_robot(None, args.resume, None, use_sim_time=args.sim_time,
                           wait_s=args.wait, record=args.record, storage=args.storage,
                           resume=True)
        output = args.resume
    else:
        if args.prior is None or args.output is None:
            raise InputError("give --prior TWIN and -o MISSION_DIR (or --resume MISSION_DIR)",
                             field="robot")
        if args.pk_sps is not None and args.pk_sps < 0:
            raise InputError(f"expected 0 or more, got {args.pk_sps}", field="--pk-sps")
        config = load_config(args.config, {"nbs.max_sps": args.max_sps})
        reason = run_robot(args.prior, args.output, config, seed=args.seed or 0,
                           pk_sps=args.pk_sps, use_sim_time=args.sim_time, wait_s=args.wait,
                           record=args.record, storage=args.storage)
        output = args.output
    print(f"mission stopped: {reason}")
    print(f"mission folder: {output} (journal.jsonl, static.bt, dynamic.bt, mission.png)")


def _cmd_sim_robot(args) -> None:
    from ess.config import load_config
    from ess.ros.sim_robot_main import run_sim_robot
    from ess.sim.sim_robot import Blocker

    config = load_config(args.config)
    reason = run_sim_robot(args.world, config, speed=args.speed, seed=args.seed,
                           joy_script=args.joy_script, record=args.record,
                           until_stop=args.until_stop, duration_s=args.duration,
                           lidar_layout=args.lidar_layout,
                           blockers=[Blocker(x, y, r) for x, y, r in args.blocker],
                           storage=args.storage)
    print(f"sim-robot: {reason}" + (f"; bag: {args.record}" if args.record else ""))


def _cmd_replay(args) -> None:
    from ess.ros.replay import replay

    report = replay(args.bag, args.output, args.config)
    print(f"replayed {report['clouds_used']} of {report['clouds']} clouds and "
          f"{report['scans']} scans; {report['decisions_same']} of {report['decisions']} "
          f"NBS decisions the same")
    print(f"output: {args.output} (dynamic.bt, static.bt, replay.json, journal.jsonl)")


COMMANDS = {("robot", None): _cmd_robot, ("sim-robot", None): _cmd_sim_robot,
            ("replay", None): _cmd_replay}

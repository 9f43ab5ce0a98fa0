"""Does the ESS node keep up with an Ouster OS0-128 at 10 Hz? EssNode + NbsPhase over ROS 2.

A publisher process (this script with --publisher) sends OS0-128 clouds (128 x 1024 points,
ouster_ros layout, 48 B a point, 6.3 MB, organised, sensor frame) of a 30 x 20 x 8 m box hall
at 10 Hz on wall-clock stamps, each preceded by a nav_msgs/Odometry at the same stamp (the
robot drives along x at 1 m/s). The cloud QoS is the driver's (SensorDataQoS: best effort,
keep last 5) unless --reliability says otherwise; the node subscribes with config/ros.yaml's
QoS. The consumer creates an ess.ros.node.EssNode and an NbsPhase, ticks every 50 ms on the
executor like the controller (ros.step_rate_hz), and gives every cloud node.clouds() returns to
phase.add_cloud. Per cloud: conversion + transform (read_xyz, to_map inside clouds()),
add_cloud, and lag = wall time add_cloud finished - cloud stamp.

Cases: Fast DDS's default transports (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) and an XML
profile (built-in transports off, 64 MB shared memory, UDPv4 on 127.0.0.1 only), each with
the config's cloud selection (one cloud a metre), with every cloud (cloud_min_travel_m 0,
cloud_min_turn_deg 0), and, as the transport's reference, "receive only" (every cloud
converted, none inserted). The reference for add_cloud is the same clouds inserted 1 m apart
in this process without ROS ("offline"); the budget is the 100 ms between two clouds.

Fast DDS loads the XML profile once per process (a second rclpy.init in the same process
keeps the first one's transports), so each transport's consumer is a fresh process (this
script with --consumer) that spawns its publishers; this process only sets the environment,
runs the offline reference, collects and prints. All of it stays on loopback, on a random
ROS_DOMAIN_ID (one per case), with ROS_LOG_DIR in a temporary folder; Fast DDS files left in
/dev/shm by these processes are removed at the end.

    python benchmarks/bench_ros_node.py [--duration S] [--reliability R] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from common import write_json

ROWS, COLUMNS = 128, 1024
RATE_HZ = 10.0
BUDGET_S = 1.0 / RATE_HZ  # a 10 Hz LiDAR: one cloud per 100 ms
SPEED = 1.0  # m/s along x
HALL = ((-15.0, 15.0), (-10.0, 10.0), (0.0, 8.0))  # x, y, z bounds of the hall, map frame
NO_RETURN = 0.10  # share of points without a return (the driver sends zeros)
CLOUD_SPACING_M = 1.0  # distinct clouds, one taken every metre of the path ...
MAX_VARIANTS = 31  # ... at most this many (6.3 MB each)
SENSOR_FRAME = "os_sensor"
TRANSPORTS = ("default", "profile")
EVERY = {"ros.cloud_min_travel_m": 0, "ros.cloud_min_turn_deg": 0}
# name: (config overrides, whether add_cloud runs). "receive only" is the transport's
# reference: every cloud converted by clouds(), nothing inserted.
SELECTIONS = {"receive only": (EVERY, False), "per metre": ({}, True),
              "every cloud": (EVERY, True)}
SHM_PREFIXES = ("fastrtps_", "fastdds_", "fast_datasharing_", "sem.fastrtps_", "sem.fastdds_")

PROFILE_XML = """<?xml version="1.0" encoding="UTF-8"?>
<profiles xmlns="http://www.eprosima.com">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>ess_bench_shm</transport_id>
      <type>SHM</type>
      <segment_size>67108864</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>ess_bench_udp_lo</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="ess_bench_loopback" is_default_profile="true">
    <rtps>
      <builtin>
        <initialPeersList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </initialPeersList>
      </builtin>
      <useBuiltinTransports>false</useBuiltinTransports>
      <userTransports>
        <transport_id>ess_bench_shm</transport_id>
        <transport_id>ess_bench_udp_lo</transport_id>
      </userTransports>
    </rtps>
  </participant>
</profiles>
"""


class Stop(Exception):
    """SIGTERM/SIGINT: leave through the finally blocks."""



def stop_process(proc: subprocess.Popen, timeout_s: float) -> None:
    """SIGTERM, then SIGKILL if it has not gone within timeout_s."""
    if proc.poll() is None:
        proc.terminate()
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()

def _raise_stop(signum, frame):
    raise Stop(signal.Signals(signum).name)


# --- the hall and the clouds -----------------------------------------------------------
def path_ends(duration: float) -> tuple[float, float]:
    """Where the robot starts and stops: centred in the hall, 1 m/s along x."""
    half = SPEED * duration / 2
    return -half, half


def os0_cloud(sensor_xyz, rng: np.random.Generator) -> np.ndarray:
    """(ROWS*COLUMNS, 3) sensor-frame points, row by row (row 0 the top beam), of the box
    hall seen from sensor_xyz (map frame, yaw 0): 90° vertical field of view, 360° a row,
    1 cm range noise, NO_RETURN of the points zeros."""
    elevation = np.radians(np.linspace(45, -45, ROWS))[:, None]
    azimuth = np.linspace(0, 2 * np.pi, COLUMNS, endpoint=False)[None, :]
    d = np.stack([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                  np.sin(elevation) * np.ones_like(azimuth)], axis=-1).reshape(-1, 3)
    reach = np.full(len(d), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for axis, (lo, hi) in enumerate(HALL):
            p = sensor_xyz[axis]
            t = np.where(d[:, axis] > 0, (hi - p) / d[:, axis],
                         np.where(d[:, axis] < 0, (lo - p) / d[:, axis], np.inf))
            reach = np.minimum(reach, t)
    r = reach + rng.normal(0.0, 0.01, len(d))
    pts = d * r[:, None]
    pts[rng.random(len(pts)) < NO_RETURN] = 0.0
    return pts


def hall_clouds(config, duration: float) -> tuple[np.ndarray, list[np.ndarray]]:
    """The clouds the publisher sends (and the offline reference inserts): one taken every
    CLOUD_SPACING_M along the path (at most MAX_VARIANTS), sensor frame; the publisher sends
    the one taken nearest the robot's pose."""
    from ess.ros.intake import CloudIntake

    mount = CloudIntake(config)  # only its base -> sensor arithmetic
    x0, x1 = path_ends(duration)
    lo, hi = HALL[0][0] + 1.0, HALL[0][1] - 1.0
    a, b = max(x0, lo), min(x1, hi)
    n = min(MAX_VARIANTS, int(math.floor((b - a) / CLOUD_SPACING_M)) + 1)
    spots = np.linspace(a, b, max(n, 1))
    rng = np.random.default_rng(7)
    return spots, [os0_cloud(mount.sensor_pose((x, 0.0, 0.0, 0.0))[:3], rng) for x in spots]


def offline_add_cloud(duration: float) -> list[float]:
    """Reference without ROS: add_cloud of the hall's clouds one metre apart, in this
    process, with nothing else running; seconds per cloud."""
    from ess.config import load_config
    from ess.planning.nbs.phase import NbsPhase
    from ess.ros.intake import CloudIntake

    config = load_config(overrides={"ros.pose_type": "odometry"})
    intake = CloudIntake(config)
    phase = NbsPhase(config, 0.1, 0.0, (0.0, 0.0), np.random.default_rng(0))
    spots, clouds = hall_clouds(config, duration)
    times = []
    for x, pts in zip(spots, clouds):
        sensor = intake.sensor_pose((x, 0.0, 0.0, 0.0))
        pts = intake.to_map(pts, sensor)
        t0 = time.perf_counter()
        phase.add_cloud(pts, sensor)
        times.append(time.perf_counter() - t0)
    return times


# --- the publisher process ---------------------------------------------------------------
def run_publisher(args) -> int:
    began = time.monotonic()
    signal.signal(signal.SIGTERM, _raise_stop)
    signal.signal(signal.SIGINT, _raise_stop)
    from ess.config import load_config
    from ess.ros.env import require_rclpy

    rclpy = require_rclpy()
    from ess.ros.messages import pose_message
    from ess.ros.pointcloud2 import ros_cloud, stamp_msg
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions

    config = load_config(overrides={"ros.pose_type": "odometry"})
    ros = config.ros
    x0, _ = path_ends(args.duration)
    spots, points = hall_clouds(config, args.duration)
    clouds = [ros_cloud(p, SENSOR_FRAME, 0, layout="ouster", height=ROWS) for p in points]
    del points

    rclpy.init(domain_id=args.domain, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("ouster_bench_publisher")
    reliability = (ReliabilityPolicy.RELIABLE if args.reliability == "reliable"
                   else ReliabilityPolicy.BEST_EFFORT)
    # ouster_ros publishes with rclcpp::SensorDataQoS(): keep last 5, volatile
    cloud_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5, reliability=reliability,
                           durability=DurabilityPolicy.VOLATILE)
    cloud_pub = node.create_publisher(type(clouds[0]), ros.lidar_topic, cloud_qos)
    pose_pub = node.create_publisher(type(pose_message("odometry", 0, 0, 0, 0, "", stamp_msg(0))),
                                     ros.pose_topic, 50)
    out = {"published": 0, "poses": [], "publish_ms": [], "late_ticks": 0, "matched": False,
           "ready_after_s": round(time.monotonic() - began, 2)}
    try:
        end = time.monotonic() + 20.0
        while time.monotonic() < end:
            for key, pub in (("cloud_matched_after_s", cloud_pub),
                             ("pose_matched_after_s", pose_pub)):
                if key not in out and pub.get_subscription_count():
                    out[key] = round(time.monotonic() - began, 2)
            if cloud_pub.get_subscription_count() and pose_pub.get_subscription_count():
                out["matched"] = True
                out["matched_after_s"] = round(time.monotonic() - began, 2)
                break
            time.sleep(0.05)
        time.sleep(0.5)  # the subscriber's side of the match, too
        n = int(round(args.duration * RATE_HZ))
        start_mono, start_wall = time.monotonic(), time.time_ns()
        for i in range(n):
            wait = start_mono + i / RATE_HZ - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            elif wait < -0.5 / RATE_HZ:
                out["late_ticks"] += 1
            stamp = time.time_ns()
            x = x0 + SPEED * (stamp - start_wall) * 1e-9
            pose = pose_message("odometry", x, 0.0, 0.0, 0.0, ros.map_frame, stamp_msg(stamp))
            pose.twist.twist.linear.x = SPEED
            msg = clouds[int(np.argmin(np.abs(spots - x)))]
            msg.header.stamp = stamp_msg(stamp)
            t0 = time.perf_counter()
            pose_pub.publish(pose)
            cloud_pub.publish(msg)
            out["publish_ms"].append((time.perf_counter() - t0) * 1e3)
            out["poses"].append([stamp, x])
            out["published"] += 1
        time.sleep(0.5)  # reliable resends of the last ones
    except Stop:
        out["stopped"] = True
    finally:
        node.destroy_node()
        rclpy.shutdown()
        print(json.dumps(out), flush=True)
    return 0


# --- the consumer process ----------------------------------------------------------------
def wanted_clouds(config, poses) -> int:
    """How many of the published clouds the selection wants when every one arrives: the
    rule of ess.ros.intake (the first; then each after the sensor moved cloud_min_travel_m
    or turned cloud_min_turn_deg since the last one used; both 0: every cloud)."""
    from ess.ros.intake import CloudIntake

    ros, mount = config.ros, CloudIntake(config)
    every = ros.cloud_min_travel_m == 0 and ros.cloud_min_turn_deg == 0
    last, wanted = None, 0
    for _, x in poses:
        sensor = mount.sensor_pose((x, 0.0, 0.0, 0.0))
        if last is not None and not every:
            moved = math.hypot(sensor[0] - last[0], sensor[1] - last[1])
            turned = abs(math.degrees(math.remainder(sensor[3] - last[3], 2 * math.pi)))
            if not ((ros.cloud_min_travel_m > 0 and moved >= ros.cloud_min_travel_m) or
                    (ros.cloud_min_turn_deg > 0 and turned >= ros.cloud_min_turn_deg)):
                continue
        last, wanted = sensor, wanted + 1
    return wanted


def run_case(rclpy, transport: str, selection: str, domain: int, args) -> dict:
    from ess.config import load_config
    from ess.planning.nbs.phase import NbsPhase
    from ess.ros.node import EssNode
    from rclpy.clock import Clock as RosClock
    from rclpy.clock import ClockType
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    selected, process = SELECTIONS[selection]
    overrides = {"ros.pose_type": "odometry", **selected}
    if args.reliability:
        overrides["ros.lidar_reliability"] = args.reliability
    config = load_config(overrides=overrides)
    reliability = config.ros.lidar_reliability
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    rclpy.init(domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    node = EssNode(config, name="ess")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    phase = NbsPhase(config, 0.1, 0.0, (0.0, 0.0), np.random.default_rng(0))

    # conversion = from the cloud's sensor pose (just before read_xyz) to the end of to_map
    intake, mark, conversions = node.intake, [0.0], []
    sensor_pose, to_map = intake.sensor_pose, intake.to_map

    def timed_sensor_pose(base):
        out = sensor_pose(base)
        mark[0] = time.perf_counter()
        return out

    def timed_to_map(points, sensor):
        out = to_map(points, sensor)
        conversions.append(time.perf_counter() - mark[0])
        return out

    pose_lags = []
    add_pose = intake.add_pose

    def timed_add_pose(stamp_ns, pose):  # the pose's transport latency
        pose_lags.append(time.time() - stamp_ns * 1e-9)
        return add_pose(stamp_ns, pose)

    intake.sensor_pose, intake.to_map = timed_sensor_pose, timed_to_map
    intake.add_pose = timed_add_pose
    adds, lags, used_x = [], [], []
    busy = [0.0]

    def tick():
        t_in = time.perf_counter()
        clouds = node.clouds()
        for cloud in clouds:
            if process:
                t0 = time.perf_counter()
                phase.add_cloud(cloud.points, cloud.sensor_pose)
                adds.append(time.perf_counter() - t0)
            stamp_s = cloud.stamp_ns * 1e-9 if getattr(cloud, "stamp_ns", 0) else cloud.t
            lags.append(time.time() - stamp_s)
            used_x.append(float(cloud.sensor_pose[0]))
        busy[0] += time.perf_counter() - t_in

    node.create_timer(1.0 / config.ros.step_rate_hz, tick,
                      clock=RosClock(clock_type=ClockType.STEADY_TIME))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    cmd = [sys.executable, str(Path(__file__).resolve()), "--publisher",
           "--duration", str(args.duration), "--domain", str(domain),
           "--reliability", reliability]
    case_began = time.monotonic()
    pub = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, text=True)
    report = None
    try:
        deadline = time.monotonic() + args.duration + 40.0
        exited_at = None
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            if exited_at is None and pub.poll() is not None:
                exited_at = time.monotonic()
            if exited_at is not None and time.monotonic() - exited_at > 1.0:
                break  # the last clouds through clouds() and add_cloud
        if pub.poll() is None:
            pub.terminate()
        stdout, _ = pub.communicate(timeout=10)
        lines = [line for line in stdout.splitlines() if line.startswith("{")]
        report = json.loads(lines[-1]) if lines else None
    finally:
        stop_process(pub, 5)
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    case_ended = time.monotonic()
    if report is None:
        raise RuntimeError(f"the publisher of {transport}/{selection} reported nothing "
                           f"(exit {pub.returncode})")
    if not report["matched"]:
        raise RuntimeError(f"{transport}/{selection}: the publisher never saw the node")

    counts = intake.counts
    published = report["published"]
    wanted = wanted_clouds(config, report["poses"])
    work = (float(np.median(conversions)) + (float(np.median(adds)) if adds else 0.0)
            if conversions else None)
    gaps = np.diff(used_x) if len(used_x) > 1 else np.array([])

    def ms(values, q):
        return round(float(np.percentile(values, q)) * 1e3, 2) if len(values) else None

    return {
        "transport": transport, "selection": selection, "domain_id": domain,
        "reliability": reliability, "duration_s": args.duration,
        "published": published, "received": counts.received, "used": counts.used,
        "skipped": counts.skipped, "no_pose": counts.no_pose, "wanted": wanted,
        "poses_received": len(intake.poses.stamps),
        "add_cloud_runs": process, "processed": len(lags),
        "received_fraction": round(counts.received / published, 4) if published else None,
        "processed_fraction": round(len(lags) / wanted, 4) if wanted else None,
        "pose_lag_median_ms": ms(pose_lags, 50), "pose_lag_p95_ms": ms(pose_lags, 95),
        "lag_median_ms": ms(lags, 50), "lag_p95_ms": ms(lags, 95), "lag_max_ms": ms(lags, 100),
        "conversion_median_ms": ms(conversions, 50), "add_cloud_median_ms": ms(adds, 50),
        "add_cloud_p95_ms": ms(adds, 95),
        "work_budget_fraction": None if work is None else round(work / BUDGET_S, 3),
        "consumer_busy_fraction": round(busy[0] / args.duration, 3),
        "max_gap_between_used_m": round(float(gaps.max()), 2) if len(gaps) else None,
        "publish_median_ms": round(float(np.median(report["publish_ms"])), 2)
        if report["publish_ms"] else None,
        "publisher_late_ticks": report["late_ticks"],
        "publisher": {k: v for k, v in report.items() if k not in ("poses", "publish_ms")},
        "case_wall_s": round(case_ended - case_began, 2),
    }


def run_consumer(args) -> int:
    signal.signal(signal.SIGTERM, _raise_stop)
    signal.signal(signal.SIGINT, _raise_stop)
    from ess.ros.env import require_rclpy

    rclpy = require_rclpy()
    results = []
    try:
        for i, selection in enumerate(SELECTIONS):
            results.append(run_case(rclpy, args.consumer, selection, args.domain + i, args))
    except Stop:
        pass
    Path(args.result).write_text(json.dumps(results))
    return 0 if len(results) == len(SELECTIONS) else 1


# --- this process: environment, cases, table, clean-up -----------------------------------
def shm_listing() -> dict[str, float]:
    try:
        names = os.listdir("/dev/shm")
    except FileNotFoundError:
        return {}
    out = {}
    for name in names:
        if name.startswith(SHM_PREFIXES):
            try:
                out[name] = os.stat(f"/dev/shm/{name}").st_mtime
            except FileNotFoundError:
                pass
    return out


def _locked(path: str) -> bool:
    import fcntl

    try:
        with open(path, "ab") as f:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return False
    except OSError:
        return True


def clean_shm(before: dict[str, float], started: float) -> list[str]:
    """Removes the Fast DDS shared-memory files that appeared during the run and that no
    live process holds (their _el/_sl lock files are free), as `fastdds shm clean` does."""
    removed = []
    new = {n for n, m in shm_listing().items() if n not in before and m >= started - 1.0}
    for name in sorted(new):
        if name.endswith(("_el", "_sl")) or name.startswith("sem."):
            continue
        locks = [f"/dev/shm/{name}{s}" for s in ("_el", "_sl")
                 if os.path.exists(f"/dev/shm/{name}{s}")]
        if any(_locked(lock) for lock in locks):
            continue  # still in use (not ours, or not yet closed)
        for path in [f"/dev/shm/{name}", *locks]:
            try:
                os.remove(path)
                removed.append(os.path.basename(path))
            except FileNotFoundError:
                pass
    for name in sorted(new):  # port mutexes whose port is gone; lock files left alone
        path = f"/dev/shm/{name}"
        if name.startswith("sem.") and name.endswith("_mutex"):
            port = name[len("sem."):-len("_mutex")]
            if not os.path.exists(f"/dev/shm/{port}") and os.path.exists(path):
                os.remove(path)
                removed.append(name)
        elif name.endswith(("_el", "_sl")) and not os.path.exists(path[:-3]) \
                and os.path.exists(path) and not _locked(path):
            os.remove(path)
            removed.append(name)
    return removed


def transport_env(base: dict, transport: str, profile: Path) -> dict:
    env = dict(base)
    for key in ("FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE",
                "FASTDDS_BUILTIN_TRANSPORTS", "ROS_STATIC_PEERS", "RMW_IMPLEMENTATION"):
        env.pop(key, None)
    if transport == "default":
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    else:  # LOCALHOST would rewrite the profile's transports (ros2-wheels.md, trap 5)
        env.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
        env["FASTDDS_DEFAULT_PROFILES_FILE"] = str(profile)
    return env


def fmt(value, spec: str, width: int) -> str:
    return f"{'-':>{width}s}" if value is None else f"{value:{width}{spec}}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0,
                        help="seconds of publishing per case (6 cases)")
    parser.add_argument("--reliability", choices=("best_effort", "reliable"),
                        help="of the cloud publisher and the node's subscription "
                             "(default: the config's lidar_reliability)")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--publisher", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--consumer", choices=TRANSPORTS, help=argparse.SUPPRESS)
    parser.add_argument("--domain", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--result", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.duration < 2:
        parser.error("--duration must be >= 2 s")
    if args.publisher:
        return run_publisher(args)
    if args.consumer:
        return run_consumer(args)

    load_before = os.getloadavg()[0]
    print("add_cloud offline reference ...", file=sys.stderr, flush=True)
    offline = offline_add_cloud(args.duration)
    started = time.time()
    shm_before = shm_listing()
    base_domain = random.randint(100, 199 - len(TRANSPORTS) * len(SELECTIONS) + 1)
    results, failures = [], []
    with tempfile.TemporaryDirectory(prefix="ess_bench_ros_") as tmp:
        tmp = Path(tmp)
        profile = tmp / "fastdds_loopback.xml"
        profile.write_text(PROFILE_XML)
        (tmp / "log").mkdir()
        os.environ.update(ROS_DOMAIN_ID=str(base_domain), ROS_LOG_DIR=str(tmp / "log"),
                          ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        for key in ("ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS", "FASTDDS_DEFAULT_PROFILES_FILE",
                    "FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_BUILTIN_TRANSPORTS"):
            os.environ.pop(key, None)
        try:
            for i, transport in enumerate(TRANSPORTS):
                domain = base_domain + i * len(SELECTIONS)
                out = tmp / f"{transport}.json"
                env = transport_env(os.environ, transport, profile)
                env["ROS_DOMAIN_ID"] = str(domain)
                cmd = [sys.executable, str(Path(__file__).resolve()), "--consumer", transport,
                       "--domain", str(domain), "--duration", str(args.duration),
                       "--result", str(out)]
                if args.reliability:
                    cmd += ["--reliability", args.reliability]
                print(f"{transport} transports: {len(SELECTIONS)} x {args.duration:g} s "
                      f"(ROS_DOMAIN_ID {domain}..{domain + len(SELECTIONS) - 1}) ...",
                      file=sys.stderr, flush=True)
                child = subprocess.Popen(cmd, env=env)
                try:
                    child.wait(timeout=len(SELECTIONS) * (args.duration + 60))
                except (subprocess.TimeoutExpired, KeyboardInterrupt) as exc:
                    if isinstance(exc, KeyboardInterrupt):
                        failures.append("interrupted")
                    stop_process(child, 15)
                got = json.loads(out.read_text()) if out.is_file() else []
                results += got
                if child.returncode or len(got) < len(SELECTIONS):
                    failures.append(f"{transport}: consumer exit {child.returncode}")
        finally:
            removed = clean_shm(shm_before, started)

    if not results:
        print("no case finished: " + "; ".join(failures), file=sys.stderr)
        return 1
    offline_ms = float(np.median(offline)) * 1e3
    print(f"OS0-128 {ROWS} x {COLUMNS} points x 48 B (6.3 MB) at {RATE_HZ:g} Hz, "
          f"{args.duration:g} s a case, robot at {SPEED:g} m/s, cloud QoS "
          f"{results[0]['reliability']}, {os.cpu_count()} cores (load {load_before:.1f} before)\n"
          f"add_cloud offline (no ROS, {len(offline)} clouds 1 m apart): median "
          f"{offline_ms:.0f} ms")
    print(f"{'transport':9s} {'selection':12s} {'pub':>4s} {'recv':>4s} {'used':>4s} "
          f"{'recv/pub':>8s} {'done/want':>9s} {'lag p50':>8s} {'lag p95':>8s} "
          f"{'pose p95':>8s} {'conv ms':>7s} {'add ms':>7s} {'vs offl':>7s} {'of 100ms':>8s}")
    for r in results:
        add = r["add_cloud_median_ms"]
        ratio = f"{'-':>7s}" if add is None else f"{add / offline_ms:6.2f}x"
        print(f"{r['transport']:9s} {r['selection']:12s} {r['published']:4d} "
              f"{r['received']:4d} {r['used']:4d} "
              f"{fmt(r['received_fraction'], '.1%', 8)} {fmt(r['processed_fraction'], '.1%', 9)} "
              f"{fmt(r['lag_median_ms'], '.0f', 8)} {fmt(r['lag_p95_ms'], '.0f', 8)} "
              f"{fmt(r['pose_lag_p95_ms'], '.0f', 8)} "
              f"{fmt(r['conversion_median_ms'], '.1f', 7)} {fmt(add, '.0f', 7)} "
              f"{ratio} {fmt(r['work_budget_fraction'], '.0%', 8)}")
    print("default: Fast DDS's built-in transports, discovery LOCALHOST; profile: the XML "
          "profile (64 MB shared memory, UDPv4 on 127.0.0.1)\n"
          "done/want: clouds add_cloud took (receive only: converted) / clouds the selection "
          "wants of all published\n"
          "lag: add_cloud (receive only: clouds()) finished - cloud stamp, ms; pose p95: "
          "arrival - stamp of the poses, ms\n"
          "vs offl: median add_cloud / the offline one; of 100ms: (median conv + median add) "
          "/ the 100 ms between clouds")
    if removed:
        print(f"(removed {len(removed)} Fast DDS shared-memory files left in /dev/shm)")
    write_json(args.json, {"cases": results, "rows": ROWS, "columns": COLUMNS,
                           "rate_hz": RATE_HZ, "speed_m_s": SPEED, "duration_s": args.duration,
                           "cpu_count": os.cpu_count(), "load_average_before": load_before,
                           "offline_add_cloud_median_ms": round(offline_ms, 2),
                           "offline_add_cloud_ms": [round(t * 1e3, 2) for t in offline],
                           "shm_removed": removed, "failures": failures})
    if failures:
        print("failed: " + "; ".join(failures), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

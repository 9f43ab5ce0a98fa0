"""Whole missions over real DDS: `ess robot` and `ess sim-robot` in two processes (§3.5).

Loopback only (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST), a random ROS_DOMAIN_ID per test,
ROS logs in the test's folder. The simulated clock runs SPEED times faster than the wall.
"""

import json
import os
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

pytest.importorskip("rclpy")
pytest.importorskip("nav2_msgs")

from ess.journal import read_journal  # noqa: E402
from ess.maps import OccupancyMap  # noqa: E402

SPEED = 30.0
# Coarse sensors and a small candidate set (as test_controller.py): the ROS path is under
# test. Every cloud is used and none is lost, so the replay can rebuild the same model.
CONFIG = {
    "planner": {"candidate_step_m": 1.0, "candidate_offset_m": 0.5, "sps": 3},
    "robot": {"inflation_radius_m": 0.4},
    "tls": {"preset": "BLK360-0.11"},
    "lidar": {"h_step_deg": 1.0, "v_step_deg": 2.0},
    "nbs": {"candidates": 12, "min_candidates": 4, "neighbourhood_m": 8.0,
            "gain_step_deg": 3.0, "gain_threshold": 50, "max_sps": 5},
    "ros": {"lidar_reliability": "reliable", "lidar_depth": 100, "cloud_min_travel_m": 0.0,
            "cloud_min_turn_deg": 0.0, "pose_type": "odometry", "pose_topic": "/sim/odom"},
}
SCAN_S = 130.0  # BLK360-0.11
MISSION_S = 150  # wall seconds a test mission may take at most


class Ros:
    """Two ESS processes on one private DDS domain."""

    def __init__(self, tmp_path):
        self.dir = tmp_path
        self.config = tmp_path / "config.yaml"
        self.configure()
        (tmp_path / "ros_logs").mkdir()
        self.env = {**os.environ, "ROS_DOMAIN_ID": str(random.randint(100, 199)),
                    "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                    "ROS_LOG_DIR": str(tmp_path / "ros_logs"), "PYTHONUNBUFFERED": "1"}
        self.procs = []

    def configure(self, **sections):
        merged = {k: {**v, **sections.get(k, {})} for k, v in CONFIG.items()}
        self.config.write_text(yaml.safe_dump(merged))

    def start(self, name, *args):
        out = open(self.dir / f"{name}.log", "w")  # noqa: SIM115 - closed with the process
        proc = subprocess.Popen([sys.executable, "-m", "ess.cli", *map(str, args)],
                                env=self.env, stdout=out, stderr=subprocess.STDOUT)
        self.procs.append((proc, out))
        return proc

    def sim_robot(self, world, *extra, speed=SPEED):
        return self.start("sim", "sim-robot", world, "--config", self.config, "--speed", speed,
                          "--until-stop", *extra)

    def robot(self, prior, *extra):
        return self.start("robot", "robot", "--prior", prior, "-o", self.dir / "m",
                          "--config", self.config, "--sim-time", "--wait", 60, *extra)

    def log(self, name):
        return (self.dir / f"{name}.log").read_text()

    def close(self):
        for proc, out in self.procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            out.close()


@pytest.fixture
def ros(tmp_path):
    r = Ros(tmp_path)
    yield r
    r.close()


def run(pair, world, joy=None, sim_args=(), robot_args=(), speed=SPEED, **sections):
    pair.configure(**sections)
    extra = list(sim_args)
    if joy is not None:
        (pair.dir / "joy.yaml").write_text(yaml.safe_dump(joy))
        extra += ["--joy-script", pair.dir / "joy.yaml"]
    sim = pair.sim_robot(world, *extra, speed=speed)
    robot = pair.robot(world, *robot_args)
    assert robot.wait(MISSION_S) == 0, pair.log("robot")
    assert sim.wait(30) == 0, pair.log("sim")
    return read_journal(pair.dir / "m" / "journal.jsonl")


SERVICE_CALL = """
import sys
from ess.ros.env import require_rclpy
rclpy = require_rclpy()
from std_srvs.srv import Trigger
rclpy.init()
node = rclpy.create_node("ess_test_client")
client = node.create_client(Trigger, sys.argv[1])
assert client.wait_for_service(timeout_sec=20), "no service " + sys.argv[1]
future = client.call_async(Trigger.Request())
rclpy.spin_until_future_complete(node, future, timeout_sec=20)
print(future.result().success, future.result().message)
rclpy.shutdown()
"""


LATCHED_ECHO = """
import json, sys, time
from ess.ros.env import require_rclpy
rclpy = require_rclpy()
from ess.ros.node import latched
from nav_msgs.msg import OccupancyGrid, Path
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray
rclpy.init()
node = rclpy.create_node("ess_test_echo")
got = {}
def keep(name, summary):
    return lambda msg: got.__setitem__(name, summary(msg))
for topic, kind, summary in [
        ("/ess/state", String, lambda m: m.data),
        ("/ess/grid", OccupancyGrid, lambda m: [m.info.width, m.info.height, m.header.frame_id]),
        ("/ess/pk_path", Path, lambda m: len(m.poses)),
        ("/ess/scan_positions", MarkerArray, lambda m: len(m.markers)),
        ("/ess/dynamic_model", PointCloud2, lambda m: m.width)]:
    node.create_subscription(kind, topic, keep(topic, summary), latched())
end = time.monotonic() + 30
while len(got) < 5 and time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.1)
print(json.dumps(got))
rclpy.shutdown()
"""


def call(ros, service):
    """Calls a std_srvs/Trigger service from a third process; returns its message."""
    done = subprocess.run([sys.executable, "-c", SERVICE_CALL, service], env=ros.env,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def wait_for(journal, test, timeout=MISSION_S):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if journal.is_file() and any(map(test, read_journal(journal))):
            return
        time.sleep(0.2)
    raise AssertionError("the journal never showed it")


def transitions(events):
    return [(e["from"], e["to"], e["cause"]) for e in events if e["event"] == "state"]


def has(events, src, dst, cause_part=""):
    return any(a == src and b == dst and cause_part in c for a, b, c in transitions(events))


def voxels(path, which):
    centres = getattr(OccupancyMap.read(path), which)()
    return set(map(tuple, np.round(centres / 0.05).astype(int)))


def test_mission_over_dds_completes_and_replays_to_the_same_model(ros, small_world):
    events = run(ros, small_world, sim_args=["--record", ros.dir / "bag"],
                 robot_args=["--record", ros.dir / "node_bag", "--storage", "sqlite3"])
    folder = ros.dir / "m"
    for name in ("config.yaml", "journal.jsonl", "plan/plan.yaml", "plan/plan.png",
                 "static.bt", "dynamic.bt", "trajectory.csv", "lidar.laz", "mission.png"):
        assert (folder / name).is_file(), name
    scans = [e for e in events if e["event"] == "scan"]
    assert [s["phase"] for s in scans] == ["PK", "PK", "PK", "NBS", "NBS"]
    assert events[-1]["event"] == "stop" and events[-1]["reason"] == "reached 5 scanning positions"
    assert transitions(events)[-1][1] == "IDLE"
    assert has(events, "END_OF_EXPERIMENT", "IDLE", "at the start")  # Nav2 says: home again
    route = np.loadtxt(folder / "trajectory.csv", delimiter=",", skiprows=1)
    reach = np.hypot(*(route[:, 1:3] - events[0]["start"]).T)
    assert reach.max() > 8.0  # the believed poses went round the hall
    plan = yaml.safe_load((folder / "plan" / "plan.yaml").read_text())
    assert len(plan["scanning_positions"]) == 3

    # Both bags, the simulator's (MCAP) and the node's own (sqlite3), replay to the live run.
    for bag in ("bag", "node_bag"):
        out = ros.dir / f"replay_{bag}"
        done = subprocess.run([sys.executable, "-m", "ess.cli", "replay", ros.dir / bag, "-o",
                               out, "--config", ros.config], env=ros.env, capture_output=True,
                              text=True)
        assert done.returncode == 0, done.stderr
        report = yaml.safe_load((out / "replay.json").read_text())
        assert report["scans"] == 5 and report["decisions"] == 2
        assert report["decisions_same"] == 2, report["different"]
        assert report["model_clouds"] == events[-1]["clouds"]
        for which in ("occupied_centers", "free_centers"):
            live = voxels(folder / "dynamic.bt", which)
            assert live and live == voxels(out / "dynamic.bt", which), (bag, which)
        assert voxels(folder / "static.bt", "occupied_centers") == voxels(
            out / "static.bt", "occupied_centers")


def test_teleop_home_and_resume_over_dds(ros, small_world):
    # The first scan ends at 130 s; the robot then drives about 9 m (9 s) to the second SP.
    # A tenfold clock: the pad → node → Nav2 cancel → robot chain takes 0.1-0.2 s of wall
    # time, which must stay well inside the drive.
    joy = [{"t": SCAN_S + 3, "hold": ["LT"], "for": 20},  # mid-move: stop, teleop, release
           {"t": SCAN_S + 60, "hold": ["RT", "X"], "for": 5},  # home and pause
           {"t": SCAN_S + 100, "hold": ["RT", "START"], "for": 5},  # clear the local costmap
           {"t": SCAN_S + 120, "hold": ["RT", "B"], "for": 5}]  # resume
    events = run(ros, small_world, joy=joy, speed=10.0, nbs={"max_sps": 3})
    assert has(events, "MOVING", "TELEOP", "LT held")
    assert has(events, "TELEOP", "MOVING", "teleop released")
    stop = next(e for e in events if e["event"] == "state" and e["to"] == "TELEOP")
    here = np.loadtxt(ros.dir / "m" / "trajectory.csv", delimiter=",", skiprows=1)
    held = here[(here[:, 0] > stop["t"] + 5) & (here[:, 0] < stop["t"] + 15)]
    assert len(held) == 0 or np.ptp(held[:, 1]) < 0.1  # it stood while LT was held
    assert has(events, "SCANNING", "END_OF_EXPERIMENT", "operator: X")
    assert has(events, "END_OF_EXPERIMENT", "IDLE", "at the start; paused")
    assert has(events, "IDLE", "READY_TO_MOVE", "operator: B (resume)")
    assert sum(e["event"] == "scan" for e in events) == 3
    assert events[-1]["event"] == "stop"
    assert "1 local costmap clears" in ros.log("sim")  # Start → ClearEntireCostmap


def test_an_aborted_goal_gets_stuck_and_backtracks_over_dds(ros, small_world):
    # On the way from the start (1.55, 1.55) east to the second SP: Nav2 cannot see it.
    # Unattended: each scan counts as finished after a fixed time, long before the operator.
    events = run(ros, small_world, sim_args=["--blocker", 5.5, 1.55, 0.3], nbs={"max_sps": 2},
                 ros={"scan_time_s": 20.0})
    first = next(e for e in events if e["event"] == "state" and e["to"] == "READY_TO_MOVE")
    assert 20.0 <= first["t"] < 40.0 and first["cause"] == "scan finished"
    assert any(e["event"] == "goal_aborted" for e in events)
    for src, dst, cause in [("MOVING", "STUCK", "robot stuck reported"),
                            ("STUCK", "STOPPED", "stop confirmed"),
                            ("STOPPED", "GOING_BACK", "safe target confirmed"),
                            ("GOING_BACK", "SCANNING", "safe target")]:
        assert has(events, src, dst, cause), (src, dst, transitions(events))
    second = [e for e in events if e["event"] == "scan"][1]
    assert second["x"] < 5.5 - 1.5  # went back, away from the blocker


def test_services_then_sigterm_stops_the_robot_and_keeps_the_journal(ros, small_world):
    ros.configure(tls={"scan_duration_s": 3000.0})  # the operator would press A much later
    ros.sim_robot(small_world)
    robot = ros.robot(small_world)
    journal = ros.dir / "m" / "journal.jsonl"
    wait_for(journal, lambda e: e["event"] == "scan")
    assert call(ros, "/ess/scan_done") == "True scan finished"  # instead of A
    wait_for(journal, lambda e: e["event"] == "state" and e["to"] == "MOVING")
    assert call(ros, "/ess/pause") == "True holding"
    wait_for(journal, lambda e: e["event"] == "state" and "pause requested" in e["cause"])
    # What RViz would show, latched: a late subscriber gets it all.
    echo = subprocess.run([sys.executable, "-c", LATCHED_ECHO], env=ros.env,
                          capture_output=True, text=True, timeout=90)
    shown = json.loads(echo.stdout.strip().splitlines()[-1])
    assert shown["/ess/state"] == "TELEOP"
    assert shown["/ess/grid"][2] == "map" and min(shown["/ess/grid"][:2]) > 50
    assert shown["/ess/pk_path"] == 3 and shown["/ess/scan_positions"] > 6
    assert shown["/ess/dynamic_model"] > 1000  # occupied voxel centres
    assert call(ros, "/ess/resume") == "True released"
    wait_for(journal, lambda e: e["event"] == "state" and e["from"] == "TELEOP")
    robot.send_signal(signal.SIGTERM)
    assert robot.wait(30) == 0, ros.log("robot")
    events = read_journal(journal)
    assert events[-1]["event"] == "stop" and events[-1]["reason"] == "stopped by SIGTERM"
    assert len(journal.read_text().splitlines()) == len(events)  # no line cut off
    for name in ("dynamic.bt", "static.bt", "trajectory.csv", "lidar.laz", "mission.png"):
        assert (ros.dir / "m" / name).is_file(), name
    assert "Traceback" not in ros.log("robot")


def test_no_pose_is_one_line_and_no_mission_folder(ros, small_world):
    robot = ros.start("robot", "robot", "--prior", small_world, "-o", ros.dir / "m",
                      "--config", ros.config, "--wait", 2)
    assert robot.wait(60) == 2
    log = ros.log("robot").strip().splitlines()
    assert log[-1].startswith("ess: error: topic /sim/odom") and "no pose within 2 s" in log[-1]
    assert "Traceback" not in ros.log("robot") and not (ros.dir / "m").exists()


def test_robot_killed_mid_mission_resumes_from_its_last_scan(ros, small_world):
    ros.sim_robot(small_world)
    robot = ros.robot(small_world)
    folder = ros.dir / "m"
    journal = folder / "journal.jsonl"
    wait_for(journal, lambda e: e["event"] == "scan" and e["index"] == 2)
    wait_for(journal, lambda e: e["event"] == "state" and e["to"] == "MOVING"
             and e["t"] > SCAN_S * 2)  # on its way to the third SP
    robot.send_signal(signal.SIGKILL)
    robot.wait(30)
    assert (folder / "checkpoint.pkl").is_file()
    again = ros.start("robot2", "robot", "--resume", folder, "--sim-time", "--wait", 60)
    assert again.wait(MISSION_S) == 0, ros.log("robot2")
    events = read_journal(journal)
    resumed = next(i for i, e in enumerate(events) if e["event"] == "resume")
    assert events[resumed]["scans"] == 2 and events[resumed]["state"] == "SCANNING"
    before = [e["index"] for e in events[:resumed] if e["event"] == "scan"]
    after = [e["index"] for e in events[resumed:] if e["event"] == "scan"]
    assert before == [1, 2] and after == [3, 4, 5]  # nothing scanned twice, none missing
    assert events[-1]["event"] == "stop" and events[-1]["reason"] == "reached 5 scanning positions"
    assert events[resumed + 1]["t"] >= events[resumed]["t"]  # the mission clock goes on
    for name in ("static.bt", "dynamic.bt", "lidar.laz", "trajectory.csv", "mission.png"):
        assert (folder / name).is_file(), name
    assert not (folder / "checkpoint.pkl").exists()  # over: nothing left to resume
    assert not list(folder.glob(".*partial"))
    assert "Traceback" not in ros.log("robot2")

"""The ESS node: the controller's interfaces over ROS 2 topics, actions and services (§3.5).

It implements Scanner, CloudSource, PoseSource, Clock and OperatorInput itself and
Navigation through ess.ros.navigation (Nav2). It subscribes the LiDAR, the pose and the
game pad, serves pause / resume / go home and "scan done", and publishes the controller's
state, the journal's lines and what the operator wants to see in RViz. Nothing of the
algorithm is in here: the controller and the NBS phase are handed in (ess.ros.robot).

All callbacks run in one executor thread, as do the controller's steps (a wall-clock timer),
so nothing here needs a lock. While a step inserts a cloud (0.1-0.4 s for an OS0-128 cloud)
DDS keeps lidar_depth clouds; the older ones are lost, which one cloud a metre allows.
"""

from __future__ import annotations

import json
import math

import numpy as np
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Joy as JoyMsg
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String
from std_srvs.srv import Trigger

from ess.config import Config
from ess.control.interfaces import Cloud, Joy
from ess.journal import Journal
from ess.ros.intake import CloudIntake
from ess.ros.messages import pose_of
from ess.ros.pointcloud2 import ros_cloud, stamp_ns

# Every journal line, for a late subscriber too (a recorder, RViz): a mission writes a few
# thousand.
EVENTS_KEPT = 10000
LATCHED_TOPICS = {"grid": "grid_topic", "path": "path_topic", "markers": "markers_topic",
                  "dynamic": "dynamic_model_topic", "static": "static_model_topic"}


def latched(depth: int = 1) -> QoSProfile:
    """Reliable, transient local: a late subscriber still gets the last `depth` messages."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def lidar_qos(config: Config) -> QoSProfile:
    reliability = (ReliabilityPolicy.RELIABLE if config.ros.lidar_reliability == "reliable"
                   else ReliabilityPolicy.BEST_EFFORT)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=config.ros.lidar_depth,
                      reliability=reliability, durability=DurabilityPolicy.VOLATILE)


def pose_msg_type(config: Config):
    if config.ros.pose_type == "odometry":
        from nav_msgs.msg import Odometry

        return Odometry
    from geometry_msgs.msg import PoseWithCovarianceStamped

    return PoseWithCovarianceStamped


class PublishingJournal(Journal):
    """The mission journal; every line also goes out on the events topic as JSON."""

    def __init__(self, path, node: EssNode):
        super().__init__(path)
        self.node = node

    def write(self, event: str, **fields) -> dict:
        record = super().write(event, **fields)
        node = self.node
        node.say(node.events_pub, node.ros.events_topic, String(data=json.dumps(record)))
        return record


class EssNode(Node):
    """Scanner, CloudSource, PoseSource, Clock and OperatorInput of the controller."""

    def __init__(self, config: Config, name: str = "ess", use_sim_time: bool = False):
        from rclpy.parameter import Parameter

        super().__init__(name, parameter_overrides=[
            Parameter("use_sim_time", Parameter.Type.BOOL, bool(use_sim_time))])
        ros = config.ros
        self.config, self.ros = config, ros
        self.intake = CloudIntake(config, source=f"topic {ros.lidar_topic}")
        self.journal: Journal | None = None  # set by the launcher (ess.ros.robot)
        self.controller = None
        self.t0_ns: int | None = None  # mission time 0 on the ROS clock
        self.trajectory: list[tuple[float, float, float, float]] = []  # (t, x, y, yaw)
        self._joy: Joy | None = None
        self._pressed: set[int] = set()  # buttons pressed since the last joy() (none lost)
        self._scan_started: float | None = None
        self._scan_done = False
        self.steady_clock = RosClock(clock_type=ClockType.STEADY_TIME)
        self._latched: dict = {}
        self._record = None  # write(topic, msg) while recording
        # subscriptions
        self.create_subscription(PointCloud2, ros.lidar_topic, self._on_cloud, lidar_qos(config))
        self.create_subscription(pose_msg_type(config), ros.pose_topic, self._on_pose, 50)
        self.create_subscription(JoyMsg, ros.joy_topic, self._on_joy, 50)
        # what it tells
        self.state_pub = self.create_publisher(String, ros.state_topic, latched())
        self.events_pub = self.create_publisher(String, ros.events_topic, latched(EVENTS_KEPT))
        # services
        self.create_service(Trigger, ros.scan_done_service, self._on_scan_done)
        for name in ("pause", "resume", "go_home"):
            self.create_service(Trigger, f"{ros.service_prefix}/{name}",
                                lambda req, res, n=name: self._on_service(n, res))

    # --- Clock, PoseSource -------------------------------------------------------------
    def ros_now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def now(self) -> float:
        """Mission seconds: since the mission started (the ROS clock may be sim time)."""
        if self.t0_ns is None:
            return 0.0
        return (self.ros_now_ns() - self.t0_ns) * 1e-9

    def pose(self) -> np.ndarray:
        latest = self.intake.poses.latest()
        if latest is None:
            return np.array([math.nan, math.nan, math.nan])
        return np.array([latest[0], latest[1], latest[3]])


    # --- CloudSource ---------------------------------------------------------------------
    def clouds(self) -> list[Cloud]:
        out = self.intake.ready()
        for cloud in out:
            cloud.t = (cloud.stamp_ns - (self.t0_ns or 0)) * 1e-9  # on the mission clock
        return out

    def _on_cloud(self, msg: PointCloud2) -> None:
        self.intake.add_cloud(stamp_ns(msg.header.stamp), msg)
        if self._record:
            self._record(self.ros.lidar_topic, msg)

    def _on_pose(self, msg) -> None:
        if self._record:
            self._record(self.ros.pose_topic, msg)
        stamp, pose = pose_of(msg)
        if not all(map(math.isfinite, pose)):
            return  # a localisation that lost itself sends NaN: not a pose
        self.intake.add_pose(stamp, pose)
        if self.t0_ns is not None:
            t = (stamp - self.t0_ns) * 1e-9
            if not self.trajectory or math.dist(self.trajectory[-1][1:3], pose[:2]) >= 0.05:
                self.trajectory.append((t, pose[0], pose[1], pose[3]))

    # --- OperatorInput -------------------------------------------------------------------
    def joy(self) -> Joy | None:
        """The pad's latest axes, with every button pressed since the last call held (a
        press shorter than a controller tick still counts once)."""
        if self._joy is None:
            return None
        buttons = list(self._joy.buttons)
        for i in self._pressed:
            if i < len(buttons):
                buttons[i] = 1
        self._pressed.clear()
        return Joy(list(self._joy.axes), buttons)

    def _on_joy(self, msg: JoyMsg) -> None:
        if self._record:
            self._record(self.ros.joy_topic, msg)
        self._joy = Joy(list(msg.axes), list(msg.buttons))
        self._pressed.update(i for i, b in enumerate(msg.buttons) if b)

    # --- Scanner -------------------------------------------------------------------------
    def start_scan(self, position) -> dict:
        """No link to the TLS (as in the thesis): the operator starts it; A, the scan-done
        service or the fixed scan time says it is finished."""
        self._scan_started, self._scan_done = self.now(), False
        return {"finished_by": "fixed time" if self.ros.scan_time_s else "operator"}

    def scan_finished(self) -> bool:
        if self._scan_done:
            return True
        fixed = self.ros.scan_time_s
        return (fixed is not None and self._scan_started is not None and
                self.now() - self._scan_started >= fixed)

    def _on_scan_done(self, request, response):
        state = self.controller.state.value if self.controller else "IDLE"
        response.success = state == "SCANNING"
        response.message = "scan finished" if response.success else f"not scanning ({state})"
        if response.success:
            self._scan_done = True
            if self.journal is not None:
                self.journal.write("service", name="scan_done", state=state, t=self.now())
        return response

    # --- services ------------------------------------------------------------------------
    def _on_service(self, name: str, response):
        if self.controller is None:
            response.success, response.message = False, "the mission has not started"
            return response
        response.message = getattr(self.controller, name)()
        response.success = True
        return response

    # --- telling -------------------------------------------------------------------------
    def publish_state(self, state: str) -> None:
        self.say(self.state_pub, self.ros.state_topic, String(data=state))

    def say(self, publisher, topic: str, msg) -> None:
        """Publishes on `topic` (the publisher's), and records it too while recording."""
        publisher.publish(msg)
        if self._record:
            self._record(topic, msg)

    def latched_publish(self, what: str, msg) -> None:
        """Publishes on the topic of `what` (grid, path, markers, dynamic, static), latched
        so RViz started later still shows it."""
        pub = self._latched.get(what)
        if pub is None:
            topic = getattr(self.ros, LATCHED_TOPICS[what])
            pub = self._latched[what] = self.create_publisher(type(msg), topic, latched())
        pub.publish(msg)

    def record(self, path, storage: str = "mcap"):
        """Records what the node receives and says (LiDAR, pose, joy, state, journal) into
        a rosbag2 at `path`; the caller closes the returned recorder."""
        from rclpy.serialization import serialize_message

        from ess.ros.bag import BagRecorder
        from ess.ros.messages import recorded_topics

        recorder = BagRecorder(path, storage)
        for topic, msgtype in recorded_topics(self.config).items():
            recorder.add_topic(topic, msgtype)

        def write(topic, msg):
            recorder.write(topic, self.ros_now_ns(), serialize_message(msg))

        self._record = write
        return recorder

    def model_cloud(self, centres: np.ndarray):
        return ros_cloud(centres, self.ros.map_frame, self.ros_now_ns())

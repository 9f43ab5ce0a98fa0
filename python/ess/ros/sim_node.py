"""`ess sim-robot WORLD`: the simulator as a ROS 2 robot (a Husky with Nav2 and an Ouster).

It offers what `ess robot` expects from a real one, on the topics of config/ros.yaml:
- the simulated OS0's clouds (sensor_msgs/PointCloud2 in the sensor's frame, as the Ouster
  driver sends them) where the simulator takes them (every nbs.lidar_spacing_m of driving,
  where the robot stops, at the mission's start), not at 10 Hz: the node would use no more;
  and the localisation's pose at each cloud's time stamp and every 0.1 s (wall) between;
- a `nav2_msgs/action/NavigateToPose` server driving the kinematic Husky (ess.sim.sim_robot),
  with feedback; it aborts when the robot is blocked, cancels on request;
- `nav2_msgs/srv/ClearEntireCostmap` on the local costmap, and teleop Twists;
- an operator with a game pad: it presses RT+A when the simulated TLS scan it started at
  the controller's `scan` line is done, and plays a joy script (ess.sim.operator_script);
- `/clock`, the simulated time, `speed` times faster than the wall clock.
With it a whole mission runs over real DDS between two processes. `record` writes the LiDAR,
pose, joy and the node's state and journal topics into a rosbag2.
"""

from __future__ import annotations

import json
import math
import time

from geometry_msgs.msg import Twist
from nav2_msgs.action import NavigateToPose
from nav2_msgs.srv import ClearEntireCostmap
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Joy as JoyMsg
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String

from ess.config import Config
from ess.control import Teleop
from ess.control.interfaces import NavStatus
from ess.ros.intake import CloudIntake, to_sensor
from ess.ros.messages import pose_message, set_pose
from ess.ros.node import EVENTS_KEPT, latched, pose_msg_type
from ess.ros.pointcloud2 import ros_cloud, stamp_msg
from ess.sim.operator_script import JoyEvent, ScriptedOperator

EPOCH_NS = 1000 * 10**9  # sim time 0 on /clock (ROS time 0 means "no clock yet")
POSE_PERIOD_S = 0.1  # wall seconds between pose and joy messages (the joy driver's 10 Hz)
A_PRESS_WALL_S = 0.4  # how long the simulated operator holds RT+A (wall seconds)


class SimRobotNode(Node):
    """The simulated robot's side of every topic, action and service of the ESS node."""

    def __init__(self, sim, config: Config, speed: float = 1.0, joy_events=(),
                 lidar_layout: str = "xyz", recorder=None):
        super().__init__("ess_sim_robot")
        ros = config.ros
        self.sim, self.config, self.ros, self.speed = sim, config, ros, float(speed)
        self.frames = CloudIntake(config)  # only its mount arithmetic
        self.layout = lidar_layout
        # The script's times count from the mission's start (its `start` line), as the
        # journal's do, so a script means the same whatever the planning took.
        self.mission_t0: float | None = None
        self.operator = ScriptedOperator(list(joy_events), Teleop(config.teleop), self)
        self.recorder = recorder
        self.stopped = False  # the mission's `stop` line has arrived
        self.scans = 0
        reliable = QoSProfile(depth=max(ros.lidar_depth, 10),
                              reliability=ReliabilityPolicy.RELIABLE)
        self.lidar_pub = self.create_publisher(PointCloud2, ros.lidar_topic, reliable)
        self.pose_pub = self.create_publisher(pose_msg_type(config), ros.pose_topic, 50)
        self.joy_pub = self.create_publisher(JoyMsg, ros.joy_topic, 50)
        self.clock_pub = self.create_publisher(Clock, "/clock", 10)
        self.create_subscription(Twist, ros.cmd_vel_topic, self._on_twist, 10)
        self.create_subscription(String, ros.events_topic, self._on_event, latched(EVENTS_KEPT))
        self.create_subscription(String, ros.state_topic, self._on_state, latched())
        self.create_service(ClearEntireCostmap, ros.clear_costmap_service, self._on_clear)
        self.server = ActionServer(self, NavigateToPose, ros.navigate_action,
                                   execute_callback=self._execute,
                                   goal_callback=self._on_goal,
                                   cancel_callback=lambda handle: CancelResponse.ACCEPT)
        self._goal_done: Future | None = None  # the goal being driven, when it ends
        self._handle = None
        self._wall0 = time.monotonic()
        self._sim0 = sim.now()
        self._next_pose = self._next_clock = self._next_joy = 0.0
        self._joy_sent = None

    # --- time ----------------------------------------------------------------------------
    def now(self) -> float:
        """Mission time: simulated seconds since the mission's start (-inf before it)."""
        return -math.inf if self.mission_t0 is None else self.sim.now() - self.mission_t0

    def stamp_ns(self, t: float) -> int:
        return EPOCH_NS + int(round(t * 1e9))

    def step(self) -> None:
        """Moves the simulation to the wall clock's time and says what happened."""
        wall = time.monotonic()
        target = self._sim0 + self.speed * (wall - self._wall0)
        if target > self.sim.now():
            self.sim.advance_to(target)
        for cloud in self.sim.clouds():
            self._publish_cloud(cloud)
        self._drive_goal()
        if wall >= self._next_clock:
            self._next_clock = wall + 1.0 / self.ros.clock_rate_hz
            self.clock_pub.publish(Clock(clock=stamp_msg(self.stamp_ns(self.sim.now()))))
        self.step_pose()
        self._publish_joy(wall)

    def step_pose(self) -> None:
        """The localisation's pose, every POSE_PERIOD_S of wall time."""
        wall = time.monotonic()
        if wall >= self._next_pose:
            self._next_pose = wall + POSE_PERIOD_S
            x, y, yaw = self.sim.pose()
            self._publish_pose(self.sim.now(), (x, y, self.sim.truth.floor_z, yaw))

    # --- sensors -------------------------------------------------------------------------
    def _pose_msg(self, stamp: int, base):
        x, y, z, yaw = base
        return pose_message(self.ros.pose_type, x, y, z, yaw, self.ros.map_frame,
                            stamp_msg(stamp))

    def _publish_pose(self, t: float, base) -> None:
        stamp = self.stamp_ns(t)
        msg = self._pose_msg(stamp, base)
        self.pose_pub.publish(msg)
        self._record(self.ros.pose_topic, stamp, msg)

    def _publish_cloud(self, cloud) -> None:
        """The pose at the cloud's stamp first, then the cloud in the sensor's frame."""
        sensor = cloud.sensor_pose
        self._publish_pose(cloud.t, self.frames.base_pose(sensor))
        stamp = self.stamp_ns(cloud.t)
        msg = ros_cloud(to_sensor(cloud.points, sensor), "os_sensor", stamp, self.layout)
        self.lidar_pub.publish(msg)
        self._record(self.ros.lidar_topic, stamp, msg)

    # --- the operator --------------------------------------------------------------------
    def _on_event(self, msg: String) -> None:
        self._record(self.ros.events_topic, self.stamp_ns(self.sim.now()), msg)
        event = json.loads(msg.data)
        if event.get("event") == "start":
            self.mission_t0 = self.sim.now()
            self.sim.cloud_here()  # what the LiDAR sees at the start, for the first scan
        elif event.get("event") == "scan":  # the operator starts the TLS where it stands
            self.scans += 1
            self.sim.start_scan((event["x"], event["y"], event["z"]))
            done = self.now() + self.config.tls.scan_duration_s
            self.operator.events.append(JoyEvent(done, frozenset({"rt", "a"}),
                                                 A_PRESS_WALL_S * self.speed))
        elif event.get("event") == "stop":
            self.stopped = True

    def _on_state(self, msg: String) -> None:
        self._record(self.ros.state_topic, self.stamp_ns(self.sim.now()), msg)

    def _publish_joy(self, wall: float) -> None:
        joy = self.operator.joy()
        now = (tuple(joy.axes), tuple(joy.buttons))
        if now == self._joy_sent and wall < self._next_joy:
            return
        self._joy_sent, self._next_joy = now, wall + POSE_PERIOD_S
        msg = JoyMsg(axes=[float(a) for a in joy.axes], buttons=[int(b) for b in joy.buttons])
        stamp = self.stamp_ns(self.sim.now())
        msg.header.stamp = stamp_msg(stamp)
        self.joy_pub.publish(msg)
        self._record(self.ros.joy_topic, stamp, msg)

    def _on_twist(self, msg: Twist) -> None:
        self.sim.drive(msg.linear.x, msg.angular.z)

    def _on_clear(self, request, response):
        self.sim.clear_local_map()
        return response

    # --- navigation ----------------------------------------------------------------------
    def _on_goal(self, goal) -> GoalResponse:
        """Nav2 takes a new goal over the old one (preemption)."""
        p = goal.pose.pose.position
        self.sim.send_goal(p.x, p.y)
        if self.sim.status() is NavStatus.REJECTED:
            return GoalResponse.REJECT
        if self._goal_done is not None and not self._goal_done.done():
            self._goal_done.set_result("preempted")
        self._goal_done, self._handle = None, None
        return GoalResponse.ACCEPT

    async def _execute(self, handle):
        done = Future()
        self._goal_done, self._handle = done, handle
        self._started = self.sim.now()
        outcome = await done
        result = NavigateToPose.Result()
        if outcome == "reached":
            handle.succeed()
        elif outcome == "canceled":
            handle.canceled()
        else:
            result.error_code = NavigateToPose.Result.UNKNOWN
            result.error_msg = ("preempted by a newer goal" if outcome == "preempted"
                                else "robot stuck: no progress")
            handle.abort()
        return result

    def _drive_goal(self) -> None:
        done, handle = self._goal_done, self._handle
        if done is None or done.done():
            return
        if handle.is_cancel_requested:
            self.sim.cancel()
            done.set_result("canceled")
            return
        status = self.sim.status()
        if status in (NavStatus.REACHED, NavStatus.FAILED, NavStatus.IDLE):
            self._next_pose = 0.0  # where it ended, before the result (as AMCL would)
            self.step_pose()
            done.set_result("reached" if status is NavStatus.REACHED else "aborted")
        else:
            fb = NavigateToPose.Feedback()
            remaining = self.sim.progress().distance_remaining_m
            fb.distance_remaining = float(remaining) if math.isfinite(remaining) else 0.0
            t = self.sim.now() - self._started
            fb.navigation_time.sec, fb.navigation_time.nanosec = int(t), int(t % 1 * 1e9)
            x, y, yaw = self.sim.pose()
            fb.current_pose.header.frame_id = self.ros.map_frame
            set_pose(fb.current_pose.pose, x, y, 0.0, yaw)
            handle.publish_feedback(fb)

    # --- recording -----------------------------------------------------------------------
    def _record(self, topic: str, stamp: int, msg) -> None:
        if self.recorder is not None:
            self.recorder.write(topic, stamp, serialize_message(msg))

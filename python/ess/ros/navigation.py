"""The controller's Navigation over Nav2 (ess.control.interfaces.Navigation).

- send_goal: a `nav2_msgs/action/NavigateToPose` goal in the map frame; accepted → ACCEPTED,
  rejected (or no answer within goal_response_timeout_s) → REJECTED, succeeded → REACHED,
  aborted → FAILED; feedback (distance remaining, recoveries) → progress();
- cancel: the goal's cancel request and a zero Twist; IDLE once Nav2 confirms;
- drive: a `geometry_msgs/Twist` on cmd_vel_topic (a twist_mux input above Nav2's);
- clear_local_map: `nav2_msgs/srv/ClearEntireCostmap` on the local costmap.
Every call returns at once; answers arrive in the executor's callbacks. A goal's answers
that come after a newer goal was sent are ignored.
"""

from __future__ import annotations

import math
import time

from action_msgs.msg import GoalStatus
from geometry_msgs.msg import PoseStamped, Twist
from nav2_msgs.action import NavigateToPose
from nav2_msgs.srv import ClearEntireCostmap
from rclpy.action import ActionClient

from ess.config import Config
from ess.control.interfaces import NavProgress, NavStatus


def goal_pose(x: float, y: float, frame: str, stamp) -> PoseStamped:
    pose = PoseStamped()
    pose.header.frame_id, pose.header.stamp = frame, stamp
    pose.pose.position.x, pose.pose.position.y = float(x), float(y)
    pose.pose.orientation.w = 1.0  # Nav2 needs a heading; the TLS does not care
    return pose


class Nav2Navigation:
    def __init__(self, node, config: Config, journal=None):
        ros = config.ros
        self.node, self.ros, self.journal = node, ros, journal
        self.client = ActionClient(node, NavigateToPose, ros.navigate_action)
        self.clear = node.create_client(ClearEntireCostmap, ros.clear_costmap_service)
        self.twist = node.create_publisher(Twist, ros.cmd_vel_topic, 10)
        self._status = NavStatus.IDLE
        self._progress = NavProgress()
        self._goal = 0  # id of the goal sent last; older answers are ignored
        self._handle = None
        self._sent_at = math.inf
        self._orphans: set[int] = set()

    # --- Navigation ----------------------------------------------------------------------
    def send_goal(self, x: float, y: float) -> None:
        self._goal += 1
        goal_id = self._goal
        self._status, self._progress, self._handle = NavStatus.PENDING, NavProgress(), None
        self._sent_at = time.monotonic()
        if not self.client.server_is_ready():
            self._note("nav2_unavailable", action=self.ros.navigate_action)
            self._status = NavStatus.REJECTED
            return
        goal = NavigateToPose.Goal()
        goal.pose = goal_pose(x, y, self.ros.map_frame, self.node.get_clock().now().to_msg())
        future = self.client.send_goal_async(
            goal, feedback_callback=lambda fb: self._feedback(goal_id, fb))
        future.add_done_callback(lambda f: self._response(goal_id, f))

    def status(self) -> NavStatus:
        if (self._status is NavStatus.PENDING and self._handle is None and
                time.monotonic() - self._sent_at > self.ros.goal_response_timeout_s):
            self._note("goal_response_timeout", after_s=self.ros.goal_response_timeout_s)
            self._status = NavStatus.REJECTED
        return self._status

    def progress(self) -> NavProgress:
        return self._progress

    def cancel(self) -> None:
        self.twist.publish(Twist())  # stop now; Nav2 stops when the cancel arrives
        handle, moving = self._handle, self._status is NavStatus.ACCEPTED
        if self._status is NavStatus.PENDING and handle is None:
            self._orphans.add(self._goal)  # cancelled before Nav2 answered: cancel it then
        self._goal += 1  # the cancelled goal's answers no longer count
        self._handle = None
        if handle is not None and moving:
            goal_id = self._goal
            self._status = NavStatus.PENDING  # stopping: IDLE once Nav2 confirms
            handle.cancel_goal_async().add_done_callback(lambda f: self._stopped(goal_id))
        else:
            self._status = NavStatus.IDLE

    def drive(self, linear_m_s: float, angular_rad_s: float) -> None:
        msg = Twist()
        msg.linear.x, msg.angular.z = float(linear_m_s), float(angular_rad_s)
        self.twist.publish(msg)

    def clear_local_map(self) -> None:
        if not self.clear.service_is_ready():
            self._note("clear_costmap_unavailable", service=self.ros.clear_costmap_service)
            return
        self.clear.call_async(ClearEntireCostmap.Request())

    # --- answers -------------------------------------------------------------------------
    def _response(self, goal_id: int, future) -> None:
        handle = future.result()
        if goal_id in self._orphans:
            self._orphans.discard(goal_id)
            if handle is not None and handle.accepted:
                handle.cancel_goal_async()
            return
        if goal_id != self._goal:
            return
        if handle is None or not handle.accepted:
            self._status = NavStatus.REJECTED
            return
        self._handle, self._status = handle, NavStatus.ACCEPTED
        handle.get_result_async().add_done_callback(lambda f: self._result(goal_id, f))

    def _result(self, goal_id: int, future) -> None:
        if goal_id != self._goal:
            return
        status = future.result().status
        if status == GoalStatus.STATUS_SUCCEEDED:
            self._status = NavStatus.REACHED
        elif status == GoalStatus.STATUS_CANCELED:
            self._status = NavStatus.IDLE
        else:  # ABORTED (Nav2 gave up), or anything unexpected
            self._status = NavStatus.FAILED
            result = future.result().result
            self._note("goal_aborted", error_code=int(result.error_code),
                       error_msg=str(result.error_msg))

    def _stopped(self, goal_id: int) -> None:
        if goal_id == self._goal and self._status is NavStatus.PENDING:
            self._status = NavStatus.IDLE

    def _feedback(self, goal_id: int, feedback) -> None:
        if goal_id == self._goal:
            fb = feedback.feedback
            self._progress = NavProgress(float(fb.distance_remaining),
                                         int(fb.number_of_recoveries))

    def _note(self, event: str, **fields) -> None:
        if self.journal is not None:
            self.journal.write(event, **fields)

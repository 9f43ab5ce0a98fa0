"""What ESS publishes, as ROS 2 messages, and the poses it reads (rclpy message types).

Reading a pose works on rclpy and rosbags messages alike (the same attribute names), so
`ess replay` reads a bag's poses with the same function the node uses.
"""

from __future__ import annotations

import numpy as np

from ess.planning.grid2d import FREE, OCCUPIED
from ess.ros.intake import yaw_of
from ess.ros.pointcloud2 import stamp_ns

POSE_TYPES = {"pose_with_covariance": "geometry_msgs/msg/PoseWithCovarianceStamped",
              "odometry": "nav_msgs/msg/Odometry"}


def recorded_topics(config) -> dict[str, str]:
    """What a mission's bag holds (topic -> type): enough for `ess replay`."""
    ros = config.ros
    return {ros.lidar_topic: "sensor_msgs/msg/PointCloud2",
            ros.pose_topic: POSE_TYPES[ros.pose_type], ros.joy_topic: "sensor_msgs/msg/Joy",
            ros.state_topic: "std_msgs/msg/String", ros.events_topic: "std_msgs/msg/String"}


def pose_of(msg) -> tuple[int, tuple[float, float, float, float]]:
    """(stamp ns, (x, y, z, yaw)) of a PoseWithCovarianceStamped or an Odometry."""
    pose = msg.pose.pose  # both types nest a PoseWithCovariance under .pose
    p, q = pose.position, pose.orientation
    return stamp_ns(msg.header.stamp), (float(p.x), float(p.y), float(p.z),
                                        yaw_of(q.x, q.y, q.z, q.w))


def set_pose(pose, x: float, y: float, z: float, yaw: float) -> None:
    """Fills a geometry_msgs/Pose: a position and a heading about z."""
    p, q = pose.position, pose.orientation
    p.x, p.y, p.z = float(x), float(y), float(z)
    q.x = q.y = 0.0
    q.z, q.w = float(np.sin(yaw / 2)), float(np.cos(yaw / 2))


def pose_message(pose_type: str, x: float, y: float, z: float, yaw: float, frame: str,
                 stamp, child_frame: str = "base_link"):
    """A localisation message of pose_type (what a Husky's AMCL or odometry sends)."""
    if pose_type == "odometry":
        from nav_msgs.msg import Odometry

        msg = Odometry()
        msg.child_frame_id = child_frame
    else:
        from geometry_msgs.msg import PoseWithCovarianceStamped

        msg = PoseWithCovarianceStamped()
    msg.header.frame_id, msg.header.stamp = frame, stamp
    set_pose(msg.pose.pose, x, y, z, yaw)
    return msg


def occupancy_grid(grid, frame: str, stamp, z: float = 0.0):
    """nav_msgs/OccupancyGrid of a Grid2D: free 0, occupied 100, unknown -1."""
    from nav_msgs.msg import OccupancyGrid

    msg = OccupancyGrid()
    msg.header.frame_id, msg.header.stamp = frame, stamp
    info = msg.info
    info.resolution = float(grid.resolution)
    info.width, info.height = int(grid.width), int(grid.height)
    info.origin.position.x, info.origin.position.y = map(float, grid.origin)
    info.origin.position.z = float(z)
    info.origin.orientation.w = 1.0
    data = np.full(grid.data.shape, -1, np.int8)
    data[grid.data == FREE], data[grid.data == OCCUPIED] = 0, 100
    msg.data = data.ravel().tolist()  # row-major from (0, 0), as the message wants
    return msg


def sp_markers(planned, visited, frame: str, stamp, z: float):
    """visualization_msgs/MarkerArray: planned SPs (hollow, numbered), visited (filled)."""
    from visualization_msgs.msg import Marker, MarkerArray

    out = MarkerArray()
    clear = Marker()
    clear.action = Marker.DELETEALL
    out.markers.append(clear)
    for ns, points, rgb, scale in (("planned", planned, (0.1, 0.6, 1.0), 0.35),
                                   ("visited", visited, (1.0, 0.4, 0.0), 0.5)):
        for i, (x, y) in enumerate(points):
            for kind in (Marker.SPHERE, Marker.TEXT_VIEW_FACING):
                m = Marker()
                m.header.frame_id, m.header.stamp = frame, stamp
                m.ns, m.id = f"{ns}_{'text' if kind == Marker.TEXT_VIEW_FACING else 'sp'}", i
                m.type, m.action = kind, Marker.ADD
                m.pose.position.x, m.pose.position.y = float(x), float(y)
                m.pose.position.z = float(z) + (0.6 if kind == Marker.TEXT_VIEW_FACING else 0)
                m.pose.orientation.w = 1.0
                m.scale.x = m.scale.y = m.scale.z = scale
                m.color.r, m.color.g, m.color.b = rgb
                m.color.a = 0.6 if ns == "planned" else 1.0
                if kind == Marker.TEXT_VIEW_FACING:
                    m.text = str(i + 1)
                out.markers.append(m)
    return out


def sp_path(points, frame: str, stamp, z: float):
    """nav_msgs/Path through the SPs in their planned order."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path

    msg = Path()
    msg.header.frame_id, msg.header.stamp = frame, stamp
    for x, y in points:
        pose = PoseStamped()
        pose.header = msg.header
        set_pose(pose.pose, x, y, z, 0.0)
        msg.poses.append(pose)
    return msg

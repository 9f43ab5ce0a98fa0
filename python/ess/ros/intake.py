"""Which LiDAR clouds the mission uses, and where each was taken from (no rclpy).

A real LiDAR sends 10 clouds a second in its own frame; the NBS phase wants one every metre
or so, in the map frame, with the sensor pose (x, y, z, yaw) it was taken from (thesis
§3.4.3). Without TF (no tf2_ros wheel) the pose comes from the localisation topic and the
sensor's mount from config/ros.yaml, as a static base→sensor transform would.

Live (`ess robot`) and offline (`ess replay`) feed the same object in the same order, so the
same clouds are chosen and transformed the same way. Only messages' time stamps decide:
- a cloud waits until a pose at or after its stamp has arrived, then takes the pose at its
  stamp (interpolated between the two around it, when they are at most pose_gap_s apart;
  exact when one has that very stamp); at most pending_clouds wait, the oldest is dropped;
- a cloud is used when the sensor moved `cloud_min_travel_m` or turned `cloud_min_turn_deg`
  since the last used one (the first is always used); it is converted only then.
The base is taken to be level (planar navigation): the pose's roll and pitch are ignored.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from ess.config import Config
from ess.control.interfaces import Cloud
from ess.ros.pointcloud2 import read_xyz

POSE_HISTORY = 2000  # poses kept (minutes of a 10 Hz localisation)


def yaw_of(qx: float, qy: float, qz: float, qw: float) -> float:
    """Heading of a quaternion (rotation about z of its x axis)."""
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


class PoseHistory:
    """Poses (x, y, z, yaw) of the base by time stamp (integer nanoseconds)."""

    def __init__(self, size: int = POSE_HISTORY):
        self.stamps: deque[int] = deque(maxlen=size)
        self.poses: deque[tuple[float, float, float, float]] = deque(maxlen=size)

    def add(self, stamp_ns: int, pose) -> None:
        if self.stamps and stamp_ns < self.stamps[-1]:
            return  # out of order (a restarted localisation): the newest wins
        if self.stamps and stamp_ns == self.stamps[-1]:
            self.poses[-1] = tuple(map(float, pose))
            return
        self.stamps.append(int(stamp_ns))
        self.poses.append(tuple(map(float, pose)))

    @property
    def newest_ns(self) -> int | None:
        return self.stamps[-1] if self.stamps else None

    def latest(self) -> tuple[float, float, float, float] | None:
        return self.poses[-1] if self.poses else None

    def at(self, stamp_ns: int, gap_ns: int) -> tuple[float, float, float, float] | None:
        """The pose at stamp_ns; None when it is newer than the newest or older than the
        oldest pose kept, or the two poses around it are more than gap_ns apart."""
        stamps = self.stamps
        if not stamps or stamp_ns > stamps[-1] or stamp_ns < stamps[0]:
            return None
        i = bisect.bisect_left(stamps, stamp_ns)
        if stamps[i] == stamp_ns:
            return self.poses[i]
        (t0, p0), (t1, p1) = (stamps[i - 1], self.poses[i - 1]), (stamps[i], self.poses[i])
        if t1 - t0 > gap_ns:
            return None
        w = (stamp_ns - t0) / (t1 - t0)
        dyaw = math.remainder(p1[3] - p0[3], 2 * math.pi)
        return (p0[0] + w * (p1[0] - p0[0]), p0[1] + w * (p1[1] - p0[1]),
                p0[2] + w * (p1[2] - p0[2]), math.remainder(p0[3] + w * dyaw, 2 * math.pi))


@dataclass
class IntakeCounts:
    received: int = 0
    used: int = 0
    skipped: int = 0  # not needed: the sensor had not moved enough
    no_pose: int = 0  # no trustworthy pose for its stamp
    close_points: int = 0  # dropped as nearer than lidar_min_range_m


class CloudIntake:
    """Clouds in, the used ones out as ess.control.interfaces.Cloud in the map frame."""

    def __init__(self, config: Config, source: str = "PointCloud2"):
        ros = config.ros
        self.ros, self.source = ros, source
        z = config.lidar.height_m if ros.lidar_offset_z_m is None else ros.lidar_offset_z_m
        self.mount = (ros.lidar_offset_x_m, ros.lidar_offset_y_m, z,
                      math.radians(ros.lidar_offset_yaw_deg))
        self.poses = PoseHistory()
        self.counts = IntakeCounts()
        self._pending: deque[tuple[int, object]] = deque()  # (stamp, msg)
        self._last_used: tuple[float, float, float, float] | None = None

    def add_pose(self, stamp_ns: int, pose) -> None:
        self.poses.add(stamp_ns, pose)

    def add_cloud(self, stamp_ns: int, msg) -> None:
        """A PointCloud2 (rclpy or rosbags message), kept until its pose is known."""
        self.counts.received += 1
        self._pending.append((int(stamp_ns), msg))
        if len(self._pending) > self.ros.pending_clouds:  # the localisation is silent
            self._pending.popleft()
            self.counts.no_pose += 1

    def sensor_pose(self, base) -> np.ndarray:
        """(x, y, z, yaw) of the sensor for a base pose (x, y, z, yaw)."""
        x, y, z, yaw = base
        ox, oy, oz, oyaw = self.mount
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array([x + c * ox - s * oy, y + s * ox + c * oy, z + oz,
                         math.remainder(yaw + oyaw, 2 * math.pi)])

    def base_pose(self, sensor) -> tuple[float, float, float, float]:
        """(x, y, z, yaw) of the base for a sensor pose: sensor_pose's inverse."""
        ox, oy, oz, oyaw = self.mount
        yaw = math.remainder(sensor[3] - oyaw, 2 * math.pi)
        c, s = math.cos(yaw), math.sin(yaw)
        return (sensor[0] - (c * ox - s * oy), sensor[1] - (s * ox + c * oy), sensor[2] - oz,
                yaw)

    def ready(self) -> list[Cloud]:
        """The clouds to use, in arrival order, of those whose pose is known by now. Only
        the messages decide (no clock), so a replay chooses what the node chose."""
        out = []
        gap_ns = int(self.ros.pose_gap_s * 1e9)
        while self._pending:
            stamp, msg = self._pending[0]
            newest = self.poses.newest_ns
            if newest is None or newest < stamp:
                break  # its pose may still come; the ones behind it wait with it
            self._pending.popleft()
            base = self.poses.at(stamp, gap_ns)
            if base is None:  # older than every pose kept, or between poses far apart
                self.counts.no_pose += 1
                continue
            sensor = self.sensor_pose(base)
            if not self._needed(sensor):
                self.counts.skipped += 1
                continue
            out.append(Cloud(self.to_map(read_xyz(msg, self.source), sensor), sensor,
                             stamp * 1e-9, stamp))
            self._last_used = tuple(sensor)
            self.counts.used += 1
        return out

    def _needed(self, sensor: np.ndarray) -> bool:
        if self._last_used is None:
            return True
        x, y, _, yaw = self._last_used
        moved = math.hypot(sensor[0] - x, sensor[1] - y)
        turned = abs(math.degrees(math.remainder(sensor[3] - yaw, 2 * math.pi)))
        ros = self.ros
        if ros.cloud_min_travel_m == 0 and ros.cloud_min_turn_deg == 0:
            return True
        return ((ros.cloud_min_travel_m > 0 and moved >= ros.cloud_min_travel_m) or
                (ros.cloud_min_turn_deg > 0 and turned >= ros.cloud_min_turn_deg))

    def to_map(self, points: np.ndarray, sensor: np.ndarray) -> np.ndarray:
        """Sensor-frame points into the map frame; the driver's no-return zeros and the
        robot's own frame (nearer than lidar_min_range_m) are dropped, NaNs kept (the NBS
        phase drops and counts them)."""
        near = np.einsum("ij,ij->i", points, points) < self.ros.lidar_min_range_m ** 2
        if near.any():
            self.counts.close_points += int(near.sum())
            points = points[~near]
        c, s = math.cos(sensor[3]), math.sin(sensor[3])
        out = np.empty_like(points)
        out[:, 0] = c * points[:, 0] - s * points[:, 1] + sensor[0]
        out[:, 1] = s * points[:, 0] + c * points[:, 1] + sensor[1]
        out[:, 2] = points[:, 2] + sensor[2]
        return out


def to_sensor(points: np.ndarray, sensor) -> np.ndarray:
    """Map-frame points into the frame of a sensor at (x, y, z, yaw): CloudIntake.to_map's
    inverse (the simulated LiDAR publishes what a real one would)."""
    c, s = math.cos(sensor[3]), math.sin(sensor[3])
    dx, dy = points[:, 0] - sensor[0], points[:, 1] - sensor[1]
    return np.column_stack([c * dx + s * dy, -s * dx + c * dy, points[:, 2] - sensor[2]])

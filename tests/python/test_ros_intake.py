"""Which clouds the node uses and where from (ess.ros.intake): only the messages decide."""

import math

import numpy as np
import pytest

pytest.importorskip("sensor_msgs")

from ess.config import load_config  # noqa: E402
from ess.ros.intake import CloudIntake, PoseHistory, to_sensor  # noqa: E402
from ess.ros.pointcloud2 import ros_cloud  # noqa: E402

S = 10**9  # one second in nanoseconds


def intake(**ros):
    return CloudIntake(load_config(overrides={f"ros.{k}": v for k, v in ros.items()}))


def test_pose_history_interpolates_and_is_exact_at_a_stamp():
    h = PoseHistory()
    h.add(1 * S, (0.0, 0.0, 0.0, math.radians(170)))
    h.add(2 * S, (2.0, 4.0, 0.0, math.radians(-170)))
    assert h.at(2 * S, S) == (2.0, 4.0, 0.0, math.radians(-170))
    x, y, _, yaw = h.at(S + S // 2, S)
    assert (x, y) == pytest.approx((1.0, 2.0))
    assert abs(math.remainder(yaw - math.pi, 2 * math.pi)) < 1e-9  # across ±180°, not 0°
    assert h.at(3 * S, S) is None and h.at(0, S) is None
    assert h.at(S + 1, S // 2) is None  # the poses around it are too far apart


def test_a_cloud_waits_for_its_pose_and_lands_in_the_map_frame():
    it = intake(lidar_offset_x_m=0.2, lidar_offset_z_m=0.5)
    base = (3.0, 4.0, 0.1, math.pi / 2)
    sensor = it.sensor_pose(base)
    assert sensor == pytest.approx([3.0, 4.2, 0.6, math.pi / 2])
    world = np.array([[5.0, 6.0, 1.0], [np.nan, np.nan, np.nan], [3.0, 4.2, 0.6]])
    msg = ros_cloud(to_sensor(world, sensor), "os_sensor", 5 * S)
    it.add_pose(4 * S, (0, 0, 0, 0))
    it.add_cloud(5 * S, msg)
    assert it.ready() == []  # no pose at or after its stamp yet
    it.add_pose(5 * S, base)
    (cloud,) = it.ready()
    assert cloud.stamp_ns == 5 * S and cloud.sensor_pose == pytest.approx(sensor)
    assert cloud.points[0] == pytest.approx(world[0], abs=1e-5)
    assert np.isnan(cloud.points[1]).all()  # NaN passes on (the NBS phase counts it)
    assert len(cloud.points) == 2 and it.counts.close_points == 1  # the sensor's own zero


def test_clouds_are_used_per_metre_or_turn():
    it = intake(cloud_min_travel_m=1.0, cloud_min_turn_deg=30.0)
    msg = ros_cloud(np.array([[1.0, 0.0, 0.0]]), "os_sensor", 0)
    poses = [(0.0, 0.0, 0.0), (0.5, 0.0, 0.0), (1.1, 0.0, 0.0), (1.1, 0.0, math.radians(20)),
             (1.1, 0.0, math.radians(40))]
    for i, (x, y, yaw) in enumerate(poses):
        it.add_pose(i * S, (x, y, 0.0, yaw))
        it.add_cloud(i * S, msg)
    used = [c.stamp_ns // S for c in it.ready()]
    assert used == [0, 2, 4] and it.counts.skipped == 2


def test_a_silent_localisation_drops_the_oldest_clouds():
    it = intake(pending_clouds=3)
    msg = ros_cloud(np.array([[1.0, 0.0, 0.0]]), "os_sensor", 0)
    for i in range(5):
        it.add_cloud(i * S, msg)
    it.add_pose(10 * S, (0, 0, 0, 0))
    assert it.ready() == [] and it.counts.no_pose == 5  # 2 overflowed, 3 older than any pose

"""ess.sim.robot: the kinematic Husky on a generated room and on the sample hall."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from ess.config import load_config
from ess.keys import KEY_OFFSET
from ess.maps import OccupancyMap
from ess.sim import GroundTruth, Robot
from ess.sim.robot import UNREACHABLE_TIMEOUT_S
from ess.world.build import build_world

ROOT = Path(__file__).resolve().parents[2]
RES = 0.1
CFG = load_config()
ROBOT = CFG.robot  # 1 m/s, 3 m/s², inflation 0.66 m


def box_keys(lo, hi) -> np.ndarray:
    a, b = (np.round(np.asarray(v) / RES).astype(int) for v in (lo, hi))
    g = np.meshgrid(*(np.arange(a[i], b[i]) for i in range(3)), indexing="ij")
    return np.stack([x.ravel() for x in g], axis=1) + KEY_OFFSET


@pytest.fixture(scope="module")
def room() -> GroundTruth:
    """10 × 6 m room; a wall from the south side (x 4.5–5.5, y 0–4) splits its lower part;
    a closed 1.6 m box room (x 7.5–9.1, y 4.0–5.6) nobody can enter."""
    boxes = [((-0.1, -0.1, -0.1), (10.1, 6.1, 0.0)),  # floor
             ((-0.1, -0.1, 0.0), (0.0, 6.1, 2.0)), ((10.0, -0.1, 0.0), (10.1, 6.1, 2.0)),
             ((0.0, -0.1, 0.0), (10.0, 0.0, 2.0)), ((0.0, 6.0, 0.0), (10.0, 6.1, 2.0)),
             ((4.5, 0.0, 0.0), (5.5, 4.0, 2.0)),  # the obstacle
             ((7.5, 4.0, 0.0), (9.1, 4.1, 2.0)), ((7.5, 5.5, 0.0), (9.1, 5.6, 2.0)),
             ((7.5, 4.1, 0.0), (7.6, 5.5, 2.0)), ((9.0, 4.1, 0.0), (9.1, 5.5, 2.0))]
    m = OccupancyMap(RES)
    m.set_occupied_keys(np.concatenate([box_keys(*b) for b in boxes]).astype(np.int32))
    return GroundTruth.from_map(m, 0.0, (2.0, 2.0))


def test_drives_around_the_obstacle(room):
    robot = Robot(room, ROBOT)
    d = robot.drive_to((8.0, 2.0))
    assert d.reached and d.reason == "reached"
    assert d.distance_m >= 6.0  # never shorter than the straight line ...
    assert d.distance_m > 6.0 + 2 * 1.0  # ... and here a detour over y > 4.66 and back
    xy = d.poses[:, :2]
    assert (xy[:, 1].max()) > 4.0 + ROBOT.inflation_m - RES
    np.testing.assert_allclose(xy[0], (2.0, 2.0))
    np.testing.assert_allclose(xy[-1], (8.0, 2.0))
    np.testing.assert_allclose(robot.pose[:2], (8.0, 2.0))
    steps = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    assert steps.sum() == pytest.approx(d.distance_m)
    # no pose within the inflated obstacle (centre cells of the path are free)
    cells = robot.grid.world_to_cell(xy[1:-1])
    assert (robot.grid.data[cells[:, 1], cells[:, 0]] == 0).all()
    # time: the trapezoidal profile, t increasing
    v, a = ROBOT.speed_m_s, ROBOT.accel_m_s2
    assert d.duration_s == pytest.approx(d.distance_m / v + v / a)
    assert robot.t == pytest.approx(d.duration_s) and (np.diff(d.poses[:, 3]) > 0).all()
    assert robot.odometer_m == pytest.approx(d.distance_m)
    robot.wait(180.0)  # a TLS scan: the clock moves, the robot does not
    assert robot.t == pytest.approx(d.duration_s + 180.0) and robot.xy == pytest.approx((8, 2))


def test_lidar_every_half_metre_and_at_the_goal(room):
    d = Robot(room, ROBOT).drive_to((8.0, 2.0), lidar_spacing_m=0.5)
    lp = d.lidar_poses
    assert len(lp) == math.ceil(d.distance_m / 0.5)
    np.testing.assert_allclose(lp[-1, :2], (8.0, 2.0))
    gaps = np.linalg.norm(np.diff(np.r_[[[2.0, 2.0]], lp[:, :2]], axis=0), axis=1)
    assert (np.abs(gaps[:-1] - 0.5) <= RES * math.sqrt(2)).all()  # 0.5 m ± one cell
    assert gaps[-1] <= 0.5 + 1e-9
    assert (np.diff(lp[:, 3]) > 0).all() and lp[-1, 3] == pytest.approx(d.poses[-1, 3])
    d2 = Robot(room, ROBOT).drive_to((8.0, 2.0), lidar_spacing_m=2.0)
    assert len(d2.lidar_poses) == math.ceil(d.distance_m / 2.0)


@pytest.mark.parametrize("goal", [(5.0, 2.0), (5.0, 4.3), (8.3, 4.8), (20.0, 3.0)],
                         ids=["in-obstacle", "inflated", "enclosed", "outside"])
def test_unreachable_goal_waits_the_timeout_and_stays(room, goal):
    robot = Robot(room, ROBOT)
    robot.drive_to((2.5, 2.5))
    before, t0 = robot.pose.copy(), robot.t
    d = robot.drive_to(goal)
    assert not d.reached and d.reason == "unreachable" and d.distance_m == 0
    assert robot.t == pytest.approx(t0 + UNREACHABLE_TIMEOUT_S)
    np.testing.assert_array_equal(robot.pose, before)
    assert len(d.lidar_poses) == 0 and d.duration_s == pytest.approx(UNREACHABLE_TIMEOUT_S)
    d = robot.drive_to(goal, timeout_s=5.0)
    assert robot.t == pytest.approx(t0 + UNREACHABLE_TIMEOUT_S + 5.0)


def test_time_limit_stops_on_the_way(room):
    robot = Robot(room, ROBOT)
    d = robot.drive_to((8.0, 2.0), time_limit_s=3.0)
    assert d.reason == "timeout" and not d.reached
    assert robot.t == pytest.approx(3.0)
    v, a = ROBOT.speed_m_s, ROBOT.accel_m_s2
    assert d.distance_m == pytest.approx(v * (3.0 - v / a) + v**2 / (2 * a))  # run-up, cruise
    assert np.linalg.norm(robot.pose[:2] - (8.0, 2.0)) > 1.0


def test_pose_noise_is_seeded(room):
    runs = []
    for seed in (7, 7, 8):
        robot = Robot(room, ROBOT, pose_noise=(0.03, 0.01), rng=seed)
        runs.append([robot.drive_to(g) for g in ((8.0, 2.0), (2.0, 5.0))])
    for a, b in zip(runs[0], runs[1]):
        np.testing.assert_array_equal(a.estimated, b.estimated)
        np.testing.assert_array_equal(a.lidar_estimated, b.lidar_estimated)
    assert not np.array_equal(runs[0][0].estimated, runs[2][0].estimated)
    d = runs[0][0]
    np.testing.assert_array_equal(d.poses, runs[2][0].poses)  # the true path has no noise
    err = d.estimated[:, :2] - d.poses[:, :2]
    assert err.std() == pytest.approx(0.03, rel=0.25)
    np.testing.assert_array_equal(d.estimated[:, 3], d.poses[:, 3])
    quiet = Robot(room, ROBOT).drive_to((8.0, 2.0))
    np.testing.assert_array_equal(quiet.estimated, quiet.poses)


def test_drives_the_sample_hall(tmp_path_factory):
    out = tmp_path_factory.mktemp("robot") / "hall"
    build_world(ROOT / "config" / "worlds" / "factory_hall.csv", out, density=50, progress=False)
    world = GroundTruth.load(out)
    robot = Robot(world, dataclasses.replace(ROBOT, speed_m_s=0.5))
    assert np.allclose(robot.pose[:2], world.start_xy)
    goals = [(36.45, 20.15), (3.55, 4.35), (46.45, 4.05)]
    for goal in goals:
        start = robot.pose[:2].copy()
        d = robot.drive_to(goal)
        assert d.reached, goal
        assert d.distance_m >= np.linalg.norm(np.subtract(goal, start)) - 1e-9
        assert d.duration_s == pytest.approx(d.distance_m / 0.5 + 0.5 / ROBOT.accel_m_s2)
    blocked = robot.drive_to((7.5, 8.5))  # a car-body holder stands there
    assert blocked.reason == "unreachable"

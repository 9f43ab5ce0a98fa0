"""People in the simulated hall (`people:`, ess.sim.people): the LiDAR sees them, the
operator filter and the dynamic-object eraser (§3.4.3) keep them out of the models."""

import math

import numpy as np
import pytest
from ess.config import load_config
from ess.evaluation.similarity import compare
from ess.keys import centre, coord_to_key, unpack_keys
from ess.planning.grid2d import FREE
from ess.planning.nbs import NbsPhase
from ess.planning.nbs.operator_filter import operator_mask
from ess.sim.ground_truth import GroundTruth
from ess.sim.lidar import LidarModel, cylinder_ranges
from ess.sim.mission import SimMission
from ess.sim.people import People
from ess.sim.sim_robot import SimRobot

FAST = {"planner.candidate_step_m": 1.0, "planner.candidate_offset_m": 0.5,
        "robot.inflation_radius_m": 0.4, "tls": "BLK360-0.11", "nbs.candidates": 12,
        "nbs.min_candidates": 4, "nbs.neighbourhood_m": 8.0, "nbs.gain_step_deg": 3.0,
        "nbs.gain_threshold": 50, "lidar.h_step_deg": 1.0, "lidar.v_step_deg": 2.0}
PEOPLE = {"people.operator": True, "people.walkers": 3}
PK = [(1.5, 1.5), (3.0, 8.0), (12.0, 2.0)]


@pytest.fixture(scope="module")
def truth(small_world):
    return GroundTruth.load(small_world)


pytestmark = pytest.mark.usefixtures("no_mission_figures")


# --- the geometry ------------------------------------------------------------------------
def test_rays_enter_a_vertical_cylinder_where_it_is():
    o = np.array([0.0, 0.0, 1.0])
    d = np.array([[1.0, 0, 0], [0, 1.0, 0], [math.cos(0.1), math.sin(0.1), 0],
                  [math.sqrt(0.5), 0, math.sqrt(0.5)], [math.sqrt(0.5), 0, -math.sqrt(0.5)],
                  [-1.0, 0, 0], [math.cos(0.05), math.sin(0.05), 0]])
    cyl = np.array([[3.0, 0.0, 0.25, 0.0, 1.8]])  # a person 3 m ahead
    r = cylinder_ranges(o, d, cyl)
    assert r[0] == pytest.approx(2.75)  # straight at it: its near side
    assert r[1] == np.inf and r[5] == np.inf  # aside, behind
    assert r[2] == np.inf  # 0.1 rad aside passes 3 sin 0.1 = 0.30 m from its axis
    b = 3.0 * math.cos(0.05) - math.sqrt(0.25**2 - (3.0 * math.sin(0.05)) ** 2)
    assert r[6] == pytest.approx(b)  # 0.05 rad aside: 0.15 m from the axis, on it
    assert r[3] == np.inf  # 45° up: over its head (z 3.75 at x 2.75)
    assert r[4] == np.inf  # 45° down: under its feet (z -1.75 at x 2.75)
    # from above, the top; from inside, nothing
    top = cylinder_ranges([3.0, 0.0, 2.8], [[0.0, 0.0, -1.0]], cyl)
    assert top[0] == pytest.approx(1.0)
    assert cylinder_ranges([3.1, 0.0, 1.0], d, cyl).tolist() == [np.inf] * 7
    two = np.vstack([cyl, [[2.0, 0.0, 0.25, 0.0, 1.8]]])
    assert cylinder_ranges(o, d[:1], two)[0] == pytest.approx(1.75)  # the nearer


def test_the_lidar_sees_a_person_and_the_rest_as_before(truth):
    lidar = LidarModel(load_config(overrides=FAST).lidar)
    pose = np.array([*truth.start_xy, 0.0])
    person = np.array([[pose[0] + 3.0, pose[1] + 1.0, 0.25, truth.floor_z, truth.floor_z + 1.8]])
    plain = lidar.scan(truth, pose, np.random.default_rng(4)).points
    seen = lidar.scan(truth, pose, np.random.default_rng(4), occluders=person,
                      occluder_rng=np.random.default_rng(5)).points
    on = lidar.last_occluded
    axis = np.hypot(on[:, 0] - person[0, 0], on[:, 1] - person[0, 1])
    assert len(on) > 100 and np.abs(axis - 0.25).max() < 0.08  # on its surface (+ noise)
    assert on[:, 2].min() >= truth.floor_z - 0.1 and on[:, 2].max() <= truth.floor_z + 1.9
    # every other point is the scan without the person, bit for bit (same draws)
    rest = seen[: len(seen) - len(on)]
    assert {tuple(p) for p in rest} <= {tuple(p) for p in plain}
    shadow = len(plain) - len(rest)  # the hall behind the person is not seen
    assert 0 < shadow <= len(on) * 1.2


# --- the people --------------------------------------------------------------------------
def test_walkers_walk_to_and_fro_on_free_routes(truth):
    cfg = load_config(overrides={"people.walkers": 4}).people
    a = People(cfg, truth.grid, truth.start_xy, truth.floor_z, np.random.default_rng(3))
    b = People(cfg, truth.grid, truth.start_xy, truth.floor_z, np.random.default_rng(3))
    assert len(a.routes) == 4
    for ra, rb, s in zip(a.routes, b.routes, a.route_s):
        np.testing.assert_array_equal(ra, rb)  # seeded
        assert s[-1] >= cfg.min_route_m
        cells = truth.grid.world_to_cell(ra)
        assert (truth.grid.data[cells[:, 1], cells[:, 0]] == FREE).all()
    t = np.arange(0.0, 120.0, 0.5)
    xy = np.array([a.walker_xy(ti) for ti in t])  # (T, W, 2)
    step = np.hypot(*np.diff(xy, axis=0).transpose(2, 0, 1))
    assert step.max() <= cfg.walker_speed_m_s * 0.5 + 1e-9  # never faster than walking
    assert (step.sum(axis=0) > 0.9 * cfg.walker_speed_m_s * 119.5).all()  # always walking


def test_the_operator_walks_behind_the_robot_inside_the_filtered_sector(truth):
    cfg = load_config(overrides={**FAST, "people.operator": True})
    robot = SimRobot(truth, cfg, np.random.default_rng(0))
    robot.clouds()
    robot.send_goal(6.0, 1.5)  # straight east along y = 1.5
    robot.advance_to(robot.now() + 3.5)
    cloud = robot.clouds()[-1]
    x, y, _, yaw = cloud.sensor_pose
    path = robot._recent_path(cloud.t, cloud.sensor_pose[[0, 1, 3]])  # no pose noise
    op = robot.people.operator_xy(path, yaw)
    assert op == pytest.approx((x - 1.5, y), abs=0.1)
    near = np.hypot(cloud.points[:, 0] - op[0], cloud.points[:, 1] - op[1]) < 0.4
    assert near.sum() > 20  # the LiDAR sees the operator ...
    keep = operator_mask(cloud.points, cloud.sensor_pose[:3], yaw, 60, 2.0)
    assert not (keep & near).any()  # ... and the 60° / 2 m filter drops every point of them
    assert robot.occluder_points > 0


def test_the_eraser_clears_a_walker_who_has_gone(truth):
    cfg = load_config(overrides={**FAST, "people.walkers": 1, "nbs.eraser_every": 2,
                                 "nbs.operator_filter": False})
    robot = SimRobot(truth, cfg, np.random.default_rng(0))
    robot.clouds()
    people = robot.people  # one walker crossing 3 m in front of the robot, 1 m/s
    people.routes = [np.array([[4.5, 0.5], [4.5, 4.0]])]
    people.route_s = [np.array([0.0, 3.5])]
    people.offsets = np.zeros(1)
    phase = NbsPhase(cfg, truth.resolution, truth.floor_z, truth.start_xy,
                     np.random.default_rng(0))
    pose = robot.body.pose.copy()

    def walker_voxels():
        occ = phase.dynamic_model().occupied_centers()
        return int(((np.hypot(occ[:, 0] - 4.5, occ[:, 1] - 1.5) < 0.4)
                    & (occ[:, 2] > 0.3) & (occ[:, 2] < 1.8)).sum())
    for t in (1.0 / cfg.people.walker_speed_m_s, 3.0):  # at y = 1.5, then at 4.1 (gone)
        robot._cloud(pose, pose, t)
        (cloud,) = robot.clouds()
        use = phase.add_cloud(cloud.points, cloud.sensor_pose)
        if t < 2:
            assert walker_voxels() > 20 and use.erased == 0
    assert use.erased > 0 and walker_voxels() == 0


# --- whole missions ------------------------------------------------------------------------
def mission(truth, folder, **overrides):
    folder.mkdir(parents=True)
    m = SimMission(truth, load_config(overrides={**FAST, **overrides}), folder, seed=0,
                   pk_sps=PK, total_sps=5, progress=False)
    try:
        reason = m.run()
    finally:
        m.finish()
    return reason, m


def test_people_stay_out_of_the_models(truth, tmp_path):
    _, plain = mission(truth, tmp_path / "plain")
    reason, crowd = mission(truth, tmp_path / "people", **PEOPLE)
    assert reason == "reached 5 scanning positions"
    robot = crowd.robot
    assert robot.occluder_points > 20_000  # they were seen: ~7 % of the LiDAR's rays
    assert crowd.phase.filtered_points > plain.phase.filtered_points + 2000  # the operator
    # Both models against the static truth: people cost little. The operator's shadow over
    # the sector behind the robot costs most of it; what they leave costs the rest.
    labels = truth.truth
    scores = {name: [compare(m.phase.dynamic_model(), labels), compare(m.phase.static, labels)]
              for name, m in (("plain", plain), ("people", crowd))}
    for i, tol in ((0, 0.03), (1, 0.06)):  # dynamic, static
        for s in ("S", "S_M"):
            ref, got = getattr(scores["plain"][i], s), getattr(scores["people"][i], s)
            assert ref - tol < got <= ref + 0.01, (i, s, ref, got)
    # The voxels the people's points fell in (free in the truth): after the eraser almost
    # none is occupied in either model beyond what LiDAR noise leaves in the plain mission.
    pts = centre(unpack_keys(robot.occluder_keys), truth.resolution)
    key = coord_to_key(pts, truth.resolution).astype(np.int64) - labels.min_key
    inside = ((key >= 0) & (key < labels.labels.shape)).all(axis=1)
    free = np.zeros(len(pts), bool)
    free[inside] = labels.labels[tuple(key[inside].T)] == 0
    pts = pts[free]
    body = pts[:, 2] > truth.floor_z + 0.3  # above the feet
    assert len(pts) > 5000
    for model in ("dynamic", "static"):
        left = {name: m.phase.dynamic_model() if model == "dynamic" else m.phase.static
                for name, m in (("plain", plain), ("people", crowd))}
        occupied = {name: left[name].states(pts) == 1 for name in left}
        extra = int(occupied["people"].sum()) - int(occupied["plain"].sum())
        extra_body = int(occupied["people"][body].sum()) - int(occupied["plain"][body].sum())
        assert extra <= 0.02 * len(pts), (model, extra, len(pts))  # feet: the 0.1-0.2 m layer
        assert extra_body <= 0.002 * body.sum(), (model, extra_body, body.sum())

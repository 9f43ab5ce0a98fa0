"""The frontier-exploration baseline (§2.6, §4.1): frontier rule on hand-made grids, whole
missions on small generated halls, the CLI."""

import subprocess
import sys

import numpy as np
import pytest
from ess.cli import main
from ess.config import load_config
from ess.evaluation.coverage import read_rows
from ess.evaluation.evaluate import evaluate_mission
from ess.evaluation.localisation import read_localisation
from ess.evaluation.similarity import compare_points
from ess.journal import read_journal
from ess.planning.frontier import (
    Cluster,
    FrontierPlanner,
    choose,
    frontier_clusters,
    frontier_mask,
    navigation_grids,
)
from ess.planning.grid2d import FREE, OCCUPIED, UNKNOWN, Grid2D
from ess.sim.clouds import find_cloud, read_cloud_file
from ess.sim.ground_truth import GroundTruth
from ess.sim.simulate import simulate
from ess.world.truth import load_truth

# A LiDAR of 1/16 the rays: the missions run in seconds, the rule is the same.
FAST = {"lidar.h_step_deg": 0.8, "lidar.v_step_deg": 1.4, "mission.planner": "frontier"}
ROOM = """# hall: 8 6 3
# resolution: 0.1
# start: 1.5 1.5
name,x,y,z,roll,pitch,yaw,template
closet1,5.0,3.0,0,0,0,0,closet_a
"""
# Two halves behind a fence line with a 4 m gap at the top.
TWO_HALVES = """# hall: 16 10 3
# resolution: 0.1
# start: 1.5 1.5
name,x,y,z,roll,pitch,yaw,template
fence1,8.0,1.5,0,0,0,90,fence_c
fence2,8.0,4.5,0,0,0,90,fence_c
closet1,12.0,1.0,0,0,0,0,closet_a
closet2,4.0,9.0,0,0,0,0,closet_b
robot1,12.0,6.0,0,0,0,180,manipulator_a
"""


def _build(tmp_path_factory, name, layout):
    from ess.world.build import build_world

    folder = tmp_path_factory.mktemp(name)
    (folder / "hall.csv").write_text(layout)
    # 400 points/m²: enough reference points per voxel for the LiDAR's surfels (at 50 most
    # rays end where they enter a voxel and half their noisy points fall in free space).
    build_world(folder / "hall.csv", folder / "world", density=400, progress=False)
    return folder / "world"


@pytest.fixture(scope="module")
def room(tmp_path_factory):
    return _build(tmp_path_factory, "room", ROOM)


@pytest.fixture(scope="module")
def halves(tmp_path_factory):
    return _build(tmp_path_factory, "halves", TWO_HALVES)


def config(**extra):
    return load_config(overrides={**FAST, **extra})


# --- the rule on hand-made grids -------------------------------------------------------------
def _grid():
    """12 × 7 cells walled in; x 1..5 free, x 6..10 unknown; one unknown cell at (2, 3)."""
    data = np.full((7, 12), OCCUPIED, np.uint8)
    data[1:6, 1:6] = FREE
    data[1:6, 6:11] = UNKNOWN
    data[3, 2] = UNKNOWN
    return Grid2D(data, 0.1)


def test_frontier_cells_are_free_cells_next_to_unknown():
    mask = frontier_mask(_grid())
    expected = {(5, y) for y in range(1, 6)}  # the edge of the unknown half
    expected |= {(x, y) for x in (1, 2, 3) for y in (2, 3, 4)} - {(2, 3)}  # around the hole
    assert {(int(x), int(y)) for y, x in np.argwhere(mask)} == expected


def test_off_the_grid_counts_as_unknown():
    grid = Grid2D(np.zeros((3, 4), np.uint8), 0.1)  # all free, nothing around it known
    mask = frontier_mask(grid)
    assert mask[0].all() and mask[-1].all() and mask[:, 0].all() and mask[:, -1].all()
    assert not mask[1, 1:3].any()


def test_clusters_rewards_goals_and_minimum_size():
    grid = _grid()
    clusters = frontier_clusters(grid, frontier_mask(grid), min_cells=1)
    assert sorted(len(c.cells) for c in clusters) == [5, 8]
    edge = next(c for c in clusters if len(c.cells) == 5)
    hole = next(c for c in clusters if len(c.cells) == 8)
    assert edge.reward == 5  # x = 6, y = 1..5 (the corners beyond are wall)
    assert edge.goal == (5, 3)  # the middle of the edge
    assert hole.reward == 1
    assert hole.goal in {(2, 2), (1, 3), (3, 3), (2, 4)}  # next to the hole's centre
    assert [len(c.cells) for c in frontier_clusters(grid, frontier_mask(grid), 6)] == [8]


def test_best_reward_per_cost_wins():
    near = Cluster(np.zeros((4, 2), int), reward=4, goal=(0, 0))
    far = Cluster(np.zeros((10, 2), int), reward=10, goal=(1, 0))
    cut_off = Cluster(np.zeros((50, 2), int), reward=100, goal=(2, 0))
    d = np.array([[0.0, 10.0, np.inf]])  # cells
    best = choose([near, far, cut_off], d, 0.1, cost_offset_m=1.0)
    # near: 4 / (0 + 1 m) = 4; far: 10 / (1 m + 1 m) = 5; cut off: unreachable
    assert best is far
    assert near.cost_m == pytest.approx(1.0) and far.cost_m == pytest.approx(2.0)
    assert not np.isfinite(cut_off.cost_m)
    # a smaller fixed cost favours the goal next door: 4 / 0.5 = 8 > 10 / 1.5
    assert choose([near, far, cut_off], d, 0.1, cost_offset_m=0.5) is near
    assert choose([cut_off], d, 0.1, 1.0) is None


def test_planner_stops_on_the_time_budget_and_after_failures(room):
    world = GroundTruth.load(room)
    cfg = config(**{"nbs.time_budget_s": 100, "frontier.max_failures": 2})
    planner = FrontierPlanner(cfg, world.resolution, world.floor_z)
    assert planner.next_goal((1.5, 1.5), 100.0).reason == "time budget of 100 s spent"
    planner.failed((1.0, 1.0))
    planner.failed((2.0, 2.0))
    assert planner.next_goal((1.5, 1.5), 0.0).reason == "2 goals failed in a row"
    with pytest.raises(ValueError, match="sensor_pose"):
        planner.add_cloud(np.zeros((3, 3)), (np.nan, 0, 0, 0))


# --- whole missions --------------------------------------------------------------------------
FILES = ("config.yaml", "journal.jsonl", "dynamic.bt", "trajectory.csv", "coverage.csv",
         "coverage.png", "mission.png", "lidar.laz", "gathered.laz", "localisation.csv")


def test_mission_explores_and_writes_its_folder(halves, tmp_path):
    out = tmp_path / "m"
    reason = simulate(halves, out, config(), None, seed=0, progress=False)
    for name in FILES:
        assert (out / name).stat().st_size > 0, name
    assert find_cloud(out, "tls") is None  # no static scans in the baseline
    events = read_journal(out / "journal.jsonl")
    assert events[0]["event"] == "start" and events[-1]["event"] == "stop"
    assert events[-1]["reason"] == reason == "no frontier left"
    assert [e["event"] for e in events].count("stop") == 1
    goals = [e for e in events if e["event"] == "goal"]
    ends = [e for e in events if e["event"] in ("arrived", "failed")]
    assert goals and len(ends) == len(goals)
    times = [e["t"] for e in events]
    assert times == sorted(times)
    rows = read_rows(out / "coverage.csv")
    arrived = [e for e in events if e["event"] == "arrived"]
    assert [r.scan for r in rows] == list(range(len(arrived) + 1))
    # The LiDAR map grows from what the start shows to most of the hall's surfaces.
    assert rows[-1].S_static > rows[0].S_static + 0.15
    assert rows[-1].SM_tls > rows[0].SM_tls + 0.15
    # gathered.laz: thinned to 2 cm, with object ids, its own S_M as the coverage row says.
    truth = load_truth(halves / "truth.npz")
    points, ids, _ = read_cloud_file(out / "gathered.laz")
    lidar, _, _ = read_cloud_file(out / "lidar.laz")
    assert len(points) > len(lidar) > 10_000
    loc = read_localisation(out / "localisation.csv")  # one row per cloud, in time order
    assert len(loc.t) >= 10 and (np.diff(loc.t) >= 0).all() and np.abs(loc.error).max() == 0
    # ess evaluate scores the baseline by its gathered cloud, as it scores an ESS mission
    result = evaluate_mission(out, halves, progress=False)
    assert result["gathered"]["file"] == "gathered.laz" and result["gathered"]["scans"] == 0
    assert result["similarity"]["gathered"]["S_M"] == pytest.approx(rows[-1].SM_tls, abs=2e-3)
    assert result["density"]["objects"]["p50"] < 0.2  # the LiDAR saw the objects
    assert (out / "evaluation" / "objects.csv").is_file()
    keys = np.unique(np.floor(points / 0.02).astype(np.int64), axis=0)
    assert len(keys) > 0.999 * len(points)  # one per voxel (but for float32 rounding)
    assert (ids >= 0).sum() > 1000  # points on the objects carry their row of objects.csv
    sm = compare_points(points, truth).S_M
    assert sm == pytest.approx(rows[-1].SM_tls, abs=2e-3)  # float32 in the file
    # measured 0.26 (the reference cloud itself scores 0.47 on these walls-on-voxel-edges
    # worlds: a surface on a voxel boundary leaves the voxel behind it unseen)
    assert sm > 0.2


def test_closed_room_ends_with_no_frontier_left_before_the_budget(room, tmp_path):
    reason = simulate(room, tmp_path / "m", config(), None, seed=0, progress=False)
    assert reason == "no frontier left"
    stop = read_journal(tmp_path / "m" / "journal.jsonl")[-1]
    assert stop["t"] < 60 < load_config().nbs.time_budget_s  # measured ≈ 6 s, one goal


def test_bigger_hall_ends_on_the_time_budget(halves, tmp_path):
    reason = simulate(halves, tmp_path / "m", config(**{"nbs.time_budget_s": 5}), None,
                      seed=0, progress=False)
    assert reason == "time budget of 5 s spent"
    events = read_journal(tmp_path / "m" / "journal.jsonl")
    assert events[-1]["t"] == pytest.approx(5.0, abs=1e-6)  # the drive stopped at the end
    assert events[-2]["event"] == "failed" and events[-2]["reason"] == "timeout"


def test_same_seed_same_journal(room, tmp_path):
    cfg = config(**{"robot.pose_noise_xy_m": 0.03, "robot.pose_noise_yaw_deg": 0.5})
    texts = []
    for name in ("a", "b"):
        simulate(room, tmp_path / name, cfg, None, seed=7, progress=False)
        texts.append((tmp_path / name / "journal.jsonl").read_text())
    assert texts[0] == texts[1]
    assert (tmp_path / "a" / "trajectory.csv").read_text() == \
        (tmp_path / "b" / "trajectory.csv").read_text()


# --- the command line ------------------------------------------------------------------------
def test_cli_simulate_planner_frontier(room, tmp_path, capsys):
    cfg = tmp_path / "fast.yaml"
    cfg.write_text("lidar:\n  h_step_deg: 0.8\n  v_step_deg: 1.4\n")
    out = tmp_path / "m"
    assert main(["simulate", str(room), "-o", str(out), "--planner", "frontier",
                 "--config", str(cfg)]) == 0
    text = capsys.readouterr().out
    assert "mission stopped: no frontier left" in text and "gathered.laz" in text
    assert not (out / "plan").exists()  # no PK plan for the baseline
    assert read_journal(out / "journal.jsonl")[0]["planner"] == "frontier"
    assert "planner: frontier" in (out / "config.yaml").read_text()


def test_cli_bad_planner_is_status_2(room, tmp_path):
    r = subprocess.run([sys.executable, "-m", "ess.cli", "simulate", str(room), "-o",
                        str(tmp_path / "m"), "--planner", "naex"], capture_output=True,
                       text=True)
    assert r.returncode == 2 and "naex" in r.stderr and "Traceback" not in r.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text("frontier:\n  min_cluster_cells: 0\n")
    r = subprocess.run([sys.executable, "-m", "ess.cli", "simulate", str(room), "-o",
                        str(tmp_path / "m2"), "--config", str(bad)], capture_output=True,
                       text=True)
    assert r.returncode == 2 and "frontier.min_cluster_cells" in r.stderr
    assert "Traceback" not in r.stderr


def test_frontier_takes_no_prior_nor_operator(room, tmp_path):
    from ess.errors import InputError

    with pytest.raises(InputError, match="takes no prior"):
        simulate(room, tmp_path / "m", config(), room, seed=0, progress=False)
    assert not (tmp_path / "m").exists()  # refused before anything was written


def test_a_robot_closer_to_a_wall_than_its_radius_still_finds_its_way():
    grid = Grid2D(np.zeros((20, 40), np.uint8), 0.1)
    grid.data[:, 0] = OCCUPIED  # a wall 0.3 m from the robot; it inflates by 0.66 m
    grid.data[:, 30:] = UNKNOWN
    raw, nav = navigation_grids(grid, (3, 10), 0.66)
    assert nav.data[10, 3] == FREE and grid.inflate(0.66).data[10, 3] == OCCUPIED
    assert raw.data[10, 30] == UNKNOWN and nav.data[10, 30] == UNKNOWN  # not inflated
    reach = nav.reachable((3, 10))
    assert (frontier_mask(raw) & reach)[:, 29].sum() >= 10  # the unknown edge is reachable

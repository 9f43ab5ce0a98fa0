"""Whole missions in the simulator on a small generated hall and a real Gazebo world: files,
journal, faults."""

import json
from pathlib import Path

import numpy as np
import pytest
from ess.config import load_config
from ess.evaluation.localisation import read_localisation
from ess.journal import read_journal
from ess.maps import OccupancyMap
from ess.planning.nbs.operator_filter import operator_mask
from ess.sim.ground_truth import GroundTruth
from ess.sim.mission import SimMission, run_mission
from ess.sim.simulate import simulate

FAST = {"planner.candidate_step_m": 1.0, "planner.candidate_offset_m": 0.5,
        "robot.inflation_radius_m": 0.4, "tls": "BLK360-0.11", "nbs.candidates": 20,
        "nbs.min_candidates": 5, "nbs.neighbourhood_m": 8.0, "nbs.gain_step_deg": 2.0,
        "nbs.gain_threshold": 50}


@pytest.fixture
def hall(small_world):
    return small_world


def config(**extra):
    return load_config(overrides={**FAST, **extra})


def test_mission_writes_the_mission_folder(hall, tmp_path):
    out = tmp_path / "m"
    reason = simulate(hall, out, config(**{"planner.sps": 3, "nbs.max_sps": 5}), None, seed=1,
                      progress=False)
    for name in ("config.yaml", "journal.jsonl", "static.bt", "dynamic.bt", "tls.laz",
                 "lidar.laz", "trajectory.csv", "coverage.csv", "coverage.png", "mission.png",
                 "plan/plan.yaml"):
        assert (out / name).stat().st_size > 0, name
    events = read_journal(out / "journal.jsonl")
    scans = [e for e in events if e["event"] == "scan"]
    assert 1 <= len(scans) <= 5
    assert {"index", "phase", "x", "y", "z", "gain", "t"} <= set(scans[0])
    assert [e["phase"] for e in scans[:3]] == ["PK", "PK", "PK"]
    stops = [e for e in events if e["event"] == "stop"]
    assert len(stops) == 1 and stops[0]["reason"] == reason
    times = [e["t"] for e in events if "t" in e]
    assert times == sorted(times)  # simulated time only moves forward
    rows = (out / "coverage.csv").read_text().splitlines()
    assert len(rows) >= len(scans) + 1
    static = OccupancyMap.read(out / "static.bt")
    assert len(static.occupied_centers()) > 1000


def test_same_seed_same_mission(hall, tmp_path):
    runs = []
    for name in ("a", "b"):
        simulate(hall, tmp_path / name, config(**{"planner.sps": 2, "nbs.max_sps": 4}), None,
                 seed=3, progress=False)
        runs.append([(e["x"], e["y"]) for e in read_journal(tmp_path / name / "journal.jsonl")
                     if e["event"] == "scan"])
    assert runs[0] == runs[1]


def test_without_prior_the_first_scan_is_at_the_start(hall, tmp_path):
    simulate(hall, tmp_path / "m", config(**{"nbs.max_sps": 2}), None, seed=0, use_pk=False,
             progress=False)
    scans = [e for e in read_journal(tmp_path / "m" / "journal.jsonl") if e["event"] == "scan"]
    assert scans[0]["phase"] == "NBS"
    assert (scans[0]["x"], scans[0]["y"]) == pytest.approx((1.5, 1.5), abs=0.1)


def test_unreachable_sp_is_skipped_and_recorded(hall, tmp_path):
    world = GroundTruth.load(hall)
    pk = [(1.5, 1.5), (5.0, 5.0), (3.0, 8.0)]  # (5, 5) is inside robot1's pedestal
    run_mission(world, tmp_path / "m", config(**{"control.on_reach_timeout": "skip"}), pk, 2,
                seed=0, progress=False)
    events = read_journal(tmp_path / "m" / "journal.jsonl")
    unreachable = [e for e in events if e["event"] == "unreachable"]
    assert unreachable and unreachable[0]["x"] == pytest.approx(5.0)
    assert [(e["x"], e["y"]) for e in events if e["event"] == "scan"][:2] == \
        [pytest.approx((1.5, 1.5), abs=0.11), pytest.approx((3.0, 8.0), abs=0.11)]


def test_nan_points_are_dropped(hall, tmp_path):
    world = GroundTruth.load(hall)
    # Every cloud gets 15 % more points that are not finite (ess.sim.faults).
    faulty = config(**{"faults.bad_points.probability": 1.0, "faults.bad_points.fraction": 0.15})
    mission = SimMission(world, faulty, tmp_path, seed=0, pk_sps=[(1.5, 1.5)], total_sps=1,
                         progress=False)
    try:
        assert mission.run() == "reached 1 scanning positions"
    finally:
        mission.finish()
    stop = read_journal(tmp_path / "journal.jsonl")[-1]
    assert stop["event"] == "stop" and stop["dropped_points"] > 100
    assert mission.phase.clouds >= 2 and mission.phase.dynamic.num_leaf_nodes() > 1000


def test_no_reachable_candidate_ends_at_the_start(hall, tmp_path, monkeypatch):
    from ess.planning import nbs

    monkeypatch.setattr(nbs.NbsPlanner, "sample", lambda self, *a: np.zeros((0, 2)))
    reason = simulate(hall, tmp_path / "m", config(**{"nbs.max_sps": 5}), None, seed=0,
                      use_pk=False, progress=False)
    assert "no reachable candidate" in reason
    events = read_journal(tmp_path / "m" / "journal.jsonl")
    assert json.dumps(events[-1]).count("no reachable candidate") == 1


def test_operator_sector_behind_the_robot():
    pts = np.array([[-1.0, 0.0, 1.0], [1.0, 0.0, 1.0], [-3.0, 0.0, 1.0], [-1.0, 0.9, 1.0]])
    keep = operator_mask(pts, (0.0, 0.0, 0.7), yaw=0.0, sector_deg=60, distance_m=2.0)
    assert keep.tolist() == [False, True, True, True]  # 0.9 m aside at 1 m is 42°: kept


def test_simulate_refuses_a_used_mission_folder(hall, tmp_path):
    import subprocess
    import sys

    out = tmp_path / "m"
    out.mkdir()
    (out / "journal.jsonl").write_text('{"event": "start"}\n')
    r = subprocess.run([sys.executable, "-m", "ess.cli", "simulate", str(hall), "-o", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "not empty" in r.stderr and "Traceback" not in r.stderr
    assert (out / "journal.jsonl").read_text() == '{"event": "start"}\n'  # nothing lost


def test_plan_on_a_disturbed_twin_run_in_the_real_hall(hall, tmp_path):
    """Prior and truth differ (§4.3): the plan is made on a copy with robot1 moved by 1.5 m."""
    from conftest import SMALL_HALL
    from ess.world.build import build_world

    (tmp_path / "moved.csv").write_text(SMALL_HALL.replace("robot1,5.0,5.0", "robot1,3.5,5.0"))
    build_world(tmp_path / "moved.csv", tmp_path / "prior", density=20, progress=False)
    reason = simulate(hall, tmp_path / "m", config(**{"planner.sps": 3, "nbs.max_sps": 4}),
                      tmp_path / "prior", seed=0, progress=False)
    assert reason
    plan = (tmp_path / "m" / "plan" / "plan.yaml").read_text()
    assert str(tmp_path / "prior") in plan  # planned on the prior ...
    events = read_journal(tmp_path / "m" / "journal.jsonl")
    assert sum(e["event"] == "scan" for e in events) >= 3  # ... scanned in the truth


def test_clouds_go_into_the_model_where_the_robot_believes_it_is(hall, tmp_path):
    from ess.planning.nbs import NbsPhase
    from ess.sim.sim_robot import SimRobot

    world = GroundTruth.load(hall)
    cfg = config(**{"nbs.operator_filter": False})
    centres = []
    for offset in (0.0, 1.0):
        robot = SimRobot(world, cfg, np.random.default_rng(0))
        robot.clouds()  # the one taken at the start
        phase = NbsPhase(cfg, world.resolution, world.floor_z, world.start_xy,
                         np.random.default_rng(0))
        pose = robot.body.pose.copy()
        robot._cloud(pose, pose + [offset, 0.0, 0.0], 0.0)
        (cloud,) = robot.clouds()
        phase.add_cloud(cloud.points, cloud.sensor_pose)
        centres.append(phase.dynamic_model().occupied_centers())
    # The same cloud, registered 1 m further along x: the model moves with the belief.
    assert len(centres[0]) == pytest.approx(len(centres[1]), rel=0.02)
    assert centres[1][:, 0].mean() - centres[0][:, 0].mean() == pytest.approx(1.0, abs=0.02)
    assert centres[1][:, 1].mean() == pytest.approx(centres[0][:, 1].mean(), abs=0.02)


def test_pose_noise_reaches_the_journal(hall, tmp_path):
    overrides = {"planner.sps": 3, "nbs.max_sps": 3, "robot.pose_noise_xy_m": 0.05}
    simulate(hall, tmp_path / "m", config(**overrides), None, seed=2, progress=False)
    scans = [e for e in read_journal(tmp_path / "m" / "journal.jsonl") if e["event"] == "scan"]
    error = [np.hypot(e["x"] - e["x_true"], e["y"] - e["y_true"]) for e in scans]
    assert len(scans) == 3 and all(0 < d < 0.3 for d in error)
    # localisation.csv: the pose of every LiDAR cloud, believed and true (Fig. 4.5)
    loc = read_localisation(tmp_path / "m" / "localisation.csv")
    assert len(loc.t) >= 10
    assert loc.summary()["x"]["rms"] == pytest.approx(0.05, rel=0.5)
    assert np.abs(loc.error[:, 2]).max() == 0.0  # the simulated localisation has no z error
    simulate(hall, tmp_path / "exact", config(**{**overrides, "robot.pose_noise_xy_m": 0.0}),
             None, seed=2, progress=False)
    scans = [e for e in read_journal(tmp_path / "exact" / "journal.jsonl")
             if e["event"] == "scan"]
    assert all((e["x_true"], e["y_true"]) == (e["x"], e["y"]) for e in scans)


AWS_WORLD = (Path(__file__).resolve().parents[2] / ".." /
             "shared/data/real/aws_small_warehouse/worlds/no_roof_small_warehouse.world")


@pytest.mark.skipif(not AWS_WORLD.is_file(), reason=f"real data absent: {AWS_WORLD}")
def test_mission_in_the_real_aws_gazebo_warehouse(tmp_path):
    """A real Gazebo world (AWS small warehouse) imported and built, then scanned."""
    from ess.world.build import build_world
    from ess.world.sdf_import import import_sdf

    layout = import_sdf(AWS_WORLD, tmp_path / "aws")
    build_world(layout, tmp_path / "aws" / "world", density=100, progress=False)
    out = tmp_path / "m"
    reason = simulate(tmp_path / "aws" / "world", out,
                      config(**{"planner.sps": 3, "nbs.max_sps": 5}), None, seed=0,
                      progress=False)
    events = read_journal(out / "journal.jsonl")
    scans = [e for e in events if e["event"] == "scan"]
    assert reason == "reached 5 scanning positions" and len(scans) == 5
    assert not [e for e in events if e["event"] == "unreachable"]
    rows = (out / "coverage.csv").read_text().splitlines()[1:]
    s_tls = [float(r.split(",")[5]) for r in rows]
    assert s_tls == sorted(s_tls) and s_tls[-1] > 0.2  # every scan adds, the warehouse shows
    assert (out / "mission.png").stat().st_size > 0
    assert GroundTruth.load(tmp_path / "aws" / "world").name == "aws"  # the pictures' titles

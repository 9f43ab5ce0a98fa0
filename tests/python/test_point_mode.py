"""§4.2's evaluation program as `mission.mode: point` on the small hall (conftest.py), and
coverage.csv's scores of both scanners."""

import math

import numpy as np
import pytest
from ess.config import load_config
from ess.errors import InputError
from ess.evaluation.coverage import HEADER, HEADER_NO_DYNAMIC, plot_coverage, read_rows
from ess.evaluation.similarity import compare_points
from ess.journal import read_journal
from ess.sim.clouds import read_cloud_file
from ess.sim.ground_truth import GroundTruth
from ess.sim.lidar import LidarModel
from ess.sim.sim_robot import Blocker
from ess.sim.simulate import simulate
from ess.sim.tls import TlsModel

FAST = {"planner.candidate_step_m": 1.0, "planner.candidate_offset_m": 0.5,
        "robot.inflation_radius_m": 0.4, "tls": "BLK360-0.11", "nbs.candidates": 20,
        "nbs.min_candidates": 5, "nbs.neighbourhood_m": 8.0, "nbs.gain_step_deg": 2.0,
        "nbs.gain_threshold": 50}


def config(**extra):
    return load_config(overrides={**FAST, "mission.mode": "point", **extra})


def ply_points(path) -> np.ndarray:
    points = read_cloud_file(path)[0]
    return np.asarray(points, np.float64).reshape(-1, 3)


@pytest.fixture(scope="module")
def point_run(small_world, tmp_path_factory):
    """A point mission of 2 PK + 2 NBS SPs, the sensors' scan() calls recorded."""
    out = tmp_path_factory.mktemp("point") / "m"
    calls = {"tls": [], "lidar": []}
    tls_scan, lidar_scan = TlsModel.scan, LidarModel.scan

    def tls_spy(self, world, sp, rng=None):
        calls["tls"].append((np.asarray(sp, float).copy(), rng))
        return tls_scan(self, world, sp, rng)

    def lidar_spy(self, world, pose, rng=None, reported_pose=None):
        scan = lidar_scan(self, world, pose, rng, reported_pose)
        calls["lidar"].append((scan.origin.copy(), rng, reported_pose))
        return scan

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(TlsModel, "scan", tls_spy)
        mp.setattr(LidarModel, "scan", lidar_spy)
        reason = simulate(small_world, out, config(**{"planner.sps": 2, "nbs.max_sps": 4}),
                          None, seed=5, progress=False)
    return out, reason, calls


def scans_of(out):
    return [e for e in read_journal(out / "journal.jsonl") if e["event"] == "scan"]


def test_every_scan_is_taken_exactly_at_its_sp(point_run, small_world):
    out, reason, calls = point_run
    world, cfg = GroundTruth.load(small_world), config()
    scans = scans_of(out)
    assert reason == "reached 4 scanning positions"
    assert [e["phase"] for e in scans] == ["PK", "PK", "NBS", "NBS"]
    plan = (out / "plan" / "plan.csv").read_text().splitlines()[1:]
    assert len(plan) == 2
    for e, (origin, rng) in zip(scans, calls["tls"], strict=True):
        # The scanner stands on the SP, at its height above the floor, without any error.
        assert origin.tolist() == [e["x"], e["y"], world.floor_z + cfg.tls.height_m] and \
            e["z"] == origin[2]
        assert (e["x_true"], e["y_true"]) == (e["x"], e["y"]) and rng is None  # no noise
    for e, (origin, rng, believed) in zip(scans, calls["lidar"], strict=True):
        assert origin.tolist() == [e["x"], e["y"], world.floor_z + cfg.lidar.height_m]
        assert rng is None and believed is None
    events = read_journal(out / "journal.jsonl")
    for d, e in zip([d for d in events if d["event"] == "decision"], scans[2:], strict=True):
        assert (d["x"], d["y"]) == (e["x"], e["y"])  # the NBS SP as decided, not near it


def test_no_trajectory_between_sps_and_scan_time_only(point_run):
    out, _, _ = point_run
    scans = scans_of(out)
    rows = [tuple(map(float, line.split(","))) for line in
            (out / "trajectory.csv").read_text().splitlines()[1:]]
    assert [r[1:3] for r in rows] == [(round(e["x"], 3), round(e["y"], 3)) for e in scans]
    duration = config().tls.scan_duration_s
    assert [r[0] for r in rows] == [i * duration for i in range(len(scans))]
    stop = read_journal(out / "journal.jsonl")[-1]
    assert stop["event"] == "stop" and stop["t"] == len(scans) * duration


def test_one_lidar_cloud_per_scan(point_run):
    out, _, calls = point_run
    scans = scans_of(out)
    stop = read_journal(out / "journal.jsonl")[-1]
    assert stop["clouds"] == stop["lidar_scans"] == len(calls["lidar"]) == len(scans)
    assert [e["clouds"] for e in scans] == list(range(1, len(scans) + 1))
    assert len(ply_points(out / "lidar.laz")) == sum(e["lidar_points"] for e in scans)


def test_tls_points_carry_their_scan_and_object(point_run):
    out, _, _ = point_run
    _, ids, scan = read_cloud_file(out / "tls.laz")
    assert (np.diff(scan) >= 0).all()  # scan k's points, in order
    counts = np.bincount(scan, minlength=len(scans_of(out)))
    # output.tls_voxel_m (5 mm) drops only points closer than that, rare at 50 points/m²
    measured = np.array([e["points"] for e in scans_of(out)])
    assert (counts <= measured).all() and counts.sum() >= 0.99 * measured.sum()
    assert (ids >= 0).any()  # reference ids: which object each point lies on


def test_mission_folder_and_both_scanners_scores(point_run, small_world):
    out, _, _ = point_run
    for name in ("config.yaml", "journal.jsonl", "static.bt", "dynamic.bt", "tls.laz",
                 "lidar.laz", "trajectory.csv", "coverage.csv", "coverage.png", "mission.png"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "coverage.csv").read_text().splitlines()[0].split(",") == HEADER
    rows = read_rows(out / "coverage.csv")
    assert len(rows) == 4
    dyn = [r.SM_dynamic for r in rows]
    assert all(0 < v < 1 for v in dyn) and dyn[-1] > dyn[0]  # the LiDAR's model grows
    assert all(math.isfinite(r.S_dynamic) for r in rows)
    # No scanner uncertainty, perfect alignment: every TLS point is in an occupied voxel.
    truth = GroundTruth.load(small_world).truth
    tls = compare_points(ply_points(out / "tls.laz"), truth)
    assert tls.Mf == 0 and tls.Ho > 1000
    assert rows[-1].SM_tls == pytest.approx(tls.S_M, abs=1e-9)


def test_point_robot_scores_at_least_the_robot_for_the_same_pk_sps(point_run, small_world,
                                                                    tmp_path):
    out, _, _ = point_run
    robot = tmp_path / "robot"
    simulate(small_world, robot, config(**{"planner.sps": 2, "nbs.max_sps": 2,
                                           "mission.mode": "robot"}),
             None, seed=5, progress=False)
    point_rows, robot_rows = read_rows(out / "coverage.csv"), read_rows(robot / "coverage.csv")
    assert len(robot_rows) == 2
    # The same plan; the robot scans near each SP with range noise, the point robot on it.
    assert (robot / "plan" / "plan.csv").read_text() == (out / "plan" / "plan.csv").read_text()
    assert point_rows[1].SM_tls >= robot_rows[1].SM_tls - 0.01
    truth = GroundTruth.load(small_world).truth
    assert compare_points(ply_points(robot / "tls.laz"), truth).Mf > 0  # noise: some miss
    assert math.isfinite(robot_rows[-1].SM_dynamic)  # the robot mode scores the LiDAR too


def test_same_seed_same_journal(point_run, small_world, tmp_path):
    out, _, _ = point_run
    simulate(small_world, tmp_path / "again", config(**{"planner.sps": 2, "nbs.max_sps": 4}),
             None, seed=5, progress=False)

    def timeless(path):  # compute_s is wall-clock time
        return [{k: v for k, v in e.items() if k != "compute_s"} for e in read_journal(path)]

    assert timeless(tmp_path / "again" / "journal.jsonl") == timeless(out / "journal.jsonl")


def test_without_a_plan_the_first_scan_is_at_the_start(small_world, tmp_path):
    simulate(small_world, tmp_path / "m", config(**{"nbs.max_sps": 2}), None, seed=0,
             use_pk=False, progress=False)
    scans = scans_of(tmp_path / "m")
    start = GroundTruth.load(small_world).start_xy
    assert [e["phase"] for e in scans] == ["NBS", "NBS"]
    assert (scans[0]["x"], scans[0]["y"]) == tuple(float(v) for v in start)


def test_point_mode_refuses_what_only_a_driving_robot_has(small_world, tmp_path):
    with pytest.raises(InputError, match="mission.mode"):
        simulate(small_world, tmp_path / "m", config(), None, seed=0,
                 blockers=[Blocker(3.0, 3.0, 0.5)], progress=False)
    assert not (tmp_path / "m").exists()


def test_coverage_files_without_the_dynamic_scores_still_read(tmp_path):
    old = tmp_path / "coverage.csv"
    old.write_text(",".join(HEADER_NO_DYNAMIC) + "\n1,PK,0.5,1.5,130.0,0.2,0.25,0.1,0.05\n")
    (row,) = read_rows(old)
    assert (row.S_tls, row.SM_static) == (0.2, 0.05)
    assert math.isnan(row.S_dynamic) and math.isnan(row.SM_dynamic)
    plot_coverage([row], tmp_path / "c.png")  # the LiDAR's series left out, no error
    assert (tmp_path / "c.png").stat().st_size > 0
    short = tmp_path / "short.csv"
    short.write_text(",".join(HEADER) + "\n1,PK,0.5,1.5,130.0,0.2,0.25,0.1,0.05\n")
    with pytest.raises(InputError, match="field 'S_dynamic'"):
        read_rows(short)  # the new header promises the scores: a row without them is torn

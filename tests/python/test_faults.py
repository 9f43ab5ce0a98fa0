"""Faults injected into simulated missions (`faults:`, ess.sim.faults): each one is written
to the journal, and the mission carries on or ends cleanly with its reason recorded."""

import math

import numpy as np
import pytest
from ess.config import load_config
from ess.errors import InputError
from ess.evaluation.localisation import read_localisation
from ess.journal import read_journal
from ess.resources import config_path
from ess.sim.clouds import read_cloud_file
from ess.sim.ground_truth import GroundTruth
from ess.sim.mission import SimMission
from ess.sim.sim_robot import SimRobot

# Coarse sensors and few candidates: the faults are under test, not the coverage.
FAST = {"planner.candidate_step_m": 1.0, "planner.candidate_offset_m": 0.5,
        "robot.inflation_radius_m": 0.4, "tls": "BLK360-0.11", "nbs.candidates": 12,
        "nbs.min_candidates": 4, "nbs.neighbourhood_m": 8.0, "nbs.gain_step_deg": 3.0,
        "nbs.gain_threshold": 50, "lidar.h_step_deg": 1.0, "lidar.v_step_deg": 2.0,
        "nbs.lidar_spacing_m": 1.5}
START, FAR, EAST = (1.5, 1.5), (3.0, 8.0), (12.0, 2.0)
PK = [START, FAR, EAST]
SCAN_S = 130.0  # BLK360-0.11


@pytest.fixture(scope="module")
def truth(small_world):
    return GroundTruth.load(small_world)


pytestmark = pytest.mark.usefixtures("no_mission_figures")


class Run:
    """A finished mission: its reason, journal, models and folder."""

    def __init__(self, truth, folder, pk, max_sps, seed=0, **overrides):
        self.config = load_config(overrides={**FAST, **overrides})
        folder.mkdir(parents=True, exist_ok=True)
        mission = SimMission(truth, self.config, folder, seed=seed, pk_sps=pk,
                             total_sps=max_sps, progress=False)
        try:
            self.reason = mission.run()
        finally:
            mission.finish()
        self.mission, self.folder = mission, folder
        self.events = read_journal(folder / "journal.jsonl")

    def of(self, kind):
        return [e for e in self.events if e["event"] == kind]

    def faults(self, kind):
        return [e for e in self.of("fault") if e["kind"] == kind]

    @property
    def scans(self):
        return self.of("scan")

    def has(self, src, dst, cause=""):
        return any(e["from"] == src and e["to"] == dst and cause in e["cause"]
                   for e in self.of("state"))

    def ended_cleanly(self):
        stops = self.of("stop")
        assert len(stops) == 1 and stops[0]["reason"] == self.reason and self.events[-1] is \
            stops[0], self.events[-3:]
        assert self.has("END_OF_EXPERIMENT", "IDLE")  # home, standing
        times = [e["t"] for e in self.events if "t" in e]
        assert times == sorted(times)
        return True


def mission(truth, tmp_path, name, pk=PK, max_sps=3, **overrides):
    return Run(truth, tmp_path / name, pk, max_sps, **overrides)


@pytest.fixture(scope="module")
def plain(truth, tmp_path_factory):
    """The mission every comparison is made against: no faults."""
    return Run(truth, tmp_path_factory.mktemp("plain") / "m", PK, 4)


# --- the config ------------------------------------------------------------------------
def test_faults_are_off_by_default_and_every_value_is_explained():
    c = load_config()
    assert not c.faults.enabled and not c.people.enabled
    assert c.control.scan_timeout_s == 900.0 and c.control.on_scan_timeout == "continue"
    assert c.faults.localisation.max_drift_z_m == 0.4  # the thesis' real robot (§4)
    for name in ("faults.yaml", "people.yaml", "control.yaml"):
        for line in config_path(name).read_text().splitlines():
            code = line.split("#")[0]
            if ":" in code and code.split(":", 1)[1].strip() != "":
                assert "#" in line, f"{name}: no comment on {line!r}"


@pytest.mark.parametrize("text,key,expected", [
    ("faults: {stuck: {for_s: 0}}", "faults.stuck.for_s", "a number > 0"),
    ("faults: {stuck: {goals: [0]}}", "faults.stuck.goals", "a list (each an integer >= 1)"),
    ("faults: {stuck: {goals: 2}}", "faults.stuck.goals", "a list (each an integer >= 1)"),
    ("faults: {nav_abort: {probability: 1.5}}", "faults.nav_abort.probability", "<= 1"),
    ("faults: {scan_hang: {scanz: [1]}}", "faults.scan_hang.scanz", "valid keys: probability"),
    ("faults: {hang: {}}", "faults.hang", "valid keys: nav_abort, stuck"),
    ("faults: {teleop: 3}", "faults.teleop", "expected a mapping"),
    ("faults: {localisation: {jump_at_s: [10, -1]}}", "faults.localisation.jump_at_s",
     "each a number >= 0"),
    ("faults: {stuck: {reported: maybe}}", "faults.stuck.reported", "true or false"),
    ("people: {walkers: 1.5}", "people.walkers", "an integer >= 0"),
    ("control: {on_scan_timeout: wait}", "control.on_scan_timeout", "'continue', 'end'"),
])
def test_a_bad_fault_value_names_the_file_and_the_field(tmp_path, text, key, expected):
    path = tmp_path / "user.yaml"
    path.write_text(text + "\n")
    with pytest.raises(InputError) as err:
        load_config(path)
    msg = str(err.value)
    assert str(path) in msg and f"'{key}'" in msg and expected in msg, msg


def test_faults_config_round_trips_and_takes_overrides(tmp_path):
    from ess.config import save_config

    c = load_config(overrides={"faults.stuck": {"goals": [3, 1], "for_s": 20},
                               "faults.localisation.jump_at_s": "[300]",
                               "people.walkers": 2})
    assert c.faults.stuck.goals == (1, 3) and c.faults.stuck.for_s == 20.0
    assert c.faults.localisation.jump_at_s == (300.0,) and c.faults.enabled
    assert load_config(save_config(c, tmp_path / "config.yaml")) == c


# --- nothing configured, nothing changes --------------------------------------------------
def test_a_fault_that_never_fires_changes_nothing(truth, tmp_path, plain):
    # The fault machinery runs (its own generator, a draw per cloud, goal and scan) but the
    # mission's generator is untouched: the same scans, models and scores, bit for bit.
    quiet = mission(truth, tmp_path, "quiet", max_sps=4, **{"faults.scan_hang.scans": [99]})
    assert quiet.mission.robot.faults is not None and not quiet.of("fault")
    assert [(e["x"], e["y"], e["t"]) for e in quiet.scans] == \
        [(e["x"], e["y"], e["t"]) for e in plain.scans]
    assert (quiet.folder / "coverage.csv").read_text() == \
        (plain.folder / "coverage.csv").read_text()
    assert (quiet.folder / "dynamic.bt").read_bytes() == (plain.folder / "dynamic.bt").read_bytes()


# --- navigation ------------------------------------------------------------------------
def test_navigation_abort_backtracks_and_the_mission_goes_on(truth, tmp_path):
    run = mission(truth, tmp_path, "abort", **{"faults.nav_abort.goals": [1]})
    (abort,) = run.faults("nav_abort")
    assert abort["goal"] == 1 and (abort["x"], abort["y"]) == pytest.approx(FAR)
    assert SCAN_S < abort["t"] < SCAN_S + 10  # on the way, not before it set off
    stuck = next(e for e in run.of("state") if e["to"] == "STUCK")
    assert stuck["t"] == pytest.approx(abort["t"]) and stuck["cause"] == "robot stuck reported"
    for src, dst in [("STUCK", "STOPPED"), ("STOPPED", "GOING_BACK"), ("GOING_BACK", "SCANNING")]:
        assert run.has(src, dst), (src, dst)
    assert run.reason == "reached 3 scanning positions" and len(run.scans) == 3
    assert run.scans[2]["x"] == pytest.approx(EAST[0], abs=0.11)  # the plan goes on
    assert run.ended_cleanly()


@pytest.mark.parametrize("reported", [True, False])
def test_a_stuck_robot_is_detected_and_the_mission_goes_on(truth, tmp_path, reported):
    run = mission(truth, tmp_path, "stuck", pk=[START, FAR], max_sps=2,
                  **{"faults.stuck.goals": [1], "faults.stuck.for_s": 60,
                     "faults.stuck.reported": reported})
    (stuck,) = run.faults("stuck")
    assert stuck["for_s"] == 60 and stuck["reported"] is reported
    to_stuck = next(e for e in run.of("state") if e["to"] == "STUCK")
    if reported:  # the navigation's progress checker: robot.stuck_timeout_s (10 s)
        assert to_stuck["cause"] == "robot stuck reported"
        assert to_stuck["t"] - stuck["t"] == pytest.approx(10.0)
    else:  # the stack never says so: the controller's feedback check (30 s)
        assert to_stuck["cause"] == "no progress for 30 s"
        assert to_stuck["t"] - stuck["t"] == pytest.approx(30.0, abs=0.6)
    assert run.reason == "reached 2 scanning positions" and len(run.scans) == 2
    assert run.ended_cleanly()
    # it did not move while stuck
    traj = np.array(run.mission.robot.trajectory)
    during = traj[(traj[:, 0] > stuck["t"] + 0.01) & (traj[:, 0] < stuck["t"] + 59.9)]
    if len(during):
        at = traj[traj[:, 0] <= stuck["t"]][-1, 1:3]
        assert np.abs(during[:, 1:3] - at).max() < 1e-9


def test_a_goal_blocked_by_an_object_not_in_the_twin(truth, tmp_path):
    run = mission(truth, tmp_path, "blocked", **{"faults.blocked_goal.goals": [1]})
    (block,) = run.faults("blocked_goal")
    assert (block["x"], block["y"]) == pytest.approx(FAR) and block["radius_m"] == 0.6
    (lost,) = run.of("unreachable")
    assert lost["reason"] == "reach timeout" and (lost["x"], lost["y"]) == pytest.approx(FAR)
    assert run.has("MOVING", "SCANNING", "reach timeout: scan where it stands")
    second = run.scans[1]
    d = math.dist((second["x_true"], second["y_true"]), FAR)
    assert 0.6 + 0.4 - 0.15 < d < 2.5  # as near as the object lets it
    assert run.reason == "reached 3 scanning positions" and run.ended_cleanly()
    # the LiDAR saw the object: occupied voxels where the truth is free
    c = run.mission.phase.dynamic_model().occupied_centers()
    inside = (np.hypot(c[:, 0] - FAR[0], c[:, 1] - FAR[1]) < 0.7) & (c[:, 2] > 0.3) & \
        (c[:, 2] < 1.2)
    assert inside.sum() > 20


# --- the scanner -------------------------------------------------------------------------
def test_a_scan_that_never_finishes_times_out_and_the_mission_goes_on(truth, tmp_path):
    run = mission(truth, tmp_path, "hang", **{"faults.scan_hang.scans": [2]})
    (hang,) = run.faults("scan_hang")
    (timeout,) = run.of("scan_timeout")
    assert hang["scan"] == 2 and timeout["index"] == 2 and timeout["action"] == "continue"
    assert timeout["t"] - hang["t"] == pytest.approx(900.0)
    assert timeout["waited_s"] == pytest.approx(900.0)
    assert run.has("SCANNING", "READY_TO_MOVE", "scan timeout: no end and no A after 900 s")
    assert run.reason == "reached 3 scanning positions" and len(run.scans) == 3
    assert run.scans[1]["points"] == 0  # the hung scan's data never came
    _, _, scan_of_point = read_cloud_file(run.folder / "tls.laz")
    assert set(np.unique(scan_of_point)) == {0, 2}
    assert run.ended_cleanly()


def test_a_scan_timeout_can_end_the_mission(truth, tmp_path):
    run = mission(truth, tmp_path, "hang_end", **{"faults.scan_hang.scans": [2],
                                                  "control.on_scan_timeout": "end"})
    assert run.reason == "scan 2 did not finish within 900 s" and len(run.scans) == 2
    assert run.has("SCANNING", "END_OF_EXPERIMENT", "scan timeout")
    assert run.ended_cleanly()


# --- the LiDAR ---------------------------------------------------------------------------
def test_lidar_dropouts_the_scan_is_registered_where_the_robot_is(truth, tmp_path):
    # No cloud from 131 s for 10 s: the whole drive to FAR (7 s), its arrival included.
    run = mission(truth, tmp_path, "drop", **{"faults.lidar_dropout.at_s": [SCAN_S + 1],
                                              "faults.lidar_dropout.probability": 0.2})
    window = [e for e in run.faults("lidar_dropout") if e["window"]]
    randoms = [e for e in run.faults("lidar_dropout") if not e["window"]]
    assert len(window) == 1 and window[0]["t"] == SCAN_S + 1 and randoms
    robot = run.mission.robot
    assert run.mission.phase.clouds == len(robot.localisation)  # every cloud that came
    came = np.array([row[0] for row in robot.localisation])
    assert not ((came >= SCAN_S + 1) & (came < SCAN_S + 11)).any()
    assert robot.faults.clouds - len(came) >= len(randoms) + 3  # the drive's, lost
    second = run.scans[1]  # the last cloud was at the start: the localisation says where
    assert second["pose_from"] == "localisation"
    assert (second["x"], second["y"]) == pytest.approx((second["x_true"], second["y_true"]))
    assert run.reason == "reached 3 scanning positions" and run.ended_cleanly()


def test_nan_and_inf_points_are_dropped_and_counted(truth, tmp_path, plain):
    run = mission(truth, tmp_path, "bad", max_sps=4, **{"faults.bad_points.probability": 0.5})
    bad = run.faults("bad_points")
    assert len(bad) > 10 and all(e["points"] == math.ceil(0.1 * e["of"]) for e in bad)
    assert run.of("stop")[0]["dropped_points"] == sum(e["points"] for e in bad)
    # The finite points are those of the plain mission: the same models, the same scans.
    assert (run.folder / "dynamic.bt").read_bytes() == (plain.folder / "dynamic.bt").read_bytes()
    assert [(e["x"], e["y"]) for e in run.scans] == [(e["x"], e["y"]) for e in plain.scans]


def test_bad_points_are_nan_and_inf_in_one_or_all_coordinates(truth):
    cfg = load_config(overrides={**FAST, "faults.bad_points.probability": 1.0})
    robot = SimRobot(truth, cfg, np.random.default_rng(0))
    (cloud,) = robot.clouds()
    bad = cloud.points[~np.isfinite(cloud.points).all(axis=1)]
    good = cloud.points[np.isfinite(cloud.points).all(axis=1)]
    assert len(bad) == math.ceil(0.1 * len(good))
    assert np.isnan(bad).any() and np.isposinf(bad).any() and np.isneginf(bad).any()
    assert (~np.isfinite(bad)).all(axis=1).any() and (np.isfinite(bad).sum(axis=1) == 2).any()
    assert robot.fault_log[0]["kind"] == "bad_points"  # kept without a journal


# --- the localisation ----------------------------------------------------------------------
def test_z_drift_of_the_real_robot_mission_ends_cleanly(truth, tmp_path, plain):
    # 0.1 m/min up to the thesis' 0.4 m: the clouds are registered up to 0.4 m too high.
    run = mission(truth, tmp_path, "zdrift", max_sps=4,
                  **{"faults.localisation.drift_z_m_per_min": 0.1})
    (drift,) = run.faults("localisation_drift")
    assert drift["t"] == 0.0 and drift["drift_z_m_per_min"] == 0.1
    loc = read_localisation(run.folder / "localisation.csv")
    dz = loc.error[:, 2]  # believed minus true
    assert dz.max() == pytest.approx(0.4) and dz.min() >= 0
    np.testing.assert_allclose(dz, np.minimum(0.1 * loc.t / 60, 0.4), atol=1e-4)  # as written
    # The PK plan is driven whatever the models say (all 3 PK SPs scanned, at the right x-y),
    # and then the floor, lifted into the 0.1-0.9 m band, leaves no free candidate: NBS ends
    # cleanly at the start (the mission would need z from the floor, not the localisation).
    assert [e["phase"] for e in run.scans] == ["PK"] * 3
    assert run.reason == "no reachable candidate" and run.ended_cleanly()
    # The scores: the TLS data are registered scan to scan and do not care; the models do.
    after3 = [np.genfromtxt(r.folder / "coverage.csv", delimiter=",", names=True)[2]
              for r in (plain, run)]
    assert after3[1]["S_tls"] == pytest.approx(after3[0]["S_tls"], abs=1e-9)
    assert after3[1]["S_dynamic"] < after3[0]["S_dynamic"] - 0.1


def test_a_localisation_jump_shifts_the_maps_and_the_mission_goes_on(truth, tmp_path):
    run = mission(truth, tmp_path, "jump", max_sps=4,
                  **{"faults.localisation.jump_at_s": [SCAN_S + 5],
                     "faults.localisation.jump_xy_m": 0.5})
    (jump,) = run.faults("localisation_jump")
    assert jump["t"] == SCAN_S + 5 and math.hypot(jump["dx"], jump["dy"]) == pytest.approx(0.5)
    first, *later = run.scans
    assert (first["x"], first["y"]) == (first["x_true"], first["y_true"])
    for e in later:  # believed minus true: the jump, at every later scan
        assert (e["x"] - e["x_true"], e["y"] - e["y_true"]) == \
            pytest.approx((jump["dx"], jump["dy"]), abs=1e-6)
    # the goals are where it believes they are: it truly stands 0.5 m beside them
    assert (later[0]["x"], later[0]["y"]) == pytest.approx(FAR, abs=0.11)
    assert run.reason == "reached 4 scanning positions" and run.ended_cleanly()


# --- the operator ------------------------------------------------------------------------
def test_teleop_at_random_times(truth, tmp_path):
    run = mission(truth, tmp_path, "teleop", **{"faults.teleop.per_hour": 20,
                                                "faults.teleop.at_s": [SCAN_S + 3]})
    teleop = run.faults("teleop")
    assert len(teleop) >= 3 and teleop[0]["t"] == SCAN_S + 3
    into = [e for e in run.of("state") if e["to"] == "TELEOP"]
    back = [e for e in run.of("state") if e["from"] == "TELEOP"]
    assert len(into) == len(back) >= 2  # every one handed back
    assert {e["t"] for e in into} <= {e["t"] for e in teleop}
    assert all(b["cause"] == "teleop released: autonomy again" for b in back)
    assert run.reason == "reached 3 scanning positions" and run.ended_cleanly()


# --- checkpoints -------------------------------------------------------------------------
def test_a_mission_with_faults_and_people_resumes_the_same(truth, tmp_path, monkeypatch):
    faults = {"faults.nav_abort.probability": 0.3, "faults.lidar_dropout.probability": 0.1,
              "faults.bad_points.probability": 0.2, "faults.teleop.per_hour": 10,
              "faults.localisation.drift_xy_m_per_min": 0.02,
              "people.operator": True, "people.walkers": 2}
    ref = mission(truth, tmp_path, "ref", **faults)
    assert ref.of("fault")
    config = load_config(overrides={**FAST, **faults})
    out = tmp_path / "killed"
    out.mkdir()
    killed = SimMission(truth, config, out, seed=0, pk_sps=PK, total_sps=3, progress=False)
    original = SimMission._checkpoint

    def kill_after_the_second_scan(self):
        original(self)
        if self._saved >= 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(SimMission, "_checkpoint", kill_after_the_second_scan)
    with pytest.raises(KeyboardInterrupt):
        killed.run()
    killed.finish(ended=False)
    monkeypatch.undo()
    resumed = SimMission.resume(out, truth, progress=False)
    try:
        assert resumed.run() == ref.reason
    finally:
        resumed.finish()

    def plain_events(folder):
        return [{k: v for k, v in e.items() if k != "compute_s"}
                for e in read_journal(folder / "journal.jsonl") if e["event"] != "resume"]

    assert plain_events(out) == plain_events(ref.folder)
    assert (out / "dynamic.bt").read_bytes() == (ref.folder / "dynamic.bt").read_bytes()


"""The controller's remote operator (the node's pause / resume / go-home services) and its
second stuck detector, the navigation's feedback (§3.5.1), through the simulator."""

import math

from ess.config import load_config
from ess.control.interfaces import NavProgress
from ess.journal import read_journal
from ess.sim.ground_truth import GroundTruth
from ess.sim.mission import SimMission
from test_controller import FAR, FAST, SCAN_S, START, has


def mission(small_world, tmp_path, **overrides):
    config = load_config(overrides={**FAST, **overrides})
    (tmp_path / "m").mkdir()
    return SimMission(GroundTruth.load(small_world), config, tmp_path / "m", 0, [START, FAR], 3,
                      progress=False)


def run_until(m, t_end=math.inf, until=lambda: False):
    """The mission loop of SimMission.run, stopping at t_end or when until() holds."""
    c, before = m.controller, None
    while not c.done and m.robot.now() < t_end and not until():
        t = m.robot.now() if c.state is not before else min(m.robot.next_event(),
                                                           c.next_deadline, t_end)
        if math.isinf(t):
            break
        m.robot.advance_to(t)
        before = c.state
        c.step()


def events(m):
    return read_journal(m.out / "journal.jsonl")


def test_pause_holds_the_robot_and_resume_goes_on(small_world, tmp_path):
    m = mission(small_world, tmp_path)
    c = m.controller
    c.start()
    run_until(m, SCAN_S + 3.0)  # on its way to FAR
    assert c.state.value == "MOVING"
    assert c.pause() == "holding"
    run_until(m, m.robot.now() + 1.0)
    here = m.robot.true_pose()[:2]
    run_until(m, m.robot.now() + 30.0)
    assert c.state.value == "TELEOP"
    assert math.dist(m.robot.true_pose()[:2], here) < 1e-6  # it stands while paused
    assert c.resume() == "released"
    run_until(m, until=lambda: c.state.value == "SCANNING")
    e = events(m)
    assert has(e, "MOVING", "TELEOP", "pause requested")
    assert has(e, "TELEOP", "MOVING", "teleop released")
    scan = [x for x in e if x["event"] == "scan"][-1]
    assert math.dist((scan["x"], scan["y"]), FAR) < 0.3  # it got there after all


def test_go_home_pauses_at_the_start_and_resume_goes_back_to_the_sp(small_world, tmp_path):
    m = mission(small_world, tmp_path)
    c = m.controller
    c.start()
    run_until(m, SCAN_S + 3.0)
    assert c.go_home() == "going home"
    run_until(m, until=lambda: c.state.value == "IDLE")
    assert c.paused and math.dist(m.robot.true_pose()[:2], START) < 0.3
    assert c.resume() == "resumed"
    run_until(m)
    e = events(m)
    assert has(e, "MOVING", "END_OF_EXPERIMENT", "service: go home")
    assert has(e, "IDLE", "READY_TO_MOVE", "operator: B (resume)")
    assert [x["name"] for x in e if x["event"] == "service"] == ["go_home", "resume"]
    assert any(math.dist((x["x"], x["y"]), FAR) < 0.3 for x in e if x["event"] == "scan")


def test_feedback_without_progress_is_stuck(small_world, tmp_path):
    m = mission(small_world, tmp_path, **{"control.progress_timeout_s": 2.0})
    m.robot.progress = lambda: NavProgress(distance_remaining_m=5.0)  # never closer
    m.controller.start()
    run_until(m, until=lambda: m.controller.state.value == "STUCK")
    e = events(m)
    assert has(e, "MOVING", "STUCK", "no progress for 2 s")
    moving = next(x["t"] for x in e if x["event"] == "state" and x["to"] == "MOVING")
    stuck = next(x["t"] for x in e if x["event"] == "state" and x["to"] == "STUCK")
    assert 2.0 <= stuck - moving < 3.0


def test_too_many_recoveries_is_stuck(small_world, tmp_path):
    m = mission(small_world, tmp_path, **{"control.max_recoveries": 2})
    m.robot.progress = lambda: NavProgress(distance_remaining_m=float("nan"), recoveries=3)
    m.controller.start()
    run_until(m, until=lambda: m.controller.state.value == "STUCK")
    assert has(events(m), "MOVING", "STUCK", "3 recoveries")

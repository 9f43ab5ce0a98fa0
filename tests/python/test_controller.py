"""Every transition of Fig. 3.8 (§3.5.1), driven through the simulator: the journal must show
each one with its cause."""

import math

import pytest
import yaml
from ess.config import load_config
from ess.journal import read_journal
from ess.sim.ground_truth import GroundTruth
from ess.sim.mission import run_mission
from ess.sim.operator_script import load_joy_script
from ess.sim.sim_robot import Blocker

# Coarse sensors and a small candidate set: the rules are under test, not the coverage.
FAST = {"planner.candidate_step_m": 1.0, "planner.candidate_offset_m": 0.5,
        "robot.inflation_radius_m": 0.4, "tls": "BLK360-0.11", "nbs.candidates": 12,
        "nbs.min_candidates": 4, "nbs.neighbourhood_m": 8.0, "nbs.gain_step_deg": 3.0,
        "nbs.gain_threshold": 50, "lidar.h_step_deg": 1.0, "lidar.v_step_deg": 2.0}
START = (1.5, 1.5)
FAR = (3.0, 8.0)  # free, west of robot1's cell; about 7 m of driving from the start
SCAN_S = 130.0  # BLK360-0.11's scan time: the first drive starts then


@pytest.fixture(scope="module")
def truth(small_world):
    return GroundTruth.load(small_world)


def mission(truth, tmp_path, pk, max_sps=3, joy=None, blockers=(), **overrides):
    events = None
    tmp_path.mkdir(parents=True, exist_ok=True)
    if joy is not None:
        (tmp_path / "joy.yaml").write_text(yaml.safe_dump(joy))
        events = load_joy_script(tmp_path / "joy.yaml")
    config = load_config(overrides={**FAST, **overrides})
    out = tmp_path / "m"
    reason = run_mission(truth, out, config, pk, max_sps, seed=0, progress=False,
                         joy_events=events, blockers=list(blockers))
    return reason, read_journal(out / "journal.jsonl")


def transitions(events):
    return [(e["from"], e["to"], e["cause"]) for e in events if e["event"] == "state"]


def has(events, src, dst, cause_part=""):
    return any(a == src and b == dst and cause_part in c for a, b, c in transitions(events))


def scans(events):
    return [(e["x"], e["y"]) for e in events if e["event"] == "scan"]


def test_plain_mission_goes_through_the_optimal_transitions(truth, tmp_path):
    reason, events = mission(truth, tmp_path, [START, FAR], max_sps=3)
    assert reason == "reached 3 scanning positions"
    assert transitions(events)[0] == ("IDLE", "SCANNING", "started; the start is the first SP")
    for src, dst, cause in [("SCANNING", "READY_TO_MOVE", "scan finished"),
                            ("READY_TO_MOVE", "MOVING", "target confirmed"),
                            ("MOVING", "SCANNING", "target reached"),
                            ("SCANNING", "END_OF_EXPERIMENT", "reached 3 scanning positions"),
                            ("END_OF_EXPERIMENT", "IDLE", "at the start")]:
        assert has(events, src, dst, cause), (src, dst)
    assert scans(events)[:2] == [pytest.approx(START, abs=0.11), pytest.approx(FAR, abs=0.11)]
    assert events[-1]["event"] == "stop" and events[-1]["reason"] == reason
    times = [e["t"] for e in events if "t" in e]
    assert times == sorted(times)
    # The next SP is decided while the scan runs: the decision is logged at the scan's time.
    decision = next(e for e in events if e["event"] == "decision")
    scan3 = [e for e in events if e["event"] == "scan"][1]
    assert decision["t"] == pytest.approx(scan3["t"])


def test_blocked_goal_gets_stuck_and_backtracks_to_a_checkpoint(truth, tmp_path):
    # A blocker the navigation does not see, on the way from the start to FAR.
    reason, events = mission(truth, tmp_path, [START, FAR], max_sps=2,
                             blockers=[Blocker(1.55, 5.5, 0.3)])
    for src, dst, cause in [("MOVING", "STUCK", "robot stuck reported"),
                            ("STUCK", "STOPPED", "stop confirmed"),
                            ("STOPPED", "GOING_BACK", "safe target confirmed"),
                            ("GOING_BACK", "SCANNING", "safe target")]:
        assert has(events, src, dst, cause), (src, dst, transitions(events))
    checkpoint = next(e for e in events if e["event"] == "checkpoint")
    second = scans(events)[1]
    assert second == pytest.approx((checkpoint["x"], checkpoint["y"]), abs=0.05)
    assert math.dist(second, (1.55, 5.5)) > 1.5  # it went back, away from the blocker
    stuck = next(e for e in events if e["event"] == "state" and e["to"] == "STUCK")
    moving = next(e for e in events if e["event"] == "state" and e["to"] == "MOVING")
    assert stuck["t"] - moving["t"] >= 10.0  # Nav2's progress checker waited


def test_unreachable_sp_times_out_and_scans_where_the_robot_stands(truth, tmp_path):
    inside = (5.0, 5.0)  # in robot1's pedestal
    reason, events = mission(truth, tmp_path, [START, inside], max_sps=2)
    assert has(events, "MOVING", "SCANNING", "reach timeout: scan where it stands")
    lost = [e for e in events if e["event"] == "unreachable"]
    assert lost and (lost[0]["x"], lost[0]["y"]) == inside
    here = scans(events)[1]
    assert math.dist(here, START) > 1.0 and math.dist(here, inside) < 2.0  # as near as it got
    moving = next(e for e in events if e["event"] == "state" and e["to"] == "MOVING")
    timeout = next(e for e in events if e["event"] == "state" and "reach timeout" in e["cause"])
    assert timeout["t"] - moving["t"] == pytest.approx(60 + 3 * math.dist(START, inside),
                                                      abs=1.0)


def test_unreachable_sp_can_be_skipped(truth, tmp_path):
    reason, events = mission(truth, tmp_path, [START, (5.0, 5.0), FAR], max_sps=2,
                             **{"control.on_reach_timeout": "skip"})
    assert has(events, "READY_TO_MOVE", "READY_TO_MOVE", "reach timeout, SP skipped") or \
        has(events, "MOVING", "READY_TO_MOVE", "reach timeout, SP skipped")
    assert scans(events)[1] == pytest.approx(FAR, abs=0.11)


def test_lt_held_while_moving_stops_and_release_resumes(truth, tmp_path):
    reason, events = mission(truth, tmp_path, [START, FAR], max_sps=2,
                             joy=[{"t": SCAN_S + 3, "hold": ["LT"], "for": 20}])
    assert has(events, "MOVING", "TELEOP", "LT held")
    assert has(events, "TELEOP", "MOVING", "teleop released")
    assert has(events, "MOVING", "SCANNING", "target reached")
    assert scans(events)[1] == pytest.approx(FAR, abs=0.11)
    reached = next(e for e in events if e["event"] == "state" and e["cause"] == "target reached")
    assert reached["t"] > SCAN_S + 3 + 20  # it stood while LT was held


def test_bumper_and_stick_drive_the_robot(truth, tmp_path):
    # During the first scan, RB + stick forward for 3 s; release hands back (to SCANNING).
    reason, events = mission(truth, tmp_path, [START, FAR], max_sps=2,
                             joy=[{"t": 10, "hold": ["RB"], "for": 3, "stick": [1.0, 0.0]}])
    assert has(events, "SCANNING", "TELEOP", "bumper held")
    assert has(events, "TELEOP", "SCANNING", "teleop released")
    import numpy as np

    traj = np.loadtxt(tmp_path / "m" / "trajectory.csv", delimiter=",", skiprows=1)
    during = traj[(traj[:, 0] > 10) & (traj[:, 0] <= 13.5)]
    moved = np.hypot(*(during[-1, 1:3] - during[0, 1:3]))
    assert moved == pytest.approx(0.5 * 3, abs=0.25)  # max_linear_m_s × 3 s


def test_rt_x_goes_home_and_pauses_rt_b_resumes(truth, tmp_path):
    reason, events = mission(truth, tmp_path, [START, FAR], max_sps=2,
                             joy=[{"t": SCAN_S + 4, "hold": ["RT", "X"]},
                                  {"t": SCAN_S + 60, "hold": ["RT", "B"]}])
    assert has(events, "MOVING", "END_OF_EXPERIMENT", "operator: X")
    assert has(events, "END_OF_EXPERIMENT", "IDLE", "at the start; paused")
    assert has(events, "IDLE", "READY_TO_MOVE", "operator: B (resume)")
    assert scans(events)[1] == pytest.approx(FAR, abs=0.11)  # the interrupted SP, after all
    assert reason == "reached 2 scanning positions"


def test_rt_y_scans_where_the_robot_stands(truth, tmp_path):
    reason, events = mission(truth, tmp_path, [START, FAR], max_sps=2,
                             joy=[{"t": SCAN_S + 4, "hold": ["RT", "Y"]}])
    assert has(events, "MOVING", "SCANNING", "operator: Y (scan here)")
    here = scans(events)[1]
    assert 1.0 < math.dist(here, START) < math.dist(FAR, START) - 1.0  # on the way


def test_buttons_without_rt_do_nothing(truth, tmp_path):
    _, plain = mission(truth, tmp_path / "a", [START, FAR], max_sps=2)
    _, pressed = mission(truth, tmp_path / "b", [START, FAR], max_sps=2,
                         joy=[{"t": SCAN_S + 4, "hold": ["X"]}, {"t": SCAN_S + 5, "hold": ["Y"]},
                              {"t": 20, "hold": ["A"]}, {"t": SCAN_S + 6, "hold": ["B"]}])
    assert transitions(plain) == transitions(pressed)
    assert not [e for e in pressed if e["event"] == "button"]


def test_rt_a_finishes_the_scan_early(truth, tmp_path):
    _, events = mission(truth, tmp_path, [START, FAR], max_sps=2,
                        joy=[{"t": 30, "hold": ["RT", "A"]}])
    done = next(e for e in events if e["event"] == "state" and e["cause"] == "scan finished")
    assert done["t"] == pytest.approx(30.0)


def test_first_best_scans_at_planned_sp1_not_at_the_start(truth, tmp_path):
    """planner.first: best — the mission drives to plan SP 1 before its first scan."""
    from ess.sim.simulate import simulate

    config = load_config(overrides={**FAST, "planner.first": "best", "planner.sps": 2,
                                    "nbs.max_sps": 2})
    simulate(truth.folder, tmp_path / "m", config, None, seed=0, progress=False)
    plan = yaml.safe_load((tmp_path / "m" / "plan" / "plan.yaml").read_text())
    planned = [(sp["x"], sp["y"]) for sp in plan["scanning_positions"]]
    events = read_journal(tmp_path / "m" / "journal.jsonl")
    assert math.dist(planned[0], START) > 1.0
    assert scans(events) == [pytest.approx(p, abs=0.11) for p in planned]
    assert transitions(events)[0] == ("IDLE", "READY_TO_MOVE", "started; the start is no SP")


def test_time_budget_ends_the_pk_phase_with_the_drive_home(truth, tmp_path):
    reason, events = mission(truth, tmp_path, [START, FAR, (13.0, 8.0)], max_sps=5,
                             **{"nbs.time_budget_s": SCAN_S + 30})
    assert reason.startswith("time budget")
    assert has(events, "SCANNING", "END_OF_EXPERIMENT", "time budget")
    assert has(events, "END_OF_EXPERIMENT", "IDLE", "at the start")
    assert len(scans(events)) == 2  # the PK plan had 3 SPs


class ShortPad:
    """A pad with fewer buttons than the layout names (module level: a mission's checkpoint
    pickles its operator)."""

    def joy(self):
        from ess.control import Joy

        return Joy(axes=[1.0] * 6, buttons=[0] * 5)

    def next_change(self, now):
        return math.inf


def test_a_short_joy_message_is_journaled_not_a_crash(truth, tmp_path):
    """A pad with fewer buttons than the layout names: one clear journal line, no crash."""
    from ess.sim.mission import SimMission

    (tmp_path / "m").mkdir()
    sim = SimMission(truth, load_config(overrides=FAST), tmp_path / "m", 0, [START, FAR], 2,
                     progress=False)
    sim.robot.operator = ShortPad()
    try:
        reason = sim.run()
    finally:
        sim.finish()
    events = read_journal(tmp_path / "m" / "journal.jsonl")
    errors = [e for e in events if e["event"] == "joy_error"]
    assert len(errors) == 1 and "5 button values" in errors[0]["message"]
    assert "teleop.button_start is 7" in errors[0]["message"]  # the highest index needed
    assert reason == "reached 2 scanning positions"


def test_simulate_refuses_a_bad_joy_script_before_writing_anything(small_world, tmp_path):
    import subprocess
    import sys

    (tmp_path / "joy.yaml").write_text("- {t: 10, hold: [RT, Q]}\n")
    out = tmp_path / "m"
    r = subprocess.run([sys.executable, "-m", "ess.cli", "simulate", str(small_world), "-o",
                        str(out), "--joy-script", str(tmp_path / "joy.yaml")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "joy.yaml" in r.stderr and "event 1.hold" in r.stderr and "unknown buttons" in r.stderr
    assert not out.exists()


def test_low_gain_returns_to_the_start_and_asks_again_once(truth, tmp_path):
    """§3.4.6 with after_return: continue — back at the start, one more decision, then end."""
    reason, events = mission(truth, tmp_path, [START, FAR], max_sps=5,
                             **{"nbs.gain_threshold": 10**9, "nbs.after_return": "continue"})
    decisions = [e["action"] for e in events if e["event"] == "decision"]
    assert decisions == ["return", "end"]
    assert has(events, "SCANNING", "READY_TO_MOVE", "scan finished")
    assert has(events, "MOVING", "END_OF_EXPERIMENT", "at the start; best gain")
    assert has(events, "END_OF_EXPERIMENT", "IDLE", "at the start")
    assert "below threshold" in reason and len(scans(events)) == 2

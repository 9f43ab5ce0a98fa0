"""The parts processed one after another in the NBS phase (§3.4.7, planner.part_mode
sequential): the region gain, the phase's part rules, and whole missions with 2 parts."""

import json

import numpy as np
import pytest
from ess.config import load_config
from ess.journal import read_journal
from ess.keys import coord_to_key, pack_keys
from ess.maps import UNKNOWN, DenseGrid
from ess.planning.division import PartMap
from ess.planning.nbs import NbsPhase
from ess.planning.nbs.core import gains
from ess.planning.nbs.parts import PartRegion, PartSchedule
from ess.planning.run_plan import run_plan
from ess.sim.simulate import simulate
from test_nbs_phase import room_cloud

RES = 0.1
FAST = {"planner.candidate_step_m": 1.0, "planner.candidate_offset_m": 0.5,
        "robot.inflation_radius_m": 0.4, "tls": "BLK360-0.11", "nbs.candidates": 20,
        "nbs.min_candidates": 5, "nbs.neighbourhood_m": 8.0, "nbs.gain_step_deg": 2.0,
        "nbs.gain_threshold": 50, "planner.parts": 2}


def halves() -> PartMap:
    """The 8 × 8 m room of room_cloud cut at x = 4 m: part 0 west, part 1 east."""
    labels = np.zeros((80, 80), np.int64)
    labels[:, 40:] = 1
    labels[30:50, 30:50] = -1  # unlabelled cells (an obstacle in the prior) get the nearest
    return PartMap(labels, RES, (0.0, 0.0))


def test_part_map_round_trips_through_its_journal_record():
    parts = halves()
    record = parts.to_record()
    assert len(record["labels"]) < 1000  # compressed: 6400 labels in a few hundred bytes
    again = PartMap.from_record(json.loads(json.dumps(record)))  # as the journal stores it
    assert again.k == 2 and (again.labels == parts.labels).all()
    assert again.resolution == parts.resolution and again.origin == parts.origin
    xy = np.random.default_rng(0).uniform(-2, 10, (500, 2))
    assert (again.part_at(xy) == parts.part_at(xy)).all()
    with pytest.raises(ValueError, match="'shape'"):
        PartMap.from_record({k: v for k, v in record.items() if k != "shape"})
    with pytest.raises(ValueError, match="labels are unreadable"):
        PartMap.from_record({**record, "labels": "not base64!"})
    with pytest.raises(ValueError):
        PartMap.from_record({**record, "shape": [81, 80]})  # does not fit the labels


def room_phase(**overrides) -> NbsPhase:
    config = load_config(overrides={"nbs.gain_step_deg": 3.0, "nbs.candidates": 30,
                                    "nbs.min_candidates": 4, "nbs.neighbourhood_m": 8.0,
                                    "robot.inflation_radius_m": 0.4, "nbs.gain_threshold": 1,
                                    "planner.part_mode": "sequential", **overrides})
    p = NbsPhase(config, RES, 0.0, (2.0, 2.0), np.random.default_rng(0))
    p.add_cloud(room_cloud(np.random.default_rng(1), 60000), (2.0, 2.0, 0.7, 0.0))
    return p


def test_part_map_tiles_the_plane():
    parts = halves()
    xy = np.array([[1.0, 1.0], [3.95, 7.0], [4.05, 7.0], [3.5, 4.0], [4.5, 4.0],
                   [-50.0, 3.0], [50.0, 3.0], [2.0, -9.0]])
    assert parts.part_at(xy).tolist() == [0, 0, 1, 0, 1, 0, 1, 0]
    assert parts.part_at(np.c_[xy, np.ones(len(xy))]).tolist() == parts.part_at(xy).tolist()
    assert parts.k == 2


def _region_gain_reference(grid, candidates, dirs, min_range, max_range, band, inside):
    """The region gain composed in Python from the core's batched ray cast: the first-unknown
    voxel of every ray, kept in the band and range, counted when inside (the reference the
    core's region mask is checked against)."""
    out = []
    for c in candidates:
        hit, end = grid.cast_rays(c, dirs, float(max_range), False)
        end = np.asarray(end)[~np.asarray(hit, bool)]  # stopped at unknown (or max range)
        d = np.linalg.norm(end - c, axis=1)
        end = end[(end[:, 2] >= band[0]) & (end[:, 2] <= band[1]) & (d >= min_range)
                  & (d <= max_range)]
        end = end[grid.states(end) == UNKNOWN]
        end = end[np.asarray(inside(end), bool)] if len(end) else end
        out.append(len(np.unique(pack_keys(coord_to_key(end, grid.resolution)))))
    return np.array(out)


def test_region_gain_is_the_core_gain_split_by_part():
    p = room_phase()
    p.add_scan((2.0, 2.0, 1.0))
    grid = DenseGrid.from_map(p.static)
    cands = np.array([[2.0, 2.0, 1.0], [3.0, 6.0, 1.0], [6.0, 3.0, 1.0], [5.5, 6.5, 1.0]])
    dirs, tls = p.planner.directions, p.config.tls
    args = (grid, cands, dirs, tls.min_range_m, tls.max_range_m, (0.1, 2.5))
    full = gains(*args)
    parts = halves()
    west, east = (gains(*args, region=PartRegion(parts, k).plane_mask()) for k in (0, 1))
    everywhere = gains(*args, region=(np.ones((1, 1), bool), 1.0, (0.0, 0.0)))
    assert full.min() > 100
    # Each counted voxel is in exactly one part; a one-cell mask tiles the whole plane.
    assert everywhere.tolist() == full.tolist()
    assert (west + east).tolist() == full.tolist()
    assert west[1] > east[1] and east[2] > west[2]  # a candidate sees most of its own half
    # The same counts as composing the gain from the ray cast and the part map in Python.
    for k, got in ((0, west), (1, east)):
        ref = _region_gain_reference(*args, lambda c, k=k: parts.part_at(c) == k)
        assert got.tolist() == ref.tolist()
    with pytest.raises(ValueError, match="mask must be 2-D"):
        gains(*args, region=(np.ones(4, bool), 0.1, (0.0, 0.0)))
    with pytest.raises(ValueError, match="resolution <= 0"):
        gains(*args, region=(np.ones((2, 2), bool), 0.0, (0.0, 0.0)))


def test_share_of_the_sps_left_split_over_the_parts_left():
    s = PartSchedule(halves(), [(1.0, 1.0), (2.0, 5.0), (6.0, 2.0)], max_sps=10)
    assert s.pk_parts.tolist() == [0, 0, 1]
    assert s.due((2.0, 5.0)) and not s.due((6.0, 2.0))
    s.begin_nbs(scans_done=2)  # 10 - 2 done - 1 PK SP of part 1 = 7 over 2 parts
    assert s.share == 4 and not s.share_used
    s.nbs_scans = 4
    assert s.share_used
    s.end("its share is used")
    assert s.current == 1 and s.share is None and s.due((6.0, 2.0))
    s.begin_nbs(scans_done=7)  # part 0 used its 4, part 1's PK SP is done: 3 left
    assert s.share == 3
    kinds = [(e["part"], e["kind"]) for e in s.take_events()]
    assert kinds == [(0, "start"), (0, "nbs"), (0, "end"), (1, "start"), (1, "nbs")]
    assert s.take_events() == []
    with pytest.raises(ValueError, match="part order"):
        PartSchedule(halves(), [(1.0, 1.0), (6.0, 2.0), (2.0, 5.0)], max_sps=10)


def test_decisions_stay_in_the_current_part_until_it_ends():
    p = room_phase()
    assert p.use_parts(halves(), [(2.0, 2.0), (6.0, 2.0)], max_sps=4)
    p.add_scan((2.0, 2.0, 1.0), prior=True)
    assert not p.pk_due((6.0, 2.0))  # part 1's PK SP waits for part 0's NBS
    d = p.next_scan()  # share: 4 - 1 done - 1 PK SP later = 2, ceil(2 / 2) = 1
    parts = halves()
    assert d.action == "scan" and d.part == 0 and len(d.candidates) >= 4
    assert (parts.part_at(d.candidates) == 0).all() and parts.part_at([d.target])[0] == 0
    p.add_scan((*d.target, 1.0))
    done = p.next_scan()
    assert done.action == "next_part" and "share of 1 NBS SPs is used" in done.reason
    assert "part 1 starts" in done.reason and p.pk_due((6.0, 2.0))
    p.add_scan((6.0, 2.0, 1.0), prior=True)
    d = p.next_scan()
    assert d.action == "scan" and d.part == 1 and (parts.part_at(d.candidates) == 1).all()
    p.add_scan((*d.target, 1.0))
    assert p.next_scan().action == "end"  # the last part's share used: the mission is over
    kinds = [(e["part"], e["kind"]) for e in p.take_part_events()]
    assert kinds == [(0, "start"), (0, "nbs"), (0, "end"), (1, "start"), (1, "nbs"),
                     (1, "end")]


def test_a_part_ends_when_its_best_gain_is_below_the_threshold():
    p = room_phase(**{"nbs.gain_threshold": 10**9, "nbs.after_return": "continue"})
    assert p.use_parts(halves(), [(2.0, 2.0)], max_sps=10)
    p.add_scan((2.0, 2.0, 1.0), prior=True)
    d = p.next_scan()
    assert d.action == "next_part" and "below threshold" in d.reason and d.part == 0
    last = p.next_scan()  # the last part: §3.4.6, back to the start once, then over
    assert last.action == "return" and last.part == 1 and "below threshold" in last.reason
    assert p.next_scan().action == "end"
    ends = [e for e in p.take_part_events() if e["kind"] == "end"]
    assert [e["part"] for e in ends] == [0, 1, 1] and "below threshold" in ends[0]["reason"]


def test_merged_ignores_the_parts():
    merged, plain = room_phase(**{"planner.part_mode": "merged"}), room_phase()
    assert not merged.use_parts(halves(), [(2.0, 2.0)], max_sps=4)
    assert merged.pk_due((6.0, 2.0)) and merged.take_part_events() == []
    for p in (merged, plain):
        p.add_scan((2.0, 2.0, 1.0))
    a, b = merged.next_scan(), plain.next_scan()  # plain: sequential, but never given parts
    assert a.action == b.action == "scan" and a.target == b.target and a.part is None
    assert not (halves().part_at(a.candidates) == 0).all()  # candidates in both halves


# --- whole missions on the small hall (tests/python/conftest.py), 2 parts -------------------
def config(**extra):
    return load_config(overrides={**FAST, **extra})


def parts_of(hall, cfg, tmp_path) -> PartMap:
    """The mission's division again (the PK phase is seeded: the same plan)."""
    return run_plan(hall, tmp_path / "replan", cfg, progress=False).parts


def test_merged_mission_unchanged(small_world, tmp_path):
    """The SPs of a merged mission with 2 parts, seed 4, as the code before the sequential
    mode chose them (recorded on commit 60e5a10)."""
    simulate(small_world, tmp_path / "m", config(**{"planner.sps": 1, "nbs.max_sps": 4}), None,
             seed=4, progress=False)
    events = read_journal(tmp_path / "m" / "journal.jsonl")
    scans = [(e["phase"], e["x"], e["y"]) for e in events if e["event"] == "scan"]
    expected = [("PK", 1.55, 1.55), ("PK", 9.85, 0.65), ("NBS", 14.65352, 4.39221),
                ("NBS", 12.178469, 6.780072)]
    assert [s[0] for s in scans] == [e[0] for e in expected]
    assert np.allclose([s[1:] for s in scans], [e[1:] for e in expected], atol=1e-5)
    assert not [e for e in events if e["event"] == "part"]


@pytest.mark.parametrize("mode", ["robot", "point"])
def test_sequential_mission_keeps_each_part_s_sps_inside_it(small_world, tmp_path, mode):
    cfg = config(**{"planner.sps": 1, "nbs.max_sps": 5, "planner.part_mode": "sequential",
                    "mission.mode": mode})
    simulate(small_world, tmp_path / "m", cfg, None, seed=4, progress=False)
    events = read_journal(tmp_path / "m" / "journal.jsonl")
    parts = parts_of(small_world, cfg, tmp_path)
    current, seen, nbs_in = None, [], {0: 0, 1: 0}
    for e in events:
        if e["event"] == "part" and e["kind"] == "start":
            current = e["part"]
            seen.append(current)
        elif e["event"] == "scan" and e["phase"] == "NBS":
            # Every NBS SP chosen while in part i lies inside part i (the target as chosen;
            # the robot may stop short of it, the point robot stands on it).
            assert parts.part_at([(e["x"], e["y"])])[0] == current
            nbs_in[current] += 1
        elif e["event"] == "decision" and "x" in e:
            assert parts.part_at([(e["x"], e["y"])])[0] == current
            assert e["reason"].startswith(f"part {current}:")
    assert seen == [0, 1]  # the parts in their order, each once
    assert nbs_in[0] >= 1 and nbs_in[1] >= 1
    ends = [e for e in events if e["event"] == "part" and e["kind"] == "end"]
    assert ends[0]["part"] == 0 and ends[0]["reason"]  # why part 0 ended
    # Part 1's PK SP comes after part 0 ended, and all of part 0's scans before it.
    order = [(e["event"], e.get("phase"), e.get("part")) for e in events
             if e["event"] == "scan" or (e["event"] == "part" and e["kind"] == "end")]
    first_end = order.index(("part", None, 0))
    pk = [(e["x"], e["y"]) for e in events if e["event"] == "scan" and e["phase"] == "PK"]
    assert parts.part_at(pk).tolist() == [0, 1]
    assert [o[1] for o in order[first_end + 1:]][0] == "PK"


def test_the_plan_s_parts_are_the_map_s(small_world, tmp_path):
    result = run_plan(small_world, tmp_path / "plan", config(**{"planner.sps": 2}),
                      progress=False)
    sps = result.plan.scanning_positions
    xy = [(sp.x, sp.y) for sp in sps]
    assert result.parts.k == 2
    assert result.parts.part_at(xy).tolist() == [sp.part for sp in sps]
    assert sorted({sp.part for sp in sps}) == [0, 1]
    one = run_plan(small_world, tmp_path / "one", config(**{"planner.parts": 1}),
                   progress=False)
    assert one.parts is None

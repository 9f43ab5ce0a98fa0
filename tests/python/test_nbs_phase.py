"""The NBS phase as an object (§3.4): its rules on hand-made clouds and models, no simulator."""

import numpy as np
import pytest
from ess.config import load_config
from ess.planning.nbs import NbsPhase

RES = 0.1


def phase(**overrides):
    config = load_config(overrides={"nbs.gain_step_deg": 3.0, "nbs.candidates": 12,
                                    "nbs.min_candidates": 4, "nbs.neighbourhood_m": 6.0,
                                    "robot.inflation_radius_m": 0.4, **overrides})
    return NbsPhase(config, RES, 0.0, (2.0, 2.0), np.random.default_rng(0))


def room_cloud(rng, n=40000):
    """Points on the floor, walls and ceiling of a 8 × 8 × 3 m room (sensor inside)."""
    u = rng.random((n, 3)) * [8.0, 8.0, 3.0]
    face = rng.integers(0, 6, n)
    for axis, side, value in ((0, 0, 0.0), (0, 1, 8.0), (1, 2, 0.0), (1, 3, 8.0), (2, 4, 0.0),
                              (2, 5, 3.0)):
        u[face == side, axis] = value
    return u


def test_cloud_rules_nan_operator_and_thinning():
    p = phase()
    rng = np.random.default_rng(1)
    cloud = room_cloud(rng)
    cloud[::50] = np.nan
    behind = np.array([[1.0, 2.0, 0.5], [1.2, 2.1, 1.0]])  # 1 m behind a robot facing +x
    use = p.add_cloud(np.vstack([cloud, behind]), (2.0, 2.0, 0.7, 0.0))
    assert use.dropped == len(cloud[::50]) and use.filtered >= 2
    assert 0 < use.inserted < len(cloud)  # one point per voxel
    occupied = p.dynamic_model().occupied_centers()
    assert not (np.linalg.norm(occupied[:, :2] - [1.05, 2.05], axis=1) < 0.1).any()
    assert p.clouds == 1 and p.last_pose.tolist() == [2.0, 2.0, 0.7, 0.0]
    off = phase(**{"nbs.operator_filter": False})
    assert off.add_cloud(behind, (2.0, 2.0, 0.7, 0.0)).filtered == 0


def test_empty_and_all_nan_clouds_change_nothing():
    p = phase()
    assert p.add_cloud(np.full((10, 3), np.nan), (2, 2, 0.7, 0)).inserted == 0
    assert p.add_cloud(np.zeros((0, 3)), (2, 2, 0.7, 0)).inserted == 0
    assert p.clouds == 0 and p.dynamic.num_leaf_nodes() == 0
    with pytest.raises(ValueError, match="sensor_pose"):
        p.add_cloud(np.zeros((1, 3)), (2, 2, np.nan, 0))


def test_eraser_runs_with_every_nth_cloud():
    p = phase(**{"nbs.eraser_every": 3})
    rng = np.random.default_rng(2)
    walls = room_cloud(rng)
    person = np.column_stack([np.full(50, 4.0), np.full(50, 2.0), np.linspace(0.1, 1.8, 50)])
    p.add_cloud(np.vstack([walls, person]), (2.0, 2.0, 0.7, 0.0))  # the person stands there

    def person_voxels():
        occupied = p.dynamic_model().occupied_centers()
        return int((np.linalg.norm(occupied[:, :2] - [4.05, 2.05], axis=1) < 0.1).sum())

    before = person_voxels()
    erased = [p.add_cloud(walls, (2.0, 2.0, 0.7, 0.0)).erased for _ in range(4)]
    assert erased[0] == 0  # cloud 2: no eraser
    assert erased[1] > 0  # cloud 3: the rays through the gone person free its voxels
    assert erased[2] == 0 and erased[3] == 0
    assert before >= 15 and person_voxels() <= before // 5  # the person is (mostly) gone


def test_pk_scans_wait_for_the_batch_nbs_scans_do_not():
    p = phase()
    p.add_cloud(room_cloud(np.random.default_rng(3)), (2.0, 2.0, 0.7, 0.0))
    assert p.add_scan((2.0, 2.0, 1.0), prior=True) is None
    assert p.add_scan((5.0, 5.0, 1.0), prior=True) is None
    assert p.static.num_leaf_nodes() == 0 and p.approximated == 0
    batch = p.finish_prior()
    assert batch["positions"] == 2 and batch["newly_occupied"] > 1000
    assert p.approximated == 2 and p.finish_prior() is None
    single = p.add_scan((6.0, 2.0, 1.0))
    assert single["positions"] == 1 and p.static_updates == 2


def test_the_dynamic_snapshot_follows_the_clouds():
    from ess.maps import DenseGrid

    p = phase(**{"nbs.eraser_every": 2})
    rng = np.random.default_rng(4)
    assert p.grid("dynamic", cached_only=True) is None  # made at the first cloud
    p.add_cloud(room_cloud(rng), (2.0, 2.0, 0.7, 0.0))
    followed = p.grid("dynamic", cached_only=True)
    assert followed is not None and not followed.has_clearance
    p.add_scan((2.0, 2.0, 1.0))  # the static update makes its clearance fields
    assert p.grid("dynamic", cached_only=True) is followed and followed.has_clearance
    person = np.column_stack([np.full(50, 4.0), np.full(50, 3.0), np.linspace(0.1, 1.8, 50)])
    for c, x in enumerate((2.5, 3.0, 3.5, 4.5)):  # a person there, then gone (the eraser)
        cloud = np.vstack([room_cloud(rng), person]) if c < 2 else room_cloud(rng)
        p.add_cloud(cloud, (x, 2.0, 0.7, 0.0))
        assert p.grid("dynamic", cached_only=True) is followed  # kept, not made again
    fresh = DenseGrid.from_map(p.dynamic_model())
    assert followed.dims == fresh.dims
    np.testing.assert_array_equal(followed.array(), fresh.array())
    assert not followed.has_clearance
    assert p.grid("dynamic") is followed and followed.has_clearance  # fields made on demand
    assert p.erased_voxels > 0


def test_next_scan_returns_to_the_start_below_the_threshold():
    p = phase(**{"nbs.gain_threshold": 10**9})
    p.add_cloud(room_cloud(np.random.default_rng(4)), (2.0, 2.0, 0.7, 0.0))
    p.add_scan((2.0, 2.0, 1.0))
    d = p.next_scan()
    assert d.action == "end" and "below threshold" in d.reason and d.compute_s > 0
    cont = phase(**{"nbs.gain_threshold": 10**9, "nbs.after_return": "continue"})
    cont.add_cloud(room_cloud(np.random.default_rng(4)), (2.0, 2.0, 0.7, 0.0))
    assert cont.next_scan().action == "return"  # once from the start ...
    assert cont.next_scan().action == "end"  # ... and then it is over


def test_next_scan_picks_the_best_gain_away_from_rejected_targets():
    p = phase(**{"nbs.gain_threshold": 1})
    p.add_cloud(room_cloud(np.random.default_rng(5)), (2.0, 2.0, 0.7, 0.0))
    p.add_scan((2.0, 2.0, 1.0))
    d = p.next_scan()
    assert d.action == "scan" and d.gain == d.gains.max() > 0
    assert np.hypot(d.target[0] - 2.0, d.target[1] - 2.0) >= p.config.nbs.min_distance_m
    assert 0.4 < d.target[0] < 7.6 and 0.4 < d.target[1] < 7.6  # inside the known room
    p.reject(d.target)
    again = p.next_scan()
    assert all(np.hypot(*(c - d.target)) >= 0.5 for c in again.candidates)


def test_footprint_free_needs_known_free_space():
    p = phase()
    p.add_cloud(room_cloud(np.random.default_rng(6)), (2.0, 2.0, 0.7, 0.0))
    assert p.footprint_free([(4.0, 4.0), (0.1, 4.0), (20.0, 4.0)]).tolist() == [
        True, False, False]  # free; at the wall; never seen


def test_the_phase_imports_no_simulator():
    import subprocess
    import sys

    code = ("import sys, ess.planning.nbs, ess.control; "
            "print(sorted(m for m in sys.modules if m.startswith(('ess.sim', 'ess.ros'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"

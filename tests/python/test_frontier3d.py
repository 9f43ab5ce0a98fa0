"""Volumetric frontiers (ess.planning.frontier3d): the rule on hand-made voxel arrays and
maps, and the baseline going on with 3D goals once the floor plan is known."""

import numpy as np
import pytest
from ess.config import load_config
from ess.evaluation.coverage import read_rows
from ess.journal import read_journal
from ess.maps import FREE, OCCUPIED, UNKNOWN, DenseGrid, OccupancyMap
from ess.planning.frontier3d import (
    frontier_clusters_3d,
    frontier_voxels,
    unknown_borders,
    view_distance,
    viewpoint,
)
from ess.planning.grid2d import Grid2D
from ess.sim.simulate import simulate
from test_frontier import TWO_HALVES, _build

LIDAR = load_config().lidar  # Ouster OS0: ±45°, min range 0.3 m (scanners.yaml)


def test_frontier_voxels_are_free_voxels_next_to_unknown_above_z_lo():
    states = np.full((5, 5, 5), FREE, np.int8)
    states[2, 2, 2] = UNKNOWN
    mask = frontier_voxels(states)
    assert mask.sum() == 6  # its six face neighbours, not the edge or corner ones
    assert mask[1, 2, 2] and mask[2, 2, 3] and not mask[1, 1, 2]
    assert frontier_voxels(states, z_lo=3).sum() == 1  # only the one above it
    # Off the array is not unknown: an all-free block has no frontier.
    assert not frontier_voxels(np.full((3, 3, 3), FREE, np.int8)).any()
    states[2, 2, 1] = OCCUPIED  # occupied voxels are never frontier
    assert not frontier_voxels(states)[2, 2, 1]


def test_unknown_borders_counts_each_unknown_voxel_once_per_cluster():
    states = np.full((6, 3, 3), FREE, np.int8)
    states[2:4, 1, 1] = UNKNOWN  # two unknown voxels side by side
    labels = np.zeros(states.shape, np.int64)
    labels[frontier_voxels(states)] = 1
    labels[5] = 2  # a second cluster far from them: borders nothing
    rewards = unknown_borders(states, labels, 2)
    assert rewards.tolist() == [0, 2, 0]


def test_view_distance_puts_the_target_inside_the_vertical_field_of_view():
    assert view_distance(4.0, 1.0, LIDAR) == pytest.approx(3.0)  # tan 45° = 1
    assert view_distance(-1.0, 1.0, LIDAR) == pytest.approx(2.0)
    assert view_distance(1.0, 1.0, LIDAR) == pytest.approx(LIDAR.min_range_m)
    flat = load_config(overrides={"lidar.v_max_deg": 0.0}).lidar
    assert view_distance(2.0, 1.0, flat) == np.inf  # it never looks up


def _walled_map():
    """Free 10 × 10 × 3 m with a wall at x = 5 (y 0..6, full height)."""
    m = OccupancyMap(0.1)
    g = np.mgrid[0.05:10:0.1, 0.05:10:0.1, 0.05:3:0.1].reshape(3, -1).T
    m.set_free(g)
    m.set_occupied(g[(np.abs(g[:, 0] - 5.05) < 0.01) & (g[:, 1] < 6.0)])
    m.update_inner()
    return m


def test_viewpoint_is_the_nearest_cell_by_path_with_a_clear_sight_line():
    m = _walled_map()
    grid = Grid2D(np.zeros((100, 100), np.uint8), 0.1)
    target = np.array([7.05, 2.05, 1.05])  # d_min = the 0.3 m minimum range; band to 4.3 m
    cells = np.array([[70, 20],   # under the target: closer than d_min
                      [30, 20],   # 4.0 m away, but the wall at x = 5 is in the way
                      [60, 50],   # 3.2 m, clear
                      [20, 20],   # 5.0 m: beyond the band
                      [80, 50]],  # 3.2 m, clear, farther by path than [60, 50]
                     np.int32)
    xy = grid.cell_to_world(cells)
    path = np.array([0.5, 1.0, 2.0, 0.2, 3.0])
    assert viewpoint(target, xy, path, 1.0, LIDAR, 4.0, m) == 2
    path[4] = 1.5
    assert viewpoint(target, xy, path, 1.0, LIDAR, 4.0, m) == 4
    assert viewpoint(target, xy[:2], path[:2], 1.0, LIDAR, 4.0, m) is None
    # A target 4.05 m above the sensor needs as much distance (45°): of the cells only
    # [20, 20] is that far, and it looks over the 3 m wall.
    high = np.array([7.05, 2.05, 5.05])
    assert viewpoint(high, xy, path, 1.0, LIDAR, 4.0, m) == 3
    assert viewpoint(high, xy, path, 1.0, LIDAR, 0.5, m) is None  # band too narrow


def test_clusters_3d_find_an_unknown_pocket_and_its_reward():
    m = OccupancyMap(0.1)
    g = np.mgrid[0.05:4:0.1, 0.05:4:0.1, 0.05:2:0.1].reshape(3, -1).T
    pocket = (np.abs(g - [2.15, 2.15, 1.15]) < 0.11).all(axis=1)  # 3 × 3 × 3 voxels
    assert pocket.sum() == 27
    m.set_free(g[~pocket])
    m.update_inner()
    dense = DenseGrid.from_map(m, padding=0)
    clusters = frontier_clusters_3d(dense, 0.0, 0.5, min_voxels=20)
    assert len(clusters) == 1
    c = clusters[0]
    assert c.voxels == 54  # 9 free voxels on each of the pocket's 6 faces, 26-connected
    assert c.reward == 26  # every pocket voxel but the centre touches one of them
    assert np.linalg.norm(c.target - [2.15, 2.15, 1.15]) == pytest.approx(0.2, abs=1e-6)
    assert frontier_clusters_3d(dense, 0.0, 0.5, min_voxels=55) == []
    assert frontier_clusters_3d(dense, 0.0, 1.5, min_voxels=1) == []  # all below z_clear


# --- the baseline's 3D phase -----------------------------------------------------------------
FAST = {"lidar.h_step_deg": 0.8, "lidar.v_step_deg": 1.4, "mission.planner": "frontier",
        "nbs.time_budget_s": 300}


@pytest.fixture(scope="module")
def halves(tmp_path_factory):
    return _build(tmp_path_factory, "halves3d", TWO_HALVES)


def test_the_baseline_goes_on_with_3d_frontiers_and_sees_more(halves, tmp_path):
    runs = {}
    for volumetric in (False, True):
        out = tmp_path / str(volumetric)
        cfg = load_config(overrides={**FAST, "frontier.volumetric": volumetric})
        reason = simulate(halves, out, cfg, None, seed=0, progress=False)
        runs[volumetric] = (reason, read_journal(out / "journal.jsonl"),
                            read_rows(out / "coverage.csv"))
    reason, events, rows = runs[True]
    kinds = [e["kind"] for e in events if e["event"] == "goal"]
    assert "3d" in kinds and kinds == sorted(kinds)  # all 2D goals first, then the 3D ones
    assert [e["kind"] for e in runs[False][1] if e["event"] == "goal"].count("3d") == 0
    assert reason in ("no frontier left", "time budget of 300 s spent")
    looks = np.array([[e["look_x"], e["look_y"], e["look_z"]] for e in events
                      if e["event"] == "goal" and e["kind"] == "3d"])
    gaps = np.linalg.norm(looks[:, None] - looks[None], axis=2)[np.triu_indices(len(looks), 1)]
    assert (gaps > load_config().frontier.goal_tolerance_m).all()  # each target once
    # Measured: gathered S_M 0.259 after the 2D phase, 0.284 with the 3D goals.
    assert rows[-1].SM_tls > runs[False][2][-1].SM_tls + 0.01
    assert rows[-1].t_s > runs[False][2][-1].t_s  # the 3D phase used more of the budget


def test_one_snapshot_per_state_of_the_map():
    """An arrival's voxel count and the next 3D decision share one dense snapshot."""
    from ess.planning.frontier import FrontierPlanner

    planner = FrontierPlanner(load_config(overrides=FAST), 0.1, 0.0)
    rng = np.random.default_rng(0)
    wall = np.column_stack([np.full(500, 3.0), rng.uniform(-2, 2, 500), rng.uniform(0, 2, 500)])
    planner.add_cloud(wall, (0.0, 0.0, 0.7, 0.0))
    first = planner.snapshot()
    assert planner.snapshot() is first
    planner.add_cloud(wall + [1.0, 0.0, 0.0], (0.0, 0.0, 0.7, 0.0))
    assert planner.snapshot() is not first
    assert planner.snapshot().count(0) > first.count(0)  # the second cloud freed more air

"""Scanning position candidates (§3.3.1): free, reachable, uniform, seeded; start errors."""

from __future__ import annotations

import re

import numpy as np
import pytest
from ess.errors import InputError
from ess.planning.candidates import (
    reachable_mask,
    resolve_start,
    sample_candidates,
    sample_candidates_with_report,
)
from ess.planning.grid2d import FREE, OCCUPIED, UNKNOWN, Grid2D

RES, RADIUS, STEP = 0.1, 0.3, 1.0


def hall() -> Grid2D:
    """20 x 15 m at 0.1 m: outer walls, an inner wall with a 2 m door, boxes, a closed room
    (free inside, unreachable) and an unknown patch."""
    d = np.zeros((150, 200), np.uint8)
    d[0, :] = d[-1, :] = d[:, 0] = d[:, -1] = OCCUPIED
    d[:, 100] = OCCUPIED
    d[60:80, 100] = FREE  # the door
    d[20:30, 30:45] = OCCUPIED  # boxes
    d[100:110, 140:170] = OCCUPIED
    d[120:150, 20:60] = OCCUPIED  # the closed room: walls around a free inside
    d[122:149, 22:58] = FREE
    d[40:60, 150:170] = UNKNOWN
    return Grid2D(d, RES, (0.0, 0.0))


@pytest.fixture
def grids():
    raw = hall()
    return raw, raw.inflate(RADIUS)


def free_reachable(inflated: Grid2D, start_xy=(5.0, 7.0)):
    return reachable_mask(inflated, resolve_start(inflated, start_xy))


def test_every_candidate_free_reachable_and_off_walls(grids):
    raw, inflated = grids
    reach = free_reachable(inflated)
    cand = sample_candidates(inflated, reach, STEP, np.random.default_rng(1))
    assert cand.dtype == np.int32 and cand.shape[1] == 2 and len(cand) > 100
    assert len(np.unique(cand, axis=0)) == len(cand)
    x, y = cand[:, 0], cand[:, 1]
    assert np.all(inflated.data[y, x] == FREE) and np.all(reach[y, x])
    assert np.all(raw.data[y, x] == FREE)
    # Off every wall by the inflation radius: no raw obstacle cell within RADIUS (unknown
    # cells are not inflated unless asked for).
    occ = np.argwhere(raw.data == OCCUPIED)[:, ::-1]
    d = np.sqrt(((cand[:, None, :] - occ[None, :, :]) ** 2).sum(-1)).min(axis=1) * RES
    assert d.min() > RADIUS
    # Nothing in the closed room (free but unreachable) nor in the unknown patch.
    assert not np.any((y >= 120) & (x >= 20) & (x < 60))
    assert not np.any((y >= 40) & (y < 60) & (x >= 150) & (x < 170))
    # Both sides of the door get candidates.
    assert np.any(x < 100) and np.any(x > 100)


def test_count_matches_area_over_step_squared(grids):
    _, inflated = grids
    reach = free_reachable(inflated)
    expected = reach.sum() * RES ** 2 / STEP ** 2
    for seed in range(5):
        cand, report = sample_candidates_with_report(inflated, reach, STEP,
                                                     np.random.default_rng(seed))
        assert abs(len(cand) - expected) < 0.3 * expected
        assert report.lattice == report.kept + report.duplicates + report.dropped
        assert report.lattice == pytest.approx(20 * 15 / STEP ** 2, abs=40)
    half = sample_candidates(inflated, reach, STEP / 2, np.random.default_rng(0))
    assert abs(len(half) - 4 * expected) < 0.3 * 4 * expected


def test_reproducible_by_seed_and_redraws_only_add(grids):
    _, inflated = grids
    reach = free_reachable(inflated)
    a = sample_candidates(inflated, reach, STEP, np.random.default_rng(7))
    b = sample_candidates(inflated, reach, STEP, np.random.default_rng(7))
    c = sample_candidates(inflated, reach, STEP, np.random.default_rng(8))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # The first draw of each point is the same with fewer redraws: a subset.
    once = sample_candidates(inflated, reach, STEP, np.random.default_rng(7), max_redraws=0)
    assert len(once) < len(a)
    assert {tuple(p) for p in once} <= {tuple(p) for p in a}


def test_zero_offset_is_the_lattice(grids):
    _, inflated = grids
    reach = free_reachable(inflated)
    cand = sample_candidates(inflated, reach, STEP, np.random.default_rng(3), offset_m=0.0)
    step = int(round(STEP / RES))
    assert len(np.unique(cand[:, 0] % step)) == 1 and len(np.unique(cand[:, 1] % step)) == 1


def test_start_outside_the_map_names_the_bounds(grids):
    _, inflated = grids
    with pytest.raises(InputError, match=re.escape(
            "plan.yaml: field 'start': start (25.00, 3.00) is outside the map "
            "[0.00, 20.00] × [0.00, 15.00]")):
        resolve_start(inflated, (25.0, 3.0), source="plan.yaml")


def suggested(message: str) -> np.ndarray:
    m = re.search(r"nearest free reachable cell: \((-?[\d.]+), (-?[\d.]+)\)", message)
    assert m, message
    return np.array([float(m.group(1)), float(m.group(2))])


def test_start_in_obstacle_names_the_nearest_open_cell(grids):
    _, inflated = grids
    with pytest.raises(InputError, match=r"start \(3\.50, 2\.50\) is inside an obstacle "
                                         r"\(inflated by 0\.30 m\)") as err:
        resolve_start(inflated, (3.5, 2.5), inflation_m=RADIUS)
    xy = suggested(str(err.value))
    # A box spans x 3.0-4.5, y 2.0-3.0: its nearest open side is 0.5 m + radius away.
    assert np.linalg.norm(xy - (3.5, 2.5)) < 0.5 + RADIUS + 2 * RES
    cell = resolve_start(inflated, xy)  # the suggestion itself is a valid start
    assert reachable_mask(inflated, cell).sum() > 0.5 * (inflated.data == FREE).sum()
    with pytest.raises(InputError, match="in unknown space"):
        resolve_start(inflated, (16.0, 5.0))


def test_enclosed_pocket_reaches_nothing():
    d = np.zeros((50, 60), np.uint8)
    d[0, :] = d[-1, :] = d[:, 0] = d[:, -1] = OCCUPIED
    d[20:23, 20:23] = OCCUPIED
    d[21, 21] = FREE  # a free cell walled in on all eight sides
    grid = Grid2D(d, RES, (1.0, -2.0))
    cell = resolve_start(grid, (1.0 + 2.15, -2.0 + 2.15))
    assert cell == (21, 21)
    with pytest.raises(InputError, match=r"nothing is reachable from the start \(3\.15, 0\.15\)"
                                         r".*nearest free reachable cell") as err:
        reachable_mask(grid, cell)
    xy = suggested(str(err.value))
    assert np.linalg.norm(xy - (3.15, 0.15)) == pytest.approx(2 * RES, abs=1e-9)


def test_bad_step_and_shape(grids):
    _, inflated = grids
    reach = free_reachable(inflated)
    with pytest.raises(InputError, match="step must be > 0"):
        sample_candidates(inflated, reach, 0.0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="reachable: expected shape"):
        sample_candidates(inflated, reach[:-1], STEP, np.random.default_rng(0))


def test_candidates_on_geb079(real_map):
    from ess.planning.prior import load_prior

    prior = load_prior(real_map("geb079.bt"), start=(5.0, 0.0))
    inflated = prior.grid.inflate(0.3)
    reach = reachable_mask(inflated, resolve_start(inflated, prior.start_xy))
    cand = sample_candidates(inflated, reach, 1.0, np.random.default_rng(0))
    assert np.all(inflated.data[cand[:, 1], cand[:, 0]] == FREE)
    assert np.all(reach[cand[:, 1], cand[:, 0]])
    # Where the free region is narrower than the step (the corridor: ~1 m of robot-centre
    # positions), lattice points beside it also hit it after redraws, so the count is above
    # area / step² but below (width + step) / width times it.
    area = reach.sum() * inflated.resolution ** 2
    assert area < len(cand) < 3 * area
    xs = inflated.cell_to_world(cand)[:, 0]
    assert xs.min() < -4 and xs.max() > 26  # along the whole corridor
    gaps = np.diff(np.sort(xs))
    assert gaps.max() < 2.0

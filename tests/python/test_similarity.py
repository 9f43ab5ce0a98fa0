"""Similarity S and S_M (Eqs. 3.7, 3.8) against hand-counted Table 3.1 cells."""

from __future__ import annotations

import numpy as np
import pytest
from ess.errors import InputError
from ess.evaluation import compare, compare_points
from ess.keys import KEY_OFFSET, centre
from ess.maps import DenseGrid, OccupancyMap
from ess.world.truth import Truth

RES = 0.1
MIN_KEY = np.array([KEY_OFFSET - 2, KEY_OFFSET + 3, KEY_OFFSET - 1], np.int32)  # x, z < 0


def small_truth() -> Truth:
    """4×4×4: x = 0 plane occupied (16), x = 1, 2 free (32), x = 3 interior (16)."""
    labels = np.zeros((4, 4, 4), np.int8)
    labels[0], labels[3] = 1, 2
    return Truth(labels, MIN_KEY, RES, MIN_KEY + 1)


def centres(truth: Truth, ijk) -> np.ndarray:
    return centre(np.asarray(ijk).reshape(-1, 3) + truth.min_key, truth.resolution)


def grid_ijk(xs, ys, zs) -> np.ndarray:
    return np.stack(np.meshgrid(xs, ys, zs, indexing="ij"), axis=-1).reshape(-1, 3)


def model_of(truth: Truth, occupied=(), free=()) -> OccupancyMap:
    m = OccupancyMap(truth.resolution)
    if len(occupied):
        m.set_occupied(centres(truth, occupied))
    if len(free):
        m.set_free(centres(truth, free))
    return m


def both(model, truth):
    """compare by both methods (and from a snapshot), which must agree."""
    c = compare(model, truth)
    assert compare(model, truth, method="states") == c
    assert compare(DenseGrid.from_map(model), truth) == c
    return c


def test_every_table_cell_counted_by_hand():
    t = small_truth()
    occupied = np.concatenate([grid_ijk([0], [0, 1], range(4)),  # 8 Ho
                               grid_ijk([1], [0], range(4)),  # 4 Mf
                               grid_ijk([3], range(4), range(4)),  # interior: nowhere
                               [[6, 0, 0], [-3, 1, 1]]])  # outside the truth: nowhere
    free = np.concatenate([grid_ijk([0], [2], range(4)),  # 4 Mo
                           grid_ijk([2], range(3), range(4)),  # 12 Hf
                           [[5, 5, 5]]])
    c = both(model_of(t, occupied, free), t)
    assert (c.Go, c.Gf, c.Ho, c.Hf, c.Mo, c.Mf, c.Uo, c.Uf) == (16, 32, 8, 12, 4, 4, 4, 16)
    assert c.S == pytest.approx((8 + 0.12 - 4 - 4) / (16 + 0.32), rel=1e-12)
    assert c.S_M == pytest.approx((8 - 4) / 16, rel=1e-12)


def test_truth_against_itself_scores_one():
    t = small_truth()
    c = both(model_of(t, np.argwhere(t.labels == 1), np.argwhere(t.labels == 0)), t)
    assert (c.Ho, c.Hf, c.Mo, c.Mf, c.Uo, c.Uf) == (16, 32, 0, 0, 0, 0)
    assert c.S == 1.0 and c.S_M == 1.0


def test_empty_model_scores_zero():
    t = small_truth()
    c = both(OccupancyMap(RES), t)
    assert (c.Uo, c.Uf, c.Ho + c.Hf + c.Mo + c.Mf) == (16, 32, 0)
    assert c.S == 0.0 and c.S_M == 0.0


def test_all_free_marked_occupied_is_negative():
    t = small_truth()
    c = both(model_of(t, np.argwhere(t.labels == 0)), t)
    assert (c.Mf, c.Ho) == (32, 0)
    assert c.S == pytest.approx(-32 / (16 + 0.01 * 32), rel=1e-12)
    assert c.S_M == pytest.approx(-2.0, rel=1e-12)


def test_interior_counts_nowhere():
    t = small_truth()
    inside = np.argwhere(t.labels == 2)
    for m in (model_of(t, inside), model_of(t, free=inside)):
        c = both(m, t)
        assert (c.Go, c.Gf, c.Ho, c.Hf, c.Mo, c.Mf) == (16, 32, 0, 0, 0, 0)


def test_resolution_mismatch_names_both():
    with pytest.raises(InputError, match=r"0\.2 m.*0\.1 m"):
        compare(OccupancyMap(0.2), small_truth())
    with pytest.raises(InputError, match=r"0\.05 m.*0\.1 m"):
        compare_points(np.zeros((1, 3)), small_truth(), resolution=0.05)
    with pytest.raises(ValueError, match="method"):
        compare(OccupancyMap(RES), small_truth(), method="fast")


def test_points_as_a_model():
    t = small_truth()
    pts = np.concatenate([centres(t, grid_ijk([0], range(4), [0, 1])),  # 8 occupied voxels
                          centres(t, [[0, 0, 0]]) + 0.03,  # same voxel again: counted once
                          centres(t, [[1, 1, 1], [2, 3, 3]]),  # 2 free → Mf
                          centres(t, [[3, 0, 0], [9, 9, 9]]),  # interior, outside: nowhere
                          [[np.nan, 0, 0], [np.inf, 1, 1]]])
    c = compare_points(pts, t, resolution=RES)
    assert (c.Go, c.Gf, c.Ho, c.Hf, c.Mo, c.Mf, c.Uo, c.Uf) == (16, 32, 8, 0, 0, 2, 8, 30)
    assert c.S_M == pytest.approx(6 / 16, rel=1e-12)
    assert compare_points(np.empty((0, 3)), t).S == 0.0


@pytest.fixture(scope="module")
def sample_hall(tmp_path_factory):
    from ess.world.build import build_world
    from ess.world.sample_hall import factory_hall
    from ess.world.truth import load_truth

    out = tmp_path_factory.mktemp("hall") / "hall"
    build_world(factory_hall(), out, density=300.0, progress=False)  # coarse cloud, same voxels
    return OccupancyMap.read(out / "model.bt"), load_truth(out / "truth.npz")


def test_sample_hall_model_against_its_truth(sample_hall):
    model, truth = sample_hall
    c = compare(model, truth)
    assert c.Go > 10**6 and c.Gf > 10 * c.Go
    # model.bt holds exactly the truth's surface voxels and no free space.
    assert (c.Ho, c.Mf, c.Mo, c.Hf, c.Uo, c.Uf) == (c.Go, 0, 0, 0, 0, c.Gf)
    assert c.S_M == 1.0
    assert c.S == c.Go / (c.Go + 0.01 * c.Gf)
    assert compare_points(model.occupied_centers(), truth) == c

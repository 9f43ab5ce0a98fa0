"""NBS core through its Python wrappers, on hand-made scenes with exact expectations."""

import numpy as np
import pytest
from ess.config import load_config
from ess.maps import FREE, OCCUPIED, UNKNOWN, DenseGrid, OccupancyMap
from ess.planning.nbs import core as nbs_core

RES = 0.1


def centres(i, j, k):
    """Voxel centres of the index ranges (i, j, k) at RES."""
    g = np.stack(np.meshgrid(i, j, k, indexing="ij"), axis=-1).reshape(-1, 3)
    return (g + 0.5) * RES


def room(door_open=True):
    """Free room x, y in [0, 4), z in [0, 2.5), occupied shell; unknown 1 x 2 m doorway in x = 4."""
    shell = centres(np.arange(-1, 41), np.arange(-1, 41), np.arange(-1, 26))
    idx = np.floor(shell / RES).astype(int)
    inside = ((idx >= 0) & (idx < [40, 40, 25])).all(axis=1)
    door = (idx[:, 0] == 40) & (idx[:, 1] >= 15) & (idx[:, 1] < 25) & (idx[:, 2] >= 0) & \
        (idx[:, 2] < 20) & door_open
    m = OccupancyMap(RES)
    m.set_free(shell[inside])
    m.set_occupied(shell[~inside & ~door])
    return m, shell[door]


@pytest.fixture(scope="module")
def dirs():
    return nbs_core._core._sphere_directions(0.5, 0.5, 180.0)


def test_gain_counts_doorway_voxels_in_band(dirs):
    m, door = room()
    grid = DenseGrid.from_map(m)
    c = [[1.02, 2.03, 1.01], [1.02, 2.03, 1.01]]
    g = nbs_core.gains(grid, c, dirs, 0.6, 60.0, (-10, 10))
    assert g.dtype == np.int64 and list(g) == [len(door), len(door)] == [200, 200]
    assert nbs_core.gains(grid, c[:1], dirs, 0.6, 60.0, (0.5, 1.5))[0] == 100
    near = np.linalg.norm(door - c[0], axis=1) < 3.2
    assert 0 < near.sum() < 200
    assert nbs_core.gains(grid, c[:1], dirs, 3.2, 60.0, (-10, 10))[0] == (~near).sum()
    assert nbs_core.gains(grid, c[:1], dirs, 0.6, 2.5, (-10, 10))[0] == 0  # beyond max range


def test_all_known_view_has_no_gain(dirs):
    m, _ = room(door_open=False)
    assert nbs_core.gains(DenseGrid.from_map(m), [[1.02, 2.03, 1.01]], dirs, 0.0, 60.0,
                          (-10, 10))[0] == 0


def test_gain_checks_band_and_shapes(dirs):
    grid = DenseGrid.from_map(room()[0])
    with pytest.raises(ValueError, match="z_band"):
        nbs_core.gains(grid, [[1, 1, 1]], dirs, 0.6, 60.0, (2.0, 1.0))
    with pytest.raises(ValueError, match="candidates"):
        nbs_core.gains(grid, np.zeros((2, 2)), dirs, 0.6, 60.0, (0, 1))


def test_gain_directions_follow_the_tls_field():
    tls = load_config().tls
    d = nbs_core.gain_directions(1.0, tls)
    assert nbs_core.nadir_exclusion_deg(tls) == pytest.approx(90 + tls.v_min_deg)
    assert d[:, 2].min() == pytest.approx(np.sin(np.radians(tls.v_min_deg)))
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)


def test_approximate_static_box_front_occupied_air_free_back_unknown():
    box = centres(np.arange(20, 25), np.arange(-3, 2), np.arange(0, 5))
    dynamic, static = OccupancyMap(RES), OccupancyMap(RES)
    dynamic.set_occupied(box)
    tls = load_config().tls
    pos = [0.03, -0.04, 0.27]
    s = nbs_core.approximate_static(static, dynamic, pos, tls)
    assert s == {"visible": 25, "newly_occupied": 25, "newly_free": s["newly_free"]}
    assert s["newly_free"] > 100
    front, back = box[box[:, 0] < 2.1], box[box[:, 0] > 2.4]
    assert (static.states(front) == OCCUPIED).all()
    assert (static.states(back) == UNKNOWN).all()
    assert list(static.states([[1.55, -0.05, 0.25], [3.05, -0.05, 0.25]])) == [FREE, UNKNOWN]
    # Batch over two SPs, the second behind the box: its back face comes in too.
    total = nbs_core.approximate_static_batch(static, dynamic, [pos, [4.53, -0.04, 0.27]], tls)
    assert total["visible"] == 50 and total["newly_occupied"] == 25
    assert (static.states(back) == OCCUPIED).all()


def test_eraser_removes_person_between_sensor_and_wall():
    wall = centres([40], np.arange(-20, 20), np.arange(-20, 20))
    person = centres(np.arange(20, 23), np.arange(-2, 2), np.arange(-5, 5))
    behind = centres([50], np.arange(-2, 2), [0])
    dynamic = OccupancyMap(RES)
    for v in (wall, person, behind):
        dynamic.set_occupied(v)
    yz = np.stack(np.meshgrid(np.arange(-40, 40), np.arange(-40, 40)), -1).reshape(-1, 2)
    yz = (yz + 0.5) * 0.05
    cloud = np.column_stack([np.full(len(yz), 4.01), yz])
    origin = [0.05, 0.05, 0.05]
    assert nbs_core.erase_along_rays(dynamic, origin, cloud, 1.5) == 0  # rays cut short
    assert nbs_core.erase_along_rays(dynamic, origin, cloud, 30.0) == len(person)
    assert (dynamic.states(person) == FREE).all()
    assert (dynamic.states(wall) == OCCUPIED).all()
    assert (dynamic.states(behind) == OCCUPIED).all()
    assert nbs_core.erase_along_rays(dynamic, origin, np.empty((0, 3)), 30.0) == 0


def test_static_snapshot_kept_current_equals_a_fresh_one(real_map):
    """approximate_static's in-place update of the static snapshot, on a real map as the
    dynamic model: after each of several scans (the box growing, occupied voxels of an
    earlier state shed) it equals a fresh from_map, states and rays alike."""
    dynamic = OccupancyMap.read(real_map("geb079.bt"))
    dynamic_grid = DenseGrid.from_map(dynamic)
    rng = np.random.default_rng(3)
    free = dynamic.free_centers()
    static = OccupancyMap(dynamic.resolution)
    stale = free[rng.choice(len(free), 200, replace=False)]
    static.set_occupied(stale)  # occupied air of an earlier state: the rays shed it
    snapshot = DenseGrid.from_map(static)
    grew = False
    tls = load_config().tls
    dirs = rng.normal(size=(3000, 3))
    for pos in free[rng.choice(len(free), 3, replace=False)]:
        before = snapshot.dims
        nbs_core.approximate_static(static, dynamic, pos, tls, dynamic_grid=dynamic_grid,
                                    static_grid=snapshot)
        fresh = DenseGrid.from_map(static)
        grew |= snapshot.dims != before
        assert np.array_equal(snapshot.min_key, fresh.min_key) and snapshot.dims == fresh.dims
        assert np.array_equal(snapshot.array(), fresh.array())
        for ignore_unknown in (False, True):
            a = snapshot.cast_rays(pos, dirs, 30.0, ignore_unknown)
            b = fresh.cast_rays(pos, dirs, 30.0, ignore_unknown)
            assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert grew
    assert (snapshot.states(stale) == FREE).sum() > 0

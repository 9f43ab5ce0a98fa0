import numpy as np
import pytest
from ess.errors import InputError
from ess.maps import FREE, OCCUPIED, UNKNOWN, DenseGrid, OccupancyMap


def test_states_after_inserting_a_cloud():
    m = OccupancyMap(0.1)
    dropped = m.insert_point_cloud([[2.05, 0.05, 0.05], [np.nan, 0, 0], [np.inf, 1, 1]],
                                   [0.05, 0.05, 0.05])
    assert dropped == 2
    s = m.states([[2.05, 0.05, 0.05], [1.0, 0.05, 0.05], [0.05, 3.0, 0.05]])
    assert list(s) == [OCCUPIED, FREE, UNKNOWN]


def test_shape_is_checked():
    m = OccupancyMap(0.1)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        m.set_occupied(np.zeros((4, 2)))


def test_bt_round_trip_and_dense_snapshot(tmp_path):
    m = OccupancyMap(0.2)
    rng = np.random.default_rng(1)
    pts = rng.uniform(-3, 3, size=(500, 3))
    m.set_occupied(pts)
    m.write(tmp_path / "m.bt")
    back = OccupancyMap.read(tmp_path / "m.bt")
    assert back.resolution == pytest.approx(0.2)
    assert len(back.occupied_centers()) == len(m.occupied_centers())
    grid = DenseGrid.from_map(back)
    assert grid.count(OCCUPIED) == len(m.occupied_centers())
    assert (grid.states(pts) == OCCUPIED).all()
    assert grid.array().shape == grid.dims
    assert not grid.array().flags.writeable


def test_missing_and_corrupt_files_give_input_errors(tmp_path):
    with pytest.raises(InputError, match="no such map file"):
        OccupancyMap.read(tmp_path / "none.bt")
    bad = tmp_path / "bad.bt"
    bad.write_bytes(b"\x00\x01garbage")
    with pytest.raises(InputError, match="bad.bt: not a valid OctoMap"):
        OccupancyMap.read(bad)


def test_dense_traversal_equals_castray_on_real_map(real_map):
    m = OccupancyMap.read(real_map("fr_078_tidyup.bt"))
    grid = DenseGrid.from_map(m)
    rng = np.random.default_rng(3)
    free = m.free_centers()
    origins = free[rng.integers(len(free), size=20000)]
    dirs = rng.normal(size=(20000, 3))
    for ignore_unknown in (False, True):
        h1, e1 = m.cast_rays(origins, dirs, 15.0, ignore_unknown)
        h2, e2 = grid.cast_rays(origins, dirs, 15.0, ignore_unknown)
        assert h1.sum() > 2000
        np.testing.assert_array_equal(h1, h2)
        np.testing.assert_allclose(e1[h1], e2[h1], atol=1e-6)
    for i in range(200):
        end = origins[i] + 5.0 * dirs[i] / np.linalg.norm(dirs[i])
        np.testing.assert_array_equal(m.ray_keys(origins[i], end), grid.ray_keys(origins[i], end))


def test_dense_traversal_on_sparse_occupied_only_map():
    """Like a prior model: occupied voxels only, rays pass unknown space up to a max range."""
    rng = np.random.default_rng(11)
    m = OccupancyMap(0.1)
    # floor, a wall and scattered boxes of a 20 x 12 x 4 m room
    floor = np.stack(np.meshgrid(np.arange(0, 20, 0.1), np.arange(0, 12, 0.1), [0.05]), -1)
    wall = np.stack(np.meshgrid([19.95], np.arange(0, 12, 0.1), np.arange(0, 4, 0.1)), -1)
    boxes = rng.uniform([1, 1, 0], [19, 11, 3], size=(3000, 3))
    for part in (floor, wall, boxes):
        m.set_occupied(part.reshape(-1, 3))
    grid = DenseGrid.from_map(m)
    origins = rng.uniform([0.5, 0.5, 0.5], [19.5, 11.5, 2.0], size=(30000, 3))
    dirs = rng.normal(size=(30000, 3))
    # Without a max range OctoMap walks escaping rays to its key limit: fewer rays there.
    for max_range, n in ((3.0, 30000), (12.0, 30000), (-1.0, 1000)):
        h1, e1 = m.cast_rays(origins[:n], dirs[:n], max_range, True)
        h2, e2 = grid.cast_rays(origins[:n], dirs[:n], max_range, True)
        np.testing.assert_array_equal(h1, h2)
        np.testing.assert_allclose(e1[h1], e2[h1], atol=1e-6)
        assert 0.05 < h1.mean() < 1.0


def test_parallel_insertion_equals_octomaps():
    rng = np.random.default_rng(5)
    origin = np.array([0.33, -0.21, 1.07])
    cloud = origin + rng.normal(size=(20000, 3)) * [6.0, 6.0, 1.5]
    cloud[::50] = np.nan  # dropped and counted by both
    a, b = OccupancyMap(0.1), OccupancyMap(0.1)
    for _ in range(2):  # a second cloud updates what the first one made
        assert a.insert_point_cloud(cloud, origin, 8.0, lazy=True) == 400
        assert b.insert_point_cloud_parallel(cloud, origin, 8.0) == (400, 0)
        cloud = cloud + [0.5, 0.0, 0.0]
        origin = origin + [0.5, 0.0, 0.0]
    a.update_inner()
    b.update_inner()
    ga, gb = DenseGrid.from_map(a), DenseGrid.from_map(b)
    assert ga.dims == gb.dims
    np.testing.assert_array_equal(ga.array(), gb.array())
    assert ga.count(OCCUPIED) > 1000 and ga.count(FREE) > 100000


def test_a_snapshot_that_follows_the_insertions_equals_a_fresh_one():
    rng = np.random.default_rng(8)
    m = OccupancyMap(0.1)
    grid = DenseGrid.from_map(m)  # of the empty map: the box comes with the first cloud
    origin = np.array([0.33, -0.21, 1.07])
    for c in range(8):
        cloud = origin + rng.normal(size=(8000, 3)) * [5.0, 4.0, 1.0]
        if c % 3 == 1:  # something in the air that later clouds see through (the eraser)
            cloud[:2000] = origin + rng.normal(size=(2000, 3)) * 0.8
        m.insert_point_cloud_parallel(cloud, origin, 7.0, erase=c % 2 == 1, follow=grid)
        fresh = DenseGrid.from_map(m)
        assert grid.dims == fresh.dims
        np.testing.assert_array_equal(grid.min_key, fresh.min_key)
        np.testing.assert_array_equal(grid.array(), fresh.array())
        origin = origin + [0.6, 0.2, 0.0]
    assert not grid.has_clearance
    grid.refresh_clearance()
    assert grid.has_clearance
    directions = rng.normal(size=(5000, 3))
    hit, end = grid.cast_rays(origin, directions, 9.0)
    hit_fresh, end_fresh = fresh.cast_rays(origin, directions, 9.0)
    np.testing.assert_array_equal(hit, hit_fresh)
    np.testing.assert_array_equal(end, end_fresh)
    assert hit.sum() > 1000


def test_insertion_with_the_eraser_frees_a_departed_object():
    from ess.planning.nbs.core import erase_along_rays

    ys, zs = np.meshgrid(np.arange(-2, 2, 0.05), np.arange(0, 2, 0.05))
    wall = np.column_stack([np.full(ys.size, 5.02), ys.ravel(), zs.ravel()])
    person = np.array([[2.55, 0.05, z] for z in np.arange(0.05, 1.8, 0.1)])
    origin = np.array([0.05, 0.05, 1.05])
    maps = [OccupancyMap(0.1), OccupancyMap(0.1)]
    for m in maps:
        m.insert_point_cloud(np.vstack([wall, person]), origin, 10.0)
    assert (maps[0].states(person) == OCCUPIED).all()
    # The person has walked off; this cloud sees the wall behind where they stood.
    reference_erased = erase_along_rays(maps[0], origin, wall, 10.0)
    maps[0].insert_point_cloud(wall, origin, 10.0)
    dropped, erased = maps[1].insert_point_cloud_parallel(wall, origin, 10.0, erase=True)
    maps[1].update_inner()
    assert dropped == 0 and erased == reference_erased > 0
    np.testing.assert_array_equal(maps[0].states(person), maps[1].states(person))
    assert (maps[1].states(person) == FREE).sum() >= 10  # the rays through the person's voxels

"""ess.keys against OctoMap itself (through ess._core): voxel for voxel, on voxel borders too."""

from __future__ import annotations

import numpy as np
import pytest
from ess import keys
from ess.maps import OCCUPIED, OccupancyMap

RESOLUTIONS = [0.1, 0.05, 0.02]


def border_points(res: float) -> np.ndarray:
    """Coordinates exactly on voxel faces (k * res, negative ones too), float64 and float32,
    half of them where `c / res` and `c * (1 / res)` fall into different voxels."""
    c = np.arange(-600, 600) * res
    c = np.r_[c, c.astype(np.float32)]
    split = np.floor(c / res) != np.floor(c * (1.0 / res))
    assert split.sum() >= 20, "no coordinates where the two roundings disagree"
    c = np.r_[c[split], c[~split][::8], 0.0, -0.0, 1e-12, -1e-12, res / 2, -res / 2]
    rng = np.random.default_rng(7)
    # Each point has one border coordinate; the others random, so the voxels stay apart.
    pts = rng.uniform(-30.0, 30.0, (len(c), 3))
    pts[np.arange(len(c)), rng.integers(0, 3, len(c))] = c
    return pts


def octomap_keys(points: np.ndarray, res: float) -> tuple[np.ndarray, np.ndarray]:
    """The keys and float centres OctoMap gives the voxels of set_occupied(points)."""
    m = OccupancyMap(res)
    m.set_occupied(points)
    got = m.occupied_centers()
    # occupied_centers() of a single voxel is OctoMap's float32 keyToCoord; its key is exact.
    return keys.coord_to_key(got, res), got


@pytest.mark.parametrize("res", RESOLUTIONS)
def test_keys_and_centres_agree_with_octomap(res):
    pts = border_points(res)
    k = keys.coord_to_key(pts, res)
    want = np.unique(keys.pack_keys(k))
    assert len(want) == len(pts)  # the random coordinates keep every voxel a leaf of its own
    got_keys, got_centres = octomap_keys(pts, res)
    order = np.argsort(keys.pack_keys(got_keys))
    np.testing.assert_array_equal(keys.pack_keys(got_keys)[order], want)
    # keyToCoord: OctoMap rounds the float64 centre to float32, bit for bit.
    mine = keys.centre(keys.unpack_keys(want), res).astype(np.float32)
    np.testing.assert_array_equal(got_centres[order].astype(np.float32), mine)
    # The checked variant gives the same keys (all in range here).
    k_checked, ok = keys.coord_to_key_checked(pts, res)
    assert ok.all()
    np.testing.assert_array_equal(k_checked, k)
    # And the map finds each point in the voxel ess.keys names (coordToKeyChecked, search).
    m = OccupancyMap(res)
    m.set_occupied_keys(k.astype(np.int32))
    assert (m.states(pts) == OCCUPIED).all()


@pytest.mark.parametrize("res", RESOLUTIONS)
def test_centre_and_corner_of_a_key(res):
    k = np.arange(-3000, 3000, 7) + keys.KEY_OFFSET
    np.testing.assert_array_equal(keys.coord_to_key(keys.centre(k, res), res), k)
    np.testing.assert_allclose(keys.centre(k, res) - keys.corner(k, res), res / 2, atol=1e-12)
    np.testing.assert_array_equal(keys.corner(k, res), (k - 32768) * res)
    # A coordinate a hair below a voxel's corner is in the voxel underneath.
    below = keys.corner(k, res) - 1e-9
    np.testing.assert_array_equal(keys.coord_to_key(below, res), k - 1)
    # OctoMap finds the voxel at ess.keys' centre (double coordToKeyChecked, search).
    kk = np.c_[k, k[::-1], np.full(len(k), keys.KEY_OFFSET - 1)]
    m = OccupancyMap(res)
    m.set_occupied_keys(kk.astype(np.int32))
    assert (m.states(keys.centre(kk, res)) == OCCUPIED).all()
    assert (m.states(keys.centre(kk + [0, 0, 1], res)) != OCCUPIED).all()


@pytest.mark.parametrize("res", RESOLUTIONS)
def test_centre_is_octomaps_double_key_to_coord(res):
    """A pruned 2x2x2 block's first voxel comes out of occupied_centers() as OctoMap's double
    keyToCoord, unrounded: ess.keys.centre must equal it bit for bit."""
    rng = np.random.default_rng(11)
    lows = 2 * np.unique(rng.integers(-16000, 16000, (300, 3)), axis=0) + keys.KEY_OFFSET
    child = np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)])
    m = OccupancyMap(res)
    m.set_occupied(keys.centre((lows[:, None] + child).reshape(-1, 3), res))
    assert m.num_leaf_nodes() == len(lows)  # every block pruned to one node
    first = m.occupied_centers()[0::8]  # a pruned node's voxels, its lowest corner's first
    k = keys.coord_to_key(first, res)
    np.testing.assert_array_equal(np.unique(keys.pack_keys(k)), np.unique(keys.pack_keys(lows)))
    np.testing.assert_array_equal(keys.centre(k, res), first)


def test_pack_unpack_round_trip_and_order():
    rng = np.random.default_rng(3)
    k = rng.integers(0, keys.KEY_RANGE, (10_000, 3))
    k[:4] = [[0, 0, 0], [65535, 65535, 65535], [0, 65535, 0], [65535, 0, 65535]]
    packed = keys.pack_keys(k)
    assert packed.dtype == np.int64 and (packed >= 0).all()
    np.testing.assert_array_equal(keys.unpack_keys(packed), k)
    # Packed keys sort as the rows do (x first, then y, then z).
    np.testing.assert_array_equal(np.argsort(packed, kind="stable"),
                                  np.lexsort((k[:, 2], k[:, 1], k[:, 0])))
    assert keys.unpack_keys(keys.pack_keys(np.zeros((0, 3), int))).shape == (0, 3)


def test_checked_flags_out_of_range_and_non_finite():
    res = 0.1
    limit = keys.KEY_OFFSET * res  # keys 0..65535 hold [-3276.8, 3276.8)
    pts = np.array([[0.0, 0.0, 0.0], [-limit, 0.0, 0.0], [limit - 1e-9, 1.0, -1.0],
                    [limit, 0.0, 0.0], [0.0, -limit - 1e-9, 0.0], [0.0, 0.0, 1e30],
                    [np.nan, 0.0, 0.0], [0.0, np.inf, 0.0], [0.0, 0.0, -np.inf]])
    k, ok = keys.coord_to_key_checked(pts, res)
    np.testing.assert_array_equal(ok, [True, True, True] + [False] * 6)
    np.testing.assert_array_equal(k[ok], keys.coord_to_key(pts[ok], res))
    np.testing.assert_array_equal(k[1], [0, keys.KEY_OFFSET, keys.KEY_OFFSET])
    np.testing.assert_array_equal(k[2], [65535, 32778, 32758])
    assert (k[~ok] == -1).all()
    # OctoMap agrees on the in-range edge voxels and finds nothing for the rest.
    m = OccupancyMap(res)
    m.set_occupied_keys(k[ok].astype(np.int32))
    np.testing.assert_array_equal(m.states(pts) == OCCUPIED, ok)
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        keys.coord_to_key_checked(np.zeros((4, 2)), res)


def test_float32_points_are_widened_not_computed_in_float32():
    res = 0.05
    p32 = (np.arange(-2000, 2000) * res).astype(np.float32)
    in_f32 = np.floor(p32 * np.float32(1.0 / res)).astype(np.int64) + keys.KEY_OFFSET
    got = keys.coord_to_key(p32, res)
    np.testing.assert_array_equal(got, keys.coord_to_key(p32.astype(np.float64), res))
    assert (got != in_f32).any()  # float32 arithmetic would differ: this test can tell
    k, _ = octomap_keys(np.c_[p32, np.zeros((len(p32), 2))], res)
    np.testing.assert_array_equal(np.sort(k[:, 0]), np.unique(got))


@pytest.mark.parametrize("res", [0.1, 0.05, 1.0 / 3.0])
def test_pack_point_keys_is_pack_keys_of_coord_to_key(res):
    """The core's one-pass packing equals the numpy formula bit for bit: on voxel borders (and
    their float neighbours), at random, out of range and non-finite, float32 and float64."""
    rng = np.random.default_rng(11)
    border = np.arange(-300, 300) * res
    c = np.concatenate([border, np.nextafter(border, -np.inf), np.nextafter(border, np.inf),
                        rng.uniform(-4000, 4000, 3000), [1e30, -1e30, np.nan, np.inf]])
    pts = np.stack([rng.permutation(c) for _ in range(3)], axis=1)
    with np.errstate(invalid="ignore"):
        for p in (pts, pts.astype(np.float32), np.asfortranarray(pts), pts[::2]):
            np.testing.assert_array_equal(keys.pack_point_keys(p, res),
                                          keys.pack_keys(keys.coord_to_key(p, res)))
    assert keys.pack_point_keys(np.zeros((0, 3)), res).shape == (0,)
    with pytest.raises(ValueError, match="shape"):
        keys.pack_point_keys(np.zeros((4, 2)), res)


def test_add_keys_is_union1d_of_sorted_known_keys():
    from ess.keys import add_keys

    rng = np.random.default_rng(5)
    known = np.zeros(0, np.int64)
    for _ in range(6):  # a mission's scans: overlapping batches, repeats within a batch
        new = rng.integers(0, 1 << 40, 3000)
        new = np.r_[new, new[:500], known[:200]]
        expected = np.union1d(known, new)
        known = add_keys(known, new)
        assert known.dtype == np.int64
        assert np.array_equal(known, expected)
    assert np.array_equal(add_keys(np.zeros(0, np.int64), []), np.zeros(0, np.int64))
    assert np.array_equal(add_keys(np.zeros(0, np.int64), [7, 7]), [7])

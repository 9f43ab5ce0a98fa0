"""ess.pointcloud.downsample: the C++ centroid path against numpy's grouping (unique + bincount,
the formula it replaced), bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from ess.pointcloud import downsample, finite_rows, voxel_groups


def numpy_centroids(points: np.ndarray, voxel: float) -> np.ndarray:
    """The former implementation: voxel_groups, then bincount sums in input order."""
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    pts = pts[np.isfinite(pts).all(axis=1)]
    inverse, first = voxel_groups(pts, voxel)
    counts = np.bincount(inverse, minlength=len(first)).astype(np.float64)
    sums = np.stack([np.bincount(inverse, weights=pts[:, i], minlength=len(first))
                     for i in range(3)], axis=1)
    return sums / counts[:, None]


def lidar_like(rng: np.random.Generator, n: int) -> np.ndarray:
    """Points on a few planes with range noise, some NaN rows, cells on both sides of 0."""
    pts = rng.uniform(-25.0, 25.0, (n, 3))
    pts[: n // 3, 2] = -0.02 + rng.normal(0, 0.01, n // 3)  # a floor around z = 0
    pts[n // 3: n // 2, 0] = 7.3 + rng.normal(0, 0.015, n // 2 - n // 3)  # a wall
    pts[rng.integers(0, n, 50)] = np.nan
    pts[rng.integers(0, n, 20), 1] = np.inf
    return pts


@pytest.mark.parametrize("voxel", [0.1, 0.05, 0.3])
def test_centroids_equal_numpys_bit_for_bit(voxel):
    pts = lidar_like(np.random.default_rng(3), 60_000)
    got, want = downsample(pts, voxel), numpy_centroids(pts, voxel)
    assert got.shape == want.shape and len(got) > 1000
    assert np.array_equal(got, want)  # same cells, same order, same sums


def test_points_on_cell_borders_and_a_huge_extent():
    # Coordinates exactly on borders (floor of the quotient decides), and an extent of 10^7
    # cells, beyond 21 bits an axis: the ranked fallback gives the same order.
    pts = np.array([[0.3, 0.0, -0.1], [0.2999999, 0.0, -0.1], [-0.0, 0.1, 0.2],
                    [1e6, -1e6, 5.0], [1e6, -1e6, 5.01], [-3e5, 2.0, 0.0]])
    for voxel in (0.1, 0.01):
        assert np.array_equal(downsample(pts, voxel), numpy_centroids(pts, voxel))


def test_empty_and_all_nan_give_no_points_and_a_bad_voxel_is_refused():
    assert downsample(np.zeros((0, 3)), 0.1).shape == (0, 3)
    assert downsample(np.full((4, 3), np.nan), 0.1).shape == (0, 3)
    with pytest.raises(ValueError, match="voxel"):
        downsample(np.zeros((2, 3)), 0.0)


@pytest.mark.parametrize("voxel", [0.01, 0.1])
def test_first_per_voxel_equals_numpys_first_points(voxel):
    """The C++ hash pass against numpy's unique (downsample's 'first' indices), on a TLS-like
    cloud at the 1 cm a gathered scan is thinned to (NaN and inf rows dropped)."""
    from ess.pointcloud import first_per_voxel

    pts = lidar_like(np.random.default_rng(8), 200_000)
    pts = np.vstack([pts, pts[::3] + 1e-4])  # repeated cells, the later points not first
    _, want = downsample(pts, voxel, method="first", return_index=True)
    got = first_per_voxel(pts, voxel)
    assert got.dtype == np.int64 and len(got) > 1000
    assert np.array_equal(got, np.sort(want))
    with pytest.raises(ValueError, match="voxel"):
        first_per_voxel(pts, 0.0)


def test_finite_rows_marks_rows_with_any_nan_or_inf():
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(1000, 3))
    for bad, col in ((np.nan, 0), (np.inf, 1), (-np.inf, 2), (np.nan, 2)):
        pts[rng.integers(0, 1000, 40), col] = bad
    got = finite_rows(pts)
    assert got.dtype == bool and got.shape == (1000,)
    assert np.array_equal(got, np.isfinite(pts).all(axis=1))
    assert 0 < got.sum() < 1000
    assert finite_rows(np.zeros((0, 3))).shape == (0,)

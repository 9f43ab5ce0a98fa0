"""The frontier baseline's fine map (ess.sim.gathered.VoxelCloud) against thinning all its
clouds at once."""

import numpy as np
import pytest
from ess.pointcloud import downsample
from ess.sim import gathered
from ess.sim.gathered import VoxelCloud


@pytest.mark.parametrize("compact_every", [1 << 20, 500])
def test_first_point_per_voxel_over_many_clouds(monkeypatch, compact_every):
    monkeypatch.setattr(gathered, "MIN_COMPACT", compact_every)  # 500: many merges
    rng = np.random.default_rng(0)
    clouds = [rng.uniform(-1.0, 1.0, (3000, 3)) for _ in range(8)]
    clouds[3][:5] = np.nan  # dropped
    ids = [np.full(len(c), i, np.int32) for i, c in enumerate(clouds)]
    cloud = VoxelCloud(0.1)
    for c, i in zip(clouds, ids, strict=True):
        cloud.add(c, i)
    every = np.vstack(clouds)
    want, keep = downsample(every, 0.1, method="first", return_index=True)
    assert len(cloud) == len(want)
    # The same voxels, each with its first measurement (float32 as gathered.ply holds it).
    order = np.lexsort(np.floor(want / 0.1).T[::-1])
    got = cloud.points
    assert got.dtype == np.float32
    assert np.array_equal(got, want[order].astype(np.float32))
    assert np.array_equal(cloud.object_ids, np.concatenate(ids)[keep][order])
    keys = np.floor(got.astype(np.float64) / 0.1).astype(np.int64)
    assert len(np.unique(keys, axis=0)) == len(got)  # one per voxel, sorted by voxel
    assert (np.diff(keys[:, 0]) >= 0).all()


def test_an_empty_or_non_finite_cloud_adds_nothing():
    cloud = VoxelCloud(0.02)
    cloud.add(np.zeros((0, 3)), np.zeros(0, np.int32))
    cloud.add(np.full((4, 3), np.inf), np.zeros(4, np.int32))
    assert len(cloud) == 0 and cloud.points.shape == (0, 3)
    with pytest.raises(ValueError, match="voxel"):
        VoxelCloud(0.0)

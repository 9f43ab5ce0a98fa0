"""reference_index.npz: written by the build, loaded by GroundTruth, refused when stale, and
computed as before when absent; the memory-mapped reference equals the one read whole."""

from __future__ import annotations

import logging
import shutil
import subprocess
import sys

import numpy as np
import pytest
from ess.errors import InputError
from ess.maps import OccupancyMap
from ess.sim import GroundTruth
from ess.sim import reference_index as rindex
from ess.sim.surfels import fit_surfels
from ess.world.reference import map_ply, read_ply, write_ply


@pytest.fixture
def world(small_world, tmp_path):
    """A private copy of the session's small world (copied: new mtimes, same contents)."""
    out = tmp_path / "world"
    shutil.copytree(small_world, out)
    return out


def computed(folder) -> GroundTruth:
    """The world loaded with its index removed: everything derived is computed."""
    (folder / rindex.INDEX_NAME).unlink(missing_ok=True)
    w = GroundTruth.load(folder)
    assert w._index is None
    return w


def assert_same_derived(a: GroundTruth, b: GroundTruth) -> None:
    np.testing.assert_array_equal(a.voxel_centres, b.voxel_centres)
    np.testing.assert_array_equal(a._voxel_packed, b._voxel_packed)
    np.testing.assert_array_equal(a.reference_voxels, b.reference_voxels)
    for x, y in zip(a.surfels, b.surfels):
        np.testing.assert_array_equal(x, y)  # NaN where too few points, in both
    np.testing.assert_array_equal(a.voxel_object_ids, b.voxel_object_ids)
    assert a.reference_density == b.reference_density


def test_build_writes_an_index_that_equals_the_computed_values(world, tmp_path):
    assert (world / rindex.INDEX_NAME).is_file()
    loaded = GroundTruth.load(world)
    assert loaded._index is not None
    assert loaded.reference_voxels.dtype == np.int32
    assert (loaded.reference_voxels >= 0).all()  # every reference point in an occupied voxel
    assert loaded.reference_density == pytest.approx(50, rel=0.05)
    other = tmp_path / "plain"
    shutil.copytree(world, other)
    assert_same_derived(loaded, computed(other))
    # ... and the formulas themselves, on the reference read whole (not memory-mapped)
    points, ids = read_ply(world / "reference.ply")
    occupancy = OccupancyMap.read(world / "model.bt")
    centres, keys = rindex.sorted_voxels(occupancy)
    vox = rindex.voxel_index(keys, points, occupancy.resolution)
    np.testing.assert_array_equal(vox, loaded.reference_voxels)
    centroid, normal = fit_surfels(points, vox, len(centres))
    np.testing.assert_array_equal(centroid, loaded.surfels[0])
    np.testing.assert_array_equal(normal, loaded.surfels[1])


def test_memory_mapped_reference_equals_read_ply(world):
    points, ids = read_ply(world / "reference.ply")
    mapped, mapped_ids, offset = map_ply(world / "reference.ply")
    np.testing.assert_array_equal(mapped, points)
    np.testing.assert_array_equal(mapped_ids, ids)
    assert mapped.dtype == np.float32 and mapped_ids.dtype == np.int32
    assert not mapped.flags.writeable and offset > 0
    w = GroundTruth.load(world)
    np.testing.assert_array_equal(w.reference_points, points)


def test_truncated_reference_is_an_input_error(world):
    path = world / "reference.ply"
    data = path.read_bytes()
    path.write_bytes(data[:-10])
    with pytest.raises(InputError, match="truncated PLY"):
        map_ply(path)


def test_missing_index_is_computed(world):
    w = computed(world)
    assert len(w.reference_voxels) == len(w.reference_points)
    assert np.isfinite(w.surfels[0]).any()


def _stale(world, caplog) -> GroundTruth:
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="ess.sim.reference_index"):
        w = GroundTruth.load(world)
        assert w._index is None
    assert any("stale" in r.message or "unreadable" in r.message for r in caplog.records)
    return w


def test_another_reference_makes_the_index_stale(world, tmp_path, caplog):
    points, ids = read_ply(world / "reference.ply")
    keep = np.arange(len(points)) % 3 != 1  # a reference sampled otherwise: a third fewer
    write_ply(world / "reference.ply", points[keep], ids[keep])
    w = _stale(world, caplog)
    assert len(w.reference_voxels) == keep.sum()  # computed from the new reference
    # Same size, one sampled row changed (the first one is always in the digest).
    write_ply(world / "reference.ply", points, ids)
    rindex.write_reference_index(world)
    assert GroundTruth.load(world)._index is not None
    moved = points.copy()
    moved[0] += np.float32(0.01)
    write_ply(world / "reference.ply", moved, ids)
    _stale(world, caplog)


def test_another_model_makes_the_index_stale(world, caplog):
    m = OccupancyMap.read(world / "model.bt")
    m.set_occupied(np.array([[14.55, 8.55, 3.45]]))  # free air under the roof
    m.write(world / "model.bt")
    _stale(world, caplog)


def test_other_format_or_garbage_is_not_used(world, caplog, monkeypatch):
    monkeypatch.setattr(rindex, "FORMAT", rindex.FORMAT + 1)
    _stale(world, caplog)
    monkeypatch.undo()
    assert GroundTruth.load(world)._index is not None
    (world / rindex.INDEX_NAME).write_bytes(b"not an npz")
    _stale(world, caplog)


def test_world_index_command_writes_it_for_an_old_folder(world):
    (world / rindex.INDEX_NAME).unlink()
    r = subprocess.run([sys.executable, "-m", "ess.cli", "world", "index", str(world)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert rindex.INDEX_NAME in r.stdout
    assert GroundTruth.load(world)._index is not None
    r = subprocess.run([sys.executable, "-m", "ess.cli", "world", "index", str(world / "no")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "not a world folder" in r.stderr


def fit_surfels_before(points, voxel, n_voxels):
    """fit_surfels as it was before it went column by column (the reference)."""
    ok = voxel >= 0
    p, v = np.asarray(points, np.float64)[ok], voxel[ok]
    count = np.bincount(v, minlength=n_voxels).astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        sums = np.stack([np.bincount(v, p[:, i], n_voxels) for i in range(3)], 1)
        centroid = sums / count[:, None]
    d = p - centroid[v]
    cov = np.empty((n_voxels, 3, 3))
    for i in range(3):
        for j in range(i, 3):
            cov[:, i, j] = cov[:, j, i] = np.bincount(v, d[:, i] * d[:, j], n_voxels)
    enough = count >= 3
    normal = np.full((n_voxels, 3), np.nan)
    normal[enough] = np.linalg.eigh(cov[enough])[1][:, :, 0]
    return centroid, normal


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_surfels_column_by_column_equal_the_formula_before(dtype):
    rng = np.random.default_rng(2)
    n_voxels = 400
    voxel = rng.integers(-1, n_voxels, 20000).astype(np.int32)
    voxel[voxel == 7] = 8  # voxel 7 empty
    voxel[:2][voxel[:2] >= 0] = 9
    points = (rng.normal(size=(20000, 3)) * 0.03 + 40.0).astype(dtype)
    for vox in (voxel, np.abs(voxel)):  # with and without points outside every voxel
        got, want = fit_surfels(points, vox, n_voxels), fit_surfels_before(points, vox, n_voxels)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])
        assert np.isnan(got[0][7]).all() and np.isfinite(got[1][8]).all()


def test_index_arrays_are_memory_mapped_and_equal_the_npz(world):
    w = GroundTruth.load(world)
    vox = w.reference_voxels
    assert isinstance(vox, np.memmap) and not vox.flags.writeable
    with np.load(world / rindex.INDEX_NAME) as z:
        for name in rindex.ARRAYS:
            np.testing.assert_array_equal(w._index[name], z[name])

"""Thin wrappers over the C++ maps: check dtype and shape, turn file errors into InputError."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ess import _core
from ess.errors import InputError

UNKNOWN, FREE, OCCUPIED = _core.UNKNOWN, _core.FREE, _core.OCCUPIED


def as_points(points, name: str = "points") -> np.ndarray:
    """(N,3) float64 C-contiguous view (a copy only when the input is not already one)."""
    arr = np.ascontiguousarray(points, dtype=np.float64)
    if arr.ndim == 1 and arr.size == 3:
        arr = arr.reshape(1, 3)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {np.shape(points)}")
    return arr


class _RayCasting:
    """Batched rays, the same call on the OcTree (reference) and on the dense snapshot."""

    _raw = None

    def cast_rays(self, origins, directions, max_range: float = -1.0,
                  ignore_unknown: bool = False, threads: int = 0):
        """For each direction (from one origin or one per ray): (hit mask, end points).

        A hit ends at the centre of the first occupied voxel; a ray stops without a hit at
        unknown space (unless ignore_unknown) or beyond max_range (> 0). threads 0: all.
        """
        return self._raw.cast_rays(as_points(origins, "origins"),
                                   as_points(directions, "directions"),
                                   max_range, ignore_unknown, threads)

    def ray_keys(self, origin, end) -> np.ndarray:
        """OctoMap keys of the voxels from origin up to, not including, end's voxel."""
        return self._raw.ray_keys(np.asarray(origin, float), np.asarray(end, float))


def _map_from_bytes(data: bytes) -> OccupancyMap:
    return OccupancyMap(_raw=_core._OccupancyMap.from_bytes(bytes(data)))


class OccupancyMap(_RayCasting):
    """An OctoMap OcTree: occupied / free / unknown voxels at one resolution."""

    def __init__(self, resolution: float | None = None, *, _raw=None):
        if _raw is None:
            if resolution is None or not resolution > 0:
                raise ValueError(f"resolution must be > 0, got {resolution}")
            _raw = _core._OccupancyMap(float(resolution))
        self._raw = _raw

    def __reduce__(self):
        # Mission checkpoints: every node's log-odds (C++ toBytes), uncompressed: the
        # checkpoint compresses the whole pickle in its background writer (ess.checkpoint).
        return _map_from_bytes, (self._raw.to_bytes(),)

    @classmethod
    def read(cls, path: str | os.PathLike) -> OccupancyMap:
        path = Path(path)
        if not path.is_file():
            raise InputError("no such map file (expected an OctoMap .bt or .ot)", path=path)
        try:
            return cls(_raw=_core._OccupancyMap.read(str(path)))
        except RuntimeError as err:
            raise InputError(str(err).split(": ", 1)[-1], path=path) from None

    def write(self, path: str | os.PathLike) -> None:
        self._raw.write(str(path))

    @property
    def resolution(self) -> float:
        return self._raw.resolution

    def num_leaf_nodes(self) -> int:
        return self._raw.num_leaf_nodes()

    def insert_point_cloud(self, points, origin, max_range: float = -1.0,
                           lazy: bool = False) -> int:
        """Integrates a cloud seen from origin; returns how many non-finite points were dropped.

        lazy: leave inner nodes stale (much faster for a stream of clouds); call
        update_inner() before the map is read, written or snapshot.
        """
        return self._raw.insert_point_cloud(as_points(points), np.asarray(origin, float),
                                            max_range, lazy)

    def insert_point_cloud_parallel(self, points, origin, max_range: float = -1.0,
                                    erase: bool = False,
                                    follow: DenseGrid | None = None) -> tuple[int, int]:
        """insert_point_cloud(lazy=True) on all threads; the same result, bit for bit.

        erase: the dynamic-object eraser first (as ess.planning.nbs.core.erase_along_rays).
        follow: a from_map snapshot of this map as it is before the insertion; the voxels whose
        state changed are written into it, so that it equals a from_map of the map after it
        (box included) without reading the tree; its clearance fields are then stale
        (DenseGrid.refresh_clearance). Returns (dropped non-finite points, erased voxels)."""
        dropped, erased, changes = self._raw.insert_point_cloud_parallel(
            as_points(points), np.asarray(origin, float), max_range, 0, erase,
            follow is not None)
        if follow is not None:
            follow._raw.apply_changes(changes)
        return dropped, erased

    def update_inner(self) -> None:
        self._raw.update_inner()

    def set_occupied(self, points) -> None:
        self._raw.set_occupied(as_points(points))

    def set_free(self, points) -> None:
        self._raw.set_free(as_points(points))

    def set_occupied_keys(self, keys) -> None:
        keys = np.ascontiguousarray(keys, dtype=np.int32)
        if keys.ndim != 2 or keys.shape[1] != 3:
            raise ValueError(f"keys must have shape (N, 3), got {keys.shape}")
        self._raw.set_occupied_keys(keys)

    def states(self, points) -> np.ndarray:
        """UNKNOWN (-1), FREE (0) or OCCUPIED (1) for each point."""
        return self._raw.states(as_points(points))

    def occupied_centers(self) -> np.ndarray:
        return self._raw.occupied_centers()

    def free_centers(self) -> np.ndarray:
        return self._raw.free_centers()

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self._raw.bounds()


class DenseGrid(_RayCasting):
    """Flat snapshot of an OccupancyMap for fast ray traversal (same voxels as castRay)."""

    def __init__(self, raw):
        self._raw = raw

    @classmethod
    def from_map(cls, occupancy_map: OccupancyMap, padding: int = 1,
                 clearance: bool = True) -> DenseGrid:
        """Snapshot of the map over its known box grown by `padding` voxels. clearance False:
        without the clearance fields, for snapshots only read as states (castRay still
        works, voxel by voxel); they cost about as much as the rest."""
        return cls(_core._DenseGrid.from_map(occupancy_map._raw, padding, clearance))

    def update(self, occupancy_map: OccupancyMap, clearance: bool = True) -> None:
        self._raw.update(occupancy_map._raw, clearance)

    @property
    def has_clearance(self) -> bool:
        """Whether the clearance fields are current (castRay jumps across clear space)."""
        return self._raw.has_clearance

    def refresh_clearance(self) -> None:
        """Makes the clearance fields again from the states, as from_map does."""
        self._raw.refresh_clearance()

    @property
    def resolution(self) -> float:
        return self._raw.resolution

    @property
    def min_key(self) -> np.ndarray:
        return np.array(self._raw.min_key, dtype=np.int32)

    @property
    def dims(self) -> tuple[int, int, int]:
        return tuple(self._raw.dims)

    def array(self) -> np.ndarray:
        """Read-only (nx, ny, nz) int8 view of the states."""
        return self._raw.array()

    def count(self, state: int) -> int:
        return self._raw.count(state)

    def states(self, points) -> np.ndarray:
        return self._raw.states(as_points(points))

    def occupied_centers(self) -> np.ndarray:
        """(N, 3) centres of the occupied voxels: the map's occupied_centers() as of the
        snapshot, in the grid's order (x fastest, then y, then z), at a fraction of the cost."""
        return self._raw.centers(OCCUPIED)


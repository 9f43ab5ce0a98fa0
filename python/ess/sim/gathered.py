"""The fine global map of the LiDAR points (§4.1): one point per voxel of `voxel` metres.

In the Naex experiments the gathered cloud was the robot's second, finer global map (≈ 2 cm
between points). `VoxelCloud` keeps it incrementally: each cloud is thinned on its own to
the first point per voxel (a kept point is a real measurement and its object id follows
it), and the clouds waiting are merged into the map whenever they outnumber its points; the
first measurement of every voxel wins.

Memory: a LiDAR's range noise scatters its points through a volume, so at 2 cm a long
mission keeps tens of millions of voxels. Each is stored as its packed voxel key (int64,
kept sorted), its point in float32 (what gathered.laz holds, to 0.1 mm) and its object id:
24 bytes,
and a merge needs about as much again. (Re-thinning the whole map in float64 with
full-size temporaries, as before, got a 3D-frontier mission killed for want of memory at
10.6 GB after 5 minutes.)
"""

from __future__ import annotations

import numpy as np

from ess.keys import coord_to_key_checked, pack_keys

MIN_COMPACT = 1 << 20  # points waiting before a merge is worth its sort


class VoxelCloud:
    """Points and object ids, one per voxel of edge `voxel` (floor(p / voxel) grid cells)."""

    def __init__(self, voxel: float):
        if not voxel > 0:
            raise ValueError(f"voxel must be > 0 m, got {voxel}")
        self.voxel = float(voxel)
        self._keys = np.zeros(0, np.int64)  # sorted, unique
        self._points = np.zeros((0, 3), np.float32)
        self._ids = np.zeros(0, np.int32)
        self._waiting: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._waiting_n = 0

    def add(self, points: np.ndarray, object_ids: np.ndarray) -> None:
        """One cloud (non-finite points, and points beyond the key range, are dropped)."""
        pts = np.asarray(points, np.float64).reshape(-1, 3)
        keys, ok = coord_to_key_checked(pts, self.voxel)
        rows = np.flatnonzero(ok)
        packed = pack_keys(keys[rows])
        packed, first = np.unique(packed, return_index=True)  # the first point per voxel
        if len(packed) == 0:
            return
        rows = rows[first]
        ids = np.asarray(object_ids, np.int32).reshape(-1)[rows]
        self._waiting.append((packed, pts[rows].astype(np.float32), ids))
        self._waiting_n += len(packed)
        if self._waiting_n > max(len(self._keys), MIN_COMPACT):
            self._compact()

    def _compact(self) -> None:
        if not self._waiting:
            return
        keys = np.concatenate([k for k, _, _ in self._waiting])
        pts = np.concatenate([p for _, p, _ in self._waiting])
        ids = np.concatenate([i for _, _, i in self._waiting])
        self._waiting, self._waiting_n = [], 0
        keys, first = np.unique(keys, return_index=True)  # clouds in arrival order: first wins
        stored = np.zeros(len(keys), bool)
        if len(self._keys):
            at = np.minimum(np.searchsorted(self._keys, keys), len(self._keys) - 1)
            stored = self._keys[at] == keys
        new = first[~stored]  # voxels the map does not hold yet
        merged = np.concatenate([self._keys, keys[~stored]])
        order = np.argsort(merged, kind="stable")
        self._keys = merged[order]
        self._points = np.concatenate([self._points, pts[new]])[order]
        self._ids = np.concatenate([self._ids, ids[new]])[order]

    @property
    def points(self) -> np.ndarray:
        """(N, 3) float32, one per voxel (the first point measured in it), sorted by voxel."""
        self._compact()
        return self._points

    @property
    def object_ids(self) -> np.ndarray:
        self._compact()
        return self._ids

    def __len__(self) -> int:
        self._compact()
        return len(self._keys)

"""The fine global map of the LiDAR points (§4.1): one point per voxel of `voxel` metres.

In the Naex experiments the gathered cloud was the robot's second, finer global map (≈ 2 cm
between points). `VoxelCloud` keeps it incrementally: each cloud is thinned on its own
(ess.pointcloud.downsample, method 'first', so a kept point is a real measurement and its
object id follows it), and the map is compacted again whenever the new points outnumber
the kept ones, so memory stays near the map's own size and the first measurement of every
voxel wins.
"""

from __future__ import annotations

import numpy as np

from ess.pointcloud import downsample

MIN_COMPACT = 1 << 20  # points waiting before a compaction is worth its sort


class VoxelCloud:
    """Points and object ids, at most one point per voxel once compacted."""

    def __init__(self, voxel: float):
        if not voxel > 0:
            raise ValueError(f"voxel must be > 0 m, got {voxel}")
        self.voxel = float(voxel)
        self._points = np.zeros((0, 3))
        self._ids = np.zeros(0, np.int32)
        self._waiting: list[tuple[np.ndarray, np.ndarray]] = []
        self._waiting_n = 0

    def add(self, points: np.ndarray, object_ids: np.ndarray) -> None:
        """One cloud (non-finite points are dropped)."""
        pts, idx = downsample(points, self.voxel, method="first", return_index=True)
        if len(pts) == 0:
            return
        self._waiting.append((pts, np.asarray(object_ids, np.int32).reshape(-1)[idx]))
        self._waiting_n += len(pts)
        if self._waiting_n > max(len(self._points), MIN_COMPACT):
            self._compact()

    def _compact(self) -> None:
        if not self._waiting:
            return
        pts = np.vstack([self._points, *(p for p, _ in self._waiting)])
        ids = np.concatenate([self._ids, *(i for _, i in self._waiting)])
        self._waiting, self._waiting_n = [], 0
        self._points, keep = downsample(pts, self.voxel, method="first", return_index=True)
        self._ids = ids[keep]

    @property
    def points(self) -> np.ndarray:
        """(N, 3) float64, one per voxel (the first point measured in it), sorted by voxel."""
        self._compact()
        return self._points

    @property
    def object_ids(self) -> np.ndarray:
        self._compact()
        return self._ids

    def __len__(self) -> int:
        self._compact()
        return len(self._points)

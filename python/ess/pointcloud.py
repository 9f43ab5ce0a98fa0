"""Voxel downsampling of point clouds, for every stage that thins clouds.

Downsampling (§2.4.2: "each new scan is uniformly downsampled") keeps one point per voxel,
the centroid of the voxel's points or the first of them (which keeps a real measurement and
lets attributes such as object ids follow by index). The voxels are a plain grid of edge
`voxel` (floor(p / voxel)); they are not OctoMap's keys and need not be (ess.keys is).
"""

from __future__ import annotations

import numpy as np

from ess import _core


def finite_rows(points: np.ndarray) -> np.ndarray:
    """(N,) bool: the rows of an (N,3) array whose three values are all finite. The same as
    np.isfinite(points).all(axis=1), which reduces rows of three slowly: 5 ms for a LiDAR
    cloud, where three column ands take 0.7 ms."""
    f = np.isfinite(points)
    return f[:, 0] & f[:, 1] & f[:, 2]


def _voxel_labels(points: np.ndarray, voxel: float) -> np.ndarray:
    """One label per point, equal for the points of one voxel (floor(p / voxel)): an int64
    per point, or (N, 3) int64 rows for a huge extent at a tiny voxel."""
    if not voxel > 0:
        raise ValueError(f"voxel must be > 0 m, got {voxel}")
    keys = np.floor(np.asarray(points, np.float64) / voxel).astype(np.int64)
    if len(keys) == 0:
        return np.zeros(0, np.int64)
    keys -= keys.min(axis=0)
    span = keys.max(axis=0) + 1
    if float(span[0]) * float(span[1]) * float(span[2]) < 2.0**62:  # one int64 per voxel
        return (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]
    return keys


def voxel_groups(points: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """(inverse (N,) voxel label of each point, first (V,) index of each voxel's first point)."""
    labels = _voxel_labels(points, voxel)
    if len(labels) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    if labels.ndim == 1:
        _, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
    else:  # a huge extent at a tiny voxel: slower row-wise unique
        _, first, inverse = np.unique(labels, axis=0, return_index=True, return_inverse=True)
    return inverse.ravel(), first


def first_per_voxel(points: np.ndarray, voxel: float) -> np.ndarray:
    """Indices, ascending, of the first point of each voxel (downsample's 'first' points,
    kept in their input order), without the inverse labels. Non-finite points are dropped.
    One hash pass in C++: numpy's sort took 12 s for the millions of points of a TLS scan."""
    if not voxel > 0:
        raise ValueError(f"voxel must be > 0 m, got {voxel}")
    pts = np.ascontiguousarray(np.asarray(points, np.float64).reshape(-1, 3))
    return _core._first_per_voxel(pts, float(voxel))


def downsample(points: np.ndarray, voxel: float, method: str = "centroid",
               return_index: bool = False):
    """One point per voxel of edge `voxel`: the centroid of its points, or the first one.

    Non-finite points are dropped first. return_index (method 'first' only): also the indices
    of the kept points, to carry attributes along.
    """
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    if method == "centroid" and not return_index:
        if not voxel > 0:
            raise ValueError(f"voxel must be > 0 m, got {voxel}")
        # The same grouping and sums in C++ (the LiDAR's hot path), bit for bit.
        return _core._voxel_centroids(np.ascontiguousarray(pts), float(voxel))
    finite = np.flatnonzero(finite_rows(pts))
    pts = pts[finite]
    inverse, first = voxel_groups(pts, voxel)
    if method == "first":
        out = pts[first]
        return (out, finite[first]) if return_index else out
    if method != "centroid":
        raise ValueError(f"method must be 'centroid' or 'first', got {method!r}")
    if return_index:
        raise ValueError("return_index needs method='first' (a centroid is no input point)")
    counts = np.bincount(inverse, minlength=len(first)).astype(np.float64)
    sums = np.stack([np.bincount(inverse, weights=pts[:, i], minlength=len(first))
                     for i in range(3)], axis=1)
    return sums / counts[:, None]

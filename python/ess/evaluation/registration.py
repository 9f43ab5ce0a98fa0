"""The C++ evaluation kernels of §3.6.2: nearest distances (density) and per-object ICP (6D pose).

Thin wrappers over ``ess._core``: they check shapes, hand the core C-contiguous float32 clouds
(a copy only when the input is not one already) and turn its transforms into pose errors.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ess import _core
from ess.pointcloud import finite_rows


def as_cloud(points, name: str = "points") -> np.ndarray:
    """(N,3) float32 C-contiguous view of points (a copy only when it is not one already)."""
    arr = np.ascontiguousarray(points, dtype=np.float32)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {np.shape(points)}")
    return arr


def nearest_distances(queries, cloud, threads: int = 0,
                      max_distance: float = math.inf) -> np.ndarray:
    """(N,) float32: the distance from each query (N,3) to its nearest point of cloud (M,3).

    Exact search in a PCL k-d tree built once over the cloud (~40 B per cloud point); the
    queries (at most 2^32 - 2) run on `threads` threads (0: all) in a spatial order.
    Non-finite cloud points are skipped; an empty cloud gives +inf, a non-finite query NaN.
    Both are used as float32. max_distance: a query without a point this close gets +inf,
    and the search stays inside that radius — far faster when most queries are far from the
    cloud (a mission's first scans cover little of the hall).
    """
    return _core.nearest_distances(as_cloud(queries, "queries"), as_cloud(cloud, "cloud"),
                                   int(threads), float(max_distance))


@dataclass(frozen=True)
class Alignment:
    """Per object k: its ICP result (all arrays have K rows)."""

    transforms: np.ndarray  # (K,4,4) about the origin o: p -> R (p - o) + o + t
    fitness: np.ndarray  # (K,) mean squared distance (m²) within the last stage's distance
    target_points: np.ndarray  # (K,) int64: finite target points in the crop, before thinning
    inliers: np.ndarray  # (K,) int64: source points with a crop point within inlier_m, aligned
    converged: np.ndarray  # (K,) bool: aligned and every ICP stage converged

    def pose_errors(self) -> np.ndarray:
        """(K,6) [dx, dy, dz, droll, dpitch, dyaw] of every object (see pose_errors)."""
        return pose_errors(self.transforms)


def align_objects(source, offsets, origins, target, *, crop_margin_m: float = 0.5,
                  schedule_m: Sequence[float] = (0.5, 0.1, 0.03), max_iterations: int = 50,
                  transformation_epsilon: float = 1e-8, min_target_points: int = 50,
                  max_target_points: int = 200_000, max_source_points: int = 20_000,
                  inlier_m: float = 0.02, threads: int = 0) -> Alignment:
    """Aligns each object's reference points into the gathered cloud with PCL's ICP.

    source (N,3): all objects' reference points at their digital-twin poses, grouped by object;
    offsets (K+1) ints: object k owns source[offsets[k]:offsets[k+1]] (0 first, N last,
    non-decreasing); origins (K,3): each object's pivot (its twin pose position); target (M,3):
    the gathered cloud. Non-finite target rows are dropped (a copy of the finite rows);
    a non-finite source point or origin is a ValueError.

    Each object's crop is the axis-aligned box of its points grown by crop_margin_m. ICP runs
    one stage per correspondence distance of schedule_m, coarse to fine, each from the last
    stage's transform (up to max_iterations each). A crop with more than max_target_points
    points, and an object with more than max_source_points, is thinned by a random sample
    seeded by the object's index (reproducible, and the same on any thread count). An object
    with an empty source or fewer than min_target_points crop points is not aligned: identity
    transform, NaN fitness, converged False, no inliers. The inliers are the object's source
    points (all of them) that, aligned, have a point of the (thinned) crop within inlier_m,
    found on the crop's own k-d tree.
    """
    source = as_cloud(source, "source")
    target = as_cloud(target, "target")
    finite = finite_rows(target)
    if not finite.all():
        target = np.ascontiguousarray(target[finite])
    offsets = np.asarray(offsets)
    if offsets.ndim != 1 or offsets.size == 0 or not np.issubdtype(offsets.dtype, np.integer):
        raise ValueError(f"offsets must be a 1-D integer array of K + 1 entries, got "
                         f"{offsets.dtype} {offsets.shape}")
    origins = np.ascontiguousarray(origins, dtype=np.float64)
    if origins.ndim != 2 or origins.shape[1] != 3 or len(origins) != offsets.size - 1:
        raise ValueError(f"origins must have shape (K, 3) = ({offsets.size - 1}, 3) for "
                         f"{offsets.size} offsets, got {origins.shape}")
    out = _core.align_objects(source, offsets.astype(np.int64).tolist(), origins, target,
                              crop_margin_m=float(crop_margin_m),
                              schedule_m=[float(d) for d in schedule_m],
                              max_iterations=int(max_iterations),
                              transformation_epsilon=float(transformation_epsilon),
                              min_target_points=int(min_target_points),
                              max_target_points=int(max_target_points),
                              max_source_points=int(max_source_points),
                              inlier_m=float(inlier_m), threads=int(threads))
    return Alignment(**out)


def pose_errors(transforms) -> np.ndarray:
    """(K,6) [dx, dy, dz, droll, dpitch, dyaw] (m, radians) of (K,4,4) transforms about origins.

    The translation is t; the angles are R's roll-pitch-yaw in the ZYX convention,
    R = Rz(yaw) Ry(pitch) Rx(roll), pitch in [-pi/2, pi/2] (roll and yaw are not unique at
    pitch = ±pi/2, far from the small errors measured here).
    """
    m = np.asarray(transforms, dtype=np.float64)
    if m.ndim == 2:
        m = m[None]
    if m.ndim != 3 or m.shape[1:] != (4, 4):
        raise ValueError(f"transforms must have shape (K, 4, 4), got {np.shape(transforms)}")
    r = m[:, :3, :3]
    roll = np.arctan2(r[:, 2, 1], r[:, 2, 2])
    pitch = np.arctan2(-r[:, 2, 0], np.hypot(r[:, 0, 0], r[:, 1, 0]))
    yaw = np.arctan2(r[:, 1, 0], r[:, 0, 0])
    return np.column_stack([m[:, :3, 3], roll, pitch, yaw])

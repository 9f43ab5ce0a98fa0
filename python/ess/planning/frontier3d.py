"""Volumetric frontiers: what the frontier baseline explores once the floor plan is known.

A 2D frontier planner has nothing left to do as soon as the LiDAR has seen the whole floor
(in an open hall after about 3 minutes), while the hall still has unseen volume: shadows
behind machines, the floor under tables, the tops of cells. The 3D rule, in the spirit of
the point-cloud exploration of Naex (§2.6), takes over there:

- frontier voxels: known-free voxels of the LiDAR map with an unknown 6-neighbour, above
  the floor's noise band; off the map's bounding box does not count as unknown (the rays
  never reached there, there is nothing to see from inside the hall);
- clusters: their 26-connected components of at least min_voxels voxels; the reward is the
  number of distinct unknown voxels a cluster borders, the target the cluster voxel nearest
  its centroid;
- the viewpoint: among the robot's reachable floor cells, those whose horizontal distance
  to the target puts it inside the LiDAR's vertical field of view (and beyond its minimum
  range), up to view_band_m farther; of those, the nearest by path whose sight line to the
  target crosses no occupied voxel. A cluster with no such cell cannot be seen from the
  floor and is skipped.

The arithmetic is here as plain functions of arrays; ess.planning.frontier.FrontierPlanner
holds the state (the map, the dead targets) and decides between 2D and 3D goals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ess.config import ScannerConfig
from ess.keys import centre, coord_to_key
from ess.maps import FREE, UNKNOWN, DenseGrid, OccupancyMap

_TWENTY_SIX = np.ones((3, 3, 3), bool)


@dataclass
class Cluster3D:
    """One connected run of frontier voxels."""

    voxels: int  # frontier voxels in the cluster
    reward: int  # distinct unknown voxels it borders
    target: np.ndarray  # (3,) world centre of its voxel nearest the centroid


def frontier_voxels(states: np.ndarray, z_lo: int = 0) -> np.ndarray:
    """(nx, ny, nz) bool: free voxels with an unknown 6-neighbour, from z index z_lo up.
    Neighbours off the array are not unknown."""
    unknown = states == UNKNOWN
    near = np.zeros_like(unknown)
    for axis in range(3):
        lo = [slice(None)] * 3
        hi = [slice(None)] * 3
        lo[axis], hi[axis] = slice(None, -1), slice(1, None)
        near[tuple(lo)] |= unknown[tuple(hi)]  # the neighbour at +1 is unknown
        near[tuple(hi)] |= unknown[tuple(lo)]  # ... at -1
    mask = (states == FREE) & near
    mask[:, :, :max(int(z_lo), 0)] = False
    return mask


def unknown_borders(states: np.ndarray, labels: np.ndarray, n: int) -> np.ndarray:
    """(n + 1,) int: per label, the distinct unknown voxels 6-adjacent to its voxels."""
    unknown = np.flatnonzero(states.ravel() == UNKNOWN)
    pairs = []  # label * size + unknown voxel's flat index: one entry per (cluster, voxel)
    shape = states.shape
    idx = np.unravel_index(unknown, shape)
    for axis in range(3):
        for step in (-1, 1):
            nb = [c.copy() for c in idx]
            nb[axis] += step
            ok = (nb[axis] >= 0) & (nb[axis] < shape[axis])
            lab = np.zeros(len(unknown), np.int64)
            lab[ok] = labels[tuple(c[ok] for c in nb)]
            hit = lab > 0
            pairs.append(lab[hit] * states.size + unknown[hit])
    unique = np.unique(np.concatenate(pairs))
    return np.bincount(unique // states.size, minlength=n + 1)


def frontier_clusters_3d(dense: DenseGrid, floor_z: float, z_clear_m: float,
                         min_voxels: int) -> list[Cluster3D]:
    """The map's volumetric frontier clusters of at least min_voxels voxels, frontier voxels
    counted from z_clear_m above floor_z (below it the floor's range noise makes them)."""
    states = dense.array()
    res, key0 = dense.resolution, dense.min_key
    z_lo = int(coord_to_key(floor_z + z_clear_m, res)) + 1 - int(key0[2])  # voxels wholly above
    mask = frontier_voxels(states, z_lo)
    labels, n = ndimage.label(mask, structure=_TWENTY_SIX)
    if n == 0:
        return []
    rewards = unknown_borders(states, labels, n)
    out = []
    for i, where in enumerate(ndimage.find_objects(labels), start=1):
        cells = np.argwhere(labels[where] == i)
        if len(cells) < min_voxels:
            continue
        cells += [s.start for s in where]
        c = cells.mean(axis=0)
        nearest = cells[int(np.argmin(((cells - c) ** 2).sum(axis=1)))]
        target = centre((nearest + key0)[None].astype(np.int64), res)[0]
        out.append(Cluster3D(len(cells), int(rewards[i]), target))
    return out


def view_distance(target_z: float, sensor_z: float, lidar: ScannerConfig) -> float:
    """The least horizontal distance from which a LiDAR at sensor_z sees a point at
    target_z inside its vertical field of view and beyond its minimum range."""
    dz = target_z - sensor_z
    limit = lidar.v_max_deg if dz > 0 else -lidar.v_min_deg  # elevation reach that way
    if limit <= 0:
        return np.inf  # the LiDAR never looks that way
    need = abs(dz) / np.tan(np.radians(limit)) if limit < 90 else 0.0
    return float(max(need, np.sqrt(max(lidar.min_range_m ** 2 - dz ** 2, 0.0))))


def viewpoint(target: np.ndarray, xy: np.ndarray, path_m: np.ndarray, sensor_z: float,
              lidar: ScannerConfig, view_band_m: float, lidar_map: OccupancyMap,
              candidates: int = 16) -> int | None:
    """Index into xy (K, 2), the world centres of the floor cells the robot can stand on, of
    the viewpoint for target (module doc), or None.

    path_m (K,) is each cell's path length from the robot; the candidates nearest by path
    (at most `candidates`) are checked for a free sight line, nearest first."""
    d_min = view_distance(float(target[2]), sensor_z, lidar)
    if not np.isfinite(d_min) or len(xy) == 0:
        return None
    d = np.hypot(xy[:, 0] - target[0], xy[:, 1] - target[1])
    ring = np.flatnonzero((d >= d_min) & (d <= d_min + view_band_m)
                          & (d <= lidar.max_range_m))
    if len(ring) == 0:
        return None
    ring = ring[np.argsort(path_m[ring], kind="stable")[:candidates]]
    origins = np.column_stack([xy[ring], np.full(len(ring), sensor_z)])
    rays = target[None, :] - origins
    length = np.linalg.norm(rays, axis=1)
    hit, ends = lidar_map.cast_rays(origins, rays / length[:, None],
                                    max_range=float(length.max()), ignore_unknown=True)
    # One max_range serves all rays, so a hit counts only before the target's own voxel.
    reach = np.linalg.norm(np.asarray(ends) - origins, axis=1)
    blocked = np.asarray(hit, bool) & (reach < length - lidar_map.resolution)
    clear = np.flatnonzero(~blocked)
    return int(ring[clear[0]]) if len(clear) else None

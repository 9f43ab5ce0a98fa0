"""Thin typed wrappers over the NBS core (§3.4.3, §3.4.5): gain, static approximation, eraser.

They take ess.maps objects, check shapes and release into C++; the NBS phase builds on them.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ess import _core
from ess.maps import DenseGrid, OccupancyMap, as_points


class Scanner(Protocol):
    """What the static approximation needs of a scanner (ess.config.ScannerConfig has it)."""

    min_range_m: float
    max_range_m: float
    v_min_deg: float  # elevation of the lowest ray: the cone below it is not seen


def nadir_exclusion_deg(scanner: Scanner) -> float:
    """Half-angle of the blind cone under the scanner (BLK360: v_min −60° → 30°)."""
    return max(0.0, 90.0 + scanner.v_min_deg)


def gain_directions(step_deg: float, scanner: Scanner) -> np.ndarray:
    """Gain rays (Eq. 3.6): 360° of azimuth × the TLS vertical field, polar 0..90° − v_min."""
    return _core._sphere_directions(step_deg, step_deg, 90.0 - scanner.v_min_deg)


def gains(static_grid: DenseGrid, candidates, directions, min_range: float, max_range: float,
          z_band: tuple[float, float], threads: int = 0, region=None) -> np.ndarray:
    """Gain of each candidate (§3.4.5): distinct first-unknown voxels of its rays.

    static_grid: a current DenseGrid of the static model. candidates: (N,3) sensor positions.
    A voxel counts when a ray stops at it (unknown, not beyond max_range), its centre is at
    least min_range away and its z lies in z_band = (z_min, z_max), in world coordinates (add
    the floor height to a band given above the floor). region (§3.4.7, the parts one after
    another): None, or (mask, resolution, origin), a (height, width) bool mask of the plane
    with cell (x, y) = mask[y, x] whose lower corner is origin + (x, y) * resolution; a voxel
    then counts only where the cell under its centre is set (beyond the mask: the nearest
    edge cell). The rays stop where they do without it. Returns (N,) int64.
    """
    z_min, z_max = (float(z) for z in z_band)
    if not z_min <= z_max:
        raise ValueError(f"z_band must be (low, high), got {z_band}")
    extra = {}
    if region is not None:
        mask, resolution, origin = region
        extra = dict(region=np.ascontiguousarray(mask, np.uint8),
                     region_resolution=float(resolution),
                     region_origin=[float(origin[0]), float(origin[1])])
    return _core._gains(static_grid._raw, as_points(candidates, "candidates"),
                        as_points(directions, "directions"), float(min_range), float(max_range),
                        z_min, z_max, threads, **extra)


def approximate_static(static_map: OccupancyMap, dynamic_map: OccupancyMap, position,
                       scanner: Scanner, *, dynamic_grid: DenseGrid | None = None,
                       dynamic_occupied: np.ndarray | None = None,
                       static_grid: DenseGrid | None = None, threads: int = 0) -> dict[str, int]:
    """One approximated static scan from `position` (the sensor, §3.4.3), in place.

    The dynamic model's voxels the TLS would see become occupied in static_map and the air
    the rays cross becomes free (voxels already occupied stay so). dynamic_grid and
    dynamic_occupied (its occupied centres, in any order) may be passed in when already at
    hand; they must be of dynamic_map as it is now. Returns {"visible", "newly_occupied",
    "newly_free"}. A DenseGrid of static_map is stale afterwards, but static_grid: a from_map
    snapshot of static_map as it is now, when given, is brought up to date in place (the same
    grid as a fresh from_map with its padding, without reading the tree again).
    """
    if dynamic_grid is None:
        dynamic_grid = DenseGrid.from_map(dynamic_map)
    if dynamic_occupied is None:  # the snapshot's: the same voxels, read without the tree
        dynamic_occupied = dynamic_grid.occupied_centers()
    pos = as_points(position, "position")
    if len(pos) != 1:
        raise ValueError(f"position must be one point, got {len(pos)}")
    return _core._approximate_static(static_map._raw, dynamic_grid._raw,
                                     as_points(dynamic_occupied, "dynamic_occupied"), pos[0],
                                     scanner.min_range_m, scanner.max_range_m,
                                     nadir_exclusion_deg(scanner), threads,
                                     None if static_grid is None else static_grid._raw)


def approximate_static_batch(static_map: OccupancyMap, dynamic_map: OccupancyMap, positions,
                             scanner: Scanner, dynamic_grid: DenseGrid | None = None,
                             threads: int = 0) -> dict[str, int]:
    """All SPs at once (the first approximation, after the PK SPs, §3.4.3): one scan per
    position against the same dynamic model, the snapshot shared (dynamic_grid: a current
    one, when at hand). The result does not depend on the order (free never overwrites
    occupied, and only dynamic-occupied voxels become occupied). Returns the counts summed
    over the positions."""
    positions = as_points(positions, "positions")
    grid = dynamic_grid if dynamic_grid is not None else DenseGrid.from_map(dynamic_map)
    occupied = grid.occupied_centers()
    total = {"visible": 0, "newly_occupied": 0, "newly_free": 0}
    for p in positions:
        stats = approximate_static(static_map, dynamic_map, p, scanner, dynamic_grid=grid,
                                   dynamic_occupied=occupied, threads=threads)
        for k in total:
            total[k] += stats[k]
    return total


def erase_along_rays(dynamic_map: OccupancyMap, origin, points, max_range: float = -1.0,
                     threads: int = 0) -> int:
    """Dynamic-object eraser (§3.4.3): occupied voxels on the rays from origin to the new
    points (before each point's voxel; rays cut at max_range > 0) are set free, except voxels
    holding a point of this cloud. Returns how many were removed."""
    o = as_points(origin, "origin")
    if len(o) != 1:
        raise ValueError(f"origin must be one point, got {len(o)}")
    return _core._erase_along_rays(dynamic_map._raw, o[0], as_points(points), float(max_range),
                                   threads)

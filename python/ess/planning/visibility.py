"""Visibility of §3.3.2–§3.3.3 for many scanning position candidates, with a progress bar.

Each function returns one sorted int64 array of covered element ids per position: model voxel
indices (into the `targets` array) in 3D, flat cell indices in 2D. These sets are what the
greedy selection covers.
"""

from __future__ import annotations

import numpy as np
from tqdm import tqdm

from ess import _core
from ess.maps import DenseGrid, OccupancyMap, as_points
from ess.planning.grid2d import Grid2D, RayOffsets

CHUNK = 8  # positions per call into the core: both threads busy, the bar still moves


def _chunks(n: int, progress: bool, desc: str):
    bar = tqdm(total=n, desc=desc, unit="SPC", disable=not progress, leave=False)
    for start in range(0, n, CHUNK):
        stop = min(n, start + CHUNK)
        yield start, stop
        bar.update(stop - start)
    bar.close()


def tls_visibility(grid: DenseGrid, positions, targets, min_range: float, max_range: float,
                   nadir_exclusion_deg: float = 0.0, reference: OccupancyMap | None = None,
                   progress: bool = True) -> list[np.ndarray]:
    """The TLS special case (reverse visibility): targets whose line to the position is free.

    reference: cast with OctoMap's castRay on this map instead of the dense traversal.
    """
    positions, targets = as_points(positions, "positions"), as_points(targets, "targets")
    raw_ref = reference._raw if reference is not None else None
    sets: list[np.ndarray] = []
    for a, b in _chunks(len(positions), progress, "visibility (TLS)"):
        sets += _core._visible_targets(grid._raw, positions[a:b], targets, min_range, max_range,
                                       nadir_exclusion_deg, raw_ref)
    return sets


def sphere_directions(h_step_deg: float, v_step_deg: float, v_max_deg: float) -> np.ndarray:
    """Unit vectors of Eqs. 3.3–3.5: azimuth over 360°, polar angle 0..v_max from the zenith."""
    return _core._sphere_directions(h_step_deg, v_step_deg, v_max_deg)


def forward_visibility(grid: DenseGrid, positions, targets, directions, min_range: float,
                       max_range: float, progress: bool = True) -> list[np.ndarray]:
    """Forward rays (§3.3.3): the targets that are the first hit of some direction."""
    positions, targets = as_points(positions, "positions"), as_points(targets, "targets")
    directions = as_points(directions, "directions")
    sets: list[np.ndarray] = []
    for a, b in _chunks(len(positions), progress, "visibility (forward)"):
        sets += _core._forward_visible_targets(grid._raw, positions[a:b], targets, directions,
                                               min_range, max_range)
    return sets


def visibility_2d(grid: Grid2D, cells: np.ndarray, max_range: float, min_range: float,
                  step_deg: float = 1.0, circle: str = "angle",
                  progress: bool = True) -> list[np.ndarray]:
    """Visited cells (§3.3.2) of each candidate cell on the (not inflated) 2D grid."""
    rays = RayOffsets.for_range(max_range, grid.resolution, step_deg=step_deg, method=circle)
    sets: list[np.ndarray] = []
    for a, b in _chunks(len(cells), progress, "visibility (2D)"):
        sets += grid.visited_cells_batch(cells[a:b], rays, min_range)
    return [np.asarray(s, dtype=np.int64) for s in sets]

"""Ground-truth voxel grid for the similarity score (§3.6.1, Eq. 3.7/3.8).

The grid is aligned with OctoMap's keys (ess.keys: floor(coord * (1 / res)) + 32768):
labels[i, j, k] is the voxel with key min_key + (i, j, k), whose lower corner is
origin + (i, j, k) * res.
It covers the hall bounds and every occupied key (so the shell's outer layer is inside).

labels: 1 = occupied (a surface voxel of the model), 0 = free space observable from the start
(the 6-connected component of non-occupied voxels holding the start at sensor height), 2 = the
rest of the non-occupied voxels: inside solids or enclosed spaces no ray can ever reach, which
must count neither as Gf nor Go.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from ess.errors import InputError
from ess.fileio import atomic_path
from ess.keys import coord_to_key, corner

OCCUPIED, FREE, INTERIOR = 1, 0, 2
SENSOR_HEIGHT = 1.0  # m above the floor: roughly where a TLS on the robot looks from


@dataclass
class Truth:
    labels: np.ndarray  # (nx, ny, nz) int8
    min_key: np.ndarray  # (3,) int32
    resolution: float
    start_key: np.ndarray  # (3,) int32
    # The hall's box (world coordinates); the shell (floor, walls, roof) lies outside it.
    hall_min: np.ndarray | None = None
    hall_max: np.ndarray | None = None

    @property
    def origin(self) -> np.ndarray:
        """World coordinates of the grid's lower corner."""
        return corner(self.min_key, self.resolution)

    def counts(self) -> dict[str, int]:
        c = np.bincount(self.labels.ravel(), minlength=3)
        return {"occupied": int(c[OCCUPIED]), "free": int(c[FREE]), "interior": int(c[INTERIOR])}

    def save(self, path: str | os.PathLike) -> None:
        c = self.counts()
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as f:  # a file object keeps numpy from appending ".npz"
                np.savez_compressed(
                    f, labels=self.labels, min_key=self.min_key.astype(np.int32),
                    resolution=np.float64(self.resolution), origin=self.origin,
                    start_key=self.start_key.astype(np.int32),
                    n_occupied=np.int64(c["occupied"]), n_free=np.int64(c["free"]),
                    n_interior=np.int64(c["interior"]),
                    **({} if self.hall_min is None else
                       {"hall_min": np.asarray(self.hall_min, float),
                        "hall_max": np.asarray(self.hall_max, float)}))


def load_truth(path: str | os.PathLike) -> Truth:
    path = Path(path)
    try:
        with np.load(path) as z:
            hall = (z["hall_min"], z["hall_max"]) if "hall_min" in z.files else (None, None)
            return Truth(z["labels"], z["min_key"], float(z["resolution"]), z["start_key"], *hall)
    except (OSError, KeyError, ValueError) as e:
        raise InputError(f"not a ground-truth grid (truth.npz): {e}", path=path) from e


def build_truth(occupied_keys: np.ndarray, resolution: float, hall_min, hall_max, start_xy,
                sensor_height: float = SENSOR_HEIGHT, layout_path=None) -> Truth:
    """Labels the grid over the hall bounds (and all occupied keys) from the occupied keys."""
    occupied_keys = np.asarray(occupied_keys, np.int32).reshape(-1, 3)
    lo = coord_to_key(hall_min, resolution)
    # The last voxel inside the hall is the one just below its upper bound.
    hi = coord_to_key(np.asarray(hall_max, float) - 0.5 * resolution, resolution)
    if len(occupied_keys):
        lo = np.minimum(lo, occupied_keys.min(axis=0))
        hi = np.maximum(hi, occupied_keys.max(axis=0))
    dims = (hi - lo + 1).astype(int)
    occ = np.zeros(dims, bool)
    idx = occupied_keys - lo
    occ[idx[:, 0], idx[:, 1], idx[:, 2]] = True

    start = np.array([start_xy[0], start_xy[1], float(hall_min[2]) + sensor_height])
    start_key = coord_to_key(start, resolution)
    s = start_key - lo
    if np.any(s < 0) or np.any(s >= dims):
        raise InputError(f"start {tuple(start.round(3))} lies outside the hall", path=layout_path,
                         field="start")
    if occ[tuple(s)]:
        raise InputError(f"start {tuple(start.round(3))} (at sensor height {sensor_height} m) "
                         "is inside an object's voxel", path=layout_path, field="start")
    # 6-connectivity: free space must not leak through diagonal gaps a ray could not pass.
    components, _ = ndimage.label(~occ)
    mine = components[tuple(s)]
    sizes = np.bincount(components.ravel())
    sizes[0] = 0  # label 0 = occupied voxels
    # The air of a hall is by far its largest open space; a smaller one holding the start is
    # the inside of a machine or a closed room, from which no scan could see the hall.
    if sizes[mine] < sizes.max():
        raise InputError(f"start {tuple(start.round(3))} (at sensor height {sensor_height} m) "
                         f"lies in an enclosed space of {sizes[mine]} voxels, not in the hall's "
                         f"open space of {sizes.max()} voxels (inside an object?)",
                         path=layout_path, field="start")
    free = components == mine
    del components
    labels = np.full(dims, INTERIOR, np.int8)
    labels[free] = FREE
    labels[occ] = OCCUPIED
    return Truth(labels, lo.astype(np.int32), float(resolution), start_key.astype(np.int32),
                 np.asarray(hall_min, float), np.asarray(hall_max, float))

"""The objects of a world folder (objects.csv) and which of them really moved.

objects.csv (written by `ess world build`) holds each object's pose as built — for a disturbed
world the moved pose — and the shift the disturbance applied. The evaluation compares two
worlds by object name: the twin (where the plan says the machine stands) and the truth (where
it really stands); an object's true shift is truth pose − twin pose, which is right whichever
of the two was disturbed.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ess.errors import InputError

POSE = ("x", "y", "z", "roll", "pitch", "yaw")


@dataclass(frozen=True)
class WorldObjects:
    """Rows of one objects.csv; row k is object id k of the world's reference.ply."""

    names: list[str]
    kinds: list[str]
    poses: np.ndarray  # (K, 6) x, y, z (m), roll, pitch, yaw (degrees)

    def __len__(self) -> int:
        return len(self.names)

    @property
    def xy(self) -> np.ndarray:
        return self.poses[:, :2]


def read_objects(world_dir: str | os.PathLike) -> WorldObjects:
    """objects.csv of a built world folder."""
    path = Path(world_dir) / "objects.csv"
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as err:
        raise InputError(f"cannot read the world's objects: {err.strerror}", path=path) from None
    names, kinds, poses = [], [], []
    for i, row in enumerate(rows, start=2):
        try:
            names.append(row["name"])
            kinds.append(row["kind"])
            poses.append([float(row[k]) for k in POSE])
        except KeyError as err:
            raise InputError("missing column", path=path, row=i, field=err.args[0]) from None
        except (TypeError, ValueError):
            raise InputError("expected numbers in the pose columns", path=path, row=i) from None
    arr = np.array(poses, np.float64).reshape(-1, 6)
    if not np.isfinite(arr).all():
        raise InputError("non-finite pose", path=path,
                         row=int(np.flatnonzero(~np.isfinite(arr).all(axis=1))[0]) + 2)
    return WorldObjects(names, kinds, arr)


def true_shifts(twin: WorldObjects, truth: WorldObjects, truth_path=None) -> np.ndarray:
    """(K, 2) truth − twin x-y of every twin object, matched by name."""
    where = {n: i for i, n in enumerate(truth.names)}
    missing = [n for n in twin.names if n not in where]
    if missing:
        raise InputError(f"{len(missing)} twin objects are not in the truth world, e.g. "
                         f"'{missing[0]}' (the truth must be a disturbed copy of the twin)",
                         path=truth_path)
    rows = np.array([where[n] for n in twin.names], np.int64)
    return truth.xy[rows] - twin.xy


def object_points(points: np.ndarray, ids: np.ndarray, count: int) -> list[np.ndarray]:
    """points grouped by object id 0..count-1 (ids < 0, the hall's shell, are left out)."""
    order = np.argsort(ids, kind="stable")
    sorted_ids = ids[order]
    bounds = np.searchsorted(sorted_ids, np.arange(count + 1))
    return [points[order[bounds[k]:bounds[k + 1]]] for k in range(count)]

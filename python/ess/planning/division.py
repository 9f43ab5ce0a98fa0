"""Division of the model into k parts processed one after another (thesis §3.4.7).

The thesis leaves the shape of the parts open. We cut the free area into k strips across the
longer axis of its bounding box (for a hall longer in x: parts side by side in x), because
strips are what an operator expects ("first the west end, then the middle, ..."), each part
is reached from the previous one through one boundary, and the order of the parts is simply
their label. Free cells are taken column by column (rows within a column) and the sequence is
cut into k runs of equal length, so parts differ by at most one cell; a boundary column may
be shared by two neighbouring parts, split at a row (a one-step staircase boundary).

How NBS uses the parts is one of ``PART_MODES`` (see ``PartMode``).
"""

from __future__ import annotations

import base64
import binascii
import zlib
from enum import Enum

import numpy as np


class PartMode(str, Enum):
    """The two ways of using the parts in the NBS phase (§3.4.7).

    MERGED ('merged'): the division is used in the PK phase only. The PK SPs of all parts
    are visited in their order (part after part); NBS then starts in the last part and its
    candidates are not restricted to any part.
    SEQUENTIAL ('sequential'): the division is used in NBS too. The parts are processed one
    after another, and while a part is processed the next SP is chosen only among candidates
    inside that part.
    """

    MERGED = "merged"
    SEQUENTIAL = "sequential"


PART_MODES: tuple[str, ...] = tuple(m.value for m in PartMode)
"""Valid values of the part mode: ``("merged", "sequential")`` (see ``PartMode``)."""


def divide(free_mask: np.ndarray, k: int) -> np.ndarray:
    """Labels (H, W) int: 0..k-1 on free cells, -1 elsewhere; k strips of equal free area.

    ``free_mask[y, x]`` is True on free cells (the grid2d convention). The strips are stacked
    along the longer side of the free cells' bounding box (x on a tie), numbered from the low
    end. A ValueError when there is no free cell, k < 1, or k exceeds the number of columns
    (rows) across that axis that hold a free cell (a part must be at least one strip wide).
    """
    mask = np.asarray(free_mask)
    if mask.ndim != 2:
        raise ValueError(f"free_mask: expected a 2-D (H, W) array, got shape {mask.shape}")
    mask = mask.astype(bool)
    if not isinstance(k, (int, np.integer)) or k < 1:
        raise ValueError(f"k: expected an integer >= 1 parts, got {k!r}")
    labels = np.full(mask.shape, -1, dtype=np.int64)
    ys, xs = np.nonzero(mask)
    if ys.size == 0:
        raise ValueError("free_mask: no free cell to divide")
    along_x = np.ptp(xs) >= np.ptp(ys)
    major, minor = (xs, ys) if along_x else (ys, xs)
    lines = np.unique(major).size
    if k > lines:
        axis = "columns" if along_x else "rows"
        raise ValueError(f"k = {k} parts, but the free area spans only {lines} {axis} "
                         f"along its longer axis")
    order = np.lexsort((minor, major))  # by major coordinate, then minor
    # Position p of the sequence goes to part floor(p k / N): runs differ by at most one.
    part = (np.arange(order.size, dtype=np.int64) * k) // order.size
    labels[ys[order], xs[order]] = part
    return labels


def part_of(labels: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Part label of each (x, y) cell of the (N, 2) array cells; -1 outside the grid or on
    cells that are not free."""
    lab = np.asarray(labels)
    c = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    x, y = c[:, 0], c[:, 1]
    inside = (x >= 0) & (y >= 0) & (x < lab.shape[1]) & (y < lab.shape[0])
    out = np.full(len(c), -1, dtype=np.int64)
    out[inside] = lab[y[inside], x[inside]]
    return out


def part_sizes(labels: np.ndarray, k: int) -> np.ndarray:
    """Free cells per part, (k,) int64."""
    lab = np.asarray(labels).ravel()
    return np.bincount(lab[lab >= 0], minlength=k)


class PartMap:
    """The parts as regions of the plane, for the NBS phase of ``sequential`` (§3.4.7).

    ``divide`` labels only the free reachable cells of the prior. The NBS phase asks about
    points the prior may call occupied (a moved machine, a voxel the LiDAR sees) or that lie
    outside the prior's grid, so every point of the plane is given the part of the nearest
    labelled cell (outside the grid: of the nearest edge cell): the parts tile the plane and
    their boundaries stay where ``divide`` drew them.
    """

    def __init__(self, labels: np.ndarray, resolution: float, origin=(0.0, 0.0)):
        from scipy.ndimage import distance_transform_edt

        lab = np.asarray(labels, dtype=np.int64)
        if lab.ndim != 2 or not (lab >= 0).any():
            raise ValueError("labels: expected a 2-D array with at least one labelled cell")
        if not resolution > 0:
            raise ValueError(f"resolution must be > 0, got {resolution}")
        # Index of the nearest labelled cell of every cell (Euclidean, in cells).
        _, (iy, ix) = distance_transform_edt(lab < 0, return_indices=True)
        self.labels = lab[iy, ix]
        self.k = int(lab.max()) + 1
        self.resolution = float(resolution)
        self.origin = (float(origin[0]), float(origin[1]))

    @classmethod
    def from_grid(cls, labels: np.ndarray, grid) -> PartMap:
        """Of a Grid2D's labels (``divide``'s output on that grid)."""
        return cls(labels, grid.resolution, grid.origin)

    def to_record(self) -> dict:
        """JSON-safe fields for the journal's `parts` line (ess replay rebuilds the map from
        them): the labels as int16, zlib-compressed and base64-encoded (a few kB a hall)."""
        data = np.ascontiguousarray(self.labels, np.int16)
        return {"k": self.k, "resolution": self.resolution, "origin": list(self.origin),
                "shape": list(data.shape),
                "labels": base64.b64encode(zlib.compress(data.tobytes(), 6)).decode("ascii")}

    @classmethod
    def from_record(cls, record: dict) -> PartMap:
        """The map of to_record's fields; ValueError naming the field when they are bad."""
        try:
            shape = tuple(int(n) for n in record["shape"])
            raw = zlib.decompress(base64.b64decode(record["labels"], validate=True))
            labels = np.frombuffer(raw, np.int16).reshape(shape)
            return cls(labels, float(record["resolution"]), tuple(record["origin"]))
        except KeyError as ex:
            raise ValueError(f"the parts record has no {ex.args[0]!r}") from None
        except (TypeError, zlib.error, binascii.Error) as ex:
            raise ValueError(f"the parts record's labels are unreadable ({ex})") from None

    def part_at(self, xy) -> np.ndarray:
        """(N,) part of each (N, 2) world point (of each (x, y[, z]) row)."""
        p = np.asarray(xy, dtype=np.float64)
        p = p.reshape(-1, p.shape[-1])[:, :2]
        cells = np.floor((p - np.asarray(self.origin)) / self.resolution).astype(np.int64)
        h, w = self.labels.shape
        x = np.clip(cells[:, 0], 0, w - 1)
        y = np.clip(cells[:, 1], 0, h - 1)
        return self.labels[y, x]

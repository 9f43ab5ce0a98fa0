"""The 2D occupancy grid of the PK phase (thesis §3.3.1, §3.3.2, §3.3.5) over the C++ core.

Cells are (x, y) integer pairs; ``grid.data[y, x]`` holds 0 free, 1 occupied, 255 unknown,
and a cell's flat index is ``y * width + x``. Distances of Dijkstra are in cells (1 per
straight step, √2 per diagonal); multiply by ``resolution`` for metres.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence

import numpy as np

from ess import _core

FREE, OCCUPIED, UNKNOWN = 0, 1, 255


def _cells(cells: np.ndarray | Sequence[Sequence[int]], name: str) -> np.ndarray:
    """(N, 2) int32 C-contiguous cells, or a ValueError naming the argument."""
    arr = np.asarray(cells)
    if arr.size == 0:
        return np.zeros((0, 2), dtype=np.int32)
    if arr.ndim == 1 and arr.shape == (2,):
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name}: expected (N, 2) integer cells (x, y), got shape {arr.shape}")
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"{name}: expected integer cells, got dtype {arr.dtype}")
    return np.ascontiguousarray(arr, dtype=np.int32)


def _cell(cell: Iterable[int], name: str) -> tuple[int, int]:
    c = _cells(np.asarray(list(cell)), name)
    if len(c) != 1:
        raise ValueError(f"{name}: expected one cell (x, y), got {len(c)}")
    return int(c[0, 0]), int(c[0, 1])


def bresenham_line(a: Iterable[int], b: Iterable[int]) -> np.ndarray:
    """All cells of the Bresenham line from a to b, both included: (K, 2) int32."""
    (x0, y0), (x1, y1) = _cell(a, "a"), _cell(b, "b")
    return _core._bresenham_line(x0, y0, x1, y1)


def circle_points(radius: float, step_deg: float = 1.0, method: str = "angle") -> np.ndarray:
    """End points of a circle of `radius` cells around (0, 0), (K, 2) int32, unique.

    method "angle": Eq. 3.1–3.2, floor(R cos θ), floor(R sin θ) for θ ∈ [-180°, 180°) by
    step_deg; "bresenham": the midpoint circle (radius rounded to an integer).
    """
    if not radius >= 0:
        raise ValueError(f"radius: expected >= 0 cells, got {radius}")
    if method == "angle":
        if not step_deg > 0:
            raise ValueError(f"step_deg: expected > 0, got {step_deg}")
        return _core._circle_points_angle(float(radius), float(step_deg))
    if method == "bresenham":
        return _core._circle_points_bresenham(int(round(radius)))
    raise ValueError(f"method: expected 'angle' or 'bresenham', got {method!r}")


class RayOffsets:
    """Precomputed Bresenham rays from (0, 0) to circle end points (§3.3.2)."""

    def __init__(self, endpoints: np.ndarray | Sequence[Sequence[int]]):
        self._raw = _core._ray_offsets(_cells(endpoints, "endpoints"))

    @classmethod
    def for_range(cls, max_range: float, resolution: float, step_deg: float = 1.0,
                  method: str = "angle") -> RayOffsets:
        """Rays of a scanner of `max_range` metres on a grid of `resolution` metres."""
        if not resolution > 0:
            raise ValueError(f"resolution: expected > 0 m, got {resolution}")
        return cls(circle_points(max_range / resolution, step_deg, method))

    def __len__(self) -> int:
        return len(self._raw)

    @property
    def offsets(self) -> np.ndarray:
        """(K, 2) int32 cell offsets of all rays, one ray after the other."""
        return self._raw.offsets

    @property
    def starts(self) -> np.ndarray:
        """(R + 1,) int64: ray i is offsets[starts[i]:starts[i + 1]]."""
        return self._raw.starts


class Grid2D:
    """A 2D occupancy grid: uint8 cells, resolution (m) and origin (world x, y of the lower
    corner of cell (0, 0))."""

    def __init__(self, data: np.ndarray, resolution: float, origin: Sequence[float] = (0.0, 0.0)):
        arr = np.asarray(data)
        if arr.ndim != 2:
            raise ValueError(f"data: expected a 2-D (height, width) array, got shape {arr.shape}")
        if not (np.issubdtype(arr.dtype, np.integer) or arr.dtype == bool):
            raise ValueError(f"data: expected uint8 cells (0 free, 1 occupied, 255 unknown), "
                             f"got dtype {arr.dtype}")
        if arr.dtype != np.uint8 and arr.size and (arr.min() < 0 or arr.max() > 255):
            raise ValueError("data: cell values must lie in 0..255")
        if not resolution > 0:
            raise ValueError(f"resolution: expected > 0 m, got {resolution}")
        ox, oy = (float(v) for v in origin)
        self._raw = _core._Grid2D.from_array(arr.astype(np.uint8, copy=False), float(resolution),
                                             ox, oy)

    def __reduce__(self):  # pickles (mission checkpoints) as its cells, resolution, origin
        return Grid2D, (self.data.copy(), self.resolution, self.origin)

    @classmethod
    def _wrap(cls, raw: _core._Grid2D) -> Grid2D:
        grid = cls.__new__(cls)
        grid._raw = raw
        return grid

    @classmethod
    def from_octree(cls, source, z_min: float = 0.1, z_max: float = 0.9) -> Grid2D:
        """§3.3.1 projection of a 3D model over z ∈ [z_min, z_max] (voxel centres).

        source: a .bt/.ot path, an ``ess.maps.OccupancyMap`` or its raw ``_OccupancyMap``, or
        a current ``ess.maps.DenseGrid`` snapshot of one (the same grid, from an array pass).
        Cell size and cell edges are the octree's; cells never observed stay unknown.
        """
        if not z_min <= z_max:
            raise ValueError(f"z range: expected z_min <= z_max, got [{z_min}, {z_max}]")
        if isinstance(source, (str, os.PathLike)):
            path = os.fspath(source)
            if not os.path.isfile(path):
                raise FileNotFoundError(f"{path}: no such octree file")
            return cls._wrap(_core._Grid2D.from_octree_file(path, float(z_min), float(z_max)))
        raw = getattr(source, "_raw", source)
        if isinstance(raw, _core._DenseGrid):
            return cls._wrap(_core._Grid2D.from_dense(raw, float(z_min), float(z_max)))
        return cls._wrap(_core._Grid2D.from_map(raw, float(z_min), float(z_max)))

    # --- geometry -------------------------------------------------------------------------
    @property
    def data(self) -> np.ndarray:
        """(height, width) uint8 view of the cells (writable, no copy)."""
        return self._raw.data

    @property
    def width(self) -> int:
        return self._raw.width

    @property
    def height(self) -> int:
        return self._raw.height

    @property
    def shape(self) -> tuple[int, int]:
        return self._raw.height, self._raw.width

    @property
    def resolution(self) -> float:
        return self._raw.resolution

    @property
    def origin(self) -> tuple[float, float]:
        return self._raw.origin

    def __repr__(self) -> str:
        return (f"Grid2D({self.width}x{self.height}, res={self.resolution}, origin={self.origin}, "
                f"free={self.count(FREE)}, occupied={self.count(OCCUPIED)})")

    def count(self, value: int) -> int:
        return int(self._raw.count(int(value)))

    def copy(self) -> Grid2D:
        return Grid2D._wrap(self._raw.copy())

    def world_to_cell(self, xy: np.ndarray) -> np.ndarray:
        """(N, 2) world points -> (N, 2) int64 cells (floor); may lie outside the grid."""
        p = np.asarray(xy, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2:
            raise ValueError(f"xy: expected (N, 2) world points, got shape {p.shape}")
        return np.floor((p - np.asarray(self.origin)) / self.resolution).astype(np.int64)

    def cell_to_world(self, cells: np.ndarray) -> np.ndarray:
        """(N, 2) cells -> (N, 2) world coordinates of their centres."""
        c = _cells(cells, "cells")
        return np.asarray(self.origin) + (c + 0.5) * self.resolution

    def contains(self, cells: np.ndarray) -> np.ndarray:
        c = _cells(cells, "cells")
        return (c[:, 0] >= 0) & (c[:, 1] >= 0) & (c[:, 0] < self.width) & (c[:, 1] < self.height)

    def with_unknown_as(self, value: int) -> Grid2D:
        """A copy where unknown cells become `value` (the thesis' grid is binary)."""
        out = self.copy()
        out.data[out.data == UNKNOWN] = value
        return out

    # --- §3.3.1 ---------------------------------------------------------------------------
    def inflate(self, radius: float, unknown_as_occupied: bool = False) -> Grid2D:
        """Dilation by a disk of `radius` metres (cell centres within radius of an obstacle)."""
        if not radius >= 0:
            raise ValueError(f"radius: expected >= 0 m, got {radius}")
        return Grid2D._wrap(self._raw.inflated(float(radius), bool(unknown_as_occupied)))

    def _inside(self, cell: Iterable[int], name: str) -> tuple[int, int]:
        x, y = _cell(cell, name)
        if not (0 <= x < self.width and 0 <= y < self.height):
            raise ValueError(
                f"{name}: cell ({x}, {y}) is outside the {self.width}x{self.height} grid")
        return x, y

    def reachable(self, start: Iterable[int]) -> np.ndarray:
        """(height, width) bool: free cells reachable from start (8-connected); a start that
        is not free reaches nothing."""
        return self._raw.reachable(*self._inside(start, "start"))

    # --- §3.3.5 ---------------------------------------------------------------------------
    def distances(self, start: Iterable[int]) -> np.ndarray:
        """(height, width) float64 Dijkstra distances in cells from start; inf if unreachable."""
        return self._raw.distances_from(*self._inside(start, "start"))

    def shortest_path(self, start: Iterable[int], goal: Iterable[int]) -> np.ndarray:
        """(K, 2) int32 cells from start to goal inclusive; (0, 2) if unreachable."""
        return self._raw.shortest_path(*self._inside(start, "start"), *self._inside(goal, "goal"))

    def pairwise_distances(self, cells: np.ndarray) -> np.ndarray:
        """(N, N) symmetric shortest-path distances in cells between the cells."""
        return self._raw.pairwise_distances(_cells(cells, "cells"))

    # --- §3.3.2 ---------------------------------------------------------------------------
    def visited_cells(self, position: Iterable[int], rays: RayOffsets,
                      min_range: float = 0.0) -> np.ndarray:
        """Sorted flat indices (int64) of the cells the rays visit from position (§3.3.2)."""
        x, y = _cell(position, "position")
        return self._raw.visited_cells(x, y, rays._raw, float(min_range))

    def visited_cells_batch(self, positions: np.ndarray, rays: RayOffsets,
                            min_range: float = 0.0) -> list[np.ndarray]:
        """visited_cells for many positions, in parallel."""
        return self._raw.visited_cells_batch(_cells(positions, "positions"), rays._raw,
                                              float(min_range))

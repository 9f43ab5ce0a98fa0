"""The simulator's ground truth: what the sensor and robot models need of a built world.

`GroundTruth` holds the OctoMap model and its dense snapshot for ray casting, the projected 2D
grid the robot drives on, the floor, the start and, loaded only when a TLS model asks, the
reference cloud with its object ids, the voxel each reference point lies in and the surfels
fitted to them. Voxels are found with ess.keys, OctoMap's arithmetic.

A world folder's reference.ply is memory-mapped, not read; what is derived from it comes from
its reference_index.npz (written by `ess world build`, see ess.sim.reference_index) when that
belongs to the folder's files, and is computed on first use otherwise.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from ess.errors import InputError
from ess.keys import coord_to_key
from ess.maps import DenseGrid, OccupancyMap
from ess.memory import drop_mapped_pages
from ess.planning.grid2d import FREE, Grid2D
from ess.sim import reference_index as rindex
from ess.sim.surfels import fit_surfels
from ess.world.reference import map_ply


class GroundTruth:
    """Ground truth for the simulator; use `GroundTruth.load(folder)` or `.from_map(...)`."""

    def __init__(self, occupancy: OccupancyMap, grid: Grid2D, floor_z: float,
                 start_xy: tuple[float, float], reference_path: Path | None = None,
                 reference: tuple[np.ndarray, np.ndarray] | None = None,
                 reference_density: float | None = None, folder: Path | None = None):
        self.occupancy = occupancy
        self.dense = DenseGrid.from_map(occupancy)  # the fast traversal every ray uses
        self.grid = grid  # projected obstacles, not inflated (the robot inflates)
        self.floor_z = float(floor_z)
        self.start_xy = (float(start_xy[0]), float(start_xy[1]))
        self.resolution = occupancy.resolution
        self.folder = folder
        self._reference_path, self._reference = reference_path, reference
        self._density = reference_density

    @classmethod
    def load(cls, folder, reference_density: float | None = None) -> GroundTruth:
        """A world folder built by `ess world build` (model.bt, truth.npz, reference.ply)."""
        from ess.planning.prior import load_prior

        folder = Path(folder)
        missing = [n for n in ("model.bt", "truth.npz", "reference.ply")
                   if not (folder / n).is_file()]
        if not folder.is_dir() or missing:
            raise InputError("not a world folder (expected model.bt, truth.npz, reference.ply "
                             f"from `ess world build`; missing {', '.join(missing) or 'all'})",
                             path=folder)
        prior = load_prior(folder)
        if prior.start_xy is None:
            raise InputError("truth.npz holds no start", path=folder / "truth.npz")
        return cls(prior.occupancy, prior.grid, prior.floor_z, prior.start_xy,
                   reference_path=folder / "reference.ply", reference_density=reference_density,
                   folder=folder)

    @classmethod
    def from_map(cls, occupancy: OccupancyMap, floor_z: float, start_xy,
                 reference: tuple[np.ndarray, np.ndarray] | None = None,
                 reference_density: float | None = None,
                 z_band: tuple[float, float] = (0.1, 0.9)) -> GroundTruth:
        """A world in memory (tests, generated scenes): the 2D grid projected as load_prior does."""
        res = occupancy.resolution
        z_min = max(floor_z + z_band[0], floor_z + 0.5 * res + 1e-6 * res)
        grid = Grid2D.from_octree(occupancy, z_min, floor_z + z_band[1])
        if grid.count(FREE) == 0:  # a surface model: cells with nothing in the band are free
            grid = grid.with_unknown_as(FREE)
        return cls(occupancy, grid, floor_z, start_xy, reference=reference,
                   reference_density=reference_density)

    @property
    def name(self) -> str:
        """The world folder's name; `ess world import-sdf` builds into DIR/world: then DIR's."""
        if self.folder is None:
            return "world"
        if self.folder.name == "world" and (self.folder.parent / "layout.csv").is_file():
            return self.folder.parent.name
        return self.folder.name

    @functools.cached_property
    def truth(self):
        """The ground-truth labels (truth.npz) the similarity scores compare against."""
        from ess.world.truth import load_truth

        if self.folder is None:
            raise InputError("a world built in memory has no truth.npz")
        return load_truth(self.folder / "truth.npz")

    # --- the reference cloud, loaded on first use --------------------------------------------
    def _load_reference(self) -> tuple[np.ndarray, np.ndarray]:
        if self._reference is None:
            if self._reference_path is None:
                raise InputError("this world has no reference cloud")
            points, ids, _ = map_ply(self._reference_path)  # read-only views of the file
            self._reference = (points, ids)
        return self._reference

    @functools.cached_property
    def _index(self) -> rindex.ReferenceIndex | None:
        """The world folder's reference_index.npz, when it belongs to its files."""
        if self.folder is None or self._reference_path is None:
            return None
        return rindex.load_reference_index(self.folder, self.resolution)

    def drop_reference_pages(self) -> None:
        """Unmaps the pages of reference.ply and of the points' voxel index that are resident
        (ess.memory.drop_mapped_pages): 1.7 GB at 1 point/cm² once the TLS scans have read
        them all, which only the next TLS scan reads again."""
        if self._reference is not None:
            drop_mapped_pages(self._reference[0])
        if "reference_voxels" in self.__dict__:
            drop_mapped_pages(self.__dict__["reference_voxels"])

    @property
    def has_reference(self) -> bool:
        return self._reference is not None or self._reference_path is not None

    @property
    def reference_points(self) -> np.ndarray:
        """(N,3) float32 surface samples of the truth (reference.ply)."""
        return self._load_reference()[0]

    @property
    def reference_ids(self) -> np.ndarray:
        """(N,) int32 object ids: >= 0 the row of objects.csv, < 0 a shell part."""
        return self._load_reference()[1]

    @property
    def reference_density(self) -> float:
        """Points per m² of the reference cloud: given, or estimated (on the shell if any)."""
        if self._density is None:
            index = self._index
            self._density = (index.density if index is not None else
                             rindex.reference_density(*self._load_reference()))
        return self._density

    @functools.cached_property
    def _voxels(self) -> tuple[np.ndarray, np.ndarray]:
        index = self._index
        if index is not None:
            return index["voxel_centres"], index["voxel_keys"]
        return rindex.sorted_voxels(self.occupancy)

    @property
    def voxel_centres(self) -> np.ndarray:
        """(V,3) centres of the occupied voxels, sorted by key (see voxel_index)."""
        return self._voxels[0]

    @property
    def _voxel_packed(self) -> np.ndarray:
        return self._voxels[1]

    def keys(self, points: np.ndarray) -> np.ndarray:
        """(N,3) int64 OctoMap keys of points (ess.keys.coord_to_key at this resolution)."""
        return coord_to_key(points, self.resolution)

    def voxel_index(self, points: np.ndarray) -> np.ndarray:
        """(N,) int32 index into voxel_centres of each point's voxel, -1 where it is not
        occupied."""
        return rindex.voxel_index(self._voxel_packed, points, self.resolution)

    @functools.cached_property
    def reference_voxels(self) -> np.ndarray:
        """(N,) int32 voxel index of each reference point (all occupied by construction)."""
        index = self._index
        if index is not None:
            return index["reference_voxels"]
        return self.voxel_index(self.reference_points)

    @functools.cached_property
    def surfels(self) -> tuple[np.ndarray, np.ndarray]:
        """(V,3) centroid and unit normal of the reference points in each voxel of
        voxel_centres (NaN where too few for a plane): where rays meet the surface."""
        index = self._index
        if index is not None:
            return index["centroid"], index["normal"]
        return fit_surfels(self.reference_points, self.reference_voxels, len(self.voxel_centres))

    @functools.cached_property
    def surfel_field(self):
        """The surfels laid on the dense grid, for rays to the surface (ess.sim.lidar)."""
        from ess import _core

        centroid, normal = self.surfels
        return _core._SurfelField(self.dense._raw, self.voxel_centres, centroid, normal)

    @functools.cached_property
    def voxel_object_ids(self) -> np.ndarray:
        """(V,) the object most of a voxel's reference points belong to (NO_OBJECT: none)."""
        index = self._index
        if index is not None:
            return index["voxel_object_ids"]
        return rindex.majority_object_ids(self.reference_voxels, self.reference_ids,
                                          len(self.voxel_centres))

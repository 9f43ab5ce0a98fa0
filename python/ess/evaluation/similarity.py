"""Similarity of a measured model to the ground-truth voxel grid (§3.6.1, Table 3.1).

Every non-interior voxel of the truth falls in one cell of Table 3.1:

                      truth occupied (Go)   truth free (Gf)
    measured occupied        Ho                  Mf
    measured free            Mo                  Hf
    unknown                  Uo                  Uf

Truth voxels outside the model's grid are unknown; model voxels outside the truth's grid have
no ground truth and count nowhere; interior voxels (label 2, never observable) count nowhere.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ess.errors import InputError
from ess.keys import centre, coord_to_key
from ess.maps import DenseGrid, OccupancyMap, as_points
from ess.pointcloud import finite_rows
from ess.world.truth import FREE, INTERIOR, OCCUPIED, Truth

FREE_WEIGHT = 0.01  # Eq. 3.7: free space is only assumed, and there is far more of it
_CHUNK = 1 << 21  # truth voxels per states() call in the "states" method (~50 MB of centres)


@dataclass(frozen=True)
class Comparison:
    """Table 3.1 counts (voxels) and the scores derived from them."""

    Go: int
    Gf: int
    Ho: int
    Hf: int
    Mo: int  # truth occupied, measured free
    Mf: int  # truth free, measured occupied
    Uo: int
    Uf: int

    @property
    def S(self) -> float:
        """Eq. 3.7; NaN for a truth without voxels."""
        den = self.Go + FREE_WEIGHT * self.Gf
        num = self.Ho + FREE_WEIGHT * self.Hf - self.Mf - self.Mo
        return num / den if den > 0 else math.nan

    @property
    def S_M(self) -> float:
        """Eq. 3.8, for models without free space; NaN for a truth without occupied voxels."""
        return (self.Ho - self.Mf) / self.Go if self.Go > 0 else math.nan

    def as_dict(self) -> dict:
        return {**asdict(self), "S": self.S, "S_M": self.S_M}


def _check_resolution(res: float, truth: Truth, what: str) -> None:
    if not math.isclose(res, truth.resolution, rel_tol=1e-9, abs_tol=1e-12):
        raise InputError(f"{what} resolution {res:g} m differs from the ground truth's "
                         f"{truth.resolution:g} m; compare at the same resolution")


def _totals(truth: Truth) -> tuple[int, int]:
    return (int(np.count_nonzero(truth.labels == OCCUPIED)),
            int(np.count_nonzero(truth.labels == FREE)))


def _from_cells(truth: Truth, ho: int, hf: int, mo: int, mf: int) -> Comparison:
    go, gf = _totals(truth)
    return Comparison(go, gf, ho, hf, mo, mf, go - ho - mo, gf - hf - mf)


def _count_codes(labels: np.ndarray, states: np.ndarray) -> tuple[int, int, int, int]:
    """(Ho, Hf, Mo, Mf) of label and state arrays of one shape."""
    # One int8 code per voxel (label * 3 + state + 1), then a count per code: a few passes
    # over bytes instead of eight boolean masks.
    code = labels * np.int8(3)
    code += states
    code += np.int8(1)
    n = {c: int(np.count_nonzero(code == c)) for c in (2, 4, 5, 1)}
    # OCCUPIED label (1) → codes 3..5; FREE label (0) → codes 0..2; state −1/0/1 → +0/+1/+2.
    return n[5], n[1], n[4], n[2]


def _compare_grid(model: OccupancyMap | DenseGrid, truth: Truth) -> Comparison:
    grid = (model if isinstance(model, DenseGrid)
            else DenseGrid.from_map(model, padding=0, clearance=False))
    gmin, gdims = grid.min_key.astype(np.int64), np.array(grid.dims, np.int64)
    tmin, tdims = truth.min_key.astype(np.int64), np.array(truth.labels.shape, np.int64)
    lo, hi = np.maximum(gmin, tmin), np.minimum(gmin + gdims, tmin + tdims)
    if np.any(hi <= lo):
        return _from_cells(truth, 0, 0, 0, 0)
    t0, t1, g0, g1 = lo - tmin, hi - tmin, lo - gmin, hi - gmin
    labels = truth.labels[t0[0]:t1[0], t0[1]:t1[1], t0[2]:t1[2]]
    # The snapshot is x-fastest in memory; one C-order copy keeps the passes below streaming.
    states = np.ascontiguousarray(grid.array()[g0[0]:g1[0], g0[1]:g1[1], g0[2]:g1[2]])
    return _from_cells(truth, *_count_codes(labels, states))


def _compare_states(model: OccupancyMap | DenseGrid, truth: Truth) -> Comparison:
    """The same counts by querying the OcTree at every non-interior truth centre."""
    flat = np.flatnonzero(truth.labels.ravel() != INTERIOR)
    labels = truth.labels.ravel()[flat]
    states = np.empty(len(flat), np.int8)
    for i in range(0, len(flat), _CHUNK):
        ijk = np.stack(np.unravel_index(flat[i:i + _CHUNK], truth.labels.shape), axis=1)
        states[i:i + _CHUNK] = model.states(centre(ijk + truth.min_key, truth.resolution))
    return _from_cells(truth, *_count_codes(labels, states))


def compare(model: OccupancyMap | DenseGrid, truth: Truth, method: str = "grid") -> Comparison:
    """Table 3.1 counts of an OctoMap model (or an up-to-date snapshot) against the truth.

    method "grid" (default) snapshots the model once and compares arrays over the common key
    box; "states" queries the map at every truth centre (about 2x slower on the sample hall,
    kept as a cross-check). Passing a DenseGrid the caller already keeps skips the snapshot,
    the dearest step.
    """
    _check_resolution(model.resolution, truth, "model")
    if method == "grid":
        return _compare_grid(model, truth)
    if method == "states":
        return _compare_states(model, truth)
    raise ValueError(f"method must be 'grid' or 'states', got {method!r}")


def compare_points(points, truth: Truth, resolution: float | None = None) -> Comparison:
    """A gathered point cloud as a model: the voxels holding points are occupied, none free.

    Non-finite points are dropped; points outside the truth's grid count nowhere. resolution
    (if given) is the cloud's intended voxel size and must equal the truth's.
    """
    if resolution is not None:
        _check_resolution(float(resolution), truth, "point cloud")
    pts = as_points(points)
    pts = pts[finite_rows(pts)]
    idx = coord_to_key(pts, truth.resolution) - truth.min_key
    shape = np.array(truth.labels.shape)
    idx = idx[np.all((idx >= 0) & (idx < shape), axis=1)]
    # A mask over the grid removes duplicate voxels in O(N), without sorting millions of points.
    hit = np.zeros(truth.labels.size, bool)
    hit[np.ravel_multi_index(idx.T, truth.labels.shape)] = True
    seen = truth.labels.ravel()[hit]
    ho = int(np.count_nonzero(seen == OCCUPIED))
    mf = int(np.count_nonzero(seen == FREE))
    return _from_cells(truth, ho, 0, 0, mf)

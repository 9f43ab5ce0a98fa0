"""OctoMap voxel keys: the one place where coordinates become keys and keys coordinates.

The contract is octomap::OcTreeBaseImpl's arithmetic at its full depth 16 (the only depth
used here), per axis, in float64:

    key    = floor(coord * (1.0 / res)) + 32768    coordToKey (resolution_factor = 1 / res)
    centre = (key - 32768 + 0.5) * res             keyToCoord
    corner = (key - 32768) * res                   the voxel's lower face

A key is valid in 0..65535 (coordToKeyChecked); `coord_to_key_checked` flags the rest and
non-finite coordinates. `pack_keys` folds a key triple into one int64 (x << 32 | y << 16 | z)
that sorts as the (x, y, z) rows do, for fast unique, union and search.

Why exactly this arithmetic and only here: the Python package and the C++ core (ess._core,
which calls OctoMap) must put every point into the same voxel. `coord / res` and
`coord * (1.0 / res)` differ in the last bit for many coordinates (0.3 / 0.1 = 2.999…96,
0.3 * 10.0 = 3.0), and a point lying on a voxel face, common since layouts and templates use
round numbers, then lands in the neighbour voxel: a reference point outside its occupied
voxel, a truth voxel compared with the wrong model voxel. Float32 points (OctoMap's point3d,
PLY files) are widened to float64 first, as OctoMap does. A place that deliberately differs
(the voxelizer's 1e-9 shift, ess.world.reference) says so where it does.
"""

from __future__ import annotations

import numpy as np

KEY_OFFSET = 32768  # octomap::OcTreeKey tree_max_val at depth 16: the key of coordinate 0
KEY_RANGE = 1 << 16  # valid keys are 0 .. KEY_RANGE - 1


def coord_to_key(coords, resolution: float) -> np.ndarray:
    """int64 keys of coordinates, elementwise (any shape); OctoMap's coordToKey.

    No range check: non-finite or out-of-range coordinates give meaningless keys (see
    coord_to_key_checked).
    """
    scaled = np.floor(np.asarray(coords, np.float64) * (1.0 / resolution)) + KEY_OFFSET
    return scaled.astype(np.int64)


def coord_to_key_checked(points, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """(keys (..., 3) int64, ok (...) bool) of points (..., 3); OctoMap's coordToKeyChecked.

    ok is False where a coordinate is not finite or its key falls outside 0..65535; those
    rows' keys are -1 (never a valid key).
    """
    scaled = np.floor(np.asarray(points, np.float64) * (1.0 / resolution)) + KEY_OFFSET
    if scaled.shape[-1:] != (3,):
        raise ValueError(f"points must have shape (..., 3), got {scaled.shape}")
    ok = ((scaled >= 0) & (scaled < KEY_RANGE)).all(axis=-1)  # NaN compares False
    return np.where(ok[..., None], scaled, -1).astype(np.int64), ok


def centre(keys, resolution: float) -> np.ndarray:
    """float64 centres of the voxels with these keys (elementwise); OctoMap's keyToCoord.

    OctoMap's point3d overload rounds this to float32 (what occupied_centers() returns).
    """
    return (np.asarray(keys, np.int64) - KEY_OFFSET + 0.5) * resolution


def corner(keys, resolution: float) -> np.ndarray:
    """float64 lower corners (lower faces, elementwise) of the voxels with these keys."""
    return (np.asarray(keys, np.int64) - KEY_OFFSET) * resolution


def pack_keys(keys) -> np.ndarray:
    """(..., 3) keys in 0..65535 -> (...) int64, sorting as the rows do. Keys are not checked."""
    k = np.asarray(keys, np.int64)
    return (k[..., 0] << 32) | (k[..., 1] << 16) | k[..., 2]


def pack_point_keys(points, resolution: float) -> np.ndarray:
    """(N,) int64 pack_keys(coord_to_key(points, resolution)) of (N,3) points, bit for bit,
    in one pass of the C++ core (keys.hpp's arithmetic): no (N,3) float64 and int64
    temporaries, which for the 10^7 points of a TLS scan cost more than the keys themselves.
    float32 and float64 points of any strides are read in place; others are widened first."""
    from ess import _core

    p = np.asarray(points)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {p.shape}")
    if p.dtype not in (np.float32, np.float64):
        p = p.astype(np.float64)
    return _core._pack_point_keys(p, float(resolution))


def unpack_keys(packed) -> np.ndarray:
    """(...) packed keys -> (..., 3) int64 keys; the inverse of pack_keys."""
    p = np.asarray(packed, np.int64)
    return np.stack([p >> 32, (p >> 16) & 0xFFFF, p & 0xFFFF], axis=-1)


def add_keys(known: np.ndarray, new) -> np.ndarray:
    """np.union1d(known, new) for `known` sorted and without repeats (a mission's gathered
    voxels, growing scan by scan): only the new keys are made unique, then both sorted runs
    are merged in linear time (a stable sort merges runs), where np.union1d would hash all
    of `known` again -- 0.24 s per TLS scan once a hall's millions of voxels are in."""
    fresh = np.unique(np.asarray(new, np.int64))
    merged = np.concatenate([np.asarray(known, np.int64), fresh])
    merged.sort(kind="stable")
    if len(merged) < 2:
        return merged
    keep = np.empty(len(merged), bool)
    keep[0] = True
    np.not_equal(merged[1:], merged[:-1], out=keep[1:])
    return merged[keep]

"""What the simulator derives from a world's reference cloud, computed once and kept beside it.

A TLS or LiDAR model needs, of reference.ply and model.bt: the occupied voxels sorted by key,
the voxel each reference point lies in, the surfel (centroid, normal) of each voxel, the
object most of a voxel's points belong to, and the reference density. At 1 point/cm² (the
thesis' density, ~8·10^7 points in the sample hall) these take a minute to compute, so
`ess world build` writes them to reference_index.npz (written by `write_reference_index`) and
GroundTruth loads them (`load_reference_index`), computing them as before when the file is
absent or does not belong to the world's files.

Belonging: the file records the size and a digest of reference.ply (its header and 4097 rows
spread evenly over the body, read through a memory map: milliseconds even for 1.3 GB) and of
model.bt (whole: a few MB). A world folder copied elsewhere keeps its index; a reference or
model replaced or rebuilt gives a stale index, which is reported (logging) and ignored. Not
caught: an edit of reference.ply that keeps its size and leaves the sampled rows alone.

The functions here are the one definition of each derived quantity; GroundTruth's lazily
computed properties call the same ones.
"""

from __future__ import annotations

import hashlib
import json
import logging
import struct
import zipfile
from pathlib import Path

import numpy as np

from ess.fileio import atomic_path
from ess.keys import coord_to_key, pack_keys, pack_point_keys
from ess.sim.clouds import NO_OBJECT
from ess.sim.density import DENSITY_K, estimate_density
from ess.sim.surfels import fit_surfels
from ess.world.reference import map_ply

log = logging.getLogger(__name__)
INDEX_NAME = "reference_index.npz"
FORMAT = 1  # bump when the arrays or their meaning change: older files are then recomputed
SAMPLED_ROWS = 4097  # rows of reference.ply in the digest (first and last included)
_CHUNK = 2_000_000  # points per key computation: bounds the float64 temporaries (~100 MB)
ARRAYS = ("voxel_centres", "voxel_keys", "reference_voxels", "centroid", "normal",
          "voxel_object_ids")


def sorted_voxels(occupancy) -> tuple[np.ndarray, np.ndarray]:
    """(V,3) centres of the occupied voxels and (V,) their packed keys, sorted by key."""
    centres = occupancy.occupied_centers()
    packed = pack_keys(coord_to_key(centres, occupancy.resolution))
    order = np.argsort(packed)
    return centres[order], packed[order]


def voxel_index(voxel_keys: np.ndarray, points: np.ndarray, resolution: float) -> np.ndarray:
    """(N,) int32 index into voxel_keys (sorted packed keys) of each point's voxel, -1 where
    it is none of them. In chunks, so a whole reference needs no big temporaries."""
    out = np.empty(len(points), np.int32)
    if len(voxel_keys) == 0:
        out.fill(-1)
        return out
    for a in range(0, len(points), _CHUNK):
        packed = pack_point_keys(points[a:a + _CHUNK], resolution)
        i = np.minimum(np.searchsorted(voxel_keys, packed), len(voxel_keys) - 1)
        out[a:a + _CHUNK] = np.where(voxel_keys[i] == packed, i, -1)
    return out


def majority_object_ids(voxels: np.ndarray, ids: np.ndarray, n_voxels: int) -> np.ndarray:
    """(V,) the object most of a voxel's reference points belong to (NO_OBJECT: none; a tie:
    the smaller id)."""
    ok = voxels >= 0
    pair = (voxels[ok].astype(np.int64) << 32) | (ids[ok].astype(np.int64) - NO_OBJECT)
    uniq, counts = np.unique(pair, return_counts=True)
    v, obj = uniq >> 32, (uniq & 0xFFFFFFFF) + NO_OBJECT
    order = np.lexsort((-counts, v))  # per voxel, the largest count first
    first = order[np.r_[True, v[order][1:] != v[order][:-1]]]
    out = np.full(n_voxels, NO_OBJECT, np.int32)
    out[v[first]] = obj[first]
    return out


def reference_density(points: np.ndarray, ids: np.ndarray) -> float:
    """Points per m² of the reference cloud, estimated on the shell (ids < 0) when it has
    enough points (big planar faces: the estimate's best case), else on all of them."""
    shell = ids < 0
    sample = points[shell] if shell.sum() >= 100 * DENSITY_K else points
    return estimate_density(sample, np.random.default_rng(0))


def fingerprint(folder: Path) -> dict:
    """Sizes and digests of the world's reference.ply and model.bt (see the module doc)."""
    ref, model = folder / "reference.ply", folder / "model.bt"
    points, _, offset = map_ply(ref)
    h = hashlib.blake2b(digest_size=16)
    with open(ref, "rb") as f:
        h.update(f.read(offset))
    if len(points):  # whole rows (x, y, z, object_id) of the memory map
        rows = points.base.reshape(len(points), points.strides[0])
        h.update(rows[np.unique(np.linspace(0, len(points) - 1, SAMPLED_ROWS).astype(np.int64))]
                 .tobytes())
    return {"format": FORMAT, "reference_bytes": ref.stat().st_size,
            "reference_digest": h.hexdigest(), "model_bytes": model.stat().st_size,
            "model_digest": hashlib.blake2b(model.read_bytes(), digest_size=16).hexdigest()}


def compute_reference_index(occupancy, points: np.ndarray, ids: np.ndarray) -> dict:
    """Every array of the index (ARRAYS) and the density, from the model and the reference."""
    centres, keys = sorted_voxels(occupancy)
    voxels = voxel_index(keys, points, occupancy.resolution)
    centroid, normal = fit_surfels(points, voxels, len(centres))
    return {"voxel_centres": centres, "voxel_keys": keys, "reference_voxels": voxels,
            "centroid": centroid, "normal": normal,
            "voxel_object_ids": majority_object_ids(voxels, ids, len(centres)),
            "density": reference_density(points, ids)}


def write_reference_index(folder: str | Path) -> Path:
    """Computes the index of a world folder (reference.ply, model.bt) and writes it there
    atomically (uncompressed: loading it is a read, not a decompression). Returns its path."""
    from ess.maps import OccupancyMap

    folder = Path(folder)
    occupancy = OccupancyMap.read(folder / "model.bt")
    points, ids, _ = map_ply(folder / "reference.ply")
    data = compute_reference_index(occupancy, points, ids)
    source = json.dumps(fingerprint(folder), sort_keys=True)
    path = folder / INDEX_NAME
    with atomic_path(path) as tmp, open(tmp, "wb") as f:  # a file object: no ".npz" appended
        np.savez(f, source=np.array(source), resolution=np.float64(occupancy.resolution),
                 density=np.float64(data.pop("density")), **data)
    return path


class ReferenceIndex:
    """A loaded reference_index.npz. Its arrays are memory-mapped, read-only, where the file
    holds them uncompressed (as write_reference_index writes them): the 4 B per reference
    point of reference_voxels are then pages of the page cache, read when touched, not an
    anonymous copy (0.3 GB at 8·10^7 points); otherwise they are read on first use."""

    def __init__(self, path: Path, npz, density: float):
        self.path, self._npz, self.density = path, npz, density

    def __getitem__(self, name: str) -> np.ndarray:
        info = self._npz.zip.getinfo(f"{name}.npy")
        if info.compress_type != zipfile.ZIP_STORED or info.file_size < 4096:
            return self._npz[name]
        with open(self.path, "rb") as f:  # the member's .npy lies in the zip as it is
            f.seek(info.header_offset)
            local = f.read(30)  # the local file header: its name and extra field follow
            name_len, extra_len = struct.unpack("<HH", local[26:30])
            f.seek(info.header_offset + 30 + name_len + extra_len)
            version = np.lib.format.read_magic(f)
            read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0) else
                           np.lib.format.read_array_header_2_0)
            shape, fortran, dtype = read_header(f)
            offset = f.tell()
        if dtype.hasobject or not shape or 0 in shape:
            return self._npz[name]
        return np.memmap(self.path, dtype, "r", offset, shape, order="F" if fortran else "C")


def load_reference_index(folder: str | Path, resolution: float) -> ReferenceIndex | None:
    """The folder's index when it is there and belongs to its reference.ply and model.bt;
    None (and a logged warning when a file is there but stale or unreadable) otherwise."""
    folder = Path(folder)
    path = folder / INDEX_NAME
    if not path.is_file():
        return None
    try:
        npz = np.load(path, allow_pickle=False)
        source = json.loads(str(npz["source"]))
        missing = [n for n in (*ARRAYS, "density", "resolution") if n not in npz.files]
    except (OSError, ValueError, KeyError) as e:
        log.warning("%s is unreadable (%s): the reference index is computed instead", path, e)
        return None
    why = None
    if missing:
        why = f"it lacks {', '.join(missing)}"
    elif source.get("format") != FORMAT:
        why = f"format {source.get('format')}, this version reads {FORMAT}"
    elif float(npz["resolution"]) != resolution:
        why = f"resolution {float(npz['resolution'])} m, the model's is {resolution} m"
    elif source != fingerprint(folder):
        why = "reference.ply or model.bt changed since it was written"
    if why is not None:
        log.warning("%s is stale (%s): the reference index is computed instead; "
                    "`ess world index %s` writes a new one", path, why, folder)
        npz.close()
        return None
    return ReferenceIndex(path, npz, float(npz["density"]))

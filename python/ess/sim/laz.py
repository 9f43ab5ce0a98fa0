"""ESS clouds as LAZ (LAS 1.4, point format 6, compressed by lazrs): what a mission folder
keeps of its gathered points (tls.laz, lidar.laz, gathered.laz) so that a thesis-density
mission fits a disk and opens in CloudCompare, PDAL or any LAS tool.

Each point keeps what ESS's PLY rows hold:
- x, y, z as int32 counts of SCALE_M (0.1 mm): each coordinate becomes the centre of the
  0.1 mm cell it lies in (see `quantise`), so it moves by at most 0.05 mm (the TLS's noise is
  4 mm) and never crosses a voxel face of any resolution that is a multiple of 0.1 mm: a
  point keeps its OctoMap key (ess.keys), also a point lying exactly on a face, which the
  reference cloud has many of. Valid for coordinates within ±1 km of the origin (float32's
  ulp stays far below the 0.05 mm margin there; halls are < 200 m);
- an extra int32 dimension `object_id` (row of objects.csv, < 0 shell, NO_OBJECT none);
- with scans, an extra int32 dimension `scan` (the 0-based TLS scan index, exact) and the
  same index + 1 as LAS point_source_id (what PDAL filters and LAS viewers show by default;
  0 there means "not set", so index 0 is stored as 1). CloudCompare shows both extra
  dimensions as scalar fields.
Reading goes chunk by chunk (CHUNK points), so the memory stays bounded whatever the cloud's
size; a mission writes its clouds scan by scan through ess.sim.laz_append. The LAS header's
creation date is the day of writing (the LAS standard's field), so two LAZ files of the same
points differ in those 4 header bytes across days.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import laspy
import lazrs
import numpy as np

from ess.errors import InputError

SCALE_M = 1e-4  # 0.1 mm: 40 times finer than the TLS's noise; int32 counts of it span
#   ±214 km around the offset (any hall)
_PER_M = 10_000.0  # 1 / SCALE_M, exact: counts are floor(coord * _PER_M), as keys multiply
CHUNK = 1 << 20  # points per chunk: ~40 MB of temporaries at most
POINT_FORMAT = 6  # LAS 1.4's base format: layered LAZ (each field compressed apart, so the
#   constant fields cost nothing and a reader may skip fields), point_source_id, extra bytes
OBJECT_DIM, SCAN_DIM = "object_id", "scan"
_INT32 = np.iinfo(np.int32)
ERRORS = (laspy.errors.LaspyException, lazrs.LazrsError, ValueError, EOFError, OSError)


def new_header(offset: np.ndarray, scans: bool, comment: str) -> laspy.LasHeader:
    header = laspy.LasHeader(version="1.4", point_format=POINT_FORMAT)
    dims = [laspy.ExtraBytesParams(OBJECT_DIM, np.int32, "objects.csv row, <0 shell")]
    if scans:
        dims.append(laspy.ExtraBytesParams(SCAN_DIM, np.int32, "0-based TLS scan index"))
    header.add_extra_dims(dims)
    for extra in header.vlrs.get("ExtraBytesVlr")[0].extra_bytes_structs:
        # No min/max statistics: laspy 2.7 takes them from each write's first point only,
        # so they were wrong, and they made the bytes depend on how the points were batched.
        extra.options &= ~(extra.MIN_BIT_MASK | extra.MAX_BIT_MASK)
    header.scales = np.full(3, SCALE_M)
    header.offsets = offset
    header.system_identifier = "ESS"
    header.generating_software = "ESS Exploration by Static Scans"
    header.vlrs.append(laspy.VLR("ESS", 1, comment[:32], comment.encode("utf-8")))
    return header


def offset_for(metres: np.ndarray) -> np.ndarray:
    """The LAS offset of a cloud whose counts start at the whole metres `metres`: half a
    count above them, so count k stands for the centre of the cell [k, k + 1) · SCALE_M."""
    return np.asarray(metres, np.float64) + SCALE_M / 2


def quantise(xyz: np.ndarray, metres: np.ndarray) -> np.ndarray:
    """(N, 3) coordinates as LAS int32 counts: the 0.1 mm cell each lies in, counted from the
    whole metres `metres` (the LAS offset is offset_for(metres)). floor, as OctoMap's
    coordToKey, of coord · 10^4: for a float32 coordinate that product is exact in float64
    (24 + 14 bits), so cell faces and voxel faces (multiples of 0.1 mm) agree bit for bit,
    also for a point an ulp beside a face at 0."""
    counts = np.multiply(xyz, _PER_M, dtype=np.float64)  # in float64, in place from here
    np.floor(counts, out=counts)
    counts -= np.rint(np.asarray(metres, np.float64) * _PER_M)
    if len(counts) and (counts.min() < _INT32.min or counts.max() > _INT32.max):
        raise ValueError(f"points farther than {_INT32.max * SCALE_M:.0f} m from the LAZ "
                         f"offset {metres.tolist()}")
    return counts.astype(np.int32)


def first_metres(rows: np.ndarray) -> np.ndarray:
    """The whole metres a new file's counts start at: the first rows' minimum, floored."""
    xyz = np.stack([rows["x"], rows["y"], rows["z"]], 1)
    return np.floor(np.min(xyz, axis=0)).astype(np.float64) if len(rows) else np.zeros(3)


def metres_of(offsets: np.ndarray) -> np.ndarray:
    """The whole metres of a header's offset (the inverse of offset_for)."""
    return np.rint(np.asarray(offsets, np.float64) - SCALE_M / 2)


def point_record(header: laspy.LasHeader, rows: np.ndarray,
                 metres: np.ndarray) -> laspy.PackedPointRecord:
    """The structured rows (fields x, y, z, object_id[, scan]) as the header's raw LAS
    records, built in one numpy array of the point format (laspy's per-field setters copy
    and check each field: 3 of the 3.5 s per 7 M points went there)."""
    fmt = header.point_format
    raw = np.zeros(len(rows), fmt.dtype())
    xyz = np.stack([rows["x"], rows["y"], rows["z"]], 1)
    counts = quantise(xyz, metres)
    raw["X"], raw["Y"], raw["Z"] = counts[:, 0], counts[:, 1], counts[:, 2]
    raw[OBJECT_DIM] = rows["object_id"]
    if SCAN_DIM in fmt.extra_dimension_names:
        raw[SCAN_DIM] = rows["scan"]
        raw["point_source_id"] = np.clip(rows["scan"].astype(np.int64) + 1, 0, 65535)
    return laspy.PackedPointRecord(raw, fmt)


def iter_laz(path: str | os.PathLike) -> Iterator[tuple[np.ndarray, np.ndarray | None,
                                                      np.ndarray | None]]:
    """(xyz (m,3) float64, object_id (m,) int32 or None, scan (m,) int32 or None) per chunk
    of a LAZ/LAS file; InputError naming the file when it is unreadable."""
    path = Path(path)
    try:
        with laspy.open(path, laz_backend=laspy.LazBackend.LazrsParallel) as las:
            names = set(las.header.point_format.extra_dimension_names)
            done = 0
            for chunk in las.chunk_iterator(CHUNK):
                xyz = np.stack([chunk.x, chunk.y, chunk.z], axis=1)
                ids = np.asarray(chunk[OBJECT_DIM], np.int32) if OBJECT_DIM in names else None
                scan = np.asarray(chunk[SCAN_DIM], np.int32) if SCAN_DIM in names else None
                done += len(xyz)
                yield xyz, ids, scan
            if done != las.header.point_count:
                raise InputError(f"holds {done} of the {las.header.point_count} points its "
                                 "header announces (truncated?)", path=path)
    except ERRORS as ex:
        raise InputError(f"corrupt or truncated LAZ file ({str(ex).strip() or type(ex).__name__})",
                         path=path) from None


def point_count(path: str | os.PathLike) -> int:
    """The points a LAS/LAZ file's header announces."""
    try:
        with laspy.open(path) as las:
            return int(las.header.point_count)
    except ERRORS as ex:
        raise InputError(f"corrupt LAZ file ({ex})", path=path) from None


def read_laz(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(points (N,3) float32, object ids (N,) int32, scan (N,) int32 or None) of an ESS
    LAZ cloud, read into preallocated arrays (peak: the result plus one chunk). A LAS file
    without an object_id dimension gets NO_OBJECT ids."""
    from ess.sim.clouds import NO_OBJECT

    n = point_count(path)
    points = np.empty((n, 3), np.float32)
    ids = np.full(n, NO_OBJECT, np.int32)
    scan = None
    at = 0
    for xyz, cid, cscan in iter_laz(path):
        m = len(xyz)
        points[at:at + m] = xyz
        if cid is not None:
            ids[at:at + m] = cid
        if cscan is not None:
            if scan is None:
                scan = np.empty(n, np.int32)
            scan[at:at + m] = cscan
        at += m
    return points, ids, scan

"""Reads the registered point clouds a surveyor brings (E57, LAS/LAZ, PCD, PLY) into one array.

`read_cloud` is the only entry point: it picks the reader by the file's suffix and returns a
`GatheredCloud` in the file's common (world) frame. A scanner's own software (Leica BLK360 /
Cyclone, FARO Scene, Trimble RealWorks) exports E57 with one pose per scan; LAS/LAZ and PLY
from CloudCompare or PDAL; PCD from PCL/ROS tools; PLY also from ESS itself (tls.ply).

Clouds of 50-300 M points are read chunk by chunk (per E57 scan and CHUNK records, laspy's
chunk_iterator, PLY memory-mapped) straight into one preallocated float64 array, so the peak
memory is the output plus one chunk. `max_points` thins while reading, before the output
is allocated, so a 300 M point file can be looked at on a laptop.

Every library error is turned into `InputError` naming the file: the command line then gives
one clean message and exit status 2.
"""

from __future__ import annotations

import logging
import os
import struct
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import laspy
import lazrs
import numpy as np
import plyfile
import pydantic
import pye57
import pypcd4
from pye57 import libe57
from scipy.spatial.transform import Rotation

from ess.errors import InputError

log = logging.getLogger(__name__)

CHUNK = 1 << 20  # records per read: ~25 MB of float64 x,y,z beside the output, few calls
THINNING_SEED = 10  # fixed: the same file and max_points give the same thinned cloud
SUFFIXES = (".e57", ".las", ".laz", ".pcd", ".ply")
SCAN_NAMES = ("scan", "scan_index")  # per-point scan properties of PLY/PCD (ESS writes "scan")
OBJECT_NAME = "object_id"  # ESS's per-point object id (row of objects.csv, < 0 shell)


@dataclass
class GatheredCloud:
    """A point cloud in the world frame, with the per-point attributes the file carries."""

    points: np.ndarray  # (N,3) float64, world frame (the file's common frame), all finite
    scan: np.ndarray | None  # (N,) int32 0-based scan index, None if the file has none
    object_id: np.ndarray | None  # (N,) int32 (ESS clouds), None if the file has none
    source: Path

    def __len__(self) -> int:
        return len(self.points)


def read_cloud(path: str | os.PathLike, max_points: int | None = None) -> GatheredCloud:
    """Reads a registered cloud (.e57, .las, .laz, .pcd, .ply; suffix case-insensitive).

    E57: every scan, each moved by its own pose (quaternion + translation) into the file's
    frame; scan = the scan's 0-based position in data3D; points flagged in
    cartesianInvalidState / sphericalInvalidState dropped; spherical-only scans converted.
    LAS/LAZ: scaled coordinates; scan = 0-based rank of point_source_id among the ids in the
    file (ids 1,2,5 -> 0,1,2) when any id is nonzero, else None.
    PCD (ascii, binary, binary_compressed) and PLY (ascii/binary, any element with x,y,z):
    optional per-point `scan`/`scan_index` and `object_id` properties are kept as given.
    Points with a non-finite coordinate are dropped and counted in a warning.

    max_points: if the file holds more records, exactly max_points of them are drawn
    uniformly without replacement (seeded with THINNING_SEED, so reproducible) while
    reading; invalid or non-finite ones among them are then dropped, so the result may hold
    fewer. None reads everything.

    Raises InputError naming the file for a missing file, an unknown suffix, a corrupt or
    truncated file, missing x/y/z and a cloud without a single valid point.
    """
    path = Path(path)
    if max_points is not None and max_points < 1:
        raise ValueError(f"max_points must be >= 1, got {max_points}")
    suffix = path.suffix.lower()
    readers: dict[str, Callable[[Path, int | None], GatheredCloud]] = {
        ".e57": _read_e57, ".las": _read_las, ".laz": _read_las, ".pcd": _read_pcd,
        ".ply": _read_ply}
    if suffix not in readers:
        raise InputError(f"unknown point-cloud format {suffix or '(no suffix)'!r}; expected one "
                         f"of {', '.join(SUFFIXES)}", path=path)
    if not path.is_file():
        raise InputError("no such file" if not path.exists() else "not a file", path=path)
    cloud = readers[suffix](path, max_points)
    log.info("%s: %d points", path, len(cloud))
    return cloud


class _Thinning:
    """An exact uniform sample of `want` of `total` records, drawn chunk by chunk.

    Each chunk gets a hypergeometric share of what is still wanted (the law of how many of a
    uniform sample fall into it), then that many of its rows at random: the union is a
    uniform sample without replacement, and no array of `total` indices is ever built.
    """

    def __init__(self, total: int, max_points: int | None):
        self.left = total
        self.want = total if max_points is None else min(total, max_points)
        self.everything = self.want == total
        self._rng = np.random.default_rng(THINNING_SEED)

    def pick(self, n: int) -> np.ndarray | None:
        """Sorted rows to keep of the next n records; None keeps them all."""
        if self.everything:
            return None
        n = min(n, self.left)  # a file with more records than announced is caught by _Gather
        k = (self.want if n >= self.left
             else int(self._rng.hypergeometric(n, self.left - n, self.want)) if self.want else 0)
        self.left -= n
        self.want -= k
        return np.sort(self._rng.choice(n, k, replace=False))


class _Gather:
    """Fills one preallocated output chunk by chunk, dropping non-finite rows in place."""

    def __init__(self, path: Path, capacity: int, scan: bool, object_id: bool,
                 scan_dtype: type = np.int32):
        self.path = path
        self.points = np.empty((capacity, 3), np.float64)
        self.scan = np.empty(capacity, scan_dtype) if scan else None
        self.object_id = np.empty(capacity, np.int32) if object_id else None
        self.n = 0
        self.nonfinite = 0

    def add(self, xyz: Sequence[np.ndarray], keep: np.ndarray | None = None,
            scan: np.ndarray | int | None = None, object_id: np.ndarray | None = None,
            transform: Callable[[np.ndarray], None] | None = None,
            finite: bool = False) -> None:
        """Appends the rows `keep` (indices or mask; None = all) of one chunk.

        transform(block) moves the (m,3) float64 block into the world frame in place;
        finite=True skips the check for non-finite rows (integer coordinates: LAS).
        """
        if keep is not None:
            xyz = [c[keep] for c in xyz]
            scan = scan[keep] if isinstance(scan, np.ndarray) else scan
            object_id = object_id[keep] if object_id is not None else None
        m = len(xyz[0])
        if self.n + m > len(self.points):
            raise InputError(f"holds more points than its header announces "
                             f"({len(self.points)})", path=self.path)
        block = self.points[self.n:self.n + m]
        for axis in range(3):
            block[:, axis] = xyz[axis]
        if transform is not None:
            transform(block)
        ok = None if finite else np.isfinite(block).all(axis=1)
        kept = m if ok is None else int(ok.sum())
        if kept < m:  # rare: compact the block instead of masking every chunk
            self.nonfinite += m - kept
            block[:kept] = block[ok]
            scan = scan[ok] if isinstance(scan, np.ndarray) else scan
            object_id = object_id[ok] if object_id is not None else None
        if self.scan is not None:
            self.scan[self.n:self.n + kept] = scan
        if self.object_id is not None:
            self.object_id[self.n:self.n + kept] = object_id
        self.n += kept

    def finish(self) -> GatheredCloud:
        """Trims the output to the rows written (in place, no copy of the points)."""
        if self.nonfinite:
            log.warning("%s: dropped %d points with a non-finite coordinate", self.path,
                        self.nonfinite)
        if self.n == 0:
            raise InputError("holds no valid points", path=self.path)
        if self.n < len(self.points):  # invalid/non-finite rows were dropped
            self.points.resize((self.n, 3), refcheck=False)  # no views of it are alive
            for a in (self.scan, self.object_id):
                if a is not None:
                    a.resize(self.n, refcheck=False)
        return GatheredCloud(self.points, self.scan, self.object_id, self.path)


def _unreadable(kind: str, path: Path, ex: BaseException) -> InputError:
    """The library's complaint in one line (libE57 appends a debug dump), naming the file."""
    text = str(ex).strip()
    said = (text.splitlines()[0] if text else type(ex).__name__).strip()
    return InputError(f"corrupt or truncated {kind} file ({said})", path=path)


# ---------------------------------------------------------------------------------------- E57

_CARTESIAN = ("cartesianX", "cartesianY", "cartesianZ")
_SPHERICAL = ("sphericalRange", "sphericalAzimuth", "sphericalElevation")


def _read_e57(path: Path, max_points: int | None) -> GatheredCloud:
    try:
        with pye57.E57(str(path)) as e57:
            headers = [e57.get_header(i) for i in range(e57.scan_count)]
            total = sum(h.point_count for h in headers)
            thin = _Thinning(total, max_points)
            gather = _Gather(path, thin.want, scan=True, object_id=False)
            for index, header in enumerate(headers):
                _read_e57_scan(e57, header, index, path, thin, gather)
    except libe57.E57Exception as ex:
        raise _unreadable("E57", path, ex) from None
    return gather.finish()


def _e57_pose(header: pye57.ScanHeader, index: int,
              path: Path) -> Callable[[np.ndarray], None] | None:
    """The scan's pose as an in-place transform of a block, None if it has none (identity)."""
    node = header.node
    if not node.isDefined("pose"):
        return None
    pose = node["pose"]

    def value(group: str, key: str, default: float) -> float:
        # by name, not by child order: the standard does not fix the order of w,x,y,z
        return (float(pose[group][key].value()) if pose.isDefined(f"{group}/{key}")
                else default)

    w, x, y, z = (value("rotation", k, d) for k, d in (("w", 1.0), ("x", 0.0), ("y", 0.0),
                                                       ("z", 0.0)))
    try:  # scipy wants scalar-last and normalises
        rot = Rotation.from_quat([x, y, z, w]).as_matrix()
    except ValueError:
        raise InputError(f"scan {index} has a zero rotation quaternion", path=path) from None
    t = np.array([value("translation", k, 0.0) for k in "xyz"])

    def transform(block: np.ndarray) -> None:
        # local -> file frame, p' = R p + t, column by column: a (m,3) @ (3,3) matmul goes
        # through BLAS threads and was ten times slower on a busy machine
        x, y, z = (block[:, i].copy() for i in range(3))
        for i in range(3):
            block[:, i] = rot[i, 0] * x + rot[i, 1] * y + rot[i, 2] * z + t[i]

    return transform


def _read_e57_scan(e57: pye57.E57, header: pye57.ScanHeader, index: int, path: Path,
                   thin: _Thinning, gather: _Gather) -> None:
    fields = set(header.point_fields)
    if fields.issuperset(_CARTESIAN):
        coords, state = _CARTESIAN, "cartesianInvalidState"
    elif fields.issuperset(_SPHERICAL):
        coords, state = _SPHERICAL, "sphericalInvalidState"
    else:
        raise InputError(f"scan {index} has neither {'/'.join(_CARTESIAN)} nor "
                         f"{'/'.join(_SPHERICAL)} (it has {', '.join(sorted(fields))})",
                         path=path)
    names = list(coords) + ([state] if state in fields else [])
    count = header.point_count
    if count == 0:
        return
    transform = _e57_pose(header, index, path)
    data, buffers = e57.make_buffers(names, min(CHUNK, count))
    reader = header.points.reader(buffers)
    done = 0
    try:
        while (k := reader.read()) > 0:
            keep = thin.pick(k)
            if state in data:  # 0 valid; 1 direction only, 2 no return: no position to use
                valid = data[state][:k] == 0
                keep = valid if keep is None else keep[valid[keep]]
            cols = [data[c][:k] for c in coords]
            if coords is _SPHERICAL:  # the E57 standard's convention, angles in radians
                cols = [cols[i][keep] for i in range(3)] if keep is not None else cols
                keep = None
                r, az, el = cols
                r_cos = r * np.cos(el)
                cols = [r_cos * np.cos(az), r_cos * np.sin(az), r * np.sin(el)]
            gather.add(cols, keep, scan=index, transform=transform)
            done += k
    finally:
        reader.close()
    if done != count:
        raise InputError(f"scan {index} holds {done} of the {count} points its header "
                         "announces (truncated?)", path=path)


# ------------------------------------------------------------------------------------ LAS/LAZ

_LAS_ERRORS = (laspy.errors.LaspyException, lazrs.LazrsError, ValueError, EOFError, OSError,
               struct.error)


def _read_las(path: Path, max_points: int | None) -> GatheredCloud:
    try:
        with laspy.open(path) as las:  # LAZ through lazrs (in parallel when it can)
            header = las.header
            total = header.point_count
            if not header.are_points_compressed:  # a clearer message than numpy's
                room = ((path.stat().st_size - header.offset_to_point_data)
                        // header.point_format.size)
                if room < total:
                    raise InputError(f"holds {max(room, 0)} of the {total} points its header "
                                     "announces (truncated?)", path=path)
            scale, offset = np.asarray(header.scales), np.asarray(header.offsets)
            thin = _Thinning(total, max_points)
            # point_source_id is 16 bit: keep it raw, rank it once all is read
            gather = _Gather(path, thin.want, scan=True, object_id=False, scan_dtype=np.uint16)

            def transform(block: np.ndarray) -> None:
                block *= scale
                block += offset

            done = 0
            for chunk in las.chunk_iterator(CHUNK):
                rec = chunk.array
                keep = thin.pick(len(rec))
                gather.add([rec["X"], rec["Y"], rec["Z"]], keep, scan=rec["point_source_id"],
                           transform=transform, finite=True)
                done += len(rec)
    except _LAS_ERRORS as ex:
        raise _unreadable("LAS/LAZ", path, ex) from None
    if done != total:
        raise InputError(f"holds {done} of the {total} points its header announces "
                         "(truncated?)", path=path)
    cloud = gather.finish()
    cloud.scan = _rank_source_ids(cloud.scan)
    return cloud


def _rank_source_ids(ids: np.ndarray) -> np.ndarray | None:
    """0-based rank of each point_source_id among those present; None if all are 0 (unset)."""
    present = np.zeros(1 << 16, bool)
    present[ids] = True
    if not present[1:].any():
        return None
    rank = (np.cumsum(present) - 1).astype(np.int32)
    return rank[ids]


# ---------------------------------------------------------------------------------------- PCD

_PCD_ERRORS = (pydantic.ValidationError, ValueError, RuntimeError, struct.error, OSError,
               KeyError, TypeError)


def _read_pcd(path: Path, max_points: int | None) -> GatheredCloud:
    # pypcd4 reads the whole body at once (PCD files from PCL/ROS stay small enough)
    try:
        pcd = pypcd4.PointCloud.from_path(path)
    except _PCD_ERRORS as ex:
        raise _unreadable("PCD", path, ex) from None
    body, meta = pcd.pc_data, pcd.metadata
    if len(body) != meta.points:
        raise InputError(f"holds {len(body)} of the {meta.points} points its header "
                         "announces (truncated?)", path=path)
    if tuple(meta.viewpoint) != (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0):
        log.warning("%s: VIEWPOINT %s is not applied; the points are taken as already in the "
                    "world frame", path, " ".join(map(str, meta.viewpoint)))
    return _gather_table(path, body, body.dtype.names, max_points)


# ---------------------------------------------------------------------------------------- PLY

_PLY_ERRORS = (plyfile.PlyParseError, ValueError, OSError, struct.error, KeyError, IndexError)


def _read_ply(path: Path, max_points: int | None) -> GatheredCloud:
    try:  # binary bodies are memory-mapped: pages are read as the chunks touch them
        ply = plyfile.PlyData.read(str(path))
        elements = list(ply.elements)
        element = next((e for e in elements if e.name == "vertex" and _has_xyz(e)),
                       next((e for e in elements if _has_xyz(e)), None))
        if element is None:
            found = "; ".join(f"{e.name}({', '.join(p.name for p in e.properties)})"
                              for e in elements) or "no elements"
            raise InputError(f"no element with scalar properties x, y, z (found {found})",
                             path=path)
        return _gather_table(path, element.data, [p.name for p in element.properties],
                             max_points)
    except _PLY_ERRORS as ex:
        raise _unreadable("PLY", path, ex) from None


def _has_xyz(element: plyfile.PlyElement) -> bool:
    scalar = {p.name for p in element.properties if not isinstance(p, plyfile.PlyListProperty)}
    return scalar.issuperset("xyz")


def _gather_table(path: Path, body: np.ndarray, names: Iterable[str],
                  max_points: int | None) -> GatheredCloud:
    """x,y,z and the optional scan/object_id columns of a structured array, in chunks."""
    names = list(names)
    missing = [c for c in "xyz" if c not in names]
    if missing:
        raise InputError(f"no {', '.join(missing)} field (it has {', '.join(names)})",
                         path=path)
    scan_name = next((n for n in SCAN_NAMES if n in names), None)
    object_name = OBJECT_NAME if OBJECT_NAME in names else None
    for name in (scan_name, object_name):
        if name is not None and not np.issubdtype(body.dtype[name], np.integer):
            raise InputError(f"field '{name}' must be an integer (it is {body.dtype[name]})",
                             path=path)
    thin = _Thinning(len(body), max_points)
    gather = _Gather(path, thin.want, scan=scan_name is not None,
                     object_id=object_name is not None)
    for start in range(0, len(body), CHUNK):
        rows = body[start:start + CHUNK]
        gather.add([rows["x"], rows["y"], rows["z"]], thin.pick(len(rows)),
                   scan=rows[scan_name] if scan_name else None,
                   object_id=rows[object_name] if object_name else None)
    return gather.finish()

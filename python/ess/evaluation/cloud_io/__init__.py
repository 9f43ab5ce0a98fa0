"""Reads the registered point clouds a surveyor brings (E57, LAS/LAZ, PCD, PLY) into one array.

`read_cloud` is the only entry point: it picks the reader by the file's suffix and returns a
`GatheredCloud` in the file's common (world) frame. A scanner's own software (Leica BLK360 /
Cyclone, FARO Scene, Trimble RealWorks) exports E57 with one pose per scan; LAS/LAZ and PLY
from CloudCompare or PDAL; PCD from PCL/ROS tools; LAZ and PLY also from ESS itself (tls.laz,
tls.ply).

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
from collections.abc import Callable
from pathlib import Path

from ess.errors import InputError
from ess.evaluation.cloud_io.common import OBJECT_NAME, SCAN_NAMES, GatheredCloud
from ess.evaluation.cloud_io.e57 import read_e57
from ess.evaluation.cloud_io.las import read_las
from ess.evaluation.cloud_io.pcd import read_pcd
from ess.evaluation.cloud_io.ply import read_ply

__all__ = ["OBJECT_NAME", "SCAN_NAMES", "SUFFIXES", "GatheredCloud", "read_cloud"]

log = logging.getLogger(__name__)

SUFFIXES = (".e57", ".las", ".laz", ".pcd", ".ply")


def read_cloud(path: str | os.PathLike, max_points: int | None = None) -> GatheredCloud:
    """Reads a registered cloud (.e57, .las, .laz, .pcd, .ply; suffix case-insensitive).

    E57: every scan, each moved by its own pose (quaternion + translation) into the file's
    frame; scan = the scan's 0-based position in data3D; points flagged in
    cartesianInvalidState / sphericalInvalidState dropped; spherical-only scans converted.
    LAS/LAZ: scaled coordinates; scan = an integer extra dimension `scan` / `scan_index` as
    given (ESS's tls.laz), else the 0-based rank of point_source_id among the ids in the
    file (ids 1,2,5 -> 0,1,2) when any id is nonzero, else None; object_id = an integer
    extra dimension `object_id` when present.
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
        ".e57": read_e57, ".las": read_las, ".laz": read_las, ".pcd": read_pcd,
        ".ply": read_ply}
    if suffix not in readers:
        raise InputError(f"unknown point-cloud format {suffix or '(no suffix)'!r}; expected one "
                         f"of {', '.join(SUFFIXES)}", path=path)
    if not path.is_file():
        raise InputError("no such file" if not path.exists() else "not a file", path=path)
    cloud = readers[suffix](path, max_points)
    log.info("%s: %d points", path, len(cloud))
    return cloud

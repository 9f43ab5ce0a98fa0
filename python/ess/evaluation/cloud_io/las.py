"""LAS / LAZ (CloudCompare, PDAL, ESS's own tls.laz) through laspy and lazrs: scaled
coordinates; the scan from an extra dimension `scan` (or `scan_index`) when the file has one
(ESS writes it), else from each point's point_source_id; the object id from an extra
dimension `object_id` when present."""

from __future__ import annotations

import struct
from pathlib import Path

import laspy
import lazrs
import numpy as np

from ess.errors import InputError
from ess.evaluation.cloud_io import common
from ess.evaluation.cloud_io.common import Gather, GatheredCloud, Thinning, unreadable

_LAS_ERRORS = (laspy.errors.LaspyException, lazrs.LazrsError, ValueError, EOFError, OSError,
               struct.error)


def read_las(path: Path, max_points: int | None) -> GatheredCloud:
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
            thin = Thinning(total, max_points)
            extra = list(header.point_format.extra_dimension_names)
            scan_dim = next((n for n in common.SCAN_NAMES if n in extra), None)
            object_dim = common.OBJECT_NAME if common.OBJECT_NAME in extra else None
            for name in (scan_dim, object_dim):
                if name is not None and not np.issubdtype(
                        header.point_format.dimension_by_name(name).dtype, np.integer):
                    raise InputError(f"extra dimension '{name}' must be an integer", path=path)
            # point_source_id is 16 bit: keep it raw, rank it once all is read
            gather = Gather(path, thin.want, scan=True, object_id=object_dim is not None,
                            scan_dtype=np.int32 if scan_dim else np.uint16)

            def transform(block: np.ndarray) -> None:
                block *= scale
                block += offset

            done = 0
            for chunk in las.chunk_iterator(common.CHUNK):
                rec = chunk.array
                keep = thin.pick(len(rec))
                gather.add([rec["X"], rec["Y"], rec["Z"]], keep,
                           scan=rec[scan_dim or "point_source_id"],
                           object_id=rec[object_dim] if object_dim else None,
                           transform=transform, finite=True)
                done += len(rec)
    except _LAS_ERRORS as ex:
        raise unreadable("LAS/LAZ", path, ex) from None
    if done != total:
        raise InputError(f"holds {done} of the {total} points its header announces "
                         "(truncated?)", path=path)
    cloud = gather.finish()
    if scan_dim is None:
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
